"""Writing a run's results: CSV with a units sidecar, parameters, summary, plots."""

from __future__ import annotations

import csv
import json
from pathlib import Path


def write_results(result, out: Path, plots: bool = True) -> None:
    out.mkdir(parents=True, exist_ok=True)
    names = list(result.columns)
    with (out / "results.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["time", *names])
        columns = [result.t] + [result.columns[n] for n in names]
        for row in zip(*columns, strict=True):
            writer.writerow([f"{x:.12g}" for x in row])
    units = {"time": "s", **result.units}
    (out / "units.json").write_text(json.dumps(units, indent=2) + "\n")
    (out / "parameters.json").write_text(json.dumps(result.parameters, indent=2) + "\n")
    summary = {"scenario": str(result.scenario.path), "complete": result.complete,
               "stop_time_s": float(result.t[-1]), "strokes": result.metrics}  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if plots and result.complete:
        from ..report.plots import run_figures

        run_figures(result, out)

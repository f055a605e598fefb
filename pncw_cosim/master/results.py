"""Writing a run's results: CSV with a units sidecar, parameters, summary, plots."""

from __future__ import annotations

import json
from pathlib import Path

from ..report.tables import write_signals


def write_results(result, out: Path, plots: bool = True) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_signals(out, result.t, result.columns, result.units)
    (out / "parameters.json").write_text(json.dumps(result.parameters, indent=2) + "\n")
    summary = {
        "scenario": str(result.scenario.path),
        "complete": result.complete,
        "stop_time_s": float(result.t[-1]),
        "strokes": result.metrics,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if plots and result.complete:
        from ..report.plots import run_figures

        run_figures(result, out)

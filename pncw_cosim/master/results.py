"""Writing a run's results: CSV with a units sidecar, parameters, summary, plots.

A run's folder appears whole or not at all: everything is written into a fresh folder beside
it and moved into place at the end, so a reader never sees a half-written folder and an
older run in the same place stays whole until the new one replaces it.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from ..report.tables import write_signals
from .runner import remove_stale


def check_output_folder(out: Path) -> None:
    """OSError before a run when its results could not be written to out."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OSError(f"--out {out}: exists and is a file, expected a folder for the results")
    parent = out.parent if out.parent != Path("") else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OSError(f"--out {out}: the folder {parent} is not writable")


def mark_superseded(out: Path) -> None:
    """Before a new run into out: an older run there says that a newer one started, so that
    if the new run is killed (nothing can be written then) the old one does not look current."""
    summary = Path(out) / "summary.json"
    try:
        document = json.loads(summary.read_text())
    except (OSError, ValueError):
        return
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    document["superseded"] = f"a newer run into this folder started at {stamp}"
    staged = summary.with_name(f".summary.json.{os.getpid()}")
    staged.write_text(json.dumps(document, indent=2) + "\n")
    os.replace(staged, summary)


def write_results(
    result, out: Path, plots: bool = True, reason: str | None = None, overrides: dict | None = None
) -> None:
    """Write a run (complete or not, with the reason it stopped) to the folder out."""
    out = Path(out)
    check_output_folder(out)
    remove_stale(out.parent, f".{out.name}.")
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.{os.getpid()}-", dir=out.parent))
    try:
        write_signals(staging, result.t, result.columns, result.units)
        parameters = json.dumps(result.parameters, indent=2) + "\n"
        (staging / "parameters.json").write_text(parameters)
        summary = {
            "scenario": str(result.scenario.path),
            "complete": result.complete,
            "reason": reason,
            "overrides": overrides or {},
            "stop_time_s": float(result.t[-1]),
            "strokes": result.metrics,
        }
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if plots and result.complete:
            from ..report.plots import run_figures

            run_figures(result, staging, overrides)
        _replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _replace(staging: Path, out: Path) -> None:
    if not out.exists():
        os.replace(staging, out)
        return
    old = out.with_name(f".{out.name}.{os.getpid()}-old")
    os.replace(out, old)
    os.replace(staging, out)
    shutil.rmtree(old, ignore_errors=True)

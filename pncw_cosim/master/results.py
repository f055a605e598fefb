"""Writing a run's results: CSV with a units sidecar, parameters, summary, plots.

A run's folder appears whole or not at all: everything is written into a fresh folder beside
it (its marker first, :mod:`.outputs`) and swapped into place at the end, so a reader never
sees a half-written folder. A complete result is replaced only by a complete one: a failed
or interrupted run beside a complete one goes to ``OUT.incomplete-<date-time>/``, or nowhere
when it stopped before its first step.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from pathlib import Path

from ..report.plots import figures_wanted
from ..report.tables import write_signals
from ..version import __version__
from .outputs import (
    check_output_folder,
    done,
    not_written,
    recover,
    replace_folder,
    staging_folder,
    write_file,
    write_marker,
)

__all__ = [
    "check_output_folder",
    "mark_superseded",
    "run_identity",
    "run_state",
    "unmark_superseded",
    "write_results",
]


def run_state(out: Path) -> str | None:
    """ "complete" or "incomplete" for a run folder at out, None when there is none."""
    try:
        summary = json.loads((Path(out) / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or "complete" not in summary:
        return None
    return "complete" if summary["complete"] is True else "incomplete"


def run_identity(scenario) -> str:
    """What makes two runs the same: the scenario file's bytes, the loaded instances (FMU
    GUIDs, which name their sources, steps and parameters with the overrides), the wiring,
    the motion and this version. Stored in summary.json; a paper keeps runs of the same."""
    document = {
        "version": __version__,
        "file": hashlib.sha256(Path(scenario.path).read_bytes()).hexdigest(),
        "instances": {
            name: [inst.guid, inst.step, inst.parameters]
            for name, inst in scenario.instances.items()
        },
        "coupling": [scenario.coupling, scenario.base_step, scenario.order],
        "connections": [str(c) for c in scenario.connections],
        "stop_time": scenario.stop_time,
        "motion": scenario.motion,
        "record": scenario.record,
    }
    text = json.dumps(document, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def mark_superseded(out: Path, note: str | None = None, name: str = "summary.json") -> str | None:
    """Before a new run into out: an older run there says that a newer one started (note,
    by default with the time), so that if the new run is killed (nothing can be written
    then) the old one does not look current. Returns the note it had before (for
    :func:`unmark_superseded`); nothing happens without a result at out/name (a JSON
    object: summary.json, or a paper's paper.json)."""
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    note = note or f"a newer run into this folder started at {stamp}"
    return _set_superseded(Path(out) / name, note)


def unmark_superseded(out: Path, previous: str | None, name: str = "summary.json") -> None:
    """Put back the note an older result had before :func:`mark_superseded` (None: none)."""
    _set_superseded(Path(out) / name, previous)


def _set_superseded(path: Path, note: str | None) -> str | None:
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(document, dict):
        return None
    previous = document.pop("superseded", None)
    if note is not None:
        document["superseded"] = note
    write_file(path, json.dumps(document, indent=2) + "\n")
    return previous


def write_results(
    result, out: Path, plots: bool = True, reason: str | None = None, overrides: dict | None = None
) -> Path | None:
    """Write a run (complete or not, with the reason it stopped) to the folder out; returns
    the folder written: out, or beside it when out holds a complete run and this one is
    not; None when it stopped before its first step and out holds a run already."""
    out = Path(out)
    recover(out)
    target = _target(result, out)
    if target is None:
        return None
    staging = staging_folder(out)  # named after out: a killed write's is found by recover
    name = "results.csv"
    try:
        write_marker(staging, "run")
        write_signals(staging, result.t, result.columns, result.units)
        done("write results.csv")
        name = "parameters.json"
        (staging / name).write_text(json.dumps(result.parameters, indent=2) + "\n")
        done(f"write {name}")
        name = "summary.json"
        (staging / name).write_text(
            json.dumps(_summary(result, reason, overrides), indent=2) + "\n"
        )
        done(f"write {name}")
        name = "figures"
        if result.complete and figures_wanted(plots):
            from ..report.plots import run_figures

            run_figures(result, staging, overrides)
            done("write figures")
        name = target.name
        replace_folder(staging, target)
    except OSError as exc:
        raise not_written(target / name if name != target.name else target, exc) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _summary(result, reason: str | None, overrides: dict | None) -> dict:
    return {
        "scenario": str(result.scenario.path),
        "complete": result.complete,
        "reason": reason,
        "overrides": overrides or {},
        "identity": run_identity(result.scenario),
        "stop_time_s": float(result.t[-1]),
        **({} if result.metrics is None else {"strokes": result.metrics}),  # None: no strokes
        **({"stepping": _stepping(result.timing)} if "loop" in result.timing else {}),
        **result.extra,
    }


def _stepping(timing: dict) -> dict:
    """Which loop stepped the run and the FMI version(s) of its instances (no times: the
    summary of a run is the same for the same run)."""
    return {key: timing[key] for key in ("loop", "fmi") if key in timing}


def _target(result, out: Path) -> Path | None:
    state = run_state(out)
    if not result.complete and len(result.t) <= 1 and state is not None:
        return None  # stopped before its first step: nothing worth an earlier run's place
    if result.complete or state != "complete":
        return out
    stamp = time.strftime("%Y%m%d-%H%M%S")
    beside = out.with_name(f"{out.name}.incomplete-{stamp}")
    count = 1
    while beside.exists():
        count += 1
        beside = out.with_name(f"{out.name}.incomplete-{stamp}-{count}")
    return beside

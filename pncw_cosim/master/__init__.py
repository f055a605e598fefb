"""The co-simulation master: scenario files, the stepping loop, results."""

from __future__ import annotations

import tomllib
from pathlib import Path

from .runner import RunError, RunResult, run_scenario_object
from .scenario import ScenarioError, default_fmu_dir, load_scenario

__all__ = ["RunError", "RunResult", "ScenarioError", "load_scenario", "run_scenario"]


def _fmu_names(path: Path) -> list[str]:
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return []  # load_scenario reports it
    tables = data.get("instances", {})
    names = [t.get("fmu") for t in tables.values() if isinstance(t, dict)]
    return [n for n in names if isinstance(n, str) and not n.endswith(".fmu")]


def run_scenario(
    path, *, out=None, fmu_dir=None, overrides=None, build=True, progress=None, plots=True
) -> RunResult:
    """Run a scenario file; returns a RunResult (signals as arrays, units, metrics).

    out: a folder for results.csv, units, parameters.json, summary.json and PNG plots.
    fmu_dir: where the FMUs are (default: fmus/ beside the scenarios/ folder, else ./fmus);
    with build=True the FMUs the scenario names are built there when missing or older than
    their sources. overrides: {"instance.parameter": value, "motion.v_max": value}.
    On failure a RunError carries the partial result, which is written to out first.
    """
    from ..fmu.build import ensure_built
    from .experiment import stop_time_of, summary_of
    from .results import write_results

    path = Path(path)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir(path)
    if build:
        ensure_built(fmu_dir, _fmu_names(path), log=lambda m: progress and progress(m))
    scenario = load_scenario(path, fmu_dir=fmu_dir, overrides=overrides)
    try:
        result = run_scenario_object(scenario, stop_time_of(scenario))
    except RunError as exc:
        if out is not None and exc.result is not None:
            write_results(exc.result, Path(out), plots=False)
        raise
    result.metrics = summary_of(result)
    if out is not None:
        write_results(result, Path(out), plots=plots)
    return result

"""The co-simulation master: scenario files, the stepping loop, results."""

from __future__ import annotations

import contextlib
import math
import time
import warnings
from pathlib import Path

from .runner import STOP, Interrupted, RunError, RunResult, SetupError, run_scenario_object
from .scenario import (
    ScenarioError,
    default_fmu_dir,
    load_scenario,
    read_toml,
    resolve_scenario,
)

__all__ = [
    "STOP",
    "Interrupted",
    "RunError",
    "RunResult",
    "ScenarioError",
    "SetupError",
    "export_ssp",
    "load_scenario",
    "prepare_scenario",
    "run_scenario",
]


def _fmu_names(path: Path) -> list[str]:
    """The FMUs a scenario file names by model name (built when missing); an SSP archive
    carries its own."""
    if Path(path).suffix == ".ssp":
        return []
    try:
        data = read_toml(Path(path))  # bounded: a FIFO or /dev/zero is refused at once
    except ScenarioError:
        return []  # load_scenario reports it
    tables = data.get("instances", {})
    if not isinstance(tables, dict):
        return []  # load_scenario reports it
    names = [t.get("fmu") for t in tables.values() if isinstance(t, dict)]
    return [n for n in names if isinstance(n, str) and not n.endswith(".fmu")]


def _fmi_of(path: Path) -> int:
    """The FMI version a scenario file's FMUs named by model name are built for (``fmi``)."""
    if Path(path).suffix == ".ssp":
        return 2
    try:
        fmi = read_toml(Path(path)).get("fmi", 2)
    except ScenarioError:
        return 2  # load_scenario reports it
    return int(fmi) if fmi in (2, 3) else 2  # load_scenario reports another value


#: the largest results a run writes unless forced (the paper's runs: about 1 MB each)
MAX_RESULTS_BYTES = 1e9
#: the largest record a run keeps in memory, forced or not
MAX_RECORD_BYTES = 4e9


def run_scenario(
    path,
    *,
    out=None,
    fmu_dir=None,
    overrides=None,
    build=True,
    progress=None,
    plots=True,
    force=False,
) -> RunResult:
    """Run a scenario file; returns a RunResult (signals as arrays, units, metrics).

    out: a folder for results.csv, units, parameters.json, summary.json and PNG plots;
    refused (OutputError) before any work when it is not empty and not a run folder of this
    tool, or a protected place (``.``, a parent of the working folder, home, ``/``).
    fmu_dir: where the FMUs are (default: fmus/ beside the scenarios/ folder, else ./fmus);
    with build=True the FMUs the scenario names are built there when missing or older than
    their sources. overrides: {"instance.parameter": value, "motion.v_max": value}.
    On failure a RunError carries the partial result, written first to out, or, when out
    holds a complete run, beside it (``OUT.incomplete-<date-time>``; not at all if it
    stopped before its first step); ``exc.written`` is that folder or None.
    force: run even when the estimated results.csv exceeds MAX_RESULTS_BYTES.
    progress: ``progress(text: str) -> None``, called with the FMU build's messages, warnings
    and,
    about twice a second while stepping, with the simulated time, the share done, the speed
    and the time left (the CLI prints the same lines).
    """
    from .experiment import check_times, stop_time_of, summary_of, warnings_of
    from .results import check_output_folder, mark_superseded, write_results

    path = resolve_scenario(path)
    if out is not None:
        out = check_output_folder(Path(out), "run")  # before the run, not after it
    scenario = prepare_scenario(
        path, fmu_dir=fmu_dir, overrides=overrides, build=build, progress=progress
    )
    stop = stop_time_of(scenario)
    check_times(scenario, stop)
    for warning in [*_check_size(scenario, stop, force), *warnings_of(scenario)]:
        warnings.warn(warning, stacklevel=2)
        if progress is not None:
            progress(f"warning: {warning}")
    previous = mark_superseded(out) if out is not None else None
    replaced = False  # whether out now holds this run (else the older one gets its note back)
    try:
        try:
            result = run_scenario_object(scenario, stop, _stepping(progress, stop))
        except RunError as exc:
            if scenario.overrides and not isinstance(exc, Interrupted):  # the likely cause
                exc.args = (f"{exc} (overrides in force: {scenario.overrides_text()})",)
            if exc.result is not None:  # the strokes that finished keep their metrics
                exc.result.metrics = summary_of(exc.result)
                if out is not None:
                    _keep_partial(exc, out, overrides)
                    replaced = exc.written == out
            raise
        result.metrics = summary_of(result)
        if out is not None:
            replaced = write_results(result, out, plots=plots, overrides=overrides) == out
    finally:
        if out is not None and not replaced:
            from .results import unmark_superseded

            with contextlib.suppress(OSError):
                unmark_superseded(out, previous)
    return result


def prepare_scenario(path, *, fmu_dir=None, overrides=None, build=True, progress=None):
    """The loaded scenario of a run (with overrides), its FMUs built first when missing or
    older than their sources (build=True)."""
    from ..fmu.build import ensure_built
    from ..fmu.trust import temp_root

    temp_root()  # a TMPDIR others could swap scratch folders in is refused before any work
    path = resolve_scenario(path)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir(path)
    if build:
        log = lambda m: progress and progress(m)  # noqa: E731
        ensure_built(fmu_dir, _fmu_names(path), log=log, fmi=_fmi_of(path))
    return load_scenario(path, fmu_dir=fmu_dir, overrides=overrides)


def _keep_partial(exc: RunError, out: Path, overrides) -> None:
    """Write a failed or interrupted run's partial result; exc.written says where (None:
    nowhere, it stopped before its first step beside a complete run)."""
    from .results import write_results

    exc.written = write_results(exc.result, out, False, str(exc), overrides)
    if exc.written is not None and exc.written != out and exc.args:
        kept = f"the results so far are in {exc.written}/, {out}/ keeps the complete earlier run"
        exc.args = (f"{exc.args[0]}; {kept}",)


def export_ssp(path, out, *, fmu_dir=None, overrides=None, build=True, progress=None) -> Path:
    """Write a scenario (with overrides) as an SSP 1.0 archive at out; returns its path.

    The FMUs are built first when missing or stale (build=True), as for a run; the archive
    runs in our master (``run_scenario("rig.ssp")``) bit for bit as the scenario does.
    """
    from .experiment import check_times, stop_time_of
    from .outputs import check_output_file
    from .ssp.writer import write_ssp

    path = resolve_scenario(path)
    if Path(path).suffix == ".ssp":
        raise ScenarioError(path, None, None, "a scenario file (.toml) to export, not an archive")
    check_output_file(Path(out))  # before the build: never onto a file this tool did not write
    scenario = prepare_scenario(
        path, fmu_dir=fmu_dir, overrides=overrides, build=build, progress=progress
    )
    stop = stop_time_of(scenario)
    check_times(scenario, stop)
    return write_ssp(scenario, stop, Path(out))


def _stepping(progress, stop: float):
    """The stepping loop's progress(k, n) as text for progress(text), twice a second; the
    speed counts from the first call (stepping only, not the set-up), "…" until known."""
    if progress is None:
        return None
    first: list = []  # (time, k) of the first call: the loop has started
    last = [0.0]

    def report(k: int, n: int) -> None:
        now = time.perf_counter()
        if not first:
            first.append((now, k))
            last[0] = now
        if now - last[0] < 0.5 and k < n:
            return
        last[0] = now
        simulated = stop * k / n
        wall, stepped = now - first[0][0], stop * (k - first[0][1]) / n
        speed = "…x real time, … s left"
        if wall > 0 and stepped > 0:
            rate = stepped / wall
            speed = f"{rate:.1f}x real time, {(stop - simulated) / rate:.1f} s left"
        progress(f"t = {simulated:.2f} s of {stop:.2f} s ({100 * k / n:.0f} %), {speed}")

    return report


#: the paper's runs: 2.4-5.1 s of simulated time, about 1 MB of results.csv
LARGE_STOP_TIME, LARGE_RESULTS_BYTES = 60.0, 50e6


def _check_size(scenario, stop: float, force: bool) -> list[str]:
    """ScenarioError before a run whose record would not fit in memory, or whose results.csv
    would exceed MAX_RESULTS_BYTES unless forced (each with its estimate); warnings for a run
    far larger than the paper's."""
    rows = math.ceil(stop / scenario.base_step - 1e-9) + 1
    outputs = sum(
        1
        for inst in scenario.instances.values()
        for v in inst.variables.values()
        if v.causality == "output"
    )
    record = rows * outputs * 8
    csv = rows * (len(scenario.record) + 1) * 24  # up to 17 digits, sign, exponent, comma
    key, value = "stop_time", stop
    if record > MAX_RECORD_BYTES:
        raise ScenarioError(
            scenario.path,
            key,
            value,
            f"a run whose record fits in memory: "
            f"{rows} samples of {outputs} outputs need {record / 1e9:.3g} GB, "
            f"at most {MAX_RECORD_BYTES / 1e9:g} GB",
        )
    if csv > MAX_RESULTS_BYTES and not force:
        raise ScenarioError(
            scenario.path,
            key,
            value,
            f"results of at most "
            f"{MAX_RESULTS_BYTES / 1e9:g} GB: {rows} samples of "
            f"{len(scenario.record)} signals make about {csv / 1e9:.3g} GB of "
            "results.csv (record fewer variables, or --force)",
        )
    if stop > LARGE_STOP_TIME or csv > LARGE_RESULTS_BYTES:
        return [
            f"a long run: {stop:g} s simulated in {rows - 1} steps, about {csv / 1e6:.3g} MB "
            "of results.csv (the paper's runs: 2.4-5.1 s, about 1 MB)"
        ]
    return []

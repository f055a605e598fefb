"""One case of a study, as a worker runs it: FMUs from bytes (cached by their hash), the
scenario with the case's overrides, one row of metrics. Never raises: a failing case is a
row with status "failed" and its error."""

from __future__ import annotations

import os
import time
import zlib
from pathlib import Path

from ..components import declared_options
from ..fmu.trust import WRITTEN, scratch_folder
from ..master import load_scenario, run_scenario
from ..master.experiment import physical_parameters
from ..metrics import experiment_row, rest_ripple, run_summary
from ..physics.choices import CONTROL_LAWS, SPOOL_MODELS, TANK_MODELS
from ..report.tables import csv_text

#: the metric columns every row has (besides the per-window ones)
SUMMARY = ("peak_kPa", "limit_cycle_kPa")


def worker_folder(fmu_hash: str, fmus: dict[str, bytes], scenario: tuple[str, str]) -> Path:
    """The worker's copy of the FMUs and the scenario file (no shared file system assumed),
    in this process's private scratch folder (``$TMPDIR/pncw-cosim-sweep-<pid>-*/<hash>``,
    made 0700 by the process, removed at its exit): each file written once per process and
    rewritten should it change; no file another process left is used."""
    folder = scratch_folder("sweep") / fmu_hash
    folder.mkdir(exist_ok=True)
    for fmu_name, data in fmus.items():
        target = folder / f"{fmu_name}.fmu"
        if not WRITTEN.unchanged(target):  # the folder's hash fixes the FMUs' bytes
            WRITTEN.write(target, data)
    name, text = scenario
    WRITTEN.write(folder / name, text.encode())  # one name may hold another study's text
    return folder


def run_case(spec: dict, fmus: dict[str, bytes]) -> dict:
    """The row of one case: its number, key, axis values, status, error, wall time, metrics
    (and, with keep_traces, its recorded signals as compressed CSV under "_trace")."""
    # the axis values, and the parameter values they set (a diameter's area, a factor's value)
    row = {"case": spec["index"], "key": spec["key"], **spec["values"], **spec.get("set", {})}
    started = time.perf_counter()
    try:
        folder = worker_folder(spec["fmu_hash"], fmus, spec["scenario"])
        scenario = folder / spec["scenario"][0]
        run = _reference if spec["engine"] == "reference" else _cosim
        metrics, trace = run(scenario, folder, spec["overrides"])
        row |= {"status": "done", "error": "", **metrics}
        if spec.get("keep_traces"):
            row["_trace"] = _csv(*trace)
    except Exception as exc:  # a case that fails is recorded; the study goes on
        row |= {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        partial = getattr(getattr(exc, "result", None), "metrics", None)
        if partial:
            row |= _flatten(partial)
    row["wall_s"] = time.perf_counter() - started
    row["worker_pid"] = os.getpid()
    return row


def _flatten(summary: dict) -> dict:
    """Per-window metrics as columns "<window>.<metric>", and the largest over windows."""
    columns = {
        f"{window}.{key}": value
        for window, entry in summary.items()
        for key, value in entry.items()
        if key != "window_s"
    }
    largest = {k: v for k, v in experiment_row(summary).items() if k != "strokes"}
    peak = max(largest["max_pressure_rise_kPa"], largest["max_pressure_drop_kPa"])
    return {**columns, **largest, "peak_kPa": peak}


def _cosim(scenario: Path, folder: Path, overrides: dict):
    result = run_scenario(scenario, fmu_dir=folder, overrides=overrides, build=False, plots=False)
    metrics = _flatten(result.metrics)
    pressure = result.scenario.metrics.get("pressure")
    if pressure in result.columns:
        p = physical_parameters(result.scenario)
        windows = result.scenario.segments  # the last one, if any, is the rest
        metrics["limit_cycle_kPa"] = rest_ripple(result.t, result[pressure], p, windows) / 1e3
    return metrics, (result.t, result.columns)


def _reference(scenario_path: Path, folder: Path, overrides: dict):
    """The monolithic scipy reference for the scenario's parameters and options."""
    from ..studies.reference import simulate

    scenario = load_scenario(scenario_path, fmu_dir=folder, overrides=overrides)
    p = physical_parameters(scenario)
    options = _options_by_fmu(scenario)
    choices = {}
    if "CylinderTank" in options:
        choices["tank"] = TANK_MODELS.key(int(options["CylinderTank"]["tank_model"]))
    if "ServoValve" in options:
        choices["valve"] = SPOOL_MODELS.key(int(options["ServoValve"]["spool_dynamics"]))
    if "FuzzySMC" in options:
        controller = options["FuzzySMC"]
        choices["law"] = CONTROL_LAWS.key(int(controller["law"]))
        choices["noise_seed"] = int(controller["noise_seed"])
    method = "active" if "ServoValve" in options else "conventional"
    result = simulate(p, method, **choices)
    signals = {"pressure": result.signals["P_b"], "motor_force": result.signals["F_m"]}
    metrics = _flatten(run_summary(result.t, signals, p))
    metrics["limit_cycle_kPa"] = rest_ripple(result.t, result.signals["P_b"], p) / 1e3
    return metrics, (result.t, result.signals)


def _options_by_fmu(scenario) -> dict[str, dict]:
    """FMU name -> the options of its instance: the component's declared defaults and the
    scenario's values (the reference rig has one instance of each FMU)."""
    options: dict[str, dict] = {}
    for inst in scenario.instances.values():
        if inst.fmu in options:
            raise ValueError(f"the reference rig has one {inst.fmu}: instance {inst.name!r}")
        options[inst.fmu] = {**declared_options(inst.fmu), **inst.parameters}
    return options


def _csv(t, columns: dict) -> bytes:
    """time and the signals as CSV (as results.csv), deflated: a trace travels back to the
    client."""
    return zlib.compress(csv_text({"time": t, **columns}).encode())

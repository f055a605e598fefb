"""What the master asks the library about an experiment: its stop time and its metrics."""

from __future__ import annotations

from ..metrics import experiment_stop_time, experiment_warnings, run_summary
from ..params import PARAMETERS_BY_NAME, default_parameters


def physical_parameters(scenario):
    """The library parameter set with every instance's overrides of library parameters."""
    values = {}
    for inst in scenario.instances.values():
        values.update({k: v for k, v in inst.parameters.items() if k in PARAMETERS_BY_NAME})
    return default_parameters().replace(**values)


def stop_time_of(scenario) -> float:
    """The scenario's stop_time, or the end of the experiments' motion."""
    if scenario.stop_time is not None:
        return scenario.stop_time
    return experiment_stop_time(physical_parameters(scenario))


def warnings_of(scenario) -> list[str]:
    """Warnings about the scenario's experiment (e.g. a velocity limit it never reaches)."""
    return experiment_warnings(physical_parameters(scenario))


def summary_of(result) -> dict:
    """Per-stroke metrics of a run from its recorded signals."""
    scenario = result.scenario
    signals = {
        role: result.columns[name]
        for role, name in scenario.metrics.items()
        if name in result.columns
    }
    if "pressure" not in signals or "motor_force" not in signals:
        return {}
    windows = scenario.segments or None  # the scenario's segments, else the strokes
    return run_summary(result.t, signals, physical_parameters(scenario), windows=windows)

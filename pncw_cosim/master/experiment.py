"""What the master asks the library about an experiment: its stop time and its metrics; and
the checks that need the stop time or the FMUs' defaults (segments and steps within the run,
overrides far from their defaults)."""

from __future__ import annotations

from ..metrics import experiment_stop_time, experiment_warnings, run_summary
from ..params import PARAMETERS_BY_NAME, default_parameters
from .scenario import ScenarioError
from .schema import is_number

#: an override this many times its default (or this many times smaller) is likely in the
#: wrong unit (mm for m, bar for Pa): warned about, still run
SUSPECT_RATIO = 100.0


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
    """Warnings about the scenario's experiment (e.g. a velocity limit it never reaches) and
    its overrides (a value far from its default)."""
    return [*override_warnings(scenario), *experiment_warnings(physical_parameters(scenario))]


def override_warnings(scenario) -> list[str]:
    """One warning per Real override more than SUSPECT_RATIO times its default (the FMU's
    declared start value) or less than its 1/SUSPECT_RATIO; none for a zero default or
    value (a zero switches an effect off)."""
    found = []
    for key, value in scenario.overrides.items():
        default = _default(scenario, key)
        if default is None or not is_number(value) or value == 0 or default == 0:
            continue
        ratio = abs(value / default)
        if 1 / SUSPECT_RATIO <= ratio <= SUSPECT_RATIO:
            continue
        unit = scenario.override_unit(key)
        found.append(
            f"{key} = {value:g}{unit} is {ratio:.3g} times its default {default:g}{unit}: "
            "values are in SI units (m, not mm; Pa, not bar)"
        )
    return found


def _default(scenario, key: str) -> float | None:
    """The declared start value of the Real parameter an override sets."""
    var = scenario.overridden(key)
    if var is None or var.type != "Real" or var.start is None:
        return None
    return float(var.start)


def check_times(scenario, stop: float) -> None:
    """ScenarioError for a segment outside the run (0 <= from < to <= stop time) or an
    instance whose step is longer than the run."""
    for index, (_, _, end) in enumerate(scenario.segments):
        if end > stop + 1e-9:
            expected = f"a time within the run: from < to <= the stop time {stop:g} s"
            raise ScenarioError(scenario.path, f"segments[{index}].to", end, expected)
    for name, inst in scenario.instances.items():
        if inst.step > stop + 1e-9:
            expected = f"a step no longer than the run (stop time {stop:g} s)"
            raise ScenarioError(scenario.path, f"instances.{name}.step", inst.step, expected)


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

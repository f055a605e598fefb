"""Scenario files mutated at random (hypothesis): each either runs or is refused with one
ScenarioError naming file, key and value; nothing else escapes (no TypeError, no crash)."""

from __future__ import annotations

import json
import math
import tomllib

import pytest
from fmi_host import ROOT
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pncw_cosim.master import RunError, ScenarioError, load_scenario
from pncw_cosim.master.runner import run_scenario_object

BASE = tomllib.loads((ROOT / "scenarios" / "active.toml").read_text())


def toml_value(value) -> str:
    """A value as TOML (inline tables for tables): enough for the mutated scenarios."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_document(data: dict) -> str:
    return "\n".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items()) + "\n"


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, (*prefix, i))


PATHS = [p for p in _paths(BASE) if p]
scalars = st.one_of(
    st.integers(-(10**400), 10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(
        [
            0,
            1,
            -1,
            1e-300,
            1e12,
            0.001,
            0.01,
            2.0,
            "x",
            "",
            "plant.P_b",
            "plant.F_f -> plant.F_m",
            "gauss-seidel",
            "CylinderTank",
        ]
    ),
    st.text(max_size=12),
    st.booleans(),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=6,
)


def _mutated(path, value, delete: bool) -> dict:
    data = json.loads(json.dumps(BASE))
    target = data
    for key in path[:-1]:
        target = target[key]
    if delete and isinstance(target, dict):
        target.pop(path[-1], None)
    else:
        target[path[-1]] = value
    return data


@settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(path=st.sampled_from(PATHS), value=values, delete=st.booleans())
def test_a_mutated_scenario_runs_or_is_refused_with_a_scenario_error(
    fmu_dir, tmp_path_factory, path, value, delete
):
    folder = tmp_path_factory.mktemp("fuzz")
    scenario_file = folder / "active.toml"
    try:
        text = toml_document(_mutated(path, value, delete))
        tomllib.loads(text)
    except (ValueError, TypeError, RecursionError):
        event("not expressible in TOML")
        return  # nothing to test
    scenario_file.write_text(text)
    try:
        scenario = load_scenario(scenario_file, fmu_dir=fmu_dir)
    except ScenarioError as exc:
        assert str(scenario_file) in str(exc) and "key '" in str(exc)
        event("refused: ScenarioError")
        return
    try:
        run_scenario_object(scenario, min(scenario.stop_time or 0.02, 0.02))
        event("ran")
    except RunError as exc:  # it ran, and an FMU refused a value: a clean stop
        assert exc.instance and str(exc)
        event("ran, stopped by an FMU's refusal")


def test_an_algebraic_loop_is_refused_naming_the_cycle(fmu_dir, tmp_path):
    text = (ROOT / "scenarios" / "active.toml").read_text()
    looped = tmp_path / "loop.toml"
    looped.write_text(
        text.replace(
            '"plant.z -> ctrl.z",', '"plant.z -> ctrl.z",\n    "plant.F_f -> plant.F_m",'
        ).replace('"drive.F_m -> plant.F_m",', "")
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(looped, fmu_dir=fmu_dir)
    assert "plant.F_f -> plant.F_m -> plant.F_f" in str(info.value) and "algebraic loop" in str(
        info.value
    )

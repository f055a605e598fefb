"""The components as declared: each model's outputs are its declared outputs, its inputs'
start values are the rig's equilibrium, its options are the enumerations'."""

from __future__ import annotations

import pytest

from pncw_cosim.components import COMPONENTS, component
from pncw_cosim.components.base import DEFAULT_STOP_TIME, RESOURCES
from pncw_cosim.metrics import experiment_stop_time
from pncw_cosim.params import PARAMETERS_BY_NAME, default_parameters
from pncw_cosim.physics.drive import balance_force
from pncw_cosim.shipped import shipped_scenarios

P = default_parameters()


def _declared(module, causality: str) -> dict:
    return {v.name: v for v in module.VARIABLES if v.causality == causality}


def _model(module):
    parameters = _declared(module, "parameter")
    options = {n: v.start for n, v in parameters.items() if n not in PARAMETERS_BY_NAME}
    options[RESOURCES] = str(shipped_scenarios())  # where an FMU's shipped files are
    inputs = {n: v.start for n, v in _declared(module, "input").items()}
    model = module.MODEL(P, options)
    model.reset(inputs)
    return model, inputs


@pytest.mark.parametrize("name", COMPONENTS)
def test_a_model_outputs_exactly_its_declared_outputs(name):
    module = component(name)
    model, inputs = _model(module)
    declared = set(_declared(module, "output"))
    assert set(model.outputs(0.0, inputs)) == declared
    model.step(0.0, 1e-2, inputs)
    assert set(model.outputs(1e-2, inputs)) == declared


@pytest.mark.parametrize("name", COMPONENTS)
def test_the_input_start_values_are_the_rig_s_equilibrium(name):
    # at the start values nothing moves: the plant holds z_top and P_d, the valve is shut,
    # the drive holds the balance, the controller commands nothing
    module = component(name)
    model, inputs = _model(module)
    model.step(0.0, 1e-2, inputs)
    out = model.outputs(1e-2, inputs)
    expected = {
        "z": P.z_top,
        "z_dot": 0.0,
        "P_b": P.P_d,
        "mdot_v": 0.0,
        "x_v": 0.0,
        "u": 0.0,
        "z_ref": P.z_top,
        "v_ref": 0.0,
        "F_m": balance_force(P),
    }
    for key, value in expected.items():
        if key in out:
            assert out[key] == pytest.approx(value, abs=1e-9 * max(1.0, abs(value))), key


@pytest.mark.parametrize("name", COMPONENTS)
def test_options_are_the_enumerations_keys(name):
    for v in component(name).VARIABLES:
        if v.type != "Integer":
            continue
        if not v.choices:  # a whole number, not a choice (a seed): its declared range
            assert v.minimum is not None and v.maximum is not None and v.minimum <= v.start
            continue
        assert v.maximum == len(v.choices) - 1 and v.minimum == 0
        for i, key in enumerate(v.choices):
            assert f"{i} = {key} (" in v.description


def test_the_proposed_stop_time_is_the_default_motion_s_end():
    trapezoid = (P.z_top - P.z_bottom) / P.v_max + P.v_max / P.a_max  # v_max is reached
    assert experiment_stop_time(P) == DEFAULT_STOP_TIME
    assert pytest.approx(3 * P.t_dwell + 2 * trapezoid, rel=1e-12) == DEFAULT_STOP_TIME

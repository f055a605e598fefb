"""The FMUs give the same answer in every host: their own clock, their own sampling
instants, a sane start, the standard's calling sequence, checked states, bounded work."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from fmi_host import NAMES, ROOT, load
from fmpy.fmi1 import FMICallException

from pncw_cosim.master import run_scenario
from pncw_cosim.studies.reference_results import CASES, read_csv

STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR = 1, 2, 3


def refused(call, *args, status=STATUS_ERROR, **kwargs):
    with pytest.raises(FMICallException) as info:
        call(*args, **kwargs)
    assert info.value.status == status
    return info.value


def started(fmus, name, label, **start):
    inst = load(fmus[name], label)
    inst.initialise(**start)
    return inst


# --- the FMU's own clock ----------------------------------------------------------------------


@pytest.mark.parametrize("point", [0.5e-3, 2e-3, -1e-3, math.nan, math.inf])
def test_a_communication_point_that_is_not_the_fmu_s_time_is_refused(fmus, point):
    inst = started(fmus, "LinearMotor", f"point-{point}")
    inst.step(1e-3)
    refused(inst.fmu.doStep, point, 1e-3)
    assert any("is not this FMU's time 0.001 s" in m for m in inst.messages())
    inst.fmu.doStep(1e-3, 1e-3)  # its own time still works


def test_a_time_a_few_ulps_off_is_the_fmu_s_time(fmus):
    inst = started(fmus, "LinearMotor", "ulps")
    t = 0.0
    for _ in range(500):
        inst.fmu.doStep(t, 1e-3)
        t += 1e-3  # accumulates: 0.5000000000000003 at the dwell's end
    assert t != 0.5 and inst.get("z_ref") == inst.get("z_top")  # the motion not started early
    inst.fmu.doStep(t, 1e-3)
    assert inst.get("v_ref") < 0.0  # and then it starts


def test_a_step_that_is_not_whole_ticks_is_refused(fmus):
    inst = started(fmus, "ServoValve", "ticks")
    refused(inst.fmu.doStep, 0.0, 1.5e-7)
    assert any("is not a whole number of 1 us ticks" in m for m in inst.messages())


def test_a_rewind_through_a_state_is_legal(fmus):
    inst = started(fmus, "CylinderTank", "rewind")
    state = inst.fmu.getFMUstate()
    inst.set(F_m=400.0)
    for k in range(5):
        inst.fmu.doStep(k * 1e-3, 1e-3)
    after = inst.get("z")
    inst.fmu.setFMUstate(state)
    inst.set(F_m=400.0)
    for k in range(5):
        inst.fmu.doStep(k * 1e-3, 1e-3)  # from the state's time, 0
    assert inst.get("z") == after
    inst.fmu.reset()
    inst.initialise()
    inst.fmu.doStep(0.0, 1e-3)  # after fmi2Reset the FMU's time is 0 again


def _trace(fmus, name: str, arithmetic: str) -> list[list[float]]:
    """The FMU's outputs on its reference input, the host's time made by ``arithmetic``."""
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    keys = [k for k in inputs if k != "time"]
    outputs = [k for k in expected if k != "time"]
    inst = load(fmus[name], f"arith-{name}-{arithmetic}")
    inst.initialise(**CASES[name][0])
    t, ns, rows = 0.0, 0, []
    for k in range(len(inputs["time"]) - 1):
        inst.set(**{key: inputs[key][k] for key in keys})
        inst.fmu.doStep(t, 1e-3)
        rows.append([float(inst.get(key)) for key in outputs])
        if arithmetic == "product":
            t = (k + 1) * 1e-3
        elif arithmetic == "sum":
            t += 1e-3
        else:  # libcosim's: integer nanoseconds
            ns += 1_000_000
            t = ns / 1e9
    return rows


@pytest.mark.parametrize("name", NAMES)
def test_every_time_arithmetic_gives_bit_identical_outputs(fmus, name):
    product = _trace(fmus, name, "product")
    assert _trace(fmus, name, "sum") == product
    assert _trace(fmus, name, "nanoseconds") == product


# --- timing that hosts cannot change ----------------------------------------------------------


def test_the_controller_stepped_at_1_ms_gives_our_master_s_result(fmu_dir, tmp_path):
    text = (ROOT / "scenarios" / "active.toml").read_text()
    fine = tmp_path / "active_ctrl_1ms.toml"
    fine.write_text(text.replace("step = 0.01  # s: 100 Hz, as on the rig", "step = 0.001"))
    assert fine.read_text() != text
    ours = run_scenario(ROOT / "scenarios" / "active.toml", fmu_dir=fmu_dir)
    host = run_scenario(fine, fmu_dir=fmu_dir)
    for key in ("plant.P_b", "ctrl.u", "valve.mdot_v"):
        np.testing.assert_array_equal(host[key], ours[key], err_msg=key)


def test_a_step_hiding_a_sampling_instant_warns_once(fmus):
    inst = started(fmus, "FuzzySMC", "three-ms")
    statuses = [inst.fmu.fmi2DoStep(inst.fmu.component, k * 3e-3, 3e-3, 1) for k in range(8)]
    assert statuses.count(STATUS_WARNING) == 1 and set(statuses) <= {0, STATUS_WARNING}
    assert any("falls inside the step" in m and "ms late" in m for m in inst.messages())


# --- a sane start -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name,variable",
    [("FuzzySMC", "P_b"), ("ServoValve", "P_b"), ("LinearMotor", "z"), ("CylinderTank", "F_m")],
)
def test_an_input_outside_its_range_is_refused(fmus, name, variable):
    inst = load(fmus[name], f"range-{name}-{variable}")
    inst.fmu.setupExperiment(startTime=0.0)
    bad = 0.0 if variable == "P_b" else 1e9
    refused(inst.set, **{variable: bad})  # e.g. the zeros an SSP runner writes at start
    assert any(f"input '{variable}' = {bad!r}" in m for m in inst.messages())
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    inst.step(1e-3)  # the start value stayed in force: no division by zero


def test_the_velocity_window_is_seeded_from_the_first_sample(fmus):
    inst = load(fmus["FuzzySMC"], "seed")
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    inst.set(z=0.05, P_b=320e3)  # the first sample, far from the start value z_top
    inst.fmu.doStep(0.0, 1e-2)
    assert inst.get("z_dot_est") == 0.0 and abs(inst.get("u")) < 1e-9


# --- the calling sequence ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "call", ["setupExperiment", "enterInitializationMode", "exitInitializationMode"]
)
def test_initialisation_calls_after_initialisation_are_refused(fmus, call):
    inst = started(fmus, "CylinderTank", f"late-{call}")
    inst.set(F_m=300.0)
    inst.step(1e-3)
    z = inst.get("z")
    arguments = (0.0,) if call == "setupExperiment" else ()
    refused(getattr(inst.fmu, call), *arguments)
    assert inst.get("z") == z  # nothing changed
    inst.step(1e-3)


# --- checked states ---------------------------------------------------------------------------


def test_another_fmu_s_state_is_refused_before_anything_changes(fmus):
    plant = started(fmus, "CylinderTank", "state-plant")
    drive = started(fmus, "LinearMotor", "state-drive")
    state = plant.fmu.getFMUstate()
    refused(drive.fmu.setFMUstate, state)
    drive.step(1e-3)


def test_a_state_with_a_nan_inside_is_refused(fmus):
    import json

    inst = started(fmus, "ServoValve", "nan-state")
    data = bytes(inst.fmu.serializeFMUstate(inst.fmu.getFMUstate()))
    document = json.loads(data)
    document["state"]["model"]["x_v"] = float("nan")
    damaged = json.dumps(document).encode()
    refused(inst.fmu.deSerializeFMUstate, damaged)
    assert any("expected a finite number" in m or "not a serialized" in m for m in inst.messages())


# --- declared ranges and bounded work ---------------------------------------------------------


@pytest.mark.parametrize("value", [math.nan, 0.0, -1.0, 0.5, 1e-9])
def test_h_max_outside_its_declared_range_is_refused(fmus, value):
    inst = load(fmus["CylinderTank"], f"h_max-{value}")
    inst.fmu.setupExperiment(startTime=0.0)
    refused(inst.set, h_max=value)
    assert any("parameter 'h_max'" in m and "[1e-06, 0.01] s" in m for m in inst.messages())


@pytest.mark.parametrize("name,parameter", [("CylinderTank", "D_bore"), ("LinearMotor", "f_drive")])
def test_an_extreme_parameter_is_refused_with_its_name(fmus, name, parameter):
    inst = load(fmus[name], f"extreme-{parameter}")
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    try:
        inst.set(**{parameter: 1e300})
        refused(inst.fmu.exitInitializationMode)
    except FMICallException as exc:  # refused at the set call already
        assert exc.status == STATUS_ERROR
    assert any(parameter in m for m in inst.messages())


def test_a_sampling_rate_beyond_the_clock_is_refused(fmus):
    inst = load(fmus["FuzzySMC"], "f_s")
    inst.fmu.setupExperiment(startTime=0.0)
    refused(inst.set, f_s=1e9)
    assert any("parameter 'f_s' = 1000000000.0" in m for m in inst.messages())


@pytest.mark.parametrize("name", ["CylinderTank", "FuzzySMC"])
def test_a_huge_step_is_discarded_at_once(fmus, name):
    inst = started(fmus, name, f"huge-{name}")
    start = time.perf_counter()
    refused(inst.fmu.doStep, 0.0, 1e6, status=STATUS_DISCARD)
    assert time.perf_counter() - start < 5.0
    assert any("at most" in m for m in inst.messages())
    assert inst.fmu.getRealStatus(2) == 0.0  # fmi2LastSuccessfulTime


def test_with_debug_logging_off_a_discarded_step_still_says_why(fmus):
    inst = load(fmus["CylinderTank"], "quiet", logging_on=False)
    inst.initialise()
    refused(inst.fmu.doStep, 0.0, 1e6, status=STATUS_DISCARD)
    assert any("at most" in m for m in inst.messages())  # the reason reaches the host


def test_the_motor_force_stays_within_its_declared_bound(fmus):
    from fmpy import read_model_description

    md = read_model_description(str(fmus["LinearMotor"]))
    declared = next(v for v in md.modelVariables if v.name == "F_m")
    inst = load(fmus["LinearMotor"], "force-bound")
    inst.initialise(F_m_max=2e4)
    inst.set(z=-0.05, z_dot=-10.0)  # far below the reference: the servo saturates
    inst.step(1e-3)
    assert inst.get("F_m") == 2e4 <= float(declared.max)

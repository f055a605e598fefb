"""The FMUs: validation, units, reference results, state, collisions, bad calls."""

from __future__ import annotations

import shutil
import sys
import zipfile

import numpy as np
import pytest
from fmi_host import NAMES, ROOT, assert_equals_reference, build, load
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from pncw_cosim import __version__
from pncw_cosim.params import default_parameters
from pncw_cosim.physics.drive import balance_force
from pncw_cosim.studies.reference_results import CASES, read_csv, reference_result

STATUS_DISCARD, STATUS_ERROR = 2, 3


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_valid_and_complete(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == pytest.approx(1e-3)
    assert f"Version {md.version}, build " in md.description and md.version == __version__
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert len(md.outputs) == len(outputs) == len(md.initialUnknowns)


def test_parameter_descriptions_carry_their_provenance(fmus):
    md = read_model_description(str(fmus["CylinderTank"]))
    by_name = {v.name: v for v in md.modelVariables}
    assert "[calibrated:" in by_name["A_t"].description
    assert "[paper:" in by_name["M"].description and by_name["M"].start == "95"


@pytest.mark.parametrize("name", NAMES)
def test_stored_reference_results_are_the_library_s(name):
    inputs, outputs = reference_result(name)
    stored_in = read_csv(ROOT / "fmus" / name / "in.csv")
    stored_out = read_csv(ROOT / "fmus" / name / "out.csv")
    for table, stored in ((inputs, stored_in), (outputs, stored_out)):
        for key, values in table.items():
            np.testing.assert_array_equal(values, stored[key], err_msg=key)


@pytest.mark.parametrize("name", NAMES)
def test_fmu_reproduces_the_library_reference_result(fmus, name):
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    signal = np.zeros(len(inputs["time"]), dtype=[(k, float) for k in inputs])
    for key, values in inputs.items():
        signal[key] = values
    stop = CASES[name][1]
    options = dict(CASES[name][0])
    result = simulate_fmu(
        str(fmus[name]),
        stop_time=stop,
        output_interval=1e-3,
        input=signal,
        start_values=options,
        output=list(expected)[1:],
    )
    for key in list(expected)[1:]:
        assert_equals_reference(name, key, result[key].astype(float), expected[key])
    assert np.ptp(expected[list(expected)[1]]) > 0.0  # the reference is not trivial


# --- FMU state --------------------------------------------------------------------------------


def library_plant_trace(steps, F=200.0):
    """What drive_plant must give: the library's CylinderTank model on the same inputs."""
    from pncw_cosim.components.cylinder_tank import CylinderTankModel
    from pncw_cosim.params import default_parameters

    model = CylinderTankModel(default_parameters(), {"tank_model": 0, "h_max": 1e-3})
    model.reset({})
    out = []
    for k in range(steps):
        model.step(k * 1e-3, 1e-3, {"F_m": F, "mdot_v": 1e-3})
        o = model.outputs((k + 1) * 1e-3, {"F_m": F, "mdot_v": 1e-3})
        out.append((o["z"], o["z_dot"], o["P_b"]))
    return out


def drive_plant(inst, steps, F=200.0):
    out = []
    for _ in range(steps):
        inst.set(F_m=F, mdot_v=1e-3)
        inst.step(1e-3)
        out.append((inst.get("z"), inst.get("z_dot"), inst.get("P_b")))
    return out


@pytest.mark.parametrize("name", ["CylinderTank", "FuzzySMC"])
def test_restored_state_continues_bit_identically(fmus, name):
    inst = load(fmus[name], f"{name}-state")
    inst.initialise()
    drive = drive_plant if name == "CylinderTank" else drive_controller
    drive(inst, 37)
    state = inst.fmu.getFMUstate()
    t0 = inst.time
    first = drive(inst, 40)
    inst.fmu.setFMUstate(state)
    inst.time = t0
    assert drive(inst, 40) == first
    inst.fmu.freeFMUstate(state)


def drive_controller(inst, steps):
    out = []
    for _ in range(steps):
        inst.set(P_b=330e3 + 1e3 * np.sin(inst.time * 40), z=0.19 - 0.3 * inst.time)
        inst.step(1e-3)
        out.append((inst.get("u"), inst.get("S"), inst.get("z_dot_est")))
    return out


@pytest.mark.parametrize("name", ["CylinderTank", "FuzzySMC", "ServoValve"])
def test_serialised_state_restores_into_a_fresh_instance(fmus, name):
    drive = {"CylinderTank": drive_plant, "FuzzySMC": drive_controller, "ServoValve": drive_valve}[
        name
    ]
    a = load(fmus[name], f"{name}-a")
    a.initialise()
    drive(a, 23)
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    b = load(fmus[name], f"{name}-b")
    b.initialise()
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.time = a.time
    assert drive(b, 30) == drive(a, 30)


def drive_valve(inst, steps):
    out = []
    for _ in range(steps):
        inst.set(u=3.0 * np.sin(inst.time * 60), P_b=320e3)
        inst.step(1e-3)
        out.append((inst.get("x_v"), inst.get("mdot_v"), inst.get("m_supply")))
    return out


# --- collisions ---------------------------------------------------------------------------------


def test_all_four_fmus_and_two_instances_of_one_run_side_by_side(fmus):
    insts = {n: load(fmus[n], f"side-{n}") for n in NAMES}
    twin = load(fmus["CylinderTank"], "side-twin")
    for inst in [*insts.values(), twin]:
        inst.initialise()
    a = drive_plant(insts["CylinderTank"], 50, F=200.0)
    b = drive_plant(twin, 50, F=-200.0)
    assert a[-1][0] > 0.19 - 1e-9 > b[-1][0]  # each instance has its own state
    for inst in insts.values():
        inst.step(1e-3)


def test_two_builds_of_one_fmu_each_run_their_own_private_library(fmus, tmp_path):
    twin = build(tmp_path, ["ServoValve"], passthrough=True)["ServoValve"]  # another build
    a, b = load(fmus["ServoValve"], "build-a"), load(twin, "build-b")
    ids = {
        read_model_description(str(p)).description.split("build ")[-1].rstrip(".")
        for p in (fmus["ServoValve"], twin)
    }
    assert len(ids) == 2
    for inst in (a, b):
        inst.initialise()
    assert drive_valve(b, 20) == [(0.0, 0.0, 0.0)] * 20  # the twin's library: no physics
    assert all(x != 0.0 for x, _, _ in drive_valve(a, 20)[1:])  # beside it, the real one's
    for build_id in ids:
        assert f"pncw_cosim_{build_id}" in sys.modules


def test_fmu_ignores_the_host_s_own_pncw_cosim(fmus, monkeypatch):
    import pncw_cosim.physics.chamber
    import pncw_cosim.physics.plant

    expected = library_plant_trace(30, F=400.0)  # before the host's copy is tampered with
    monkeypatch.setattr(pncw_cosim.physics.chamber, "pressure_rate", lambda *a: 0.0)
    monkeypatch.setattr(pncw_cosim.physics.plant, "pressure_rate", lambda *a: 0.0)
    assert library_plant_trace(3, F=400.0)[-1][2] == 320e3  # the host's copy is broken
    inst = load(fmus["CylinderTank"], "host-import")
    inst.initialise()
    assert drive_plant(inst, 30, F=400.0) == expected  # the FMU runs its own physics


def test_fmu_ignores_the_host_s_own_pythonfmu(fmus, monkeypatch):
    import pythonfmu.fmi2slave

    def broken(*args, **kwargs):
        raise RuntimeError("the host's pythonfmu was used")

    monkeypatch.setattr(pythonfmu.fmi2slave.Fmi2Slave, "log", broken)
    inst = load(fmus["LinearMotor"], "host-pythonfmu")
    inst.initialise()
    with pytest.raises(FMICallException):
        inst.fmu.getReal([999])  # the FMU logs through its own pythonfmu
    assert any("value reference 999 does not exist" in m for m in inst.messages())
    inst.step(1e-3)


def test_earlier_extraction_folder_removed_mid_process(fmus, tmp_path):
    first_dir = tmp_path / "first"
    with zipfile.ZipFile(fmus["LinearMotor"]) as z:
        z.extractall(first_dir)
    first = load(fmus["LinearMotor"], "first", folder=str(first_dir))
    first.initialise()
    first.step(1e-3)
    shutil.rmtree(first_dir)
    later = load(fmus["CylinderTank"], "later")
    later.initialise()
    assert drive_plant(later, 10) == library_plant_trace(10)  # runs its own, intact code
    first.step(1e-3)  # the first FMU, already loaded, goes on too
    assert first.get("z_ref") == pytest.approx(0.19)


# --- calling discipline and bad input -----------------------------------------------------------


def survivor(fmus):
    inst = load(fmus["ServoValve"], f"survivor-{len(sys.modules)}")
    inst.initialise()
    return drive_valve(inst, 3)


def test_do_step_before_initialisation_is_refused(fmus):
    inst = load(fmus["CylinderTank"], "early")
    with pytest.raises(FMICallException) as info:
        inst.step(1e-3)
    assert info.value.status == STATUS_ERROR  # a call in the wrong state (FMI 2.0, 2.1.3)
    assert any("refused" in m and "instantiated" in m for m in inst.messages())
    assert survivor(fmus)


def test_fixed_parameter_after_initialisation_is_refused(fmus):
    inst = load(fmus["CylinderTank"], "late-param")
    inst.initialise()
    with pytest.raises(FMICallException) as info:
        inst.set(M=120.0)
    assert info.value.status == STATUS_ERROR
    assert any("'M' is fixed" in m for m in inst.messages())
    assert inst.get("M") == 95.0  # nothing changed
    assert survivor(fmus)


def test_wrong_value_reference_is_refused(fmus):
    inst = load(fmus["LinearMotor"], "bad-vr")
    inst.initialise()
    with pytest.raises(FMICallException) as info:
        inst.fmu.getReal([999])
    assert info.value.status == STATUS_ERROR
    assert any("value reference 999 does not exist" in m for m in inst.messages())
    assert survivor(fmus)


@pytest.mark.parametrize("name,value", [("V_b0", -1e-4), ("d_rod", 0.1), ("P_d", 50e3)])
def test_invalid_parameter_is_refused_naming_it(fmus, name, value):
    inst = load(fmus["CylinderTank"], f"bad-{name}")
    inst.fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException) as info:
        inst.set(**{name: value})
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
    assert info.value.status == STATUS_ERROR
    assert any(f"parameter '{name}' = {value!r}" in m for m in inst.messages())
    assert survivor(fmus)


def test_non_finite_input_is_refused_and_the_step_fails(fmus):
    inst = load(fmus["CylinderTank"], "nan-input")
    inst.initialise()
    with pytest.raises(FMICallException) as info:
        inst.set(F_m=float("nan"))
    assert info.value.status == STATUS_ERROR  # refused when set: the previous value stays
    assert any("input 'F_m' = nan N was refused" in m for m in inst.messages())
    assert inst.get("F_m") == pytest.approx(balance_force(default_parameters()))
    inst.step(1e-3)  # no latched refusal
    inst.set(F_m=0.0)
    inst.step(1e-3)
    assert np.isfinite(inst.get("P_b"))
    assert survivor(fmus)


def test_a_step_that_cannot_be_completed_fails_without_garbage(fmus):
    inst = load(fmus["CylinderTank"], "impossible")
    inst.initialise()
    before = inst.get("P_b"), inst.get("z")
    inst.set(mdot_v=-1.0)  # in range, but it empties the chamber within the step
    with pytest.raises(FMICallException) as info:
        inst.step(5e-3)
    assert info.value.status == STATUS_DISCARD
    assert (inst.get("P_b"), inst.get("z")) == before  # state left as it was
    assert any("could not be completed" in m for m in inst.messages())
    assert inst.fmu.getRealStatus(2) == 0.0  # fmi2LastSuccessfulTime: the step did not happen
    assert survivor(fmus)


@pytest.mark.parametrize("name", NAMES)
def test_interface_docs_are_generated_from_the_model_descriptions(fmus, name):
    from pncw_cosim.report.docgen import section
    from pncw_cosim.report.interface_docs import interface_table

    table = interface_table(fmus[name])
    assert section((ROOT / "docs" / "fmus.md").read_text(), f"interface-{name}") == table
    assert table in (ROOT / "fmus" / name / "README.md").read_text()


def test_integrator_settings_in_the_docs_are_the_code_s():
    from pncw_cosim.report.docgen import section
    from pncw_cosim.report.interface_docs import integrator_text

    assert section((ROOT / "docs" / "fmus.md").read_text(), "integrator") == integrator_text()


def test_debug_logging_and_its_categories(fmus):
    inst = load(fmus["ServoValve"], "categories")
    with pytest.raises(FMICallException) as info:
        inst.fmu.setDebugLogging(True, ["no such"])
    assert info.value.status == STATUS_ERROR
    assert any("log category 'no such' does not exist" in m for m in inst.messages())
    inst.fmu.setDebugLogging(True, ["logStatusError"])  # a known category: fmi2OK

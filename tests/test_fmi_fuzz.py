"""FMI calls cannot push the native FMUs into a wrong state: random call sequences from a C
host (no crash, no hang, no fmi2OK with nonsense), every single-bit flip of a serialized state
refused, outputs checked against their declared ranges, the experiment's times checked, the
last successful time after a warning, and FMU states bounded and freed with their instance.

The fuzz seed is PNCW_FUZZ_SEED (default below): a failure names it, its sequence and call.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmi_host import NAMES, load
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from test_no_crash import _unpacked
from test_standalone import CC, HOSTS, _no_python_command

from pncw_cosim.fmu.native import MAX_STATES_PER_INSTANCE, _digest

SEED = int(os.environ.get("PNCW_FUZZ_SEED", "20261217"))
SEQUENCES, CALLS = 300, 30
STATUS_DISCARD, STATUS_ERROR = 2, 3
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


@pytest.fixture(scope="session")
def fuzz_host(tmp_path_factory):
    """tests/hosts/fuzz_host.c compiled: random FMI calls, bit flips, failing conversions."""
    import fmpy

    exe = tmp_path_factory.mktemp("hosts") / "fuzz_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    command = [CC, "-O2", "-Wall", "-I", str(headers), "-o", str(exe), str(HOSTS / "fuzz_host.c")]
    subprocess.run([*command, "-ldl", "-lm"], check=True)
    return exe


def variable_spec(fmu: Path, path: Path) -> str:
    """The fuzz host's SPEC file of an FMU (reference, type, causality, declared range)."""
    kinds = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B", "String": "S"}
    lines = [
        f"{v.valueReference} {kinds[v.type]} {v.causality} "
        f"{'-inf' if v.min is None else v.min} {'inf' if v.max is None else v.max}"
        for v in read_model_description(str(fmu)).modelVariables
    ]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _report(proc) -> dict[str, str]:
    return dict(line.split(": ", 1) for line in proc.stdout.splitlines() if ": " in line)


def _run(host, mode: str, args: list[str], tmp_path, timeout=120) -> subprocess.CompletedProcess:
    command = _no_python_command([str(host), mode, *args], tmp_path)
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{mode} hung (more than {timeout} s); seed {SEED}")


@pytest.mark.parametrize("name", NAMES)
def test_random_call_sequences_never_crash_hang_or_answer_nonsense(fmus, fuzz_host, tmp_path, name):
    spec = variable_spec(fmus[name], tmp_path / "spec.txt")
    args = [*_unpacked(fmus[name], tmp_path / "fmu"), spec, str(SEED), str(SEQUENCES), str(CALLS)]
    proc = _run(fuzz_host, "fuzz", args, tmp_path)
    where = f"seed {SEED} (PNCW_FUZZ_SEED)\n{proc.stdout[-3000:]}\n{proc.stderr[-2000:]}"
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}; {where}"
    assert proc.returncode == 0, where
    report = _report(proc)
    assert report["failures"] == "0" and report["fatal"] == "0", where
    assert int(report["calls"]) >= SEQUENCES * CALLS
    assert int(report["ok"]) > 1000 and int(report["error"]) > 1000  # both paths were driven


@pytest.mark.parametrize("name", NAMES)
def test_every_single_bit_flip_of_a_state_is_refused(fmus, fuzz_host, tmp_path, name):
    spec = variable_spec(fmus[name], tmp_path / "spec.txt")
    proc = _run(fuzz_host, "bitflips", [*_unpacked(fmus[name], tmp_path / "fmu"), spec], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    report = _report(proc)
    bits = int(report["bits"])
    assert bits > 2000
    assert int(report["refused"]) + int(report["identical"]) == bits  # none accepted as another


def test_text_that_is_not_utf8_and_overflowing_counts_are_refused(fmus, fuzz_host, tmp_path):
    fmu = fmus["LinearMotor"]
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    vr = str(by_name["trajectory_file"].valueReference)
    args = [*_unpacked(fmu, tmp_path / "fmu"), variable_spec(fmu, tmp_path / "spec.txt"), vr]
    proc = _run(fuzz_host, "conversions", args, tmp_path)
    assert proc.returncode == 0 and "FAILED" not in proc.stdout, proc.stdout + proc.stderr[-2000:]
    assert f"fmi2SetString: value for vr {vr} is not valid UTF-8" in proc.stderr
    assert f"fmi2SetString: value for vr {vr} is NULL" in proc.stderr
    assert "fmi2SetDebugLogging: category 0 is not valid UTF-8" in proc.stderr
    assert "fmi2GetReal: nvr = 9223372036854775808 is more than the FMU's" in proc.stderr
    assert "SystemError" not in proc.stderr and "has no attribute" not in proc.stderr


# --- outputs within their declared ranges -------------------------------------------------------


@pytest.mark.parametrize(
    "name,parameter,unit,output",
    [
        ("LinearMotor", "M", "kg", "F_m = nan N"),
        ("LinearMotor", "f_drive", "Hz", "F_m = nan N"),
        ("LinearMotor", "zeta_drive", "", "F_m = nan N"),
        ("ServoValve", "k_v", "m2/V", "mdot_v = nan kg/s"),
    ],
)
def test_a_model_of_extreme_parameters_is_refused_at_exit_initialization(
    fmus, name, parameter, unit, output
):
    inst = load(fmus[name], f"extreme-output-{parameter}")
    inst.fmu.setupExperiment(startTime=0.0)
    inst.set(**{parameter: 1e308})  # within the parameter's own range
    inst.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as info:
        inst.fmu.exitInitializationMode()
    assert info.value.status == STATUS_ERROR
    message = inst.messages()[-1]
    assert f"output {output}, expected a finite value in" in message
    assert f"{parameter} = 1e+308{' ' + unit if unit else ''}" in message
    with pytest.raises(FMICallException):
        inst.step(1e-3)  # still in initialization: it does not step


def _serialized(inst) -> dict:
    data = bytes(inst.fmu.serializeFMUstate(inst.fmu.getFMUstate()))
    return json.loads(data[: data.rindex(b',"digest":')] + b"}")


def _with_digest(document: dict) -> bytes:
    """A state document as the FMU would write it, digest included (an edited state)."""
    payload = json.dumps(document, separators=(",", ":")).encode()
    guid = document["guid"]
    return payload[:-1] + b',"digest":"' + _digest(payload, guid) + b'"}'


def _edit_x(model):
    model["x"][2] = -1.0  # P_b


@pytest.mark.parametrize(
    "name,edit,named",
    [
        ("CylinderTank", _edit_x, "P_b = -1.0 Pa"),
        ("ServoValve", lambda m: m.update(x_v=1e300), "x_v = 1e+300"),
        ("FuzzySMC", lambda m: m.update(u=1e300), "u = 1e+300 V"),
    ],
)
def test_a_state_giving_outputs_out_of_range_is_refused_despite_its_digest(fmus, name, edit, named):
    inst = load(fmus[name], f"absurd-state-{name}")
    inst.initialise()
    inst.step(1e-3)
    document = _serialized(inst)
    edit(document["state"]["model"])
    with pytest.raises(FMICallException) as info:
        inst.fmu.deSerializeFMUstate(_with_digest(document))
    assert info.value.status == STATUS_ERROR
    assert named in inst.messages()[-1] and "state's field 'model'" in inst.messages()[-1]
    intact = _with_digest(_serialized(inst))
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(intact))  # the same, unedited: accepted


def test_a_step_whose_outputs_leave_their_range_is_discarded_and_rolled_back(fmus):
    inst = load(fmus["FuzzySMC"], "pending-command")
    inst.initialise()
    for _ in range(5):
        inst.step(1e-3)
    document = _serialized(inst)
    document["state"]["model"]["pending_u"] = [1e300]  # the command due at the next sample
    inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(_with_digest(document)))
    before = inst.get("u")
    with pytest.raises(FMICallException) as info:
        for _ in range(10):
            inst.step(1e-3)
    assert info.value.status == STATUS_DISCARD
    assert "u = 1e+300 V" in inst.messages()[-1] and "rolled back" in inst.messages()[-1]
    assert inst.get("u") == before
    reached = inst.fmu.getRealStatus(2)
    assert reached == pytest.approx(inst.time) and reached < 0.015  # where it stood


# --- experiment, last successful time, states ---------------------------------------------------


@pytest.mark.parametrize(
    "start,stop,text",
    [
        (-1.0, None, "startTime = -1.0 s, expected a finite time >= 0 s"),
        (float("nan"), None, "startTime = nan s"),
        (float("inf"), None, "startTime = inf s"),
        (1.0, 0.5, "stopTime = 0.5 s is before startTime = 1.0 s"),
    ],
)
def test_setup_experiment_refuses_a_start_before_zero_or_a_stop_before_the_start(
    fmus, start, stop, text
):
    inst = load(fmus["CylinderTank"], f"setup-{start}-{stop}")
    with pytest.raises(FMICallException) as info:
        inst.fmu.setupExperiment(startTime=start, stopTime=stop)
    assert info.value.status == STATUS_ERROR
    assert text in inst.messages()[-1]
    inst.initialise()  # nothing changed: the FMU starts at 0
    assert inst.fmu.getRealStatus(2) == 0.0


def test_the_last_successful_time_follows_a_step_with_a_warning(fmus):
    inst = load(fmus["FuzzySMC"], "warned-step")
    inst.initialise()
    status = inst.fmu.fmi2DoStep(inst.fmu.component, 0.0, 10.0, 1)
    assert status == 1  # fmi2Warning: the command of the hidden sampling instants is late
    assert inst.fmu.getRealStatus(2) == 10.0


def _live_states() -> int:
    return len(sys.modules["pncw_cosim_fmu_states_2"].states)


def test_states_are_bounded_per_instance_and_freed_with_it(fmus):
    before = _live_states()
    inst = load(fmus["ServoValve"], "many-states")
    inst.initialise()
    states = [inst.fmu.getFMUstate() for _ in range(MAX_STATES_PER_INSTANCE)]
    assert _live_states() == before + MAX_STATES_PER_INSTANCE
    with pytest.raises(FMICallException) as info:
        inst.fmu.getFMUstate()
    assert info.value.status == STATUS_ERROR
    assert f"holds {MAX_STATES_PER_INSTANCE} live FMU states" in inst.messages()[-1]
    inst.fmu.freeFMUstate(states.pop())
    states.append(inst.fmu.getFMUstate())  # room again
    inst.fmu.freeInstance()
    assert _live_states() == before

"""The native runtime's per-step path (runtime/contract.h): fmi2GetReal and fmi2SetReal served
from buffers the C side owns, doStep's checks made in C. Judged against the Python side alone:
an Adapter over the same slave with no buffers (fmu/native.py), driven with the same calls,
must give the same values, statuses and messages after every kind of event."""

from __future__ import annotations

import ctypes
import json
import math
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from fmi_host import LOGS, load
from test_standalone import CC, HOSTS

from pncw_cosim.fmu import native
from pncw_cosim.fmu.slave import MODES, slave_class
from pncw_cosim.master.runner import STATUS


class Pair:
    """One FMU instance in the native runtime (through fmpy, in this process) and the Python
    side alone, called alike; every call's statuses and messages compared."""

    def __init__(self, fmus, name: str, instance: str):
        self.native = load(fmus[name], instance)
        self.fmu = self.native.fmu
        slave = slave_class(name)(instance_name=instance, resources=None)
        slave.modelName = name  # the built FMU's class is named after its model identifier
        self.python = native.Adapter(slave, "", 1)  # logging on, as load's instance
        self.vr = self.native.vr
        self.reals = [vr for key, vr in self.vr.items() if self.native.types[key] == "Real"]
        self.instance = instance

    def _native_messages(self) -> list[str]:
        messages = LOGS.by_instance.get(self.instance, [])
        found, messages[:] = list(messages), []
        return found

    def _python_messages(self) -> list[str]:
        return [f"[{STATUS[s]}] {text}" for s, _, text in self.python.take_log()]

    def call(self, native_call, python_call) -> int:
        """Both calls' status (asserted equal), and their messages asserted equal."""
        self._native_messages()
        status = native_call()
        expected = python_call() & ~native.LOG_PENDING
        assert (status, self._native_messages()) == (expected, self._python_messages())
        return status

    def set(self, values: dict[str, float]) -> int:
        refs = [self.vr[k] for k in values]
        vr = (ctypes.c_uint * len(refs))(*refs)
        array = (ctypes.c_double * len(refs))(*values.values())
        return self.call(
            lambda: self.fmu.dll.fmi2SetReal(self.fmu.component, vr, len(refs), array),
            lambda: self.python.set_real(_view(refs, "I"), _view(list(values.values()), "d")),
        )

    def assert_same_reals(self) -> list[float]:
        """Every Real variable read in one call on both sides: bit for bit the same."""
        n = len(self.reals)
        vr, out = (ctypes.c_uint * n)(*self.reals), (ctypes.c_double * n)()
        expected = memoryview(bytearray(8 * n))
        status = self.call(
            lambda: self.fmu.dll.fmi2GetReal(self.fmu.component, vr, n, out),
            lambda: self.python.get_real(_view(self.reals, "I"), expected),
        )
        assert status == 0
        got, want = list(out), list(expected.cast("d"))
        assert struct.pack(f"{n}d", *got) == struct.pack(f"{n}d", *want), (got, want)
        return got

    def step(self, t: float, h: float) -> int:
        return self.call(
            lambda: self.fmu.dll.fmi2DoStep(self.fmu.component, t, h, 1),
            lambda: self.python.do_step(t, h, 1),
        )

    def simple(self, native_name: str, python_name: str, *args) -> int:
        return self.call(
            lambda: getattr(self.fmu.dll, native_name)(self.fmu.component, *args),
            lambda: getattr(self.python, python_name)(),
        )

    def start(self, parameters: dict[str, float] | None = None) -> None:
        self.call(
            lambda: self.fmu.dll.fmi2SetupExperiment(self.fmu.component, 0, 0.0, 0.0, 0, 0.0),
            lambda: self.python.setup_experiment(0, 0.0, 0.0, 0, 0.0),
        )
        self.simple("fmi2EnterInitializationMode", "enter_initialization_mode")
        if parameters:
            assert self.set(parameters) == 0
        self.assert_same_reals()
        assert self.simple("fmi2ExitInitializationMode", "exit_initialization_mode") == 0


def _view(values, kind: str) -> memoryview:
    """The values as the C side hands them over: a view of their bytes."""
    return memoryview(struct.pack(f"={len(values)}{kind}", *values))


#: per FMU: a parameter change and the inputs of the steps (ServoValve: with a state and
#: feedthrough; LinearMotor: no state, stepped by C alone, outputs that follow the clock)
CASES = {
    "ServoValve": ({"P_s": 500e3}, [{"u": u, "P_b": 3e5 + 1e4 * u} for u in (1, 3, -2, 0.5)]),
    "LinearMotor": ({"v_max": 0.3}, [{"z": 0.19 - 0.01 * k, "z_dot": -0.1} for k in range(4)]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_buffered_values_are_the_python_side_s_after_every_event(fmus, name):
    parameters, inputs = CASES[name]
    pair = Pair(fmus, name, f"fast-path-events-{name}")
    pair.assert_same_reals()  # instantiated: the start values and the first outputs
    pair.start(parameters)  # a parameter change after the outputs were read, exit
    pair.assert_same_reals()
    h, t = 1e-3, 0.0
    for values in inputs:  # inputs set, read back with the outputs they give, a step
        assert pair.set(values) == 0
        pair.assert_same_reals()
        assert pair.step(t, h) == 0
        t += h
        pair.assert_same_reals()
    state = pair.fmu.getFMUstate()
    _, key = pair.python.get_state()
    before = pair.assert_same_reals()
    for values in inputs:
        pair.set({key: value + 1e-3 for key, value in values.items()})
        pair.step(t, 2 * h)
        t += 2 * h
    assert pair.assert_same_reals() != before
    pair.call(  # the state restored: its time, inputs and outputs
        lambda: pair.fmu.dll.fmi2SetFMUstate(pair.fmu.component, state),
        lambda: pair.python.set_state(key),
    )
    assert pair.assert_same_reals() == before
    assert pair.step(t - 2 * h * len(inputs), h) == 0
    pair.assert_same_reals()
    pair.simple("fmi2Reset", "reset")  # the start values again
    pair.assert_same_reals()
    pair.start()
    assert pair.step(0.0, h) == 0
    pair.assert_same_reals()


def test_a_refused_set_has_the_python_side_s_status_and_message(fmus):
    pair = Pair(fmus, "ServoValve", "fast-path-refusals")
    assert pair.set({"P_b": 0.0}) == 3  # the rig's zero before the first step: fmi2Error
    pair.assert_same_reals()
    pair.start()
    for values in (
        {"u": 1000.0},  # out of range
        {"P_b": math.nan},
        {"u": 1.0, "P_b": -math.inf},  # u is taken, P_b is not (as before)
        {"P_s": 5e5},  # a parameter while stepping
        {"mdot_v": 0.0},  # an output
    ):
        assert pair.set(values) == 3, values
        pair.assert_same_reals()
    assert pair.step(0.0, 1e-3) == 0
    assert pair.step(0.5, 1e-3) == 3  # not the FMU's time: C leaves it to Python's message
    assert pair.step(1e-3, 1.5e-7) == 3  # not whole ticks
    pair.simple("fmi2Terminate", "terminate")
    assert pair.set({"u": 1.0}) == 3  # terminated: the calling sequence refuses it
    pair.assert_same_reals()
    unknown = (ctypes.c_uint * 1)(999)
    value = (ctypes.c_double * 1)(0.0)
    assert pair.fmu.dll.fmi2SetReal(pair.fmu.component, unknown, 1, value) == 3
    assert any("value reference 999 does not exist" in m for m in pair._native_messages())


GIL_HELD_PROBE = r"""
import ctypes, json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path, helper = sys.argv[1:3]
md = read_model_description(path)
folder = extract(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
outputs = [vr["mdot_v"], vr["x_v"], vr["m_supply"]]
instances = []
for k, u in enumerate((1.0, -2.0)):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{k}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["u"]], [u])
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    instances.append(fmu)
expected = [fmu.getReal(outputs) for fmu in instances]
lib, held = ctypes.CDLL(helper), ctypes.PyDLL(helper)
get_real = ctypes.cast(instances[0].dll.fmi2GetReal, ctypes.c_void_p)
refs = (ctypes.c_uint * 3)(*outputs)
values = [(ctypes.c_double * 3)(), (ctypes.c_double * 3)()]
pointer = ctypes.c_void_p
lib.start.argtypes = [pointer] * 4 + [ctypes.c_size_t, ctypes.c_long] + [pointer] * 2
args = [get_real, instances[0].component, instances[1].component, refs, 3, 100000, *values]
assert lib.start(*args) == 0
done = held.hold_until_done(30)  # through PyDLL: this thread keeps the GIL meanwhile
lib.finish.restype = ctypes.c_long
failures = lib.finish()
print(json.dumps({"done": done, "failures": failures, "expected": expected,
                  "got": [list(v) for v in values]}))
for fmu in instances:
    fmu.terminate()
    fmu.freeInstance()
"""


@pytest.mark.skipif(CC is None, reason="no C compiler for the test helper")
def test_get_real_runs_without_the_gil_in_two_threads_on_two_instances(fmus, tmp_path):
    helper = tmp_path / "gil_held.so"
    source = HOSTS / "gil_held.c"
    subprocess.run([CC, "-O2", "-shared", "-fPIC", "-o", str(helper), str(source)], check=True)
    script = tmp_path / "probe.py"
    script.write_text(GIL_HELD_PROBE)
    command = [sys.executable, str(script), str(fmus["ServoValve"]), str(helper)]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    found = json.loads(proc.stdout.splitlines()[-1])
    assert found["done"] == 1, "the threads' fmi2GetReal calls waited for the GIL"
    assert found["failures"] == 0
    assert found["got"] == found["expected"] and found["got"][0] != found["got"][1]


def test_the_contract_s_table_and_words_are_the_adapter_s():
    contract = (Path(native.__file__).parent / "runtime" / "contract.h").read_text()
    assert f'PNCW_REAL_ENTRY_FORMAT "{native.REAL_ENTRY.format}"' in contract
    assert native.REAL_ENTRY.size == 24  # int, int, double, double: no padding in C either
    kinds = "PNCW_NOT_REAL, PNCW_REAL_PARAMETER, PNCW_REAL_INPUT, PNCW_REAL_OUTPUT"
    assert kinds in contract
    names = re.findall(r"X\(W_(\w+),", contract)
    assert names == ["MODE", "TICKS", "OUTPUTS_VALID", "CHANGED", "STEP"]
    assert [getattr(native, f"W_{n}") for n in names] == list(range(len(names)))
    modes = ", ".join(f"{i} {mode}" for i, mode in enumerate(MODES))
    assert f'X(W_MODE, "the slave\'s mode: {modes}")' in contract


def _status(call) -> int:
    """The fmi2Status of an fmpy call (fmpy raises for one above fmi2Warning)."""
    from fmpy.fmi1 import FMICallException

    try:
        call()
    except FMICallException as exc:
        return int(exc.status)
    return 0


def test_a_clock_beyond_the_runtime_s_end_is_refused_and_the_instance_stays_usable(fmus):
    motor = load(fmus["LinearMotor"], "far-start")
    refused = _status(lambda: motor.fmu.setupExperiment(startTime=1e13))
    messages = LOGS.by_instance.pop("far-start", [])
    expected = "startTime = 10000000000000.0 s is beyond 9000000000.0 s"
    assert refused == 3 and any(expected in m for m in messages), messages
    motor.fmu.setupExperiment(startTime=0.0)
    motor.fmu.enterInitializationMode()
    motor.fmu.exitInitializationMode()
    motor.fmu.doStep(0.0, 1e-3)
    motor.fmu.terminate()
    motor.fmu.freeInstance()

    valve = load(fmus["ServoValve"], "far-step")
    fmu = valve.fmu
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert _status(lambda: fmu.doStep(0.0, 1e300)) == 3
    messages = LOGS.by_instance.pop("far-step", [])
    assert any("communicationStepSize = 1e+300 s is beyond" in m for m in messages), messages
    last = ctypes.c_double()
    fmu.dll.fmi2GetRealStatus(fmu.component, 2, ctypes.byref(last))  # fmi2LastSuccessfulTime
    assert last.value == 0.0
    fmu.doStep(0.0, 1e-3)

    from test_fmi_fuzz import _serialized, _with_digest

    document = _serialized(valve)
    document["state"]["ticks"] = 2**63
    forged = _with_digest(document)
    assert _status(lambda: fmu.setFMUstate(fmu.deSerializeFMUstate(forged))) == 3
    messages = LOGS.by_instance.pop("far-step", [])
    assert any("state field 'ticks' = 9223372036854775808" in m for m in messages), messages
    fmu.doStep(1e-3, 1e-3)  # the clock the forged state did not move
    fmu.terminate()
    fmu.freeInstance()

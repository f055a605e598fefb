"""The co-simulation master: instantiates a scenario's FMUs with fmpy and steps them.

Time is an integer count k of base steps, t = k*base_step. An instance with step m*base_step
steps when k is a multiple of m. Coupling is Gauss-Seidel in the scenario's order (each
instance's inputs are set from the latest outputs just before it steps) or Jacobi (all
inputs set from the outputs at t_k, then all step). Every FMI call's status goes through one
check (fmpy's for the set-up calls; :func:`_check` for the per-step get, set and doStep,
which call the FMU's functions directly on preallocated buffers); a status above Warning,
a non-finite output or an early stop ends the run with a :class:`RunError` naming the
instance, the time and the FMU's log messages, after the results computed so far are
written. The master knows no physics: metrics come from
:func:`pncw_cosim.metrics.run_summary`.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Component,
    fmi2Real,
    fmi2Status,
    fmi2ValueReference,
    free,
)

from ..fmu import archive as untrusted
from ..fmu.trust import remove_stale, temp_root
from . import stepping
from .scenario import Scenario
from .streaming import Progress, RunView, overrides

STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


class StopRequest:
    """A request to stop the runs of this process at their next macro step: set by the CLI's
    signal handlers (which do nothing else), read by the stepping loop, before a run starts
    (a run asked to stop then computes nothing) and by a study's gathering of cases."""

    def __init__(self):
        self.flag = ctypes.c_int(0)  # the signal number as the compiled loop reads it
        self.signal = None

    @property
    def signal(self) -> int | None:
        return self._signal

    @signal.setter
    def signal(self, value: int | None) -> None:
        self._signal = value
        self.flag.value = 0 if value is None else value

    def check(self, time: float = 0.0) -> None:
        """Raise Interrupted (without a result) when a stop has been requested."""
        if self.signal is not None:
            raise Interrupted(self.signal, time)


STOP = StopRequest()


class RunError(RuntimeError):
    """A run that could not finish: instance, time, FMI call and the FMU's messages."""

    def __init__(self, instance: str, time: float, what: str, messages: list[str], result=None):
        self.instance, self.time, self.messages, self.result = instance, time, messages, result
        self.what = what
        # the FMU's last words on the failure: its start lines ([OK]) are not among them
        said = [m for m in messages if not m.startswith("[OK]")] or messages
        tail = (" FMU log: " + " | ".join(said[-3:])) if messages else ""
        super().__init__(f"instance '{instance}' at t = {time:.6g} s: {what}{tail}")


class SetupError(RunError):
    """An FMU refused the scenario before the first step (its parameters, a file they name):
    bad input, not a failed run; the FMU's message says what and why."""


class Interrupted(RunError):
    """A run stopped at a macro step by SIGINT or SIGTERM; carries the partial result."""

    def __init__(self, signum: int, time: float, result=None):
        self.signal = signum
        name = signal.Signals(signum).name
        super().__init__("(master)", time, f"interrupted by {name}", [], result)


@dataclass
class RunResult:
    """Recorded signals (SI) on the base-step grid, their units, parameters and metrics."""

    scenario: Scenario
    t: np.ndarray
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    parameters: dict[str, dict[str, dict]]
    metrics: dict = field(default_factory=dict)
    complete: bool = True
    timing: dict = field(default_factory=dict)  # seconds: setup, loop; macro steps; loop
    extra: dict = field(default_factory=dict)  # entries a caller adds to summary.json

    def __getitem__(self, name: str) -> np.ndarray:
        return self.t if name == "time" else self.columns[name]


class Logs:
    """Collects each instance's log messages (the FMI logger callback)."""

    def __init__(self):
        self.by_instance: dict[str, list[str]] = {}
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def _log(self, component, instance, status, category, message):
        self.add(instance.decode(errors="replace"), status, message)

    def add(self, instance: str, status: int, message: bytes) -> None:
        """One message of the instance (FMI 3.0's logger names none: fmi3.py says which)."""
        text = (
            f"[{STATUS[status] if 0 <= status < 6 else status}] {message.decode(errors='replace')}"
        )
        self.by_instance.setdefault(instance, []).append(text)


_REAL_IO = [
    fmi2Component,
    ctypes.POINTER(fmi2ValueReference),
    ctypes.c_size_t,
    ctypes.POINTER(fmi2Real),
]


def _prototype(dll, name: str, argtypes: list):
    function = getattr(dll, name)
    function.argtypes, function.restype = argtypes, fmi2Status
    return function


def _check(status: int, slave: _Slave, what: str, t: float) -> None:
    """The status check of the per-step calls: above fmi2Warning the run ends. (The hot
    path tests ``status > 1`` itself and calls this only then.)"""
    if status > 1:
        name = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        api = getattr(slave.fmu, "API", "fmi2")  # an FMI 3.0 instance names its own calls
        what = getattr(slave.fmu, "CALLS", {}).get(what, what)
        raise RunError(slave.name, t, f"{what} returned {api}{name}", [])


class _Slave:
    """One FMU instance with preallocated value-reference and value buffers."""

    def __init__(self, scenario: Scenario, name: str, folder: str, logs: Logs):
        inst = scenario.instances[name]
        self.name, self.inst = name, inst
        try:
            self.fmu = self._instantiate(inst, name, folder, logs)
        except RunError:
            raise
        except Exception:  # fmpy's "Failed to instantiate model": the FMU's log says why
            messages = logs.by_instance.get(name, [])
            raise RunError(name, 0.0, "the FMU could not be instantiated", messages) from None
        self.decimation = inst.decimation
        self.feedthrough = False  # some output it feeds depends directly on its inputs
        self.due = -1  # macro step at which the outputs of the last step become valid
        self.out_names: list[str] = []
        self.inputs: list[tuple[str, _Slave, int]] = []  # (input, source slave, index)

    @staticmethod
    def _instantiate(inst, name: str, folder: str, logs: Logs):
        if inst.fmi_version.startswith("3"):  # the FMI 3.0 calls behind the same interface
            from .fmi3 import Fmu3

            return Fmu3(inst.guid, folder, inst.model_identifier, name, logs)
        fmu = FMU2Slave(
            guid=inst.guid,
            unzipDirectory=folder,
            modelIdentifier=inst.model_identifier,
            instanceName=name,
        )
        fmu.instantiate(callbacks=logs.callbacks, loggingOn=True)
        return fmu

    def add_output(self, variable: str) -> int:
        if variable not in self.out_names:
            self.out_names.append(variable)
        return self.out_names.index(variable)

    def allocate_outputs(self, block, offset: int) -> None:
        """Output buffers: this instance's slice of ``block``, from element ``offset``."""
        vr = self.inst.variables
        self.out_vr = (ctypes.c_uint * len(self.out_names))(
            *[vr[n].value_reference for n in self.out_names]
        )
        self.offset = offset
        self.out_val = (ctypes.c_double * len(self.out_names)).from_buffer(
            block, offset * ctypes.sizeof(ctypes.c_double)
        )
        # memoryviews: iterating one is 7x cheaper than iterating the ctypes array
        self.out_mv = memoryview(self.out_val).cast("B").cast("d")
        self.pending = (ctypes.c_double * len(self.out_names))()
        self.pending_mv = memoryview(self.pending).cast("B").cast("d")

    def allocate_inputs(self) -> None:
        """Input buffers and the calls on them (after every instance has its outputs')."""
        vr = self.inst.variables
        self.in_vr = (ctypes.c_uint * len(self.inputs))(
            *[vr[n].value_reference for n, _, _ in self.inputs]
        )
        self.in_val = (ctypes.c_double * len(self.inputs))()
        self.copies = [
            (i, source.out_val, index) for i, (_, source, index) in enumerate(self.inputs)
        ]
        if not isinstance(self.fmu, FMU2Slave):  # FMI 3.0 (module fmi3)
            sizes = (self.out_vr, len(self.out_names), self.in_vr, len(self.inputs))
            self.get, self.put, self.step = self.fmu.per_step_calls(*sizes, self.in_val)
            return
        dll, c = self.fmu.dll, self.fmu.component
        get = _prototype(dll, "fmi2GetReal", _REAL_IO)
        put = _prototype(dll, "fmi2SetReal", _REAL_IO)
        step = _prototype(dll, "fmi2DoStep", [fmi2Component, fmi2Real, fmi2Real, fmi2Boolean])
        self.get = functools.partial(get, c, self.out_vr, len(self.out_names))
        self.put = functools.partial(put, c, self.in_vr, len(self.inputs), self.in_val)
        self.step = functools.partial(step, c)
        self.c_calls = (put, get, step)  # for the compiled loop (module stepping)

    def read(self, t: float, into=None) -> None:
        if self.out_names:
            status = self.get(self.out_val if into is None else into)
            if status > 1:
                _check(status, self, "fmi2GetReal", t)

    def write_inputs(self, t: float) -> None:
        if self.copies:
            values = self.in_val
            for i, outputs, index in self.copies:
                values[i] = outputs[index]
            status = self.put()
            if status > 1:
                _check(status, self, "fmi2SetReal", t)


def _set_parameters(slave: _Slave) -> None:
    for name, value in slave.inst.parameters.items():
        var = slave.inst.variables[name]
        if var.type == "Integer":
            slave.fmu.setInteger([var.value_reference], [int(value)])
        elif var.type == "String":
            slave.fmu.setString([var.value_reference], [str(value)])
        else:
            slave.fmu.setReal([var.value_reference], [float(value)])


def _parameters_used(slave: _Slave) -> dict[str, dict]:
    """Every parameter of the instance as used (value read back from the FMU) and its unit."""
    used = {}
    for name, var in slave.inst.variables.items():
        if var.causality != "parameter":
            continue
        if var.type == "String":
            value = slave.fmu.getString([var.value_reference])[0].decode()
        else:
            getter = slave.fmu.getInteger if var.type == "Integer" else slave.fmu.getReal
            value = getter([var.value_reference])[0]
        used[name] = {"value": value, "unit": var.unit or "1"}
    return used


class _External:
    """The values a streaming source sets, as a source of connections (its ``out_val``)."""

    def __init__(self, size: int):
        self.out_val = (ctypes.c_double * size)()


def _attach(source, slaves: dict[str, _Slave]) -> _External | None:
    """A streaming source's values as the inputs it sets (before :func:`_wire`)."""
    if source is None:
        return None
    external = _External(len(source.inputs))
    for index, (instance, variable) in enumerate(source.inputs):
        slaves[instance].inputs.append((variable, external, index))
    return external


def _wire(scenario: Scenario, slaves: dict[str, _Slave]):
    """Connect the instances; returns the output block and the recorded (instance, index)."""
    for c in scenario.connections:
        source = slaves[c.source]
        slaves[c.target].inputs.append((c.input, source, source.add_output(c.output)))
        if scenario.feeds_through(c.source, c.output):
            source.feedthrough = True
    recorded = [(slaves[i], slaves[i].add_output(v)) for i, v in scenario.record]
    # every instance's outputs in one block: one copy per macro step records them all
    block = (ctypes.c_double * sum(len(s.out_names) for s in slaves.values()))()
    offset = 0
    for slave in slaves.values():
        slave.allocate_outputs(block, offset)
        offset += len(slave.out_names)
    for slave in slaves.values():
        slave.allocate_inputs()
    return block, recorded


def run_scenario_object(
    scenario: Scenario, stop_time: float, progress=None, *, source=None, observers=(), loop=None
) -> RunResult:
    """Run a loaded scenario until stop_time [s]; raises RunError with a partial result.
    Asked to stop before its first step (a signal while the FMUs were built, the scenario
    loaded or the FMUs set up), it raises Interrupted without a result: nothing computed.

    progress: ``progress(k, n)`` every 100 macro steps. source: an
    :class:`~.streaming.InputSource` pacing the loop and setting the inputs no connection
    feeds; observers: :class:`~.streaming.Observer` objects watching it (module streaming).
    loop: "compiled" (the default, where it is built) or "python" (the reference), else
    $PNCW_COSIM_LOOP (module stepping); a run with a source steps in Python.
    """
    STOP.check()
    try:
        wanted = stepping.choice(loop)
    except ValueError as exc:
        raise SetupError("(master)", 0.0, str(exc), []) from None
    observers = [*observers, *([Progress(progress)] if progress is not None else [])]
    started = time.perf_counter()
    logs, folders, slaves = Logs(), {}, {}
    root = temp_root()  # before any FMU is unpacked there
    remove_stale(root, "pncw-run-")
    tmp = Path(tempfile.mkdtemp(prefix=f"pncw-run-{os.getpid()}-", dir=root))
    h = scenario.base_step
    n = math.ceil(stop_time / h - 1e-9)
    columns = [f"{i}.{v}" for i, v in scenario.record]
    k, current, recording, complete = 0, None, None, False
    result = RunResult(scenario, np.arange(n + 1) * h, {}, {}, {})
    try:
        for name, inst in scenario.instances.items():
            current = name
            if inst.path not in folders:
                folders[inst.path] = _extract(inst.path, tmp / inst.fmu)
            slaves[name] = _Slave(scenario, name, folders[inst.path], logs)
        external = _attach(source, slaves)
        if source is not None:  # the start values, for the initialisation
            source.set(0, 0.0, external.out_val)
        block, recorded = _wire(scenario, slaves)
        order = [slaves[name] for name in scenario.order]
        for slave in order:
            current = slave.name
            slave.fmu.setupExperiment(startTime=0.0, stopTime=n * h)
            _set_parameters(slave)
            slave.fmu.enterInitializationMode()
        for slave in order:  # the initial outputs, from the start values: no zeros sent
            current = slave.name
            slave.read(0.0)
        for _ in range(2):  # settle the initial values through the connections
            for slave in order:
                current = slave.name
                slave.write_inputs(0.0)
                slave.read(0.0)
        for slave in order:
            current = slave.name
            slave.fmu.exitInitializationMode()
            slave.read(0.0)
        for slave in order:
            current = slave.name
            result.parameters[slave.name] = _parameters_used(slave)
        early = set() if scenario.coupling == "jacobi" else {s for s in order if s.feedthrough}
        recording = _Recording(block, recorded, n + 1, early)
        recording.record(0)
        view = RunView(recording, columns, h, n)
        for observer in observers:
            observer.started(view)
        loop_start, loop_cpu = time.perf_counter(), time.process_time()
        step = _jacobi_step if scenario.coupling == "jacobi" else _gauss_seidel_step
        multirate = [s for s in order if s.decimation > 1]
        record = recording.record
        stepped = [o.stepped for o in observers if overrides(o, "stepped")]
        batched = [o.batch for o in observers if overrides(o, "batch")]
        set_inputs = None if source is None else source.set
        compiled = _compiled_loop(wanted, source, order, recording, n, h, scenario.coupling)
        watching = [o for o in observers if overrides(o, "stepped")]
        stride = math.gcd(*[getattr(o, "stepped_stride", 1) for o in watching])
        while k < n:
            while compiled is not None and k < n:  # the same steps in C, in chunks
                code = compiled.run(stepping.chunk_end(k, n, stride or stepping.CHUNK))
                k = compiled.k
                if code != stepping.DONE:
                    _raise_compiled_failure(compiled, code, k * h)
                for observe in stepped:
                    observe(k)
            end = n if source is None else source.advance(k, n)
            while k < end:
                if STOP.signal is not None:
                    raise Interrupted(STOP.signal, k * h)
                if set_inputs is not None:
                    set_inputs(k, k * h, external.out_val)
                step(order, k, n, h)
                for slave in multirate:  # outputs of a multi-rate step become valid at its end
                    if slave.due == k + 1:
                        ctypes.memmove(slave.out_val, slave.pending, ctypes.sizeof(slave.pending))
                k += 1
                record(k)
                for observe in stepped:
                    observe(k)
            if STOP.signal is not None and k < n:  # a source's wait ended by a stop request
                raise Interrupted(STOP.signal, k * h)
            for observe in batched:
                observe(k)
        complete = True
        _read_feedthrough_at_stop(order, early, n * h)
        record(n + 1)
        loop = time.perf_counter() - loop_start
        result.timing = {
            "setup_s": loop_start - started,
            "loop_s": loop,
            "loop_cpu_s": time.process_time() - loop_cpu,  # the process's, FMUs included
            "macro_steps": n,
            "loop": "python" if compiled is None else "compiled",
            "fmi": sorted({2 if hasattr(s, "c_calls") else 3 for s in order}),
        }
    except FMICallException as exc:
        raise _fail(result, recording, k, columns, current, h, str(exc), logs) from None
    except Interrupted as exc:
        if k == 0:  # asked while the FMUs were set up: nothing computed, nothing to keep
            raise Interrupted(exc.signal, 0.0) from None
        failed = _fail(result, recording, k + 1, columns, "(master)", h, exc.what, logs)
        raise Interrupted(exc.signal, exc.time, failed.result) from None
    except RunError as exc:
        raise _fail(result, recording, k + 1, columns, exc.instance, h, exc.what, logs) from None
    finally:
        if recording is not None:
            for observer in observers:
                observer.finished(k, complete)
        for slave in slaves.values():
            _close(slave)
        shutil.rmtree(tmp, ignore_errors=True)
    if abs(k * h - n * h) > 1e-12 or n * h < stop_time - 1e-9:
        raise RunError("(master)", k * h, f"stopped before the stop time {stop_time:g} s", [])
    _fill(result, recording, n + 1, columns)
    return result


#: what an FMU may carry for hosts without Python (Linux's interpreter, Windows' beside it):
#: this master is a Python host, so the FMU runtime uses the master's interpreter and the
#: bundled ones need not be unpacked (they are most of a native FMU's bytes: unpacked for
#: every run, the Windows one alone would cost a short run more than its steps)
BUNDLED_PYTHON = ("resources/python/", "resources/python-win64/")


def _extract(fmu: Path, folder: Path) -> str:
    """Unpack an FMU into folder, its bundled interpreters left out; names and sizes checked
    and bounded (:mod:`pncw_cosim.fmu.archive`) before anything is written."""
    try:
        if os.environ.get("PNCW_COSIM_PYTHON") == "bundled":  # the FMU runs its own
            untrusted.extract(fmu, folder, lambda m: True)
        else:
            untrusted.extract(fmu, folder, lambda m: not m.startswith(BUNDLED_PYTHON))
    except untrusted.ArchiveError as exc:
        raise RunError("(master)", 0.0, f"{fmu}: {exc}", []) from None
    return str(folder)


def _compiled_loop(wanted, source, order, recording, n: int, h: float, coupling: str):
    """The compiled loop of a run (module stepping), or None: the Python loop was asked
    for, a source paces the run, an instance is not an FMI 2.0 one (no ``c_calls``: FMI 3.0
    instances step through module fmi3), or it is not built."""
    if wanted != "compiled" or source is not None:
        return None
    if any(not hasattr(s, "c_calls") for s in order):
        if os.environ.get(stepping.VARIABLE, "").strip().lower() == "compiled":
            _say_python_loop_for_fmi3()
        return None
    lib = stepping.library()
    if lib is None:
        return None
    return stepping.CompiledLoop(lib, order, recording, n, h, coupling == "jacobi", STOP.flag)


@functools.cache
def _say_python_loop_for_fmi3() -> None:
    """Once per process: the compiled loop was asked for, FMI 3.0 instances step in Python."""
    sys.stderr.write(
        f"pncw-cosim: {stepping.VARIABLE}=compiled: stepping in Python, the compiled loop "
        "steps FMI 2.0 instances only and this run has FMI 3.0 ones\n"
    )


def _raise_compiled_failure(compiled, code: int, t: float) -> None:
    """What the Python loop raises where the compiled one stopped: Interrupted before the
    step, or the RunError of the call that failed (same instance, call and message)."""
    if code == stepping.STOPPED:
        raise Interrupted(STOP.signal or STOP.flag.value, t)
    slave, call, status, pending = compiled.failure()
    if call == "finite":
        _check_finite(slave, slave.pending_mv if pending else slave.out_mv, t)
    else:
        _check(status, slave, call, t)
    raise RunError(slave.name, t, f"{call} failed in the compiled loop", [])  # not reached


def _gauss_seidel_step(order: list[_Slave], k: int, n: int, h: float) -> None:
    """One macro step in the scenario's order, each instance fed the latest outputs.

    A feedthrough instance is read after its inputs are set, before it steps (its outputs at
    t); a state-output instance after it steps (at t + its step), held until then.
    """
    t = k * h
    for slave in order:
        if k % slave.decimation:
            continue
        slave.write_inputs(t)
        if slave.feedthrough:
            slave.read(t)
            _check_finite(slave, slave.out_mv, t)
        steps = min(slave.decimation, n - k)
        status = slave.step(t, steps * h, 1)
        if status > 1:
            _check(status, slave, "fmi2DoStep", t)
        if not slave.feedthrough:
            _read_after_step(slave, k, steps, h)


def _jacobi_step(order: list[_Slave], k: int, n: int, h: float) -> None:
    """One macro step with every instance fed the outputs of t_k, then all stepping."""
    t = k * h
    active = [s for s in order if k % s.decimation == 0]
    for slave in active:
        slave.write_inputs(t)
    for slave in active:
        _check(slave.step(t, min(slave.decimation, n - k) * h, 1), slave, "fmi2DoStep", t)
    for slave in active:
        _read_after_step(slave, k, min(slave.decimation, n - k), h)


def _read_after_step(slave: _Slave, k: int, steps: int, h: float) -> None:
    t = (k + steps) * h
    if steps == 1:
        slave.read(t)
        _check_finite(slave, slave.out_mv, t)
        return
    slave.read(t, into=slave.pending)
    slave.due = k + steps
    _check_finite(slave, slave.pending_mv, t)


def _read_feedthrough_at_stop(order: list[_Slave], early: set, t: float) -> None:
    """The outputs at the stop time of the instances read before they step (Gauss-Seidel
    feedthrough): their inputs set from the final outputs, then read."""
    for slave in order:
        if slave in early:
            slave.write_inputs(t)
            slave.read(t)
            _check_finite(slave, slave.out_mv, t)


class _Recording:
    """Every instance's outputs at every base step: the output block copied into a row of a
    preallocated log by one memmove per step; the recorded columns are cut out at the end.

    ``early``: instances whose outputs of t_k reach the block during macro step k (Gauss-Seidel
    feedthrough: read before they step), so row k+1 of the log holds them; their columns are
    taken one row later, and one extra row holds them at the stop time. Every recorded value
    is then the output at its row's time.
    """

    def __init__(self, block, recorded: list[tuple[_Slave, int]], rows: int, early=frozenset()):
        self.block, self.recorded, self.early = block, recorded, early
        self.log = np.full((rows + 1, len(block)), np.nan)
        self.address, self.row_bytes = self.log.ctypes.data, self.log.strides[0]

    def record(self, k: int) -> None:
        ctypes.memmove(self.address + k * self.row_bytes, self.block, self.row_bytes)

    def columns(self, rows: int) -> list[np.ndarray]:
        return [
            self.log[int(slave in self.early) :][:rows, slave.offset + index].copy()
            for slave, index in self.recorded
        ]


def _check_finite(slave: _Slave, values: memoryview, t: float) -> None:
    """Raise RunError naming the outputs just read into ``values`` that are not finite."""
    # the sum of finite outputs is finite (barring overflow); one Python call per instance
    if math.isfinite(sum(values)):
        return
    bad = [n for n, x in zip(slave.out_names, values, strict=True) if not math.isfinite(x)]
    if bad:
        raise RunError(slave.name, t, f"non-finite output {', '.join(bad)}", [])


def _fill(result: RunResult, recording, rows: int, columns) -> None:
    result.t = result.t[:rows]
    if recording is None:  # failed before the first record
        values = [np.full(rows, np.nan) for _ in columns]
    else:
        values = recording.columns(rows)
    result.columns = dict(zip(columns, values, strict=True))
    sc = result.scenario
    result.units = {c: sc.unit(*c.split(".")) for c in columns}


def _fail(result, recording, rows, columns, instance, h, what, logs) -> RunError:
    _fill(result, recording, max(rows, 1), columns)
    result.complete = False
    messages = logs.by_instance.get(instance, [])
    kind = SetupError if recording is None else RunError  # no record yet: before the 1st step
    return kind(instance, (rows - 1) * h if rows else 0.0, what, messages, result)


def _close(slave: _Slave) -> None:
    for call in (slave.fmu.terminate, slave.fmu.freeInstance):
        with contextlib.suppress(Exception):  # a failed instance may refuse to terminate
            call()

"""FMI 3.0 co-simulation instances for the master, behind the calls it makes of FMI 2.0 ones.

The runner (:mod:`.runner`) sets an instance up through fmpy's FMI 2.0 method names
(setupExperiment, setReal, getInteger, ...) and steps it through three calls on preallocated
buffers (get the outputs, set the inputs, doStep). :class:`Fmu3` offers the same over
fmpy's :class:`~fmpy.fmi3.FMU3Slave`: the set-up maps onto the FMI 3.0 calls
(fmi3EnterInitializationMode takes the experiment's times; no event mode, so
fmi3ExitInitializationMode enters step mode), and :meth:`Fmu3.per_step_calls` gives the
per-step fmi3GetFloat64, fmi3SetFloat64 and fmi3DoStep on the same buffers, with the same
status values (fmi3Status numbers FMI 2.0's OK to Fatal alike). Every status goes through the
runner's one check, so an FMI 3.0 rig runs the FMI 2.0 rig's loop, value for value.
"""

from __future__ import annotations

import ctypes
from typing import ClassVar

from fmpy import read_model_description
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Boolean,
    fmi3Float64,
    fmi3Instance,
    fmi3Status,
    fmi3ValueReference,
)

_ARRAY = [
    fmi3Instance,
    ctypes.POINTER(fmi3ValueReference),
    ctypes.c_size_t,
    ctypes.POINTER(fmi3Float64),
    ctypes.c_size_t,
]
_DO_STEP = [
    fmi3Instance,
    fmi3Float64,
    fmi3Float64,
    fmi3Boolean,
    ctypes.POINTER(fmi3Boolean),
    ctypes.POINTER(fmi3Boolean),
    ctypes.POINTER(fmi3Boolean),
    ctypes.POINTER(fmi3Float64),
]


def _prototype(dll, name: str, argtypes: list):
    function = getattr(dll, name)
    function.argtypes, function.restype = argtypes, fmi3Status
    return function


class Fmu3:
    """One FMI 3.0 co-simulation instance, instantiated; its log messages go to ``logs``
    (the runner's :class:`~.runner.Logs`) under its instance name."""

    API = "fmi3"  # the status names of the runner's messages: fmi3Discard
    #: the runner's names of the per-step calls -> the FMI 3.0 calls they are here
    CALLS: ClassVar[dict[str, str]] = {
        "fmi2GetReal": "fmi3GetFloat64",
        "fmi2SetReal": "fmi3SetFloat64",
        "fmi2DoStep": "fmi3DoStep",
    }

    def __init__(self, guid: str, folder: str, model_identifier: str, name: str, logs):
        self.fmu = FMU3Slave(
            guid=guid, unzipDirectory=folder, modelIdentifier=model_identifier, instanceName=name
        )

        def log(environment, status, category, message) -> None:
            logs.add(name, status, message)

        self.fmu.instantiate(loggingOn=True, logMessage=log)
        md = read_model_description(f"{folder}/modelDescription.xml", validate=False)
        # the master's Integers: FMI 3.0 reads and writes an Enumeration as Int64
        self._int64 = {v.valueReference for v in md.modelVariables if v.type == "Enumeration"}
        self.dll, self.component = self.fmu.dll, self.fmu.component
        self._times: tuple[float, float | None] = (0.0, None)
        # the flags fmi3DoStep reports: none of them is set by an FMU without event mode,
        # intermediate update or early return (as ours declare)
        self._flags = [fmi3Boolean() for _ in range(3)]
        self.last_successful_time = fmi3Float64()

    # --- set-up: the FMI 2.0 calls the runner makes, in FMI 3.0 ---------------------------------
    def setupExperiment(self, startTime: float = 0.0, stopTime: float | None = None) -> None:
        self._times = (startTime, stopTime)  # FMI 3.0 takes them at initialization

    def enterInitializationMode(self) -> None:
        start, stop = self._times
        self.fmu.enterInitializationMode(startTime=start, stopTime=stop)

    def exitInitializationMode(self) -> None:
        self.fmu.exitInitializationMode()  # in step mode now: no event mode was asked for

    def setReal(self, vr, values) -> None:
        self.fmu.setFloat64(vr, values)

    def setInteger(self, vr, values) -> None:
        for reference, value in zip(vr, values, strict=True):
            if reference in self._int64:
                self.fmu.setInt64([reference], [value])
            else:
                self.fmu.setInt32([reference], [value])

    def setBoolean(self, vr, values) -> None:
        self.fmu.setBoolean(vr, values)

    def setString(self, vr, values) -> None:
        self.fmu.setString(vr, values)

    def getReal(self, vr) -> list[float]:
        return self.fmu.getFloat64(vr)

    def getInteger(self, vr) -> list[int]:
        return [
            (self.fmu.getInt64 if reference in self._int64 else self.fmu.getInt32)([reference])[0]
            for reference in vr
        ]

    def getBoolean(self, vr) -> list[bool]:
        return self.fmu.getBoolean(vr)

    def getString(self, vr) -> list[bytes]:
        return [text.encode() for text in self.fmu.getString(vr)]  # as FMI 2.0's: bytes

    def terminate(self) -> None:
        self.fmu.terminate()

    def freeInstance(self) -> None:
        self.fmu.freeInstance()

    # --- the per-step calls ---------------------------------------------------------------------
    def per_step_calls(self, out_vr, n_out: int, in_vr, n_in: int, in_val):
        """(get, put, step) as the runner's FMI 2.0 ones: ``get(values)`` reads the outputs
        out_vr into values, ``put()`` writes in_val to in_vr, ``step(t, h, no_prior_state)``
        steps; each returns the status."""
        dll, c = self.dll, self.component
        get = _prototype(dll, "fmi3GetFloat64", _ARRAY)
        put = _prototype(dll, "fmi3SetFloat64", _ARRAY)
        do_step = _prototype(dll, "fmi3DoStep", _DO_STEP)
        event, terminate, early = (ctypes.byref(flag) for flag in self._flags)
        last = ctypes.byref(self.last_successful_time)

        def read(values) -> int:
            return get(c, out_vr, n_out, values, n_out)

        def write() -> int:
            return put(c, in_vr, n_in, in_val, n_in)

        def step(t: float, h: float, no_prior_state) -> int:
            return do_step(c, t, h, no_prior_state, event, terminate, early, last)

        return read, write, step

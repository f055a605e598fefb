"""The FMI 2.0 co-simulation slave shared by the FMUs (pythonfmu), over the components.

An FMU is a component (:mod:`pncw_cosim.components`: its :class:`Variable` list and a model
with ``outputs(time, inputs)``, ``step(time, h, inputs)``, ``get_state()`` and
``set_state(state)``); :func:`slave_class` makes its slave, and :class:`PncwSlave` does the
rest: registration, the calling sequence, input and parameter checks, the full FMU state, and
the complete model description (units, descriptions, bounds, model structure) that
pythonfmu alone does not write.

Status mapping (pythonfmu turns a Python exception into fmi2Fatal and ``do_step`` returning
False into fmi2Error; docs/fmus.md):

- doStep before initialisation or after termination, a non-finite input, a bad step size, or
  a step the model cannot complete: logged, state unchanged, fmi2Error;
- an unknown value reference, a parameter out of its range or set after initialisation,
  parameters that are inconsistent together (at exitInitializationMode): fmi2Fatal with a
  message naming the variable, its value, unit and allowed range.
"""

from __future__ import annotations

import importlib
import json
import math
import operator
import sys
from collections import OrderedDict
from types import ModuleType
from xml.etree.ElementTree import Element, SubElement

from ..components import component, timing
from ..components.base import (
    DEFAULT_STEP,
    DEFAULT_STOP_TIME,
    RESOURCES,
    ComponentError,
    StatelessModel,
    Variable,
)
from ..params import PARAMETERS_BY_NAME, ParameterError, default_parameters
from ..units import DISPLAY_UNITS, UNITS
from ..version import BUILD_INFO, __version__


def _pythonfmu(module: str) -> ModuleType:
    """A module of pythonfmu: inside an FMU its own copy, registered under the FMU's private
    name (``<private package>_pythonfmu``) by the FMU's loader, so that a host's pythonfmu
    never replaces it; elsewhere (the build, the tests) the installed one."""
    private = f"{__package__.split('.')[0]}_pythonfmu"
    package = private if private in sys.modules else "pythonfmu"
    return importlib.import_module(f"{package}.{module}")


_fmi2slave, _enums, _variables = (_pythonfmu(m) for m in ("fmi2slave", "enums", "variables"))
Fmi2Slave = _fmi2slave.Fmi2Slave
DefaultExperiment = _pythonfmu("default_experiment").DefaultExperiment
Boolean, Integer, Real = _variables.Boolean, _variables.Integer, _variables.Real
String = _variables.String
Fmi2Causality, Fmi2Initial = _enums.Fmi2Causality, _enums.Fmi2Initial
Fmi2Status, Fmi2Variability = _enums.Fmi2Status, _enums.Fmi2Variability
_OK, _WARNING = int(Fmi2Status.ok), int(Fmi2Status.warning)  # converted once


class FmuUsageError(RuntimeError):
    """A call the FMU refuses: the message says what was called, with what, and what is allowed."""


#: The calling sequence (FMI 2.0 co-simulation, 4.2.4): the modes each call is allowed in.
#: fmi2Reset and fmi2SetFMUstate are allowed in every mode; a mode not listed refuses.
SEQUENCE = {
    "fmi2SetupExperiment": ("instantiated",),
    "fmi2EnterInitializationMode": ("instantiated",),
    "fmi2ExitInitializationMode": ("initialization",),
    "fmi2DoStep": ("stepping",),
    "fmi2Terminate": ("stepping", "initialization"),
    "set a parameter": ("instantiated", "initialization"),
    "set an input": ("instantiated", "initialization", "stepping"),
}
MODES = ("instantiated", "initialization", "stepping", "terminated")
STATE_FORMAT = 2  # of the FMU state (the serialized one adds the GUID, native.py)


_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


def _variability(var: Variable) -> Fmi2Variability:
    if var.causality == "parameter":
        return Fmi2Variability.fixed
    return Fmi2Variability.continuous if var.type == "Real" else Fmi2Variability.discrete


class OutputCheck:
    """The check of a component's Real outputs, made once per FMU: every value finite, each
    declared range held. :meth:`passes` is the per-step fast path, one expression generated
    from the declarations (a sum for finiteness, a comparison per declared bound: 0.2-0.6 us,
    against 0.7-0.9 us for a loop over the values); :meth:`violation` explains a failure."""

    def __init__(self, variables: tuple[Variable, ...], stateful: bool):
        self.stateful = stateful  # a step changes more than the clock: check after each step
        self.variables = [v for v in variables if v.causality == "output" and v.type == "Real"]
        terms = [f"({' + '.join(f'o[{v.name!r}]' for v in self.variables) or '0.0'}) * 0.0 == 0.0"]
        for v in self.variables:
            if v.minimum is not None and math.isfinite(v.minimum):
                terms.append(f"{float(v.minimum)!r} <= o[{v.name!r}]")
            if v.maximum is not None and math.isfinite(v.maximum):
                terms.append(f"o[{v.name!r}] <= {float(v.maximum)!r}")
        # the names and bounds are the component's own declarations (repr round-trips floats)
        self._fast = eval(f"lambda o: {' and '.join(terms)}", {})

    def passes(self, outputs: dict) -> bool:
        # a sum that overflows although every value is finite: the exact check decides
        return self._fast(outputs) or self.violation(outputs) is None

    def violation(self, outputs: dict) -> str | None:
        """'name = value unit, expected ...' for the first output failing, else None."""
        for var in self.variables:
            value = outputs[var.name]
            if not var.admits(value):
                expected = f"expected a finite value in {var.range_text()}"
                return f"{var.name} = {value!r} {var.unit}, {expected}"
        return None


class PncwSlave(Fmi2Slave):
    """Base of the pncw-cosim FMUs; subclasses set VARIABLES, MODEL and the metadata."""

    VARIABLES: tuple[Variable, ...] = ()
    MODEL = None  # callable(parameter_set, options) -> model
    FMU_DESCRIPTION = ""
    author = "pncw-cosim developers"
    license = "MIT"
    default_experiment = DefaultExperiment(0.0, DEFAULT_STOP_TIME, DEFAULT_STEP)

    def __init__(self, **kwargs):
        # Fmi2Slave.__init__'s attributes, without its uuid1(): on a host without the _uuid
        # module that runs `ip link` in a subprocess inside the host (the GUID is the build's)
        self.vars = OrderedDict()
        self.instance_name = kwargs["instance_name"]
        self.resources = kwargs.get("resources")
        self.visible = kwargs.get("visible", False)
        self.log_queue = []
        self.guid = ""  # to_xml writes the build's
        self.modelName = type(self).__name__
        self._spec = {v.name: v for v in self.VARIABLES}
        self._values = {v.name: v.start for v in self.VARIABLES if v.causality == "parameter"}
        self._input_values = {v.name: v.start for v in self.VARIABLES if v.causality == "input"}
        self._mode = "instantiated"
        self._ticks = 0  # the FMU's own clock (timing.py)
        self._model = None
        self._refused: str | None = None
        self._cache: dict | None = None
        for var in self.VARIABLES:
            self._register(var)
        self._ref_cache: dict = {}
        # per-type tables value reference -> getter/setter: the per-call fast path
        self._getters = {
            t: {vr: v.getter for vr, v in self.vars.items() if isinstance(v, cls)}
            for t, cls in _TYPES.items()
        }
        self._setters = {
            t: {
                vr: v.setter
                for vr, v in self.vars.items()
                if isinstance(v, cls) and v.setter is not None
            }
            for t, cls in _TYPES.items()
        }
        # the per-step fast path: lists of Real outputs read, of Real inputs written
        real = {vr: self._spec[v.name] for vr, v in self.vars.items() if isinstance(v, Real)}
        self._real_outputs = {vr: v.name for vr, v in real.items() if v.causality == "output"}
        self._real_inputs = {vr: v.name for vr, v in real.items() if v.causality == "input"}
        self._output_reads: dict = {}
        self._writers: dict = {}  # list of references -> its setter (real_writer or checked)
        stateful = not (isinstance(self.MODEL, type) and issubclass(self.MODEL, StatelessModel))
        self._output_check = OutputCheck(self.VARIABLES, stateful)

    # --- registration -------------------------------------------------------------------------
    def _register(self, var: Variable) -> None:
        kwargs = {
            "causality": _CAUSALITY[var.causality],
            "variability": _variability(var),
            "description": var.description or var.name,
        }
        if var.causality == "output":
            kwargs["initial"] = Fmi2Initial.calculated
            kwargs["getter"] = lambda n=var.name: self._output(n)
        else:
            values = self._values if var.causality == "parameter" else self._input_values
            kwargs["getter"] = lambda n=var.name: values[n]
            kwargs["setter"] = lambda x, n=var.name: self._set(n, x)
        self.register_variable(_TYPES[var.type](var.name, **kwargs))

    # --- calling discipline -------------------------------------------------------------------
    def _refs(self, table: dict, vrs, kind: str) -> list:
        key = (id(table), tuple(vrs))  # getters and setters of one type are distinct tables
        found = self._ref_cache.get(key)
        if found is not None:  # hosts ask for the same references every step
            return found
        try:
            found = [table[vr] for vr in vrs]
            if len(self._ref_cache) > 256:  # a host asking ever new combinations
                self._ref_cache.clear()
            self._ref_cache[key] = found
            return found
        except (KeyError, TypeError):
            bad = next(vr for vr in vrs if vr not in table)
            var = self.vars.get(bad) if isinstance(bad, int) else None
            if var is not None:  # a variable this call does not take (an output, say)
                raise FmuUsageError(
                    f"{self.modelName}: value reference {bad} is {var.name!r}, "
                    f"{var.causality.name}: not settable or not a {kind} variable"
                ) from None
            raise FmuUsageError(
                f"{self.modelName}: value reference {bad} does not exist as a "
                f"{kind} variable: expected one of {sorted(table)}"
            ) from None

    @staticmethod
    def _names(plans: dict, table: dict, key: tuple) -> list:
        """The variable names of ``key`` if all are in ``table``, else [] (remembered)."""
        names = plans.get(key)
        if names is None:
            if len(plans) > 256:  # a host asking ever new combinations
                plans.clear()
            names = plans[key] = [table[vr] for vr in key] if all(vr in table for vr in key) else []
        return names

    def get_real(self, vrs):
        names = self._names(self._output_reads, self._real_outputs, tuple(vrs))
        if not names:  # not a list of outputs only: the general path
            return [float(g()) for g in self._refs(self._getters["Real"], vrs, "Real")]
        values = self._cache if self._cache is not None else self._compute_outputs()
        return [values[n] for n in names]

    # the native runtime's per-step fast paths: one reader or writer per list of references
    def real_reader(self, vrs: list[int]):
        """A callable giving the values of the Real outputs vrs, or None when vrs are not
        all Real outputs (the general getter serves them)."""
        names = [self._real_outputs.get(vr) for vr in vrs]
        if not names or None in names:
            return None
        pick = operator.itemgetter(*names)
        if len(names) == 1:
            return lambda: (
                pick(self._cache if self._cache is not None else self._compute_outputs()),
            )
        return lambda: pick(self._cache if self._cache is not None else self._compute_outputs())

    def real_writer(self, vrs: list[int]):
        """A callable setting the Real inputs vrs (non-finite values refused, the general
        setter explains), or None when vrs are not all Real inputs."""
        names = [self._real_inputs.get(vr) for vr in vrs]
        if not names or None in names:
            return None
        inputs, biggest = self._input_values, sys.float_info.max
        allowed = SEQUENCE["set an input"]
        bounds = [
            (
                -biggest if self._spec[n].minimum is None else self._spec[n].minimum,
                biggest if self._spec[n].maximum is None else self._spec[n].maximum,
            )
            for n in names
        ]

        def write(values) -> None:
            if self._mode not in allowed:
                self._set_checked(vrs, values)  # refuses, naming the calling sequence
            for value, (lo, hi) in zip(values, bounds, strict=True):
                if not lo <= value <= hi:  # out of range, infinite or NaN
                    self._set_checked(vrs, values)  # refuses, naming the input and its value
            inputs.update(zip(names, values, strict=True))
            self._cache = None

        return write

    def get_integer(self, vrs):
        return [int(g()) for g in self._refs(self._getters["Integer"], vrs, "Integer")]

    def get_boolean(self, vrs):
        return [bool(g()) for g in self._refs(self._getters["Boolean"], vrs, "Boolean")]

    def get_string(self, vrs):
        return [str(g()) for g in self._refs(self._getters["String"], vrs, "String")]

    def set_real(self, vrs, values):
        writer = self._writers.get(key := tuple(vrs))
        if writer is None:
            if len(self._writers) > 256:  # a host asking ever new combinations
                self._writers.clear()
            writer = self._writers[key] = self.real_writer(list(vrs)) or (
                lambda values: self._set_checked(vrs, values)
            )
        writer(values)

    def _set_checked(self, vrs, values) -> None:
        """The general setter: each value through its variable's checks (raises naming it)."""
        for setter, value in zip(
            self._refs(self._setters["Real"], vrs, "Real"), values, strict=True
        ):
            setter(value)

    def set_integer(self, vrs, values):
        for setter, value in zip(
            self._refs(self._setters["Integer"], vrs, "Integer"), values, strict=True
        ):
            setter(value)

    def set_boolean(self, vrs, values):
        for setter, value in zip(
            self._refs(self._setters["Boolean"], vrs, "Boolean"), values, strict=True
        ):
            setter(value)

    def set_string(self, vrs, values):
        for setter, value in zip(
            self._refs(self._setters["String"], vrs, "String"), values, strict=True
        ):
            setter(value)

    @property
    def _time(self) -> float:
        return timing.seconds(self._ticks)

    def _require(self, call: str, what: str = "") -> None:
        """FmuUsageError unless the calling sequence allows ``call`` in the current mode."""
        if self._mode not in SEQUENCE[call]:
            allowed = " or ".join(SEQUENCE[call])
            raise FmuUsageError(
                f"{call}{what} refused: the FMU is {self._mode}, expected {allowed}"
            )

    def _set(self, name: str, value) -> None:
        var = self._spec[name]
        if var.causality == "parameter":
            self._set_parameter(var, value)
            return
        self._require("set an input", f" '{name}'")
        self._check_input(var, value)
        self._input_values[name] = value
        self._cache = None

    def _check_input(self, var: Variable, value) -> None:
        if var.type != "Real":
            return
        if not var.admits(value):
            raise FmuUsageError(
                f"input '{var.name}' = {value!r} {var.unit} was refused: expected a "
                f"finite value in {var.range_text()}; the previous value stays"
            )

    def _set_parameter(self, var: Variable, value) -> None:
        if self._mode not in SEQUENCE["set a parameter"]:
            raise FmuUsageError(
                f"parameter '{var.name}' is fixed: it cannot be set after "
                f"initialisation (attempted {value!r} {var.unit})"
            )
        self._check_parameter(var, value)
        self._values[var.name] = value
        self._model = None
        self._cache = None

    def _check_parameter(self, var: Variable, value) -> None:
        """FmuUsageError naming parameter, value, unit and range for a value out of range."""
        if var.choices:
            if value not in range(len(var.choices)):
                raise FmuUsageError(
                    f"parameter '{var.name}' = {value!r} is invalid: expected {var.range_text()}"
                )
            return
        library = PARAMETERS_BY_NAME.get(var.name)
        if library is not None:
            if not library.admits(value):
                expected = f"a finite value in {library.range_text()}"
                raise FmuUsageError(str(ParameterError(var.name, value, library.unit, expected)))
            return
        if not var.admits(value):
            expected = f"a finite value in {var.range_text()}"
            raise FmuUsageError(str(ParameterError(var.name, value, var.unit, expected)))

    # --- model --------------------------------------------------------------------------------
    def _build_model(self, values: dict | None = None):
        values = self._values if values is None else values
        physical = {n: x for n, x in values.items() if n in PARAMETERS_BY_NAME}
        try:
            p = default_parameters().replace(**physical)
        except ParameterError as exc:
            raise FmuUsageError(f"{self.modelName}: {exc}") from None
        options = {n: x for n, x in values.items() if n not in PARAMETERS_BY_NAME}
        options[RESOURCES] = self.resources
        try:
            return self.MODEL(p, options)
        except ComponentError as exc:  # its message names the parameter and what is wrong
            raise FmuUsageError(f"{self.modelName}: {exc}") from None
        except (OverflowError, ZeroDivisionError, ValueError) as exc:
            raise FmuUsageError(
                f"{self.modelName}: the parameters give no usable model ({exc}); changed from "
                f"the defaults: {self._changed_parameters(values)}"
            ) from None

    def _changed_parameters(self, values: dict | None = None) -> str:
        """The parameters that differ from their defaults, with their values and units."""
        values = self._values if values is None else values
        changed = [
            f"{v.name} = {values[v.name]!r}{'' if v.unit == '1' else ' ' + v.unit}"
            for v in self.VARIABLES
            if v.causality == "parameter" and values.get(v.name) != v.start
        ]
        return ", ".join(changed) or "none"

    def _ensure_model(self):
        if self._model is None:
            self._model = self._build_model()
            self._model.reset(self._inputs())
        return self._model

    def _inputs(self) -> dict:
        return self._input_values

    def _compute_outputs(self) -> dict:
        outputs = self._ensure_model().outputs(self._time, self._inputs())
        if not self._output_check.passes(outputs):
            raise FmuUsageError(self._outputs_refused(outputs, f"at t = {self._time!r} s"))
        self._cache = outputs
        return outputs

    def _outputs_refused(self, outputs: dict, where: str, values: dict | None = None) -> str:
        """The message for outputs that fail their check: which output, its value and range,
        and the parameters changed from the defaults (the usual cause)."""
        return (
            f"{self.modelName}: output {self._output_check.violation(outputs)} {where}; "
            f"check the parameters changed from the defaults: {self._changed_parameters(values)}"
        )

    def _output(self, name: str):
        return (self._cache if self._cache is not None else self._compute_outputs())[name]

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._require("fmi2SetupExperiment")
        start = float(start_time)
        if not (math.isfinite(start) and start >= 0.0):
            raise FmuUsageError(
                f"fmi2SetupExperiment refused: startTime = {start_time!r} s, expected a finite "
                "time >= 0 s"
            )
        if stop_time is not None and not float(stop_time) >= start:  # NaN refused too
            raise FmuUsageError(
                f"fmi2SetupExperiment refused: stopTime = {stop_time!r} s is before startTime "
                f"= {start_time!r} s"
            )
        try:
            self._ticks = timing.whole_ticks(start, "startTime")
        except timing.TimingError as exc:
            raise FmuUsageError(f"fmi2SetupExperiment refused: {exc}") from None
        self._cache = None

    def enter_initialization_mode(self):
        self._require("fmi2EnterInitializationMode")
        self._mode = "initialization"

    def exit_initialization_mode(self):
        self._require("fmi2ExitInitializationMode")
        self._model = None
        self._cache = None
        try:
            self._compute_outputs()  # the first outputs: refused here when nonsense
        except Exception:
            self._model = None
            raise
        self._mode = "stepping"

    def terminate(self):
        self._require("fmi2Terminate")
        self._mode = "terminated"

    def do_step(self, current_time: float, step_size: float) -> bool:
        """pythonfmu's doStep: True for fmi2OK (the native runtime calls :meth:`step`)."""
        return self.step(current_time, step_size) <= _WARNING

    def step(self, current_time: float, step_size: float) -> int:
        """One communication step; the fmi2Status: Error for a call the FMU refuses (state
        unchanged), Discard for a step it cannot complete (state rolled back)."""
        if self._mode != "stepping":
            return self._fail(
                f"doStep at t = {current_time!r} s refused: the FMU is "
                f"{self._mode}, expected after exitInitializationMode"
            )
        try:
            timing.check_point(current_time, self._ticks)
            steps = timing.whole_ticks(step_size, "communicationStepSize")
            if steps > 0:
                timing.end_ticks(self._ticks, steps)
        except timing.TimingError as exc:
            return self._fail(f"doStep refused: {exc}")
        if steps <= 0:
            return self._fail(f"doStep refused: step size {step_size!r} s, expected > 0")
        if self._refused is not None:
            message, self._refused = self._refused, None
            return self._fail(f"doStep at t = {current_time!r} s refused: {message}")
        return self.advance(steps)

    def advance(self, steps: int) -> int:
        """The communication step of ``steps`` ticks (> 0) from the FMU's time, once the
        calling sequence and the clock allowed it (:meth:`step`, or the native runtime's C):
        the fmi2Status, Discard for a step the model cannot complete (state rolled back)."""
        start, h = self._time, timing.seconds(steps)
        saved, outputs = self._model.get_state(), None
        try:
            self._model.step(start, h, self._inputs())
            if self._output_check.stateful:  # the new state's outputs, kept for the host's read
                outputs = self._model.outputs(timing.seconds(self._ticks + steps), self._inputs())
        except Exception as exc:  # the host gets fmi2Discard, never a crash or garbage
            self._model.set_state(saved)
            return self._fail(
                f"doStep from t = {start!r} s over {h!r} s could not be completed: {exc}",
                Fmi2Status.discard,
            )
        if outputs is not None and not self._output_check.passes(outputs):
            self._model.set_state(saved)
            where = f"after the step from t = {start!r} s over {h!r} s (rolled back)"
            return self._fail(self._outputs_refused(outputs, where), Fmi2Status.discard)
        self._ticks += steps
        self._cache = outputs
        for message in getattr(self._model, "warnings", ()):  # e.g. a late controller command
            self.log(f"{self.modelName} '{self.instance_name}': {message}", Fmi2Status.warning)
        if getattr(self._model, "warnings", None):
            self._model.warnings.clear()
            return int(Fmi2Status.warning)
        return _OK

    def _fail(self, message: str, status: Fmi2Status = Fmi2Status.error) -> int:
        self.log(f"{self.modelName} '{self.instance_name}': {message}", status)
        return int(status)

    # --- FMU state: everything, not only the registered variables -----------------------------
    def _get_fmu_state(self) -> dict:
        return {
            "format": STATE_FORMAT,
            "fmu": self.modelName,
            "ticks": self._ticks,
            "mode": self._mode,
            "parameters": dict(self._values),
            "inputs": dict(self._input_values),
            "model": None if self._model is None else self._model.get_state(),
        }

    def _set_fmu_state(self, state: dict) -> None:
        """Restore a state, every field checked first: nothing changes when one is bad."""
        parameters, inputs, model = self._checked_state(state)
        self._values.clear()
        self._values.update(parameters)  # the getters hold these two dicts
        self._input_values.clear()
        self._input_values.update(inputs)
        self._ticks, self._mode, self._model = state["ticks"], state["mode"], model
        self._cache = None

    def _checked_state(self, state) -> tuple[dict, dict, object]:
        """(parameters, inputs, model) of a state of this FMU; FmuUsageError naming what is
        wrong with it (foreign, stale format, a missing or bad field, a non-finite number)."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise FmuUsageError(f"not an FMU state of format {STATE_FORMAT} of {self.modelName}")
        if state.get("fmu") != self.modelName:
            raise FmuUsageError(f"a state of {state.get('fmu')!r}, not of {self.modelName}")
        ticks, mode = state.get("ticks"), state.get("mode")
        if not (isinstance(ticks, int) and not isinstance(ticks, bool)) or not (
            0 <= ticks <= timing.MAX_TICKS
        ):
            raise FmuUsageError(
                f"state field 'ticks' = {ticks!r:.40}: expected a whole count from 0 "
                f"to {timing.MAX_TICKS}"
            )
        if mode not in MODES:
            raise FmuUsageError(f"state field 'mode' = {mode!r}: expected one of {MODES}")
        parameters, inputs = state.get("parameters"), state.get("inputs")
        for field, table, causality in (
            ("parameters", parameters, "parameter"),
            ("inputs", inputs, "input"),
        ):
            names = {v.name for v in self.VARIABLES if v.causality == causality}
            if not isinstance(table, dict) or set(table) != names:
                raise FmuUsageError(f"state field '{field}' does not hold this FMU's {field}")
        for name, value in parameters.items():
            self._check_parameter(self._spec[name], value)
        for name, value in inputs.items():
            self._check_input(self._spec[name], value)
        model = None
        if state.get("model") is not None:
            _finite(state["model"], "model")
            model = self._build_model(parameters)
            try:
                model.set_state(state["model"])
                outputs = model.outputs(timing.seconds(ticks), inputs)
            except (KeyError, TypeError, ValueError, IndexError, ArithmeticError) as exc:
                raise FmuUsageError(f"state field 'model' is damaged: {exc!r}") from None
            if not self._output_check.passes(outputs):
                where = "of the state's field 'model'"
                raise FmuUsageError(self._outputs_refused(outputs, where, parameters))
        return parameters, inputs, model

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        return json.loads(state.decode("utf-8"))

    # --- model description --------------------------------------------------------------------
    def to_xml(self, model_options=None) -> Element:
        options = {
            "canGetAndSetFMUstate": True,
            "canSerializeFMUstate": True,
            **(model_options or {}),
        }
        root = super().to_xml(options)
        info = json.loads(BUILD_INFO.read_text()) if BUILD_INFO.exists() else {}
        root.set("version", __version__)
        root.set("guid", info.get("guid", root.get("guid")))  # the content hash's, not random
        root.attrib.pop("generationDateAndTime", None)  # optional; a date breaks reproducibility
        runtime = info.get("runtime", "unbuilt")
        root.set("generationTool", f"pncw-cosim {__version__} ({runtime} runtime)")
        build = info.get("build_id", "none")
        root.set("description", f"{self.FMU_DESCRIPTION} Version {__version__}, build {build}.")
        _complete_model_description(root, self.VARIABLES)
        return root


def _complete_model_description(root: Element, variables: tuple[Variable, ...]) -> None:
    """Add UnitDefinitions, units, bounds and the model structure to pythonfmu's XML."""
    spec = {v.name: v for v in variables}
    used_units = sorted({v.unit for v in variables if v.type == "Real"})
    units = Element("UnitDefinitions")
    for name in used_units:
        unit = SubElement(units, "Unit", name=name)
        if UNITS[name] is not None:
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for shown, factor, offset in DISPLAY_UNITS.get(name, ()):
            scale = {"factor": repr(factor)} | ({"offset": repr(offset)} if offset else {})
            SubElement(unit, "DisplayUnit", name=shown, **scale)
    children = list(root)
    position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
    root.insert(position, units)
    index = {}
    for i, sv in enumerate(root.find("ModelVariables"), start=1):
        var = spec[sv.get("name")]
        index[var.name] = i
        typed = sv[0]
        if var.type == "Real":
            typed.set("unit", var.unit)
            if var.unit in DISPLAY_UNITS:
                typed.set("displayUnit", DISPLAY_UNITS[var.unit][0][0])
        if var.minimum is not None and var.type != "Boolean":
            typed.set("min", f"{var.minimum:.16g}")
        if var.maximum is not None and var.type != "Boolean":
            typed.set("max", f"{var.maximum:.16g}")
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = SubElement(structure, "Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    knowns = [index[v.name] for v in variables if v.causality != "output"]
    for var in variables:
        if var.causality != "output":
            continue
        deps = " ".join(str(index[n]) for n in var.depends_on)
        SubElement(outputs, "Unknown", index=str(index[var.name]), dependencies=deps)
        SubElement(
            initial, "Unknown", index=str(index[var.name]), dependencies=" ".join(map(str, knowns))
        )


class PythonfmuGuard:
    """For FMUs on pythonfmu's binary runtime: its wrapper turns an exception into fmi2Fatal
    and then uses a released object (a crash on the second one), so each call the FMU
    refuses is logged as an error and answered with a harmless value instead; a refused
    input also refuses the next doStep (fmi2Discard, pythonfmu's only failure status)."""

    def _guarded(self, call, *args, default=None):
        try:
            return call(*args)
        except Exception as exc:  # every exception would reach pythonfmu's wrapper
            message = f"{self.modelName} '{self.instance_name}': {exc}"
            self.log(message, Fmi2Status.error)
            self._refused = self._refused or str(exc)
            return default

    def get_real(self, vrs):
        return self._guarded(super().get_real, vrs, default=[0.0] * len(vrs))

    def get_integer(self, vrs):
        return self._guarded(super().get_integer, vrs, default=[0] * len(vrs))

    def get_boolean(self, vrs):
        return self._guarded(super().get_boolean, vrs, default=[False] * len(vrs))

    def set_real(self, vrs, values):
        self._guarded(super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._guarded(super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded(super().set_boolean, vrs, values)

    def get_string(self, vrs):
        return self._guarded(super().get_string, vrs, default=[""] * len(vrs))

    def set_string(self, vrs, values):
        self._guarded(super().set_string, vrs, values)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._guarded(super().setup_experiment, start_time, stop_time, tolerance)

    def enter_initialization_mode(self):
        self._guarded(super().enter_initialization_mode)

    def exit_initialization_mode(self):
        self._guarded(super().exit_initialization_mode)

    def terminate(self):
        self._guarded(super().terminate)

    def _set_fmu_state(self, state):
        self._guarded(super()._set_fmu_state, state)

    def _fmu_state_from_bytes(self, state):
        return self._guarded(super()._fmu_state_from_bytes, state)


def slave_class(name: str, runtime: str = "native") -> type[PncwSlave]:
    """The slave class of the FMU called ``name``, over its component module, for the
    ``native`` runtime or, guarded, for pythonfmu's."""
    module = component(name)
    attrs = {
        "VARIABLES": module.VARIABLES,
        "MODEL": module.MODEL,
        "FMU_DESCRIPTION": module.DESCRIPTION,
    }
    bases = (PythonfmuGuard, PncwSlave) if runtime == "pythonfmu" else (PncwSlave,)
    return type(f"{name}Slave", bases, attrs)


def _finite(value, where: str) -> None:
    """FmuUsageError naming the first non-finite number anywhere inside value."""
    if isinstance(value, float) and not math.isfinite(value):
        raise FmuUsageError(f"state field '{where}' = {value!r}: expected a finite number")
    if isinstance(value, dict):
        for key, item in value.items():
            _finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _finite(item, f"{where}[{i}]")

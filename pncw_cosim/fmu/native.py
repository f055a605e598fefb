"""The Python half of the native FMI 2.0 runtime: what its C binary calls on each instance.

The methods the C side calls, their arguments and what they return are written once, in
runtime/contract.h (tests/test_runtime_contract.py checks this module against it).

Every method returns an fmi2Status code, with :data:`LOG_PENDING` added while log messages
wait for :meth:`Adapter.take_log`, and never raises: a refused call is fmi2Error with a
logged message naming the call, the variable and the value, and nothing changed. Value
arrays arrive as memoryviews of the host's own buffers (references as unsigned 32-bit
integers, reals as doubles, integers and booleans as C ints); results are written into them.
FMU states live here, in a registry keyed by small integers: the C side hands the host a
key, never a pointer to dereference, so a foreign or stale state is refused, not followed.
Each state belongs to the instance that made it (at most :data:`MAX_STATES_PER_INSTANCE`
live) and is freed with it. A serialized state carries a keyed BLAKE2b digest of its bytes:
a damaged state (any single bit flipped) is refused before it is parsed. The key is the
FMU's GUID, which its model description publishes: the digest detects damage, it does not
authenticate the state's origin.

The per-step path: the C side owns each instance's buffers (the Real values by value
reference, the control words, the last successful time) and hands them over once
(:meth:`Adapter.attach`); it serves fmi2GetReal and fmi2SetReal there without Python, checked
against :attr:`Adapter.real_table`, and makes a doStep's clock and sequence checks itself.
Before each call the Adapter takes the inputs and the clock C changed (:meth:`Adapter._pull`),
after it writes back everything the call may have changed (:meth:`Adapter._push`): the
buffers always hold what the slave holds.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import itertools
import json
import struct
import sys
from types import ModuleType

from ..components.base import StatelessModel
from .slave import MODES, SEQUENCE, Fmi2Status, FmuUsageError

OK, WARNING, DISCARD, ERROR, FATAL = (int(s) for s in list(Fmi2Status)[:5])
LOG_PENDING = 0x100
STATE_FORMAT = "pncw-cosim FMU state 2"
_MAX_STATES = 1_000_000  # a host that never frees its states meets a clear error
MAX_STATES_PER_INSTANCE = 1024  # live FMU states of one instance (docs/fmus.md)
_DIGEST = b',"digest":"'  # the serialized state ends with _DIGEST + 64 hex digits + '"}'
_REGISTRY = "pncw_cosim_fmu_states_2"  # entries: (GUID, owner's keys, state)


def _registry() -> ModuleType:
    """The FMU states of the process, one registry for every pncw-cosim FMU in it (each has
    its own private copy of this module): keys never collide, and a state handed to another
    FMU is found and refused as foreign."""
    registry = sys.modules.get(_REGISTRY)
    if registry is None:
        registry = ModuleType(_REGISTRY, "FMU states of the pncw-cosim FMUs: key -> (GUID, state)")
        registry.states, registry.keys = {}, itertools.count(1)
        registry = sys.modules.setdefault(_REGISTRY, registry)
    return registry


_STATES: dict[int, tuple[str, set, dict]] = _registry().states  # key -> GUID, owner's keys, state
_KEYS = _registry().keys

# runtime/contract.h: the kinds of real_table's entries, its record, the control words
NOT_REAL, REAL_PARAMETER, REAL_INPUT, REAL_OUTPUT = range(4)
REAL_ENTRY = struct.Struct("=iidd")
W_MODE, W_TICKS, W_OUTPUTS_VALID, W_CHANGED, W_STEP = range(5)
STEP_IN_PYTHON, STEP_CHECKED_IN_C, STEP_IN_C = range(3)
_INPUT_MODES = sum(1 << MODES.index(mode) for mode in SEQUENCE["set an input"])


def real_table(slave) -> bytes:
    """The slave's variables as the C side checks them (contract.h's PncwRealEntry per value
    reference): Real parameters, inputs and outputs; C accepts a set of an input in the
    modes the calling sequence allows, within its declared range (parameters: Python)."""
    biggest = sys.float_info.max
    kinds = {"parameter": REAL_PARAMETER, "input": REAL_INPUT, "output": REAL_OUTPUT}
    entries = []
    for vr in range(len(slave.vars)):
        name = slave.vars[vr].name
        var = slave._spec[name]
        if var.type != "Real":
            entries.append(REAL_ENTRY.pack(NOT_REAL, 0, 0.0, 0.0))
            continue
        lo = -biggest if var.minimum is None else float(var.minimum)
        hi = biggest if var.maximum is None else float(var.maximum)
        modes = _INPUT_MODES if var.causality == "input" else 0
        entries.append(REAL_ENTRY.pack(kinds[var.causality], modes, lo, hi))
    return b"".join(entries)


def _copier(slots: list[tuple[str, int]], into_buffer: bool):
    """copy(values: dict, reals: buffer) writing each slot's value into the buffer (or, not
    into_buffer, the buffer's into the dict): one assignment per slot, generated once (the
    names are the component's own declarations, the slots ints), 40 % quicker than a loop."""
    pairs = [(f"r[{vr}]", f"d[{name!r}]") for name, vr in slots]
    lines = [f"    {a} = {b}" if into_buffer else f"    {b} = {a}" for a, b in pairs]
    namespace: dict = {}
    exec("def copy(d, r):\n" + ("\n".join(lines) or "    pass"), namespace)
    return namespace["copy"]


def _synced(method):
    """An Adapter method that sees what C changed before it and leaves the buffers holding
    what the slave holds after it."""

    @functools.wraps(method)
    def call(self, *args):
        self._pull()
        try:
            return method(self, *args)
        finally:
            self._push()

    return call


class Adapter:
    """One FMU instance as the C runtime sees it."""

    def __init__(self, slave, guid: str, logging_on: bool):
        self.slave = slave
        self.guid = guid
        self.logging_on = bool(logging_on)
        self.categories: set[str] | None = None  # None: every category
        self.strings: list[bytes] = []  # fmi2GetString's results, kept for the C side
        # per list of references a host asks for (its raw bytes): the references and the
        # packer of the values, so that a step's calls decode nothing twice
        self._plans: dict[tuple[bytes, str], tuple] = {}
        self.n_variables = len(slave.vars)  # the C side refuses a larger nvr at once
        self.real_table = real_table(slave)
        self._state_keys: set[int] = set()  # this instance's live FMU states
        # the C side's buffers (attach); until then, and outside the C runtime, none
        self._reals = self._words = None
        self._last: list[float] | memoryview = [0.0]  # last_successful_time
        slots = {kind: [] for kind in (REAL_PARAMETER, REAL_INPUT, REAL_OUTPUT)}
        for vr, (kind, _, _, _) in enumerate(REAL_ENTRY.iter_unpack(self.real_table)):
            if kind != NOT_REAL:
                slots[kind].append((slave.vars[vr].name, vr))
        self._write_parameters = _copier(slots[REAL_PARAMETER], into_buffer=True)
        self._write_inputs = _copier(slots[REAL_INPUT], into_buffer=True)
        self._write_outputs = _copier(slots[REAL_OUTPUT], into_buffer=True)
        self._read_inputs = _copier(slots[REAL_INPUT], into_buffer=False)

    # --- the buffers the C side owns (contract.h) -----------------------------------------------
    @property
    def last_successful_time(self) -> float:
        return self._last[0]

    @last_successful_time.setter
    def last_successful_time(self, value: float) -> None:
        self._last[0] = value

    def attach(self, reals, words, last_time) -> int:
        """Take the C side's buffers (once, at instantiation) and fill them."""
        try:
            self._reals, self._words = reals.cast("d"), words.cast("q")
            last, self._last = self._last[0], last_time.cast("d")
            self._last[0] = last
            self._push()
        except Exception as exc:
            return self._refuse("fmi2Instantiate", exc)
        return self._done()

    def _pull(self) -> None:
        """Take the inputs C set and the clock C moved (the slave's outputs are then stale)."""
        words = self._words
        if words is None or not words[W_CHANGED]:
            return
        words[W_CHANGED] = 0
        slave = self.slave
        self._read_inputs(slave._input_values, self._reals)
        slave._ticks = words[W_TICKS]
        slave._cache = None

    def _push(self) -> None:
        """Write everything C serves as the slave now has it; never raises (it runs after
        every call): a value the buffers cannot hold is logged and the outputs marked stale."""
        if self._words is None:
            return
        try:
            self._write_parameters(self.slave._values, self._reals)
            self._write_inputs(self.slave._input_values, self._reals)
            self._push_clock()
            self._push_outputs()
        except Exception as exc:
            self._words[W_OUTPUTS_VALID] = 0
            self._words[W_STEP] = STEP_IN_PYTHON
            self._refuse("buffers", exc)

    def _push_clock(self) -> None:
        slave, words = self.slave, self._words
        words[W_MODE] = MODES.index(slave._mode)
        words[W_TICKS] = slave._ticks
        model = slave._model
        if slave._mode != "stepping" or model is None or slave._refused is not None:
            words[W_STEP] = STEP_IN_PYTHON
        elif not slave._output_check.stateful and type(model).step is StatelessModel.step:
            words[W_STEP] = STEP_IN_C  # nothing but the clock moves
        else:
            words[W_STEP] = STEP_CHECKED_IN_C

    def _push_outputs(self) -> None:
        outputs = self.slave._cache
        if outputs is None:
            self._words[W_OUTPUTS_VALID] = 0
            return
        self._write_outputs(outputs, self._reals)
        self._words[W_OUTPUTS_VALID] = 1

    def _release(self) -> None:
        """Let go of the C side's buffers (the instance is freed after this)."""
        for buffer in (self._reals, self._words, self._last):
            if isinstance(buffer, memoryview):
                buffer.release()
        self._reals = self._words = None
        self._last = [0.0]

    # --- statuses and log ---------------------------------------------------------------------
    def _done(self, status: int = OK) -> int:
        if not self.slave.log_queue:  # the per-step path: nothing was logged
            return status
        worst = max((int(m.status) for m in self.slave.log_queue), default=OK)
        status = max(status, worst if worst >= ERROR else status)
        return status | LOG_PENDING if self.slave.log_queue else status

    def _refuse(self, call: str, exc: BaseException) -> int:
        text = str(exc) if isinstance(exc, FmuUsageError) else f"{type(exc).__name__}: {exc}"
        self.slave.log(
            f"{self.slave.modelName} '{self.slave.instance_name}': {call}: {text}", Fmi2Status.error
        )
        return self._done(ERROR)

    def take_log(self) -> list[tuple[int, str, str]]:
        """The waiting messages the host asked for: warnings, discards and errors always (a
        host that turned debug logging off still learns why a call was not fmi2OK), others
        when logging is on and their category is enabled."""
        queue, self.slave.log_queue[:] = list(self.slave.log_queue), []
        return [(int(m.status), m.category, m.msg) for m in queue if self._wanted(m)]

    def _wanted(self, message) -> bool:
        if int(message.status) >= WARNING:
            return True
        return self.logging_on and (self.categories is None or message.category in self.categories)

    @_synced
    def set_debug_logging(self, logging_on: int, categories: list[str]) -> int:
        known = set(self.slave.log_categories)
        unknown = [c for c in categories if c not in known]
        if unknown:
            return self._refuse(
                "fmi2SetDebugLogging",
                FmuUsageError(
                    f"log category {unknown[0]!r} does not exist: expected one of {sorted(known)}"
                ),
            )
        self.logging_on = bool(logging_on)
        self.categories = set(categories) or None
        return self._done()

    # --- calling sequence ---------------------------------------------------------------------
    @_synced
    def setup_experiment(self, tolerance_defined, tolerance, start, stop_defined, stop) -> int:
        try:
            self.slave.setup_experiment(
                start, stop if stop_defined else None, tolerance if tolerance_defined else None
            )
            self.last_successful_time = float(start)
        except Exception as exc:  # a status, never an exception to C
            return self._refuse("fmi2SetupExperiment", exc)
        return self._done()

    @_synced
    def enter_initialization_mode(self) -> int:
        return self._call("fmi2EnterInitializationMode", self.slave.enter_initialization_mode)

    @_synced
    def exit_initialization_mode(self) -> int:
        return self._call("fmi2ExitInitializationMode", self.slave.exit_initialization_mode)

    @_synced
    def terminate(self) -> int:
        return self._call("fmi2Terminate", self.slave.terminate)

    @_synced
    def reset(self) -> int:
        try:
            fresh = type(self.slave)(
                instance_name=self.slave.instance_name, resources=self.slave.resources
            )
        except Exception as exc:
            return self._refuse("fmi2Reset", exc)
        fresh.log_queue.extend(self.slave.log_queue)
        self.slave, self.last_successful_time = fresh, 0.0
        self._plans.clear()  # they read the old slave
        return self._done()

    def _call(self, name: str, method, *args) -> int:
        try:
            method(*args)
        except Exception as exc:
            return self._refuse(name, exc)
        return self._done()

    @_synced
    def do_step(self, time: float, step: float, no_set_prior: int) -> int:
        try:
            status = self.slave.step(time, step)
        except Exception as exc:
            return self._refuse("fmi2DoStep", exc)
        return self._stepped(status, time + step)

    def advance(self, steps: int, end: float) -> int:
        """fmi2DoStep once the C side made its checks (contract.h's W_STEP): the model's step
        over ``steps`` ticks, ending at the host's time ``end``; the outputs into the buffer.
        The per-step path: a step changes the clock and the outputs only."""
        if self._words[W_CHANGED]:
            self._pull()
        slave = self.slave
        try:
            status = slave.advance(steps)
        except Exception as exc:
            status = self._refuse("fmi2DoStep", exc)
        else:
            if status == OK and not slave.log_queue:
                self._last[0] = end
            else:
                status = self._stepped(status, end)
        self._words[W_TICKS] = slave._ticks
        self._push_outputs()
        return status

    def _stepped(self, status: int, end: float) -> int:
        if status == OK:
            self.last_successful_time = end
            if not self.slave.log_queue:
                return OK
        if status == WARNING:  # the step completed; a discard or an error left the FMU at
            self.last_successful_time = end  # the last successful time it had
        return self._done(status)

    def outputs(self) -> int:
        """The outputs for the slave's time and inputs into the buffer, computed when the
        slave has none (fmi2GetReal of outputs after an input changed, say)."""
        self._pull()
        slave = self.slave
        built = slave._model is not None
        try:
            if slave._cache is None:
                slave._compute_outputs()
        except Exception as exc:
            return self._refuse("fmi2GetReal", exc)
        finally:
            if not built:  # the first computation built the model: doStep may be checked in C
                self._push_clock()
            self._push_outputs()
        return self._done() if slave.log_queue else OK

    # --- values -------------------------------------------------------------------------------
    def _plan(self, vrs, call: str) -> tuple:
        """(packer, fast path or None, references) for a list of references of a call."""
        key = (bytes(vrs), call)
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) > 256:  # a host asking ever new combinations
                self._plans.clear()
            refs = vrs.cast("I").tolist()
            fast = {"get": self.slave.real_reader, "set": self.slave.real_writer}[call](refs)
            plan = self._plans[key] = (struct.Struct(f"={len(refs)}d"), fast, refs)
        return plan

    @_synced
    def get_real(self, vrs, out) -> int:
        try:
            packer, read, refs = self._plan(vrs, "get")
            packer.pack_into(out, 0, *(read() if read else self.slave.get_real(refs)))
        except Exception as exc:
            return self._refuse("fmi2GetReal", exc)
        return self._done() if self.slave.log_queue else OK

    @_synced
    def get_integer(self, vrs, out) -> int:
        return self._get_ints("fmi2GetInteger", self.slave.get_integer, vrs, out)

    @_synced
    def get_boolean(self, vrs, out) -> int:
        return self._get_ints("fmi2GetBoolean", self.slave.get_boolean, vrs, out)

    def _get_ints(self, name: str, getter, vrs, out) -> int:
        try:
            values = getter(vrs.cast("I").tolist())
            target = out.cast("i")
            for i, value in enumerate(values):
                target[i] = int(value)
        except Exception as exc:
            return self._refuse(name, exc)
        return self._done()

    @_synced
    def get_string(self, vrs) -> int:
        try:
            self.strings = [s.encode() for s in self.slave.get_string(vrs.cast("I").tolist())]
        except Exception as exc:
            return self._refuse("fmi2GetString", exc)
        return self._done()

    @_synced
    def set_real(self, vrs, values) -> int:
        try:
            packer, write, refs = self._plan(vrs, "set")
            if write:
                write(packer.unpack(values))
            else:
                self.slave.set_real(refs, packer.unpack(values))
        except Exception as exc:
            return self._refuse("fmi2SetReal", exc)
        return self._done() if self.slave.log_queue else OK

    @_synced
    def set_integer(self, vrs, values) -> int:
        try:
            self.slave.set_integer(vrs.cast("I").tolist(), values.cast("i").tolist())
        except Exception as exc:
            return self._refuse("fmi2SetInteger", exc)
        return self._done()

    @_synced
    def set_boolean(self, vrs, values) -> int:
        try:
            flags = [value != 0 for value in values.cast("i").tolist()]
            self.slave.set_boolean(vrs.cast("I").tolist(), flags)
        except Exception as exc:
            return self._refuse("fmi2SetBoolean", exc)
        return self._done()

    @_synced
    def set_string(self, vrs, values: list[str]) -> int:
        try:
            self.slave.set_string(vrs.cast("I").tolist(), values)
        except Exception as exc:
            return self._refuse("fmi2SetString", exc)
        return self._done()

    # --- FMU states ---------------------------------------------------------------------------
    @_synced
    def get_state(self) -> tuple[int, int]:
        """(status, key) of a new saved state."""
        try:
            key = self._keep(json.loads(json.dumps(self.slave._get_fmu_state())))  # a deep copy
        except Exception as exc:
            return self._refuse("fmi2GetFMUstate", exc), 0
        return self._done(), key

    def _keep(self, state: dict) -> int:
        """The key of a new live state of this instance (FmuUsageError beyond the bounds)."""
        if len(self._state_keys) >= MAX_STATES_PER_INSTANCE:
            raise FmuUsageError(
                f"this instance holds {MAX_STATES_PER_INSTANCE} live FMU states, the most it "
                "keeps: free some with fmi2FreeFMUstate first"
            )
        if len(_STATES) >= _MAX_STATES:
            raise FmuUsageError(f"{_MAX_STATES} FMU states are held: free some first")
        key = next(_KEYS)
        _STATES[key] = (self.guid, self._state_keys, state)
        self._state_keys.add(key)
        return key

    def free_instance(self) -> int:
        """fmi2FreeInstance: every live state of this instance goes with it, and so do the
        views of the C side's buffers."""
        for key in self._state_keys:
            _STATES.pop(key, None)
        self._state_keys.clear()
        self._release()
        return OK

    @_synced
    def update_state(self, key: int) -> int:
        """fmi2GetFMUstate into an existing state of this FMU."""
        try:
            self._owned(key, "fmi2GetFMUstate")
            owner = _STATES[key][1]
            _STATES[key] = (self.guid, owner, json.loads(json.dumps(self.slave._get_fmu_state())))
        except Exception as exc:
            return self._refuse("fmi2GetFMUstate", exc)
        return self._done()

    @_synced
    def set_state(self, key: int) -> int:
        try:
            state = self._owned(key, "fmi2SetFMUstate")
            self.slave._set_fmu_state(json.loads(json.dumps(state)))
            self.last_successful_time = float(self.slave._time)
        except Exception as exc:
            return self._refuse("fmi2SetFMUstate", exc)
        return self._done()

    @_synced
    def free_state(self, key: int) -> int:
        try:
            self._owned(key, "fmi2FreeFMUstate")
            _STATES.pop(key)[1].discard(key)
        except Exception as exc:
            return self._refuse("fmi2FreeFMUstate", exc)
        return self._done()

    @_synced
    def serialize_state(self, key: int) -> tuple[int, bytes]:
        try:
            state = self._owned(key, "fmi2SerializeFMUstate")
            document = {"format": STATE_FORMAT, "guid": self.guid, "state": state}
            payload = json.dumps(document, allow_nan=False, separators=(",", ":")).encode()
            data = payload[:-1] + _DIGEST + _digest(payload, self.guid) + b'"}'
        except Exception as exc:
            return self._refuse("fmi2SerializeFMUstate", exc), b""
        return self._done(), data

    @_synced
    def deserialize_state(self, data: bytes) -> tuple[int, int]:
        try:
            document = _parse_state(data, self.guid)
            self.slave._checked_state(document["state"])  # refused now, not at fmi2SetFMUstate
            key = self._keep(document["state"])
        except Exception as exc:
            return self._refuse("fmi2DeSerializeFMUstate", exc), 0
        return self._done(), key

    def _owned(self, key: int, call: str) -> dict:
        entry = _STATES.get(key)
        if entry is None:
            raise FmuUsageError(f"state {key:#x} is not a live FMU state of this process")
        guid, _, state = entry
        if guid != self.guid:
            raise FmuUsageError(f"the state belongs to another FMU (GUID {guid}), not {self.guid}")
        return state

    # --- status queries -----------------------------------------------------------------------
    def real_status(self, kind: int) -> tuple[int, float]:
        if kind == 2:  # fmi2LastSuccessfulTime
            return self._done(), self.last_successful_time
        return self._refuse(
            "fmi2GetRealStatus",
            FmuUsageError(
                f"status kind {kind} has no Real value: expected fmi2LastSuccessfulTime (2)"
            ),
        ), 0.0


def _digest(payload: bytes, guid: str) -> bytes:
    """The hex digest a serialized state of the FMU ``guid`` carries over its payload."""
    key = hashlib.blake2b(guid.encode()).digest()  # a GUID of any length as a 64-byte key
    return hashlib.blake2b(payload, key=key, digest_size=32).hexdigest().encode()


def _payload(data: bytes, guid: str) -> bytes:
    """The payload of serialized state bytes whose digest matches, else FmuUsageError."""
    cut = len(data) - len(_DIGEST) - 64 - 2
    if cut <= 0 or data[cut : cut + len(_DIGEST)] != _DIGEST or not data.endswith(b'"}'):
        raise FmuUsageError(
            f"the {len(data)} bytes are not a serialized pncw-cosim FMU state of format "
            f"{STATE_FORMAT!r} (no digest at their end)"
        )
    payload = data[:cut] + b"}"
    if not hmac.compare_digest(data[cut + len(_DIGEST) : -2], _digest(payload, guid)):
        raise FmuUsageError(
            f"the {len(data)} bytes are not a serialized state of this FMU as it wrote it: "
            "their digest does not match (damaged, edited or another FMU's)"
        )
    return payload


def _parse_state(data: bytes, guid: str) -> dict:
    """A serialized state of this FMU, or FmuUsageError saying what is wrong with it."""
    payload = _payload(bytes(data), guid)  # nothing is parsed before the digest matches
    try:
        document = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise FmuUsageError(
            f"the {len(data)} bytes are not a serialized pncw-cosim FMU state (not JSON)"
        ) from None
    if not isinstance(document, dict) or document.get("format") != STATE_FORMAT:
        raise FmuUsageError(f"the bytes are not a serialized state of format {STATE_FORMAT!r}")
    if document.get("guid") != guid:
        raise FmuUsageError(
            f"the state belongs to another FMU (GUID {document.get('guid')}), not {guid}"
        )
    if not isinstance(document.get("state"), dict):
        raise FmuUsageError("the serialized state has no state table")
    return document

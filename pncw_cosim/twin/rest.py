"""Where a twin's rig starts: at rest where the machine's axis is. A twin that joins a
moving machine waits until the axis is at rest, then sets the rest position of every
instance that has one (the plant's initial state, the drive's) to the axis's, through the
scenario's parameters; step 0 is the loop's start while the axis is still there."""

from __future__ import annotations

import bisect
import math
import time

from ..master import STOP
from .errors import TwinInputError
from .follow import MachineSource

#: the axis is at rest when its position has stayed within REST_BAND [m] for REST_TIME [s]
REST_BAND, REST_TIME = 1e-5, 0.1
#: the parameter of an FMU's rest (initial) position, the ones below it that must stay below
REST_PARAMETER, BELOW_REST = "z_top", ("z_bottom",)
#: how long the first position sample is waited for [s] (a server may send none at rest)
NO_SAMPLE_S = 0.5


def at_rest(position, now: float) -> float | None:
    """The position [m] if the axis has been at rest for REST_TIME before machine time now
    (its samples within REST_BAND of the newest; no sample in that time: at rest), else None."""
    with position.lock:
        if not position.times:
            return None
        newest = position.values[-1]
        start = bisect.bisect_left(position.times, now - REST_TIME)
        recent = position.values[max(start - 1, 0) :]  # the one held at the window's start too
        if position.times[0] > now - REST_TIME:  # too short a history to tell
            return None
    return newest if all(abs(v - newest) <= REST_BAND for v in recent) else None


def start_at_rest(sc, machine, say, poll: float = 0.01) -> tuple[float, float] | None:
    """Wait until the machine's axis is at rest (saying so once), then set the rest position
    of every instance that has one (the plant's initial state, the drive's) to the axis's:
    the rig starts where the machine is, at rest. Returns that position [m] and the machine
    time [s since 1970] it was at rest; None (the scenario's rest position kept) when a signal
    stopped the wait or no sample came in NO_SAMPLE_S."""
    said, since, since_machine = False, time.monotonic(), machine.clock()
    while True:
        now = machine.clock()
        z = at_rest(machine.samples["position"], now)
        if z is not None and machine.connected:
            break
        if STOP.signal is not None:  # Ctrl-C while waiting: the loop stops before step 0
            return None
        if not machine.samples["position"].times and time.monotonic() - since > NO_SAMPLE_S:
            say(
                f"no position sample from the machine in {NO_SAMPLE_S:g} s (a server that sends "
                "none until the axis moves): the rig starts at the scenario's rest position"
            )
            return None
        moving = machine.samples["position"].newest > since_machine  # seen, and not still
        if not said and moving and time.monotonic() - since > 2 * REST_TIME:
            said = True
            say("the machine's axis is moving: waiting until it is at rest to start the rig there")
        time.sleep(poll)
    for inst in sc.instances.values():
        names = _parameter_names(sc, inst)
        if REST_PARAMETER not in names:
            continue
        rest = inst.parameters.get(REST_PARAMETER, _default(REST_PARAMETER))
        stroke = inst.parameters.get("L", _default("L"))
        if not 0.0 <= z <= stroke:
            raise TwinInputError(
                f"--position: the machine's axis at rest at z = {z:.6g} m, outside the rig "
                f"{inst.name}'s stroke (0 to {stroke:g} m, its rest position {rest:g} m); "
                "expected the axis within the stroke"
            )
        inst.parameters[REST_PARAMETER] = z
        for name in BELOW_REST:
            below = inst.parameters.get(name, _default(name))
            if name in names and below >= z:
                inst.parameters[name] = z / 2
    if said:
        say(f"the axis at rest at z = {z:.6g} m: the rig starts there")
    return z, now


def _parameter_names(sc, inst) -> set:
    return {n for n, v in inst.variables.items() if v.causality == "parameter"}


def _default(name: str) -> float:
    from ..params import PARAMETERS_BY_NAME

    return PARAMETERS_BY_NAME[name].value


class RestStartSource(MachineSource):
    """The machine's axis from step 0 on, step 0 where the rig starts at rest: now (on the
    grid) while the axis is still at rest where it was seen, else (it moved while the FMUs
    started) the instant it was seen at rest, the loop catching up from there."""

    def __init__(self, *args, rest: tuple[float, float] | None, **kwargs):
        super().__init__(*args, **kwargs)
        self.rest = rest  # (position [m], machine time [s since 1970])

    def advance(self, k: int, n: int) -> int:
        if self.origin is None and self.rest is not None:
            now = self.machine.clock()
            still = at_rest(self.machine.samples["position"], now)
            if still is not None and abs(still - self.rest[0]) <= REST_BAND:
                self.origin = math.ceil(now / self.grid) * self.grid
            else:
                self.origin = math.floor(self.rest[1] / self.grid) * self.grid
        return super().advance(k, n)

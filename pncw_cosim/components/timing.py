"""Every FMU's own clock: an integer count of 1 µs ticks.

A host's communication points are floats made by its own time arithmetic (``t += h``,
``t0 + n*h``, ``ns / 1e9``); they reach the FMU a few ulps apart. The FMU takes a point
within :data:`TOLERANCE` ticks of its own time as that time, and hands its models times made
from the tick count alone (``ticks / 10**6``, the float nearest the exact decimal), so that
every event the models decide (dwell end, profile corners, sampling instants) falls on the
same step in every host.
"""

from __future__ import annotations

import math

TICKS_PER_SECOND = 1_000_000
TOLERANCE = 1e-3  # ticks: a communication point this close to the FMU's time is on it
MAX_TICKS = 9 * 10**15  # the C runtime's (slave_bridge.c): below 2**53, every count exact


class TimingError(ValueError):
    """A time or step the FMU refuses: the message says what was expected."""


def seconds(ticks: int) -> float:
    """The time of a tick count [s]."""
    return ticks / TICKS_PER_SECOND


def whole_ticks(value: float, what: str) -> int:
    """``value`` [s] as a whole number of ticks, or TimingError naming ``what``."""
    scaled = value * TICKS_PER_SECOND if math.isfinite(value) else math.nan
    ticks = round(scaled) if math.isfinite(scaled) else None
    if ticks is None or abs(scaled - ticks) > TOLERANCE:
        raise TimingError(f"{what} = {value!r} s is not a whole number of 1 us ticks")
    if abs(ticks) > MAX_TICKS:
        raise TimingError(
            f"{what} = {value!r} s is beyond {seconds(MAX_TICKS)!r} s, the clock's end"
        )
    return ticks


def end_ticks(ticks: int, steps: int) -> int:
    """The tick count ``steps`` after ``ticks``, or TimingError past :data:`MAX_TICKS`."""
    end = ticks + steps
    if end > MAX_TICKS:
        raise TimingError(
            f"the step of {seconds(steps)!r} s from {seconds(ticks)!r} s ends beyond "
            f"{seconds(MAX_TICKS)!r} s, the clock's end"
        )
    return end


def check_point(current: float, ticks: int) -> None:
    """TimingError unless the communication point ``current`` [s] is the FMU's time."""
    scaled = current * TICKS_PER_SECOND if math.isfinite(current) else math.nan
    if not abs(scaled - ticks) <= TOLERANCE:
        raise TimingError(
            f"communication point {current!r} s is not this FMU's time {seconds(ticks)!r} s: "
            "expected that time (a rewind needs fmi2SetFMUstate or fmi2Reset)"
        )

"""The machine's signals as the twin uses them: samples on the machine's clock, interpolated
and differentiated; the residual's filter and the CounterweightFault alarm.

Samples arrive stamped with the machine's source timestamps [s] and are interpolated
linearly between neighbours; past the newest sample the newest value is held. Velocity and
acceleration a machine does not publish are derived by centred differences of the
interpolated samples, ``(x(t + d) - x(t - d)) / 2d`` with d = DERIVATIVE_SPAN: symmetric, so
without delay, possible because the twin runs the input delay behind the machine
(docs/twin.md measures what is left).
"""

from __future__ import annotations

import bisect
import math
import threading

#: half-width of the centred differences [s]: one sample interval of a 500 Hz stream
DERIVATIVE_SPAN = 0.002
#: samples older than this behind the newest are dropped [s] (a twin further behind than
#: this holds the oldest kept)
HISTORY = 10.0


class Samples:
    """One signal's samples (machine time [s], value), appended from the link's thread."""

    def __init__(self, scale: float = 1.0):
        self.scale = scale  # to SI (e.g. 1e-3 for mm)
        self.times: list[float] = []
        self.values: list[float] = []
        self.lock = threading.Lock()

    def add(self, t: float, value: float) -> None:
        with self.lock:
            if self.times and t <= self.times[-1]:  # a repeat or an older sample
                if t == self.times[-1]:
                    self.values[-1] = value * self.scale
                return
            self.times.append(t)
            self.values.append(value * self.scale)
            if t - self.times[0] > 2 * HISTORY:
                cut = bisect.bisect_left(self.times, t - HISTORY)
                del self.times[:cut], self.values[:cut]

    @property
    def newest(self) -> float:
        """The machine time of the newest sample (-inf without one)."""
        return self.times[-1] if self.times else -math.inf

    def at(self, t: float) -> float:
        """The value at machine time t: interpolated, the newest held after it, the oldest
        before it; NaN without samples."""
        with self.lock:
            times, values = self.times, self.values
            if not times:
                return math.nan
            i = bisect.bisect_right(times, t)
            if i == 0:
                return values[0]
            if i == len(times):
                return values[-1]
            t0, t1 = times[i - 1], times[i]
            return values[i - 1] + (values[i] - values[i - 1]) * (t - t0) / (t1 - t0)

    def rate(self, t: float, span: float = DERIVATIVE_SPAN) -> float:
        """The centred difference (x(t + span) - x(t - span)) / (2 span)."""
        return (self.at(t + span) - self.at(t - span)) / (2 * span)

    def curvature(self, t: float, span: float = DERIVATIVE_SPAN) -> float:
        """The second centred difference over 2 span, the centred rate of the centred rate."""
        two = 2 * span
        return (self.at(t + two) - 2 * self.at(t) + self.at(t - two)) / (two * two)


#: defaults of the CounterweightFault alarm: a filtered residual beyond THRESHOLD [Pa] for
#: HOLD [s]; the residual's first-order filter has the time constant TAU [s]
THRESHOLD, HOLD, TAU = 5e3, 0.1, 0.05


class ResidualWatch:
    """Measured minus predicted chamber pressure, its first-order filter, and the alarm:
    raised (and kept) once the filtered residual has stayed beyond the threshold for the
    hold time; steps without a measurement (the link down) restart the count."""

    def __init__(self, h: float, threshold=THRESHOLD, hold=HOLD, tau=TAU):
        self.threshold, self.hold = threshold, hold
        self.gain = h / (tau + h)  # backward-Euler discretisation of the first-order lag
        self.h = h
        self.filtered = 0.0
        self.started = False
        self.beyond = 0.0  # how long the filtered residual has been beyond the threshold
        self.raised_at: float | None = None

    def update(self, t: float, measured: float, predicted: float) -> tuple[float, float]:
        """(residual, filtered residual) at t; measured NaN: no measurement."""
        residual = measured - predicted
        if not math.isfinite(residual):
            self.beyond = 0.0
            return math.nan, self.filtered
        if not self.started:
            self.filtered, self.started = residual, True
        self.filtered += self.gain * (residual - self.filtered)
        self.beyond = self.beyond + self.h if abs(self.filtered) > self.threshold else 0.0
        if self.raised_at is None and self.beyond >= self.hold - 1e-12:
            self.raised_at = t
        return residual, self.filtered


def percentile(values: list[float], share: float) -> float:
    """The value below which share (0..1) of values lie (nearest rank); NaN when empty."""
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(share * len(ordered)) - 1))]

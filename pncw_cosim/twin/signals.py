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
import time

#: half-width of the centred differences [s]: one sample interval of a 500 Hz stream
DERIVATIVE_SPAN = 0.002
#: samples older than this behind the newest are dropped [s] (a twin further behind than
#: this holds the oldest kept)
HISTORY = 10.0


#: a sample stamped further than this ahead of the machine's clock is refused [s] (one
#: sample stamped years ahead would otherwise hide every later one); the clock is read from
#: the server's CurrentTime, which servers commonly update once a second
FUTURE = 3.0
#: how long rejected samples may arrive without a usable one before the twin says so [s]
STALE = 1.0


class Samples:
    """One signal's samples (machine time [s], value), appended from the link's thread.

    A sample that is no number, not finite, outside [low, high] (SI), older than the newest
    or stamped more than FUTURE ahead of the machine's clock is rejected: counted in
    ``rejected`` by reason, the last usable value held; the input is not good from a
    rejected sample until the next usable one."""

    def __init__(self, scale: float = 1.0, low: float = -math.inf, high: float = math.inf):
        self.scale = scale  # to SI (e.g. 1e-3 for mm)
        self.low, self.high = low, high
        self.times: list[float] = []
        self.values: list[float] = []
        self.lock = threading.Lock()
        self.rejected: dict[str, int] = {}
        self.rejected_since: float | None = None  # monotonic time of the first rejection
        # since the last usable sample (None: the newest sample was usable)

    def add(self, t: float, value, now: float | None = None) -> str | None:
        """Append a sample; returns why it was rejected (None: taken). now: the machine's
        clock [s since 1970] (None: not checked)."""
        reason = self._refusal(t, value, now)
        with self.lock:
            if reason is None:
                self._append(t, float(value) * self.scale)
                self.rejected_since = None
            else:
                self.rejected[reason] = self.rejected.get(reason, 0) + 1
                if self.rejected_since is None:
                    self.rejected_since = time.monotonic()
        return reason

    def _refusal(self, t: float, value, now: float | None) -> str | None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return "not a number"
        try:
            number = float(value)
        except OverflowError:  # an integer beyond a float's range
            return "not finite"
        if not math.isfinite(number):
            return "not finite"
        if not self.low <= number * self.scale <= self.high:
            return "out of range"
        if not math.isfinite(t):
            return "no time"
        if now is not None and not t <= now + FUTURE:  # (an old one: a machine at rest)
            return "stamped ahead of the machine's clock"
        if self.times and t < self.times[-1]:  # (the same time again: its value replaced)
            return "older than the newest"
        return None

    def _append(self, t: float, value: float) -> None:
        if self.times and t == self.times[-1]:
            self.values[-1] = value
            return
        self.times.append(t)
        self.values.append(value)
        if t - self.times[0] > 2 * HISTORY:
            cut = bisect.bisect_left(self.times, t - HISTORY)
            del self.times[:cut], self.values[:cut]

    @property
    def good(self) -> bool:
        """Whether the newest sample that arrived was usable."""
        return self.rejected_since is None

    def stale(self) -> bool:
        """Whether only rejected samples have arrived for more than STALE."""
        since = self.rejected_since
        return since is not None and time.monotonic() - since > STALE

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
        self.measured_ok = False  # whether the last update had a usable measurement
        self.blind = 0  # steps without one (the alarm could not watch them)

    def update(self, t: float, measured: float, predicted: float) -> tuple[float, float]:
        """(residual, filtered residual) at t; measured NaN: no measurement."""
        residual = measured - predicted
        self.measured_ok = math.isfinite(measured)
        if not math.isfinite(residual):
            self.beyond = 0.0
            self.blind += 1
            return math.nan, self.filtered
        if not self.started:
            self.filtered, self.started = residual, True
        self.filtered += self.gain * (residual - self.filtered)
        self.beyond = self.beyond + self.h if abs(self.filtered) > self.threshold else 0.0
        if self.raised_at is None and self.beyond >= self.hold - 1e-12:
            self.raised_at = t
        return residual, self.filtered


class Latencies:
    """A histogram of latencies [s] in bins 1 % wide (LOWEST to HIGHEST, the ends open):
    the percentiles of a run of any length in fixed memory, O(1) per latency."""

    LOWEST, HIGHEST, RATIO = 1e-5, 1e3, 1.01

    def __init__(self):
        self.bins = int(math.log(self.HIGHEST / self.LOWEST) / math.log(self.RATIO)) + 2
        self.counts = [0] * self.bins
        self.count = 0
        self._memo: dict[tuple[float, int], float] = {}

    def add(self, latency: float) -> None:
        if not latency > self.LOWEST:  # NaN, negative (clocks apart) or tiny: the first bin
            i = 0
        else:
            i = min(self.bins - 1, 1 + int(math.log(latency / self.LOWEST) / math.log(self.RATIO)))
        self.counts[i] += 1
        self.count += 1

    def percentile(self, share: float) -> float:
        """The upper edge of the bin holding the share (0..1) nearest rank; NaN when empty."""
        if not self.count:
            return math.nan
        key = (share, self.count)  # asked every batch: scanned again only after an add
        if key not in self._memo:
            rank, seen, found = max(1, math.ceil(share * self.count)), 0, math.inf
            for i, count in enumerate(self.counts):
                seen += count
                if seen >= rank:
                    found = self.LOWEST * self.RATIO**i
                    break
            self._memo = {k: v for k, v in self._memo.items() if k[1] == self.count}
            self._memo[key] = found
        return self._memo[key]

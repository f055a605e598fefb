"""The twin's source and observer of the master's run loop: the machine's axis as the drive's
reference, paced to the wall clock; the predictions, the residual and the alarm, published.

Time: step k of the run is the machine time ``origin + k*h``, origin the first whole
multiple of the longest instance step (the controller's 10 ms) on the machine's clock
(seconds since 1970) after the loop started: the rig's sampling instants are then those
of a run started at any such instant of the machine, e.g. a cycle started on its tick.

The loop runs INPUT_DELAY behind the machine (samples arrive in
OPC UA publishing intervals, and the centred differences look ahead), in batches of
BATCH_STEPS base steps: the source waits for the wall clock, then lets the loop step to the
newest due step. Behind the wall clock (a batch that took longer than a batch period: an
overrun), it says so once and catches up: every step is computed (the physics needs each),
in batches of at most CATCH_UP_STEPS, each published when done.
"""

from __future__ import annotations

import bisect
import datetime
import math
import time

from ..master import STOP
from ..master.streaming import InputSource, Observer
from .signals import DERIVATIVE_SPAN, STALE, Latencies
from .units import DIFFERENCE_PA

#: how far behind the machine the twin runs [s]; its batches [base steps]
INPUT_DELAY, BATCH_STEPS, CATCH_UP_STEPS = 0.03, 10, 100
#: how far past a step the centred differences read the samples [s]
LOOKAHEAD = 2 * DERIVATIVE_SPAN
#: how long past the input delay a late sample is waited for [s]
SAMPLE_WAIT = 0.2
#: the start-up [s of run time]: lags count from WARM_UP_S on
WARM_UP_S = 0.5
#: the longest sleep between checks for a stop request [s]
NAP = 0.05


class MachineSource(InputSource):
    """The drive's z_cmd, v_cmd, a_cmd from the machine's samples (derived when not given);
    held, at rest, while the link is down."""

    def __init__(self, machine, drive: str, h: float, grid: float, say, delay=INPUT_DELAY):
        self.machine, self.h, self.grid, self.say = machine, h, grid, say
        self.inputs = [(drive, "z_cmd"), (drive, "v_cmd"), (drive, "a_cmd")]
        self.delay = delay
        self.origin: float | None = None  # machine time of step 0 [s since 1970]
        self.batch_period = BATCH_STEPS * h
        self.overruns, self.worst_lag, self.batches = 0, 0.0, 0
        self.behind_said = False
        self.caught_up = False
        self._last_k = 0
        self.good: list[bool] = []  # per step: the link up, the inputs usable
        self.stale_said: set[str] = set()

    def due(self) -> float:
        """The run time [s] the loop may have reached now: the input delay behind the
        machine's clock, and no further than its newest position sample while that is less
        than SAMPLE_WAIT older (a late sample is waited for; a machine at rest sends none)."""
        due = self.machine.clock() - self.origin - self.delay
        if self.machine.connected:
            newest = self.machine.samples["position"].newest - self.origin - LOOKAHEAD
            due = max(min(due, newest), due - SAMPLE_WAIT)
        return due

    def advance(self, k: int, n: int) -> int:
        if self.origin is None:  # on the grid of the longest instance step (see above)
            self.origin = math.ceil(self.machine.clock() / self.grid) * self.grid
        lag = self.due() - k * self.h
        if k > self._last_k:  # a batch was computed: how late it ended
            self.batches += 1
            # the first batches' warming up is no overrun: lags count from WARM_UP_S on
            self.caught_up |= k * self.h >= WARM_UP_S
            if self.caught_up:
                self.worst_lag = max(self.worst_lag, lag)
            if lag > self.batch_period and self.caught_up:
                self.overruns += 1
                if not self.behind_said:
                    self.behind_said = True
                    self.say(
                        f"behind the machine by {lag:.3f} s at t = {k * self.h:.3f} s: catching "
                        "up, every step computed, the published values late (overruns counted)"
                    )
        self._last_k = k
        self.check_stale()
        target = min(n, math.floor(self.due() / self.h + 1e-9))
        if target >= min(n, k + BATCH_STEPS):
            return min(target, k + CATCH_UP_STEPS)
        wait = (min(n, k + BATCH_STEPS) * self.h - self.due()) if target < n else 0.0
        if STOP.signal is None:
            time.sleep(min(max(wait, 0.0), NAP))
        return k

    def set(self, k: int, t: float, values) -> None:
        machine = self.machine
        m = (self.origin if self.origin is not None else machine.clock()) + t
        samples = machine.samples
        position = samples["position"]
        values[0] = position.at(m)
        if machine.connected:
            velocity = samples.get("velocity")
            acceleration = samples.get("acceleration")
            values[1] = velocity.at(m) if velocity else position.rate(m)
            if acceleration:
                values[2] = acceleration.at(m)
            else:
                values[2] = velocity.rate(m) if velocity else position.curvature(m)
        else:  # the last position held, at rest
            values[1] = values[2] = 0.0
        if k >= len(self.good):
            self.good.append(self.inputs_good())

    def inputs_good(self) -> bool:
        """The link up and the newest sample of every signal the drive follows usable."""
        samples = self.machine.samples
        return self.machine.connected and all(
            samples[q].good for q in ("position", "velocity", "acceleration") if q in samples
        )

    def check_stale(self) -> None:
        """Say once per signal that only rejected samples arrive (see Samples)."""
        for quantity, samples in self.machine.samples.items():
            if quantity not in self.stale_said and samples.stale():
                self.stale_said.add(quantity)
                self.say(
                    f"no usable {quantity} sample for over {STALE:g} s (rejected: "
                    f"{_counts(samples.rejected)}): the last usable value held, outputs "
                    "Uncertain"
                )


#: the published predictions: node name, recorded column's variable, FMU model, what
PREDICTIONS = (
    ("ChamberPressure", "P_b", "CylinderTank", "predicted chamber-B pressure, absolute"),
    ("ValveCommand", "u", "FuzzySMC", "predicted valve command"),
    ("SpoolPosition", "x_v", "ServoValve", "predicted valve spool position, 1 = fully open"),
    ("MotorForce", "F_m", "LinearMotor", "predicted linear-motor force, up positive"),
    ("AirSupplied", "m_supply", "ServoValve", "predicted air mass supplied since start"),
)
#: the real-time figures published: node name, unit, what
TIMING = (
    ("Overruns", "1", "batches that ended later than a batch period after they were due"),
    ("WorstLag", "s", "the largest lag of a batch's end behind the wall clock"),
    ("LatencyP50", "s", "median latency from a machine sample to the published prediction"),
    ("LatencyP99", "s", "99th percentile of that latency"),
)
RESIDUALS = (
    ("MeasuredPressure", "Pa", "the machine's measured chamber pressure, as received"),
    ("Residual", DIFFERENCE_PA, "measured minus predicted chamber pressure"),
    ("FilteredResidual", DIFFERENCE_PA, "the residual through the alarm's first-order filter"),
    ("CounterweightFault", "bool", "the filtered residual beyond the threshold for the hold"),
)

RESIDUAL_NODES = tuple(name for name, *_ in RESIDUALS)


def _counts(rejected: dict[str, int]) -> str:
    return ", ".join(f"{n} {reason}" for reason, n in rejected.items()) or "none"


class Publisher(Observer):
    """The residual at every step, the alarm, and the predictions published per batch."""

    def __init__(self, source: MachineSource, link, server, columns: dict, watch, say):
        # columns: node name -> recorded column; watch: ResidualWatch or None
        self.source, self.link, self.server = source, link, server
        self.columns, self.watch, self.say = columns, watch, say
        self.latencies = Latencies()
        self.alarm: dict | None = None
        self._published_t = 0.0  # run time of the last published values [s]
        self._pending = None
        self.blind_said = False

    def started(self, view) -> None:
        self.view, self.h = view, view.base_step
        self.log = {name: [] for name in ("P_measured", "residual", "residual_filtered")}
        self.log["fault"] = []

    def stepped(self, k: int) -> None:
        if self.watch is None:
            return
        j = k - 1  # every column holds t_j once row k is recorded
        machine = self.source.machine
        at = self.source.origin + j * self.h
        measured = machine.samples["pressure"].at(at) if machine.connected else math.nan
        predicted = self.view.value(self.columns["ChamberPressure"], j)
        residual, filtered = self.watch.update(j * self.h, measured, predicted)
        if not self.watch.measured_ok and machine.connected and not self.blind_said:
            self.blind_said = True
            self.say(
                f"no usable measured pressure at t = {j * self.h:.3f} s: the alarm cannot "
                "watch, its nodes Bad until one arrives"
            )
        self.log["P_measured"].append(measured)
        self.log["residual"].append(residual)
        self.log["residual_filtered"].append(filtered)
        raised = self.watch.raised_at is not None
        self.log["fault"].append(float(raised))
        if raised and self.alarm is None:
            self._raise(j, at, filtered)

    def _raise(self, j: int, at: float, filtered: float) -> None:
        watch = self.watch
        text = (
            f"filtered residual {filtered / 1e3:+.2f} kPa beyond ±{watch.threshold / 1e3:g} kPa "
            f"for {watch.hold:g} s"
        )
        self.alarm = {
            "name": "CounterweightFault",
            "t_s": j * self.h,
            "machine_time": _iso(at),
            "filtered_residual_kPa": filtered / 1e3,
            "threshold_kPa": watch.threshold / 1e3,
            "hold_s": watch.hold,
        }
        self.say(f"CounterweightFault at t = {j * self.h:.3f} s ({_iso(at)}): {text}")
        if self.server is not None:
            self.link.submit(self.server.alarm(text, at))

    def batch(self, k: int) -> None:
        j = k - 1
        if self.source.origin is None or j * self.h <= self._published_t:
            return
        if self.server is None or (self._pending is not None and not self._pending.done()):
            return  # the previous batch still being written: this one goes with the next
        values = {name: self.view.value(column, j) for name, column in self.columns.items()}
        if self.watch is not None and self.log["residual"]:
            values.update(
                MeasuredPressure=self.log["P_measured"][-1],
                Residual=self.log["residual"][-1],
                FilteredResidual=self.log["residual_filtered"][-1],
                CounterweightFault=self.alarm is not None,
            )
        values.update(self.timing())
        at = self.source.origin + j * self.h
        since, self._published_t = self._published_t, j * self.h
        good = self.source.inputs_good()
        doubtful = self._doubtful_residuals()
        self._pending = self.link.submit(self._publish(values, at, good, doubtful, since))

    def _doubtful_residuals(self) -> dict[str, bool]:
        """The residual nodes Uncertain (False) or Bad (True) when the pressure is not
        usable: no measurement at all (Bad), or the newest pressure sample rejected."""
        if self.watch is None:
            return {}
        if not self.watch.measured_ok:
            return dict.fromkeys(RESIDUAL_NODES, True)
        if not self.source.machine.samples["pressure"].good:
            return dict.fromkeys(RESIDUAL_NODES, False)
        return {}

    async def _publish(self, values, at: float, good: bool, doubtful, since: float) -> None:
        await self.server.publish(values, at, good, doubtful)
        self._measure(since, at)

    def _measure(self, since: float, at: float) -> None:
        """Latency of every position sample the published prediction covers: the machine's
        clock now minus the sample's source timestamp."""
        machine, origin = self.source.machine, self.source.origin
        now = machine.clock()
        position = machine.samples["position"]
        with position.lock:
            times = position.times
            first = bisect.bisect_right(times, origin + since)
            covered = times[first : bisect.bisect_right(times, at, lo=first)]
        for t in covered:
            self.latencies.add(now - t)

    def timing(self) -> dict[str, float]:
        source = self.source
        return {
            "Overruns": float(source.overruns),
            "WorstLag": source.worst_lag,
            "LatencyP50": self.latencies.percentile(0.5),
            "LatencyP99": self.latencies.percentile(0.99),
        }

    def finished(self, k: int, complete: bool) -> None:
        self.rows = k + 1


def _iso(seconds: float) -> str:
    """A machine time [s since 1970] as ISO 8601 UTC, to the millisecond."""
    moment = datetime.datetime.fromtimestamp(seconds, datetime.UTC)
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")

"""A machine's own trajectory for the drive: sampled positions as a C2 reference.

Interpolation: a clamped cubic spline through the samples (t_i, z_i) with zero velocity at
both ends. Why: the drive's feed-forward uses the acceleration (M*a_ref), so the reference
must have a continuous acceleration (a spline's is piecewise linear: position, velocity and
acceleration continuous, jerk bounded); the spline passes through every sample, as a CNC's
interpolator output demands; the axis starts and ends at rest. A spline is global: sparse
waypoints overshoot between samples, which is why the check below evaluates the spline
itself, not only the samples; give the CNC's interpolated positions (every few ms).
Outside [t_0, t_n] the reference holds the end points at rest.

The check (:func:`check_trajectory`) refuses, naming the first violating time: a position
outside the stroke [0, L]; a feed-forward force M*a + beta*v + F_bal beyond the
motor's limit F_m_max; a start away from the rest position z_top, where the servo holds
the mass before the trajectory begins (the servo cannot reach another position at once).
The stroke is the cylinder's, [0, L]; z_bottom bounds the built-in profile only.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import NoReturn

from .drive import balance_force
from .parameters import Parameters

START_TOLERANCE = 1e-4  # m: how far the first sample may be from the rest position z_top
MIN_SAMPLES = 2

State = tuple[float, float, float]  # (z [m], v [m/s], a [m/s2])


class TrajectoryError(ValueError):
    """A trajectory that cannot be followed: the message names the time and the limit."""


@dataclass(frozen=True)
class SampledTrajectory:
    """Positions z [m] at times t [s] (t_0 = 0, increasing) and the spline's second
    derivatives at the samples (:func:`sampled_trajectory` computes them)."""

    t: tuple[float, ...]
    z: tuple[float, ...]
    curvature: tuple[float, ...]  # z'' at the samples [m/s2]

    @property
    def duration(self) -> float:
        return self.t[-1]

    def reference(self, time: float) -> tuple[float, float, float]:
        """(z_ref [m], v_ref [m/s], a_ref [m/s2]) at time [s]."""
        t, z = self.t, self.z
        if time <= t[0]:
            return z[0], 0.0, 0.0
        if time >= t[-1]:
            return z[-1], 0.0, 0.0
        return self.on_segment(bisect.bisect_right(t, time) - 1, time)

    def on_segment(self, i: int, time: float) -> tuple[float, float, float]:
        """(z, v, a) of the cubic of segment [t_i, t_i+1] at time (also at its ends)."""
        i1 = i + 1
        return _on_cubic(
            self.t[i],
            self.t[i1],
            self.z[i],
            self.z[i1],
            self.curvature[i],
            self.curvature[i1],
            time,
        )


def _on_cubic(
    t0: float, t1: float, z0: float, z1: float, m0: float, m1: float, time: float
) -> tuple[float, float, float]:
    """(z, v, a) at time of the cubic through (t0, z0) and (t1, z1) with curvatures m0, m1."""
    h = t1 - t0
    a, b = (t1 - time) / h, (time - t0) / h
    position = a * z0 + b * z1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6
    slope = (z1 - z0) / h
    velocity = slope + ((1 - 3 * a * a) * m0 + (3 * b * b - 1) * m1) * h / 6
    return position, velocity, a * m0 + b * m1


def sampled_trajectory(t: Sequence[float], z: Sequence[float]) -> SampledTrajectory:
    """The clamped cubic spline (zero end velocities) through the samples; TrajectoryError
    for fewer than two samples, non-finite values or times that do not increase from 0."""
    if len(t) != len(z) or len(t) < MIN_SAMPLES:
        raise TrajectoryError(f"expected at least {MIN_SAMPLES} samples of (t, z), got {len(t)}")
    for i, (ti, zi) in enumerate(zip(t, z, strict=True)):
        if not (math.isfinite(ti) and math.isfinite(zi)):
            raise TrajectoryError(f"sample {i + 1}: t = {ti!r} s, z = {zi!r} m is not finite")
        if i == 0 and ti != 0.0:
            raise TrajectoryError(f"the first sample is at t = {ti!r} s: expected t = 0")
        if i > 0 and ti <= t[i - 1]:
            raise TrajectoryError(
                f"sample {i + 1}: t = {ti!r} s does not follow t = {t[i - 1]!r} s"
            )
    return SampledTrajectory(tuple(t), tuple(z), _finite_curvatures(t, z))


def _finite_curvatures(t: Sequence[float], z: Sequence[float]) -> tuple[float, ...]:
    """The spline's curvatures, TrajectoryError naming the first sample where they are not
    finite numbers (samples so close in time, or positions so far apart, that the spline
    overflows): a non-finite spline would pass every comparison of the check below."""
    try:
        curvature = _clamped_curvatures(t, z)
    except (ZeroDivisionError, OverflowError):
        curvature = (math.inf,) * len(t)
    for i, m in enumerate(curvature):
        if not math.isfinite(m):
            raise TrajectoryError(
                f"at t = {t[i]!r} s (sample {i + 1}) the spline through the samples is not "
                "finite: expected samples far enough apart in time for their positions"
            )
    return curvature


def _clamped_curvatures(t: Sequence[float], z: Sequence[float]) -> tuple[float, ...]:
    """Second derivatives of the cubic spline with z'(t_0) = z'(t_n) = 0: the tridiagonal
    system of the spline's continuity conditions, solved by the Thomas algorithm."""
    n = len(t)
    h = [t[i + 1] - t[i] for i in range(n - 1)]
    slope = [(z[i + 1] - z[i]) / h[i] for i in range(n - 1)]
    lower, diag, upper, rhs = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    diag[0], upper[0], rhs[0] = h[0] / 3, h[0] / 6, slope[0]  # z'(t_0) = 0
    for i in range(1, n - 1):
        lower[i], diag[i], upper[i] = h[i - 1] / 6, (h[i - 1] + h[i]) / 3, h[i] / 6
        rhs[i] = slope[i] - slope[i - 1]
    lower[-1], diag[-1], rhs[-1] = h[-1] / 6, h[-1] / 3, -slope[-1]  # z'(t_n) = 0
    for i in range(1, n):  # forward elimination
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    m = [0.0] * n
    m[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        m[i] = (rhs[i] - upper[i] * m[i + 1]) / diag[i]
    return tuple(m)


def check_trajectory(trajectory: SampledTrajectory, p: Parameters) -> None:
    """TrajectoryError naming the first time at which the drive cannot follow (module doc).

    Each segment's cubic is checked exactly, at its ends and at the instants where the
    position or the force turns (between them both are monotone): the work is proportional
    to the samples, not to the duration, and no excursion between samples is missed."""
    z0 = trajectory.z[0]
    if abs(z0 - p.z_top) > START_TOLERANCE:
        raise TrajectoryError(
            f"at t = 0 s the position {z0:.6g} m is not the rest position z_top = {p.z_top:g} m "
            f"(within {START_TOLERANCE * 1e3:g} mm): the servo holds the mass there at the start"
        )
    balance = balance_force(p)
    if abs(balance) > p.F_m_max:  # at rest, before the first sample and after the last
        _refuse_force(0.0, 0.0, balance, 0.0, 0.0, p)

    def stroke_excess(state: State) -> float:
        return _fail_closed(max(-state[0], state[0] - p.L))

    def force(state: State) -> float:
        return p.M * state[2] + p.beta * state[1] + balance

    def force_excess(state: State) -> float:
        return _fail_closed(abs(force(state)) - p.F_m_max)

    for i in _segments_to_examine(trajectory, p, balance):
        turns_z, turns_f = _turning_times(trajectory, i, p)
        left = _first_violation(trajectory, i, turns_z, stroke_excess)
        over = _first_violation(trajectory, i, turns_f, force_excess)
        if left is not None and (over is None or left[0] <= over[0]):
            first, worst = left
            z = trajectory.on_segment(i, worst)[0]
            raise TrajectoryError(
                f"at t = {first:.6g} s the position leaves the stroke [0, L] = [0, {p.L:g}] m "
                f"(z = {z:.6g} m at t = {worst:.6g} s)"
            )
        if over is not None:
            first, worst = over
            _, v, a = trajectory.on_segment(i, worst)
            _refuse_force(first, worst, force((0.0, v, a)), a, v, p)


def _fail_closed(excess: float) -> float:
    """An excess that is not a number (an overflowing cubic) counts as a violation."""
    return math.inf if math.isnan(excess) else excess


def _segments_to_examine(
    trajectory: SampledTrajectory, p: Parameters, balance: float
) -> Iterator[int]:
    """The segments whose cubic a cheap bound does not clear (a few float operations each,
    so that 10^6 samples are checked in about a second): on [t_i, t_i+1] the position is
    within 2/(3*sqrt(3))*h^2/6*(|m_i| + |m_i+1|) of the chord, the acceleration between
    m_i and m_i+1, the velocity within h/3*(|m_i| + |m_i+1|) of the chord's slope."""
    t, z, m = trajectory.t, trajectory.z, trajectory.curvature
    stroke, limit, mass, beta = p.L, p.F_m_max - abs(balance), p.M, abs(p.beta)
    bow = 2 / (3 * math.sqrt(3)) / 6
    for i in range(len(t) - 1):
        h, z0, z1, m0, m1 = t[i + 1] - t[i], z[i], z[i + 1], abs(m[i]), abs(m[i + 1])
        bend = m0 + m1
        sag = bow * h * h * bend
        slope = abs(z1 - z0) / h
        if (
            min(z0, z1) - sag >= 0.0
            and max(z0, z1) + sag <= stroke
            and mass * max(m0, m1) + beta * (slope + h * bend / 3) <= limit
        ):
            continue
        yield i


def _refuse_force(
    first: float, worst: float, force: float, a: float, v: float, p: Parameters
) -> NoReturn:
    raise TrajectoryError(
        f"at t = {first:.6g} s the feed-forward force exceeds the motor's limit "
        f"F_m_max = {p.F_m_max:g} N ({force:.6g} N at t = {worst:.6g} s: a = {a:.6g} m/s2, "
        f"v = {v:.6g} m/s)"
    )


def _turning_times(
    trajectory: SampledTrajectory, i: int, p: Parameters
) -> tuple[list[float], list[float]]:
    """The ends of segment i with the instants between them where the velocity (for the
    position) and the force's derivative (for M*a + beta*v) vanish, in order."""
    t0, t1 = trajectory.t[i], trajectory.t[i + 1]
    h = t1 - t0
    m0, m1 = trajectory.curvature[i], trajectory.curvature[i + 1]
    slope = (trajectory.z[i + 1] - trajectory.z[i]) / h
    # v(b) = c2*b^2 + c1*b + c0 on b = (time - t0)/h in [0, 1]
    c2, c1, c0 = h * (m1 - m0) / 2, h * m0, slope - h * (2 * m0 + m1) / 6
    # dF/db = M*(m1 - m0) + beta*(2*c2*b + c1)
    f2, f1 = 2 * p.beta * c2, p.M * (m1 - m0) + p.beta * c1
    force_turns = [-f1 / f2] if f2 != 0.0 else []

    def times(roots: list[float]) -> list[float]:
        inner = sorted(t0 + b * h for b in roots if 0.0 < b < 1.0)
        return [t0, *(x for x in inner if t0 < x < t1), t1]

    return times(_quadratic_roots(c2, c1, c0)), times(force_turns)


def _quadratic_roots(c2: float, c1: float, c0: float) -> list[float]:
    """The real roots of c2*x^2 + c1*x + c0 (a linear or constant one when c2 = 0)."""
    if c2 == 0.0:
        return [-c0 / c1] if c1 != 0.0 else []
    disc = c1 * c1 - 4 * c2 * c0
    if disc < 0.0:
        return []
    q = -(c1 + math.copysign(math.sqrt(disc), c1)) / 2
    return [q / c2, c0 / q] if q != 0.0 else [0.0]


def _first_violation(
    trajectory: SampledTrajectory, i: int, knots: list[float], excess: Callable[[State], float]
) -> tuple[float, float] | None:
    """(first time, worst knot) at which excess(state) > 0 on segment i, where the state is
    monotone between consecutive knots; None when there is none."""

    def value(time: float) -> float:
        return excess(trajectory.on_segment(i, time))

    for lo, hi in itertools.pairwise(knots):
        at_lo, at_hi = value(lo), value(hi)
        if at_lo > 0.0:
            return lo, lo if at_lo >= at_hi else hi
        if at_hi > 0.0:
            return _bisect_first(value, lo, hi), hi
    return None


def _bisect_first(value: Callable[[float], float], lo: float, hi: float) -> float:
    """The first time in (lo, hi] where value > 0, given value(lo) <= 0 < value(hi) and a
    monotone excursion between them (to the resolution of the floats)."""
    while True:
        mid = (lo + hi) / 2
        if not lo < mid < hi:
            return hi
        if value(mid) > 0.0:
            hi = mid
        else:
            lo = mid

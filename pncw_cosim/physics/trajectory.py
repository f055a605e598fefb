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
import math
from collections.abc import Sequence
from dataclasses import dataclass

from .drive import balance_force
from .parameters import Parameters

CHECK_STEP = 1e-3  # s: the grid the check evaluates the spline on
START_TOLERANCE = 1e-4  # m: how far the first sample may be from the rest position z_top
MIN_SAMPLES = 2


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
        t, z, m = self.t, self.z, self.curvature
        if time <= t[0]:
            return z[0], 0.0, 0.0
        if time >= t[-1]:
            return z[-1], 0.0, 0.0
        i = bisect.bisect_right(t, time) - 1
        h = t[i + 1] - t[i]
        a, b = (t[i + 1] - time) / h, (time - t[i]) / h
        position = a * z[i] + b * z[i + 1] + ((a**3 - a) * m[i] + (b**3 - b) * m[i + 1]) * h * h / 6
        slope = (z[i + 1] - z[i]) / h
        velocity = slope + ((1 - 3 * a * a) * m[i] + (3 * b * b - 1) * m[i + 1]) * h / 6
        return position, velocity, a * m[i] + b * m[i + 1]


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
    return SampledTrajectory(tuple(t), tuple(z), _clamped_curvatures(t, z))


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
    """TrajectoryError naming the first time at which the drive cannot follow (module doc)."""
    z0 = trajectory.z[0]
    if abs(z0 - p.z_top) > START_TOLERANCE:
        raise TrajectoryError(
            f"at t = 0 s the position {z0:.6g} m is not the rest position z_top = {p.z_top:g} m "
            f"(within {START_TOLERANCE * 1e3:g} mm): the servo holds the mass there at the start"
        )
    balance = balance_force(p)
    steps = math.ceil(trajectory.duration / CHECK_STEP)
    times = sorted({*(k * CHECK_STEP for k in range(steps + 1)), *trajectory.t})
    for time in times:
        z, v, a = trajectory.reference(time)
        if not 0.0 <= z <= p.L:
            raise TrajectoryError(
                f"at t = {time:.6g} s the position {z:.6g} m leaves the stroke [0, L] = "
                f"[0, {p.L:g}] m"
            )
        force = p.M * a + p.beta * v + balance
        if abs(force) > p.F_m_max:
            raise TrajectoryError(
                f"at t = {time:.6g} s the feed-forward force {force:.6g} N "
                f"(a = {a:.6g} m/s2, v = {v:.6g} m/s) exceeds the motor's limit "
                f"F_m_max = {p.F_m_max:g} N"
            )

"""The linear-motor drive: trapezoidal motion profiles and the position servo.

The motion of the paper's experiments (the project's documented assumption): the mass rests
at z_top with P_b = P_d; dwell t_dwell; down to z_bottom with a trapezoidal velocity profile
(acceleration a_max, velocity limit v_max); dwell; up again; dwell.

The servo is a PD position loop with acceleration and velocity feed-forward and a constant
balance term, clipped to the motor's force limit:

    F_m = sat( M*a_ref + beta*v_ref + F_bal + K_p*(z_ref - z) + K_d*(v_ref - z_dot) )
    F_bal = M*g - (P_d - P_e)*A_b        (weight less the nominal pneumatic force)
    K_p = M*omega**2, K_d = 2*zeta*M*omega, omega = 2*pi*f_drive

so the error dynamics of the rigid mass are a second-order system of natural frequency
f_drive (20 Hz by default) and damping zeta_drive. The drive sees only z and z_dot: any
deviation of the pneumatic force from its nominal value is a disturbance to the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from .geometry import annulus_area
from .parameters import Parameters


@dataclass(frozen=True)
class TrapezoidalMove:
    """A point-to-point move from z_start to z_end [m] starting at t_start [s].

    Acceleration a_max [m/s2] up to the velocity limit v_max [m/s], cruise, deceleration;
    a triangular profile when the distance is too short to reach v_max.
    """

    z_start: float
    z_end: float
    v_max: float
    a_max: float
    t_start: float

    @cached_property
    def _distance(self) -> float:
        return abs(self.z_end - self.z_start)

    @cached_property
    def v_peak(self) -> float:
        """Highest speed reached [m/s]."""
        return min(self.v_max, math.sqrt(self._distance * self.a_max))

    @cached_property
    def t_accel(self) -> float:
        """Duration of the acceleration (and of the deceleration) phase [s]."""
        return self.v_peak / self.a_max

    @cached_property
    def t_cruise(self) -> float:
        """Duration of the constant-velocity phase [s]."""
        return max(self._distance / self.v_peak - self.t_accel, 0.0) if self.v_peak > 0 else 0.0

    @cached_property
    def duration(self) -> float:
        return 2.0 * self.t_accel + self.t_cruise

    @cached_property
    def t_end(self) -> float:
        return self.t_start + self.duration

    def breakpoints(self) -> tuple[float, ...]:
        """Instants [s] where the acceleration jumps."""
        t1 = self.t_start + self.t_accel
        return (self.t_start, t1, t1 + self.t_cruise, self.t_end)

    def reference(self, t: float) -> tuple[float, float, float]:
        """(z_ref [m], v_ref [m/s], a_ref [m/s2]) at time t [s]; holds the end points outside."""
        direction = 1.0 if self.z_end >= self.z_start else -1.0
        a, vp, ta, tc = self.a_max, self.v_peak, self.t_accel, self.t_cruise
        if t <= self.t_start:
            return self.z_start, 0.0, 0.0
        if t >= self.t_end:
            return self.z_end, 0.0, 0.0
        tau = t - self.t_start
        if tau < ta:
            s, v, acc = 0.5 * a * (tau * tau), a * tau, a
        elif tau < ta + tc:
            s, v, acc = 0.5 * a * (ta * ta) + vp * (tau - ta), vp, 0.0
        else:
            rest = self.duration - tau
            s, v, acc = self._distance - 0.5 * a * (rest * rest), a * rest, -a
        return self.z_start + direction * s, direction * v, direction * acc


@dataclass(frozen=True)
class MotionProfile:
    """A sequence of moves with dwells between them, and the run's stop time [s]."""

    moves: tuple[TrapezoidalMove, ...]
    stop_time: float

    @property
    def z_initial(self) -> float:
        return self.moves[0].z_start

    def reference(self, t: float) -> tuple[float, float, float]:
        """(z_ref, v_ref, a_ref) at time t [s]."""
        for move in self.moves:
            if t < move.t_end:
                return move.reference(t)
        return self.moves[-1].reference(t)

    def breakpoints(self) -> tuple[float, ...]:
        """Sorted instants in [0, stop_time] where the reference acceleration jumps."""
        points = {0.0, self.stop_time}
        for move in self.moves:
            points.update(move.breakpoints())
        return tuple(sorted(t for t in points if 0.0 <= t <= self.stop_time))

    def stroke_windows(self) -> tuple[tuple[str, float, float], ...]:
        """(name, t_from, t_to) per stroke: from the start of its motion to the next motion.

        The last stroke's window ends at the stop time. Names are "down" or "up".
        """
        windows = []
        for i, move in enumerate(self.moves):
            t_to = self.moves[i + 1].t_start if i + 1 < len(self.moves) else self.stop_time
            windows.append(("down" if move.z_end < move.z_start else "up", move.t_start, t_to))
        return tuple(windows)


def paper_motion(p: Parameters) -> MotionProfile:
    """The experiments' motion from z_top down to z_bottom and back, with dwells t_dwell."""
    down = TrapezoidalMove(p.z_top, p.z_bottom, p.v_max, p.a_max, p.t_dwell)
    up = TrapezoidalMove(p.z_bottom, p.z_top, p.v_max, p.a_max, down.t_end + p.t_dwell)
    return MotionProfile((down, up), up.t_end + p.t_dwell)


def balance_force(p: Parameters) -> float:
    """F_bal [N]: the motor force that holds the mass at rest with P_b = P_d, M*g less the
    nominal pneumatic force (P_d - P_e)*A_b (eq. 1 at rest, friction aside)."""
    return p.M * p.g - (p.P_d - p.P_e) * annulus_area(p.D_bore, p.d_rod)


@dataclass(frozen=True)
class ServoGains:
    """Gains of the drive's position servo, derived from the parameter set."""

    M: float
    beta: float
    K_p: float
    K_d: float
    F_bal: float
    F_max: float

    @classmethod
    def from_params(cls, p: Parameters) -> ServoGains:
        omega = 2.0 * math.pi * p.f_drive
        return cls(
            M=p.M,
            beta=p.beta,
            K_p=p.M * (omega * omega),
            K_d=2.0 * p.zeta_drive * p.M * omega,
            F_bal=balance_force(p),
            F_max=p.F_m_max,
        )


def servo_force(
    z_ref: float,
    v_ref: float,
    a_ref: float,
    z: float,
    z_dot: float,
    gains: ServoGains,
) -> float:
    """Motor force F_m [N] commanded by the position servo, within +-F_max."""
    # the gains read into locals once (C doubles where drive.pxd compiles this)
    M, beta, F_bal, K_p, K_d = gains.M, gains.beta, gains.F_bal, gains.K_p, gains.K_d
    F_max = gains.F_max
    force = M * a_ref + beta * v_ref + F_bal + K_p * (z_ref - z) + K_d * (v_ref - z_dot)
    return -F_max if force < -F_max else (F_max if force > F_max else force)

"""Piston-load dynamics, eq. (1), with the end stops of the stroke.

    M*z_ddot + beta*z_dot + F_f = F_m + (P_b - P_e)*A_b - M*g + F_stop

(chamber A vented, P_a = P_e). F_stop is a stiff spring-damper that acts only beyond the
stroke [0, L]; it never acts inside it.
"""

from __future__ import annotations

from .friction import friction_force
from .geometry import end_stop_penetration
from .parameters import ParameterValues


def pneumatic_force(P_b: float, P_e: float, A_b: float) -> float:
    """F_p = (P_b - P_e)*A_b [N], the counterweight force on the mass (up positive)."""
    return (P_b - P_e) * A_b


def end_stop_force(z: float, z_dot: float, L: float, k_stop: float, c_stop: float) -> float:
    """Contact force [N] of the stroke's end stops: pushes back only, zero inside [0, L]."""
    depth = end_stop_penetration(z, L)
    if depth == 0.0:
        return 0.0
    force = -k_stop * depth - c_stop * z_dot
    return max(force, 0.0) if depth < 0.0 else min(force, 0.0)


class LoadParameters:
    """The parameters eqs. (1)-(2) read at every evaluation, copied from a parameter set into
    plain attributes (compiled: C doubles, read without a dictionary look-up)."""

    __slots__ = (
        "F_f1",
        "F_f2",
        "F_fm1",
        "F_fm2",
        "L",
        "M",
        "beta",
        "c_stop",
        "g",
        "k_stop",
        "v_c1",
        "v_c2",
        "v_s",
    )

    def __init__(self, p: ParameterValues):
        self.M, self.g, self.beta, self.L = p.M, p.g, p.beta, p.L
        self.k_stop, self.c_stop, self.v_s = p.k_stop, p.c_stop, p.v_s
        self.F_fm1, self.F_fm2, self.F_f1, self.F_f2 = p.F_fm1, p.F_fm2, p.F_f1, p.F_f2
        self.v_c1, self.v_c2 = p.v_c1, p.v_c2


def acceleration(
    z: float,
    z_dot: float,
    F_m: float,
    F_p: float,
    p: ParameterValues | LoadParameters,
    *,
    with_friction: bool = True,
) -> tuple[float, float]:
    """(z_ddot [m/s2], F_f [N]) of eq. (1) for motor force F_m and pneumatic force F_p [N].

    ``p`` provides M, g, beta, L, k_stop, c_stop and the friction parameters of eq. (2)
    (a :class:`~pncw_cosim.params.ParameterSet` or anything with those attributes; the
    plant passes its :class:`LoadParameters`).
    """
    load = p if isinstance(p, LoadParameters) else LoadParameters(p)
    F_applied = F_m + F_p - load.M * load.g - load.beta * z_dot
    if z < 0.0 or z > load.L:  # beyond the stroke (inside it the stops exert nothing)
        F_applied += end_stop_force(z, z_dot, load.L, load.k_stop, load.c_stop)
    F_f = 0.0
    if with_friction:
        F_f = friction_force(
            z_dot,
            F_applied,
            load.F_fm1,
            load.F_fm2,
            load.F_f1,
            load.F_f2,
            load.v_c1,
            load.v_c2,
            load.v_s,
        )
    return (F_applied - F_f) / load.M, F_f

"""Seal friction, eq. (2), with stiction at zero velocity.

Sliding (a continuous reading of eq. 2, docs/model.md; the viscous a_i*z_dot terms are
carried by beta in eq. 1):

    z_dot > 0:  F_f = F_f1 + (F_fm1 - F_f1) * exp(-5 z_dot / v_c1)
    z_dot < 0:  F_f = F_f2 + (F_fm2 - F_f2) * exp(-5 z_dot / v_c2)

Stiction: at z_dot = 0 friction takes whatever value in [F_fm2, F_fm1] balances the other
forces (F_applied), so the mass stays at rest until the net force leaves that band. Inside
the stick band |z_dot| < v_s the force blends linearly from the sticking value to the
sliding value. The result is continuous in z_dot, has no division by zero, and a velocity
inside the band with a force inside the static limits is driven back to zero (no chatter).
"""

from __future__ import annotations

from .elementary import exp


def sliding_friction(
    z_dot: float, F_fm1: float, F_fm2: float, F_f1: float, F_f2: float, v_c1: float, v_c2: float
) -> float:
    """Stribeck friction [N] while sliding (eq. 2); opposes z_dot; limits F_fm1/F_fm2 at 0+/0-."""
    if z_dot >= 0.0:
        return F_f1 + (F_fm1 - F_f1) * exp(-5.0 * z_dot / v_c1)
    return F_f2 + (F_fm2 - F_f2) * exp(-5.0 * z_dot / v_c2)


def friction_force(
    z_dot: float,
    F_applied: float,
    F_fm1: float,
    F_fm2: float,
    F_f1: float,
    F_f2: float,
    v_c1: float,
    v_c2: float,
    v_s: float,
) -> float:
    """Friction force F_f [N] of eq. (1)-(2), positive against upward motion.

    z_dot [m/s] piston velocity; F_applied [N] the sum of all other forces on the mass
    (up positive). v_s [m/s] is the half-width of the stick band.
    """
    sliding = sliding_friction(z_dot, F_fm1, F_fm2, F_f1, F_f2, v_c1, v_c2)
    speed = abs(z_dot)
    if speed >= v_s:
        return sliding
    sticking = F_fm2 if F_applied < F_fm2 else (F_fm1 if F_applied > F_fm1 else F_applied)
    w = speed / v_s
    return (1.0 - w) * sticking + w * sliding

"""Cylinder geometry and chamber-B volume.

Datum (docs/model.md, Conventions): z is the piston/mass position, up positive, z = 0 at
the bottom of the stroke where chamber B (the rod-side annulus, the lower chamber) is
smallest; z in [0, L].
"""

from __future__ import annotations

import math


def bore_area(D_bore: float) -> float:
    """A_a = pi*D**2/4 [m2], full piston area (chamber A side)."""
    return math.pi * (D_bore * D_bore) / 4.0


def rod_area(d_rod: float) -> float:
    """A_r = pi*d**2/4 [m2], piston-rod cross-section."""
    return math.pi * (d_rod * d_rod) / 4.0


def annulus_area(D_bore: float, d_rod: float) -> float:
    """A_b = A_a - A_r [m2], the chamber-B (annulus) area of eqs. (1), (3)."""
    return bore_area(D_bore) - rod_area(d_rod)


def chamber_volume(z: float, V_b0: float, A_b: float) -> float:
    """V_b(z) = V_b0 + A_b*z [m3] (eq. 3); dV_b/dt = A_b*z_dot."""
    return V_b0 + A_b * z


def end_stop_penetration(z: float, L: float) -> float:
    """How far z [m] lies beyond the stroke [0, L]: negative below 0, positive above L, else 0."""
    if z < 0.0:
        return z
    if z > L:
        return z - L
    return 0.0

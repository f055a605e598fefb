"""Compressible flow through an orifice, eqs. (4) and (8).

    mdot = C*A * P_U / sqrt(T_U) * f(P_D / P_U)        [kg/s]

with f the flow function [s*sqrt(K)/m]:

    f(r) = sqrt(k/R * (2/(k+1))**((k+1)/(k-1)))                  r <= C_r   (choked)
    f(r) = sqrt(2k/(R(k-1)) * (r**(2/k) - r**((k+1)/k)))        C_r < r <= r_lam
    f(r) = f(r_lam) * (1 - r) / (1 - r_lam)                      r_lam < r <= 1 (laminar)

The subsonic branch has an infinite slope at r = 1 (f ~ sqrt(2(1-r)/R)), which makes the
chamber-pressure ODE non-Lipschitz at equilibrium. As ISO 6358-1:2013 does with
b_lam = 0.999, the last 0.1 % of the pressure ratio is replaced by a straight line to zero
flow: continuous at r_lam, finite slope at r = 1. ``docs/model.md`` quantifies the error.
"""

from __future__ import annotations

import math

from .elementary import pow, pow_difference


def critical_pressure_ratio(k: float) -> float:
    """C_r = (2/(k+1))**(k/(k-1)), the pressure ratio of choking (0.528 for k = 1.4)."""
    return pow(2.0 / (k + 1.0), k / (k - 1.0))


def choked_flow_function(k: float, R: float) -> float:
    """f in the choked regime [s*sqrt(K)/m]: 0.040418 for k = 1.4, R = 287 J/(kg K)."""
    return math.sqrt(k / R * pow(2.0 / (k + 1.0), (k + 1.0) / (k - 1.0)))


class FlowFunction:
    """The flow function f(r) of eqs. (4)/(8) for one gas, with its laminar end region."""

    __slots__ = ("R", "_e1", "_e2", "_lam_slope", "_sub", "c_r", "f_choked", "k", "r_lam")

    def __init__(self, k: float, R: float, r_lam: float):
        self.k, self.R, self.r_lam = k, R, r_lam
        self.c_r = critical_pressure_ratio(k)
        self.f_choked = choked_flow_function(k, R)
        self._sub = 2.0 * k / (R * (k - 1.0))
        self._e1, self._e2 = 2.0 / k, (k + 1.0) / k
        self._lam_slope = self._subsonic(r_lam) / (1.0 - r_lam)

    def _subsonic(self, r: float) -> float:
        return math.sqrt(self._sub * pow_difference(r, self._e1, self._e2))

    def __call__(self, r: float) -> float:
        """f(r) [s*sqrt(K)/m] for the pressure ratio r = P_D/P_U in [0, 1]."""
        return self.value(r)

    def value(self, r: float) -> float:
        """f(r), as calling the function does (a method: compiled, a direct C call)."""
        if r <= self.c_r:
            return self.f_choked
        if r <= self.r_lam:
            return self._subsonic(r)
        return self._lam_slope * (1.0 - r)

    def mass_flow(self, P_1: float, P_2: float, CA: float, T: float) -> float:
        """Signed mass flow [kg/s] from node 1 to node 2 through effective area CA [m2].

        Positive when P_1 > P_2; swapping the nodes flips the sign exactly. T [K] is the
        upstream temperature (one temperature for the whole rig, as in the paper).
        """
        if P_1 >= P_2:
            return CA * P_1 / math.sqrt(T) * self.value(P_2 / P_1) if P_1 > 0.0 else 0.0
        return -CA * P_2 / math.sqrt(T) * self.value(P_1 / P_2)

"""Chamber-B pressure dynamics, eqs. (3), (5) and (9)."""

from __future__ import annotations


def pressure_rate(
    P_b: float, V_b: float, A_b: float, z_dot: float, mdot_in: float, k: float, R: float, T: float
) -> float:
    """dP_b/dt [Pa/s] of chamber B, eq. (3).

        dP_b/dt = (-k*P_b*A_b*z_dot + k*R*T*mdot_in) / V_b

    P_b [Pa] absolute, V_b [m3] current volume, A_b [m2] annulus, z_dot [m/s] piston velocity
    (up positive: moving up expands chamber B), mdot_in [kg/s] net mass flow into chamber B:
    -mdot_t for the conventional rig (eq. 5), mdot_v - mdot_t for the active rig (eq. 9).
    k is the polytropic exponent (1.4: adiabatic), R [J/(kg K)], T [K] the inflow temperature.
    """
    return k * (R * T * mdot_in - P_b * A_b * z_dot) / V_b

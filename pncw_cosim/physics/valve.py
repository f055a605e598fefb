"""The servo valve (FESTO MPYE 5/3 proportional valve), eqs. (6)-(8).

Conventions: the command u [V] is the voltage about the valve's centre, u = U - 5 V with U
the MPYE's 0-10 V set-point, so u in [-u_max, u_max]; u > 0 connects chamber B to supply,
u < 0 to exhaust. The spool position x_v is normalised to the full opening, x_v in [-1, 1]:
eq. (6) with h_v = omega_v = 2*pi*f_v and e_v = omega_v / u_max gives the static gain
x_v = u / u_max, and eq. (7) becomes A_v = k_v*u_max*|x_v| (= k_v*|u| in steady state).
"""

from __future__ import annotations

import math

from .elementary import exp, expm1, log
from .orifice import FlowFunction


def saturate_command(u: float, u_max: float) -> float:
    """The command the valve electronics accept: u clipped to [-u_max, u_max] [V]."""
    return -u_max if u < -u_max else (u_max if u > u_max else u)


def spool_rate(x_v: float, u: float, f_v: float, u_max: float) -> float:
    """dx_v/dt [1/s], eq. (6): first-order spool, corner frequency f_v [Hz], x_v normalised."""
    return 2.0 * math.pi * f_v * (saturate_command(u, u_max) / u_max - x_v)


def static_spool_position(u: float, u_max: float) -> float:
    """x_v [1] with the spool dynamics neglected (eq. 7): u/u_max, saturated."""
    return saturate_command(u, u_max) / u_max


def valve_mass_flow(
    x_v: float,
    P_b: float,
    P_s: float,
    P_e: float,
    CA_max: float,
    T: float,
    flow: FlowFunction,
) -> float:
    """mdot_v [kg/s], flow into chamber B, eq. (8).

    CA_max = C_2*k_v*u_max [m2] is the effective area at full opening. x_v >= 0 connects
    supply P_s to chamber B (P_U2 = P_s, P_D2 = P_b), x_v < 0 chamber B to exhaust P_e
    (P_U2 = P_b, P_D2 = P_e). Flow reverses by itself should P_b exceed P_s.
    """
    area = CA_max * abs(x_v)
    if x_v >= 0.0:
        return flow.mass_flow(P_s, P_b, area, T)
    return flow.mass_flow(P_e, P_b, area, T)


def flow_gain_b(C_2: float, k: float, k_v: float, R: float, T: float, A_b: float) -> float:
    """b = C_2*k*k_v*R*sqrt(T)/A_b [m2/(s2*sqrt(K)*V)], the valve's gain in eqs. (12)-(13).

    With it, eq. (9) without the tank flow reads dP_b/dt = (A_b/V_b)*(-k*P_b*z_dot +
    b*P_U2*f(P_D2/P_U2)*u) for the static valve of eq. (7).
    """
    return C_2 * k * k_v * R * math.sqrt(T) / A_b


def spool_after(x_v: float, u: float, h: float, f_v: float, u_max: float) -> float:
    """x_v [1] after h [s] of eq. (6) with the command u [V] held: the exact solution."""
    target = static_spool_position(u, u_max)
    return target + (x_v - target) * exp(-2.0 * math.pi * f_v * h)


def spool_integral(x_v: float, u: float, h: float, f_v: float, u_max: float) -> float:
    """Integral of x_v over [0, h] [s] under eq. (6) with u held (exact)."""
    target = static_spool_position(u, u_max)
    omega = 2.0 * math.pi * f_v
    return target * h + (x_v - target) * (-expm1(-omega * h)) / omega


def spool_zero_crossing(x_v: float, u: float, h: float, f_v: float, u_max: float) -> float | None:
    """Time in (0, h) [s] where x_v changes sign under eq. (6), or None."""
    target = static_spool_position(u, u_max)
    if x_v == 0.0 or target == 0.0 or (x_v > 0.0) == (target > 0.0):
        return None
    tau = log((x_v - target) / -target) / (2.0 * math.pi * f_v)
    return tau if 0.0 < tau < h else None


def port_flow_per_opening(
    x_v: float, P_b: float, P_s: float, P_e: float, CA_max: float, T: float, flow: FlowFunction
) -> float:
    """mdot_v / x_v [kg/s] of the port that x_v's sign opens: eq. (8) is linear in |x_v|."""
    sign = 1.0 if x_v >= 0.0 else -1.0
    return sign * valve_mass_flow(sign, P_b, P_s, P_e, CA_max, T, flow)

"""The air tank, its connection to chamber B (eq. 4) and its pressure regulator.

The paper takes the tank as large enough that its pressure equals the preset (Section 3):
that is the ``ideal`` tank. A ``finite`` tank of volume V_t integrates its own pressure,
held by a relieving regulator: below the preset it opens towards the supply, above it it
vents the tank to ambient, fully open dP_reg from the preset either way.
"""

from __future__ import annotations

from .orifice import FlowFunction


def tank_mass_flow(P_b: float, P_t: float, CA_t: float, T: float, flow: FlowFunction) -> float:
    """mdot_t [kg/s], flow from chamber B into the tank through C_1*A_t [m2], eq. (4).

    P_U1 = max(P_b, P_t), P_D1 = min(P_b, P_t); the sign is sign(P_b - P_t).
    """
    return flow.mass_flow(P_b, P_t, CA_t, T)


def regulator_opening(P_t: float, P_preset: float, dP_reg: float) -> float:
    """Regulator opening in [-1, 1]: > 0 towards supply, < 0 relieving; 0 at the preset."""
    opening = (P_preset - P_t) / dP_reg
    return -1.0 if opening <= -1.0 else (1.0 if opening >= 1.0 else opening)


def regulator_mass_flow(
    P_t: float,
    P_preset: float,
    P_s: float,
    P_e: float,
    A_reg: float,
    dP_reg: float,
    T: float,
    flow: FlowFunction,
) -> float:
    """mdot_reg [kg/s], flow into the tank through the regulator: from supply P_s while the
    tank is below its preset, out to ambient P_e (negative) while above it."""
    opening = regulator_opening(P_t, P_preset, dP_reg)
    if opening >= 0.0:
        return flow.mass_flow(P_s, P_t, A_reg * opening, T)
    return flow.mass_flow(P_e, P_t, -A_reg * opening, T)


def tank_pressure_rate(mdot_in: float, V_t: float, k: float, R: float, T: float) -> float:
    """dP_t/dt [Pa/s] of a rigid tank of volume V_t [m3] with net inflow mdot_in [kg/s]."""
    return k * R * T * mdot_in / V_t

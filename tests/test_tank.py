"""Tank branch (eq. 4) and the tank's relieving regulator."""

import math

import pytest

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.orifice import FlowFunction
from pncw_cosim.physics.tank import (
    regulator_mass_flow,
    regulator_opening,
    tank_mass_flow,
    tank_pressure_rate,
)

P = default_parameters()
FLOW = FlowFunction(P.k, P.R, P.r_lam)


def regulator(P_t):
    return regulator_mass_flow(P_t, P.P_t, P.P_s, P.P_e, P.A_reg, P.dP_reg, P.T, FLOW)


def test_tank_flow_follows_the_pressure_difference():
    assert tank_mass_flow(340e3, P.P_t, P.A_t, P.T, FLOW) > 0.0  # chamber into tank
    assert tank_mass_flow(300e3, P.P_t, P.A_t, P.T, FLOW) < 0.0  # tank into chamber
    assert tank_mass_flow(P.P_t, P.P_t, P.A_t, P.T, FLOW) == 0.0


def test_regulator_holds_the_preset():
    assert regulator_opening(P.P_t, P.P_t, P.dP_reg) == 0.0
    assert regulator(P.P_t) == 0.0
    assert regulator(P.P_t - 5e3) > 0.0  # fills from supply
    assert regulator(P.P_t + 5e3) < 0.0  # relieves to ambient
    assert regulator_opening(P.P_t - 50e3, P.P_t, P.dP_reg) == 1.0
    assert regulator_opening(P.P_t + 50e3, P.P_t, P.dP_reg) == -1.0


def test_fully_open_regulator_flow_is_the_orifice_flow_from_supply():
    P_t = P.P_t - 2 * P.dP_reg
    expected = P.A_reg * P.P_s / math.sqrt(P.T) * FLOW(P_t / P.P_s)
    assert regulator(P_t) == pytest.approx(expected, rel=1e-12)


def test_tank_pressure_rate_of_a_rigid_tank():
    assert tank_pressure_rate(1e-3, P.V_t, P.k, P.R, P.T) == pytest.approx(
        P.k * P.R * P.T * 1e-3 / P.V_t, rel=1e-12
    )

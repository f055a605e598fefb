"""Servo valve, eqs. (6)-(8), and the MPYE flow data."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pncw_cosim.params import (
    ANR_PRESSURE,
    ANR_TEMPERATURE,
    MPYE_NOMINAL_FLOW,
    default_parameters,
)
from pncw_cosim.physics.orifice import FlowFunction
from pncw_cosim.physics.valve import (
    saturate_command,
    spool_rate,
    static_spool_position,
    valve_mass_flow,
)

P = default_parameters()
FLOW = FlowFunction(P.k, P.R, P.r_lam)
CA_MAX = P.C_2 * P.k_v * P.u_max


def test_k_v_reproduces_the_data_sheet_nominal_flow():
    P_1, P_2 = 6e5 + P.P_e, 5e5 + P.P_e
    mdot = FLOW.mass_flow(P_1, P_2, CA_MAX, P.T)
    q_anr = mdot * P.R * ANR_TEMPERATURE / ANR_PRESSURE
    assert q_anr == pytest.approx(MPYE_NOMINAL_FLOW, rel=1e-9)
    assert q_anr * 60e3 == pytest.approx(700.0, rel=1e-9)


def test_spool_step_response_is_first_order_at_90_hz():
    tau = 1.0 / (2 * math.pi * P.f_v)
    u = 2.5
    t = np.linspace(0, 5 * tau, 11)
    sol = solve_ivp(
        lambda t, x: [spool_rate(x[0], u, P.f_v, P.u_max)],
        (0, t[-1]),
        [0.0],
        t_eval=t,
        rtol=1e-10,
        atol=1e-12,
    )
    expected = u / P.u_max * (1 - np.exp(-t / tau))
    assert np.max(np.abs(sol.y[0] - expected)) < 1e-8


@pytest.mark.parametrize("u,x", [(7.0, 1.0), (-9.0, -1.0), (2.5, 0.5), (0.0, 0.0)])
def test_command_saturates_at_the_valve_range(u, x):
    assert static_spool_position(u, P.u_max) == x
    assert abs(saturate_command(u, P.u_max)) <= P.u_max


def test_spool_stops_at_full_opening_under_an_oversized_command():
    assert spool_rate(1.0, 50.0, P.f_v, P.u_max) == 0.0


def test_valve_fills_on_positive_and_vents_on_negative_command():
    fill = valve_mass_flow(0.5, 320e3, P.P_s, P.P_e, CA_MAX, P.T, FLOW)
    vent = valve_mass_flow(-0.5, 320e3, P.P_s, P.P_e, CA_MAX, P.T, FLOW)
    assert fill > 0.0 > vent
    assert valve_mass_flow(0.0, 320e3, P.P_s, P.P_e, CA_MAX, P.T, FLOW) == 0.0
    # venting 320 kPa to ambient is choked: the closed form holds
    choked = 0.5 * CA_MAX * 320e3 / math.sqrt(P.T) * FLOW.f_choked
    assert vent == pytest.approx(-choked, rel=1e-12)

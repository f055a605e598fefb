"""The sampled pressure controller: nominal law, timing, estimator, state, baselines."""

import math

import numpy as np
import pytest

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.chamber import pressure_rate
from pncw_cosim.physics.controller import PressureController, least_squares_slope_weights, quantise
from pncw_cosim.physics.geometry import annulus_area, chamber_volume
from pncw_cosim.physics.orifice import FlowFunction
from pncw_cosim.physics.valve import flow_gain_b, static_spool_position, valve_mass_flow

P = default_parameters()
A_B = annulus_area(P.D_bore, P.d_rod)
B_PLANT = flow_gain_b(P.C_2, P.k, P.k_v, P.R, P.T, A_B)
EXACT = P.replace(q_z=0.0, q_p=0.0, b_min=B_PLANT, b_max=B_PLANT)


@pytest.mark.parametrize("z_dot", [0.3, -0.3, 0.05, -0.5])
def test_nominal_law_holds_the_pressure_of_the_static_valve_plant(z_dot):
    # eq. (15): with b_hat = b and no tank flow, u_hat makes dP_b/dt = 0 (eq. 13)
    ctrl = PressureController(EXACT)
    u = ctrl.nominal_command(P.P_d, z_dot)
    assert abs(u) < P.u_max
    flow = FlowFunction(P.k, P.R, P.r_lam)
    CA = P.C_2 * P.k_v * P.u_max
    mdot = valve_mass_flow(static_spool_position(u, P.u_max), P.P_d, P.P_s, P.P_e, CA, P.T, flow)
    V = chamber_volume(0.1, P.V_b0, A_B)
    rate = pressure_rate(P.P_d, V, A_B, z_dot, mdot, P.k, P.R, P.T)
    compression = P.k * P.P_d * A_B * abs(z_dot) / V
    assert abs(rate) < 1e-9 * compression


def test_b_hat_is_the_geometric_mean_and_differs_from_the_plant():
    ctrl = PressureController(P)
    assert ctrl.b_hat == pytest.approx(math.sqrt(P.b_min * P.b_max), rel=1e-15)
    assert P.b_min < B_PLANT < P.b_max and ctrl.b_hat != pytest.approx(B_PLANT, rel=0.05)


def test_equilibrium_start_commands_nothing():
    ctrl = PressureController(P)
    ctrl.reset(P.P_d, 0.19)
    for _ in range(5):
        assert ctrl.sample(P.P_d, 0.19) == 0.0
    assert ctrl.state.last["S_dot"] == 0.0 and ctrl.state.last["z_dot_est"] == 0.0


def test_one_sample_delay_applies_the_command_one_period_later():
    delayed = PressureController(EXACT, delay_samples=1)
    immediate = PressureController(EXACT, delay_samples=0)
    for ctrl in (delayed, immediate):
        ctrl.reset(P.P_d, 0.19)
    inputs = [(P.P_d + 5e3, 0.19), (P.P_d + 4e3, 0.188), (P.P_d + 2e3, 0.184)]
    now = [immediate.sample(*x) for x in inputs]
    later = [delayed.sample(*x) for x in inputs]
    assert later[0] == 0.0
    assert later[1:] == now[:-1]
    assert now[0] < 0.0  # pressure too high: vent


def test_least_squares_velocity_is_exact_on_a_ramp():
    w = np.array(least_squares_slope_weights(5, 0.01))
    z = 0.19 - 0.3 * 0.01 * np.arange(5)
    assert w @ z == pytest.approx(-0.3, rel=1e-12)
    assert w.sum() == pytest.approx(0.0, abs=1e-12)
    # numpy's own least-squares line through the same samples (an independent fit)
    assert np.polyfit(0.01 * np.arange(5), z, 1)[0] == pytest.approx(w @ z, rel=1e-12)
    with pytest.raises(ValueError, match="N_vel"):
        least_squares_slope_weights(1, 0.01)


def test_quantisation_rounds_to_the_resolution():
    assert quantise(320_100.0, 244.140625) == pytest.approx(1311 * 244.140625)
    assert quantise(0.1234567, 1e-6) == pytest.approx(0.123457, abs=1e-12)
    assert quantise(1.234, 0.0) == 1.234


@pytest.mark.parametrize("law", ["fsmc", "smc"])
def test_command_saturates_at_the_valve_range(law):
    ctrl = PressureController(P, law, delay_samples=0, velocity="true")
    ctrl.reset(P.P_d, 0.19)
    assert ctrl.sample(P.P_d, 0.19, z_dot_true=3.0) == P.u_max
    assert ctrl.sample(P.P_d, 0.19, z_dot_true=-3.0) == -P.u_max
    assert abs(ctrl.state.last["u_hat"]) > P.u_max


def test_fuzzy_authority_alone_is_g_u():
    ctrl = PressureController(P, delay_samples=0)
    ctrl.reset(P.P_d, 0.19)
    u = ctrl.sample(P.P_d - 200e3, 0.19)  # at rest: u_hat = 0, the fuzzy part saturates
    assert 0.0 < u <= P.G_u and ctrl.state.last["u_hat"] == 0.0


def test_saved_state_continues_bit_identically():
    rng = np.random.default_rng(1)
    samples = [(P.P_d + rng.normal(0, 5e3), 0.19 - 0.002 * k) for k in range(30)]
    ctrl = PressureController(P)
    ctrl.reset(P.P_d, 0.19)
    for x in samples[:10]:
        ctrl.sample(*x)
    saved = ctrl.get_state()
    first = [ctrl.sample(*x) for x in samples[10:]]
    ctrl.set_state(saved)
    second = [ctrl.sample(*x) for x in samples[10:]]
    assert first == second
    other = PressureController(P)
    other.set_state(saved)
    assert [other.sample(*x) for x in samples[10:]] == first


def test_pi_anti_windup_stops_integrating_in_saturation():
    ctrl = PressureController(P, "pi", delay_samples=0)
    ctrl.reset(P.P_d, 0.19)
    for _ in range(200):
        u = ctrl.sample(P.P_d - 100e3, 0.19)
    assert u == P.u_max
    frozen = ctrl.state.integral
    assert frozen * P.K_pi_i < 2 * P.u_max  # not wound up beyond the range
    ctrl.sample(P.P_d + 1e3, 0.19)  # error reverses: the command leaves saturation at once
    assert ctrl.sample(P.P_d + 1e3, 0.19) < P.u_max


def test_boundary_layer_smc_is_linear_inside_the_layer():
    ctrl = PressureController(EXACT, "smc", delay_samples=0)
    ctrl.reset(P.P_d, 0.19)
    ctrl.sample(P.P_d + 0.5 * P.Phi_smc, 0.19)
    assert ctrl.state.last["u_fuzzy"] == pytest.approx(-0.5 * P.K_smc, rel=1e-12)
    ctrl.sample(P.P_d + 3 * P.Phi_smc, 0.19)
    assert ctrl.state.last["u_fuzzy"] == -P.K_smc


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"law": "lqr"}, "law"),
        ({"velocity": "psychic"}, "velocity"),
        ({"delay_samples": 3}, "delay"),
    ],
)
def test_invalid_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PressureController(P, **kwargs)

"""The active method on the monolithic reference: the paper's ±15 kPa, and the ideal loop."""

import numpy as np
import pytest

from pncw_cosim.params import SETTING_VELOCITIES, default_parameters
from pncw_cosim.physics.geometry import annulus_area
from pncw_cosim.physics.valve import flow_gain_b
from pncw_cosim.studies.reference import simulate

P = default_parameters()


def largest_variation(run):
    return max(max(m.pressure_rise, m.pressure_drop) for m in run.metrics.values())


@pytest.fixture(scope="module")
def fsmc_runs():
    return {v: simulate(P.replace(v_max=v), "active") for v in SETTING_VELOCITIES}


@pytest.mark.parametrize("v", SETTING_VELOCITIES)
def test_fuzzy_smc_holds_15_kpa_at_every_velocity(fsmc_runs, v):
    run = fsmc_runs[v]
    assert largest_variation(run) <= 15e3
    assert max(m.force_variation for m in run.metrics.values()) <= 64.8
    assert np.abs(run["u"]).max() > 0.0  # the valve works for it


def test_active_beats_conventional_at_the_highest_velocity(fsmc_runs):
    conventional = simulate(P.replace(v_max=0.5))
    assert largest_variation(fsmc_runs[0.5]) < 0.5 * largest_variation(conventional)


def test_equilibrium_start_has_no_transient(fsmc_runs):
    run = fsmc_runs[0.5]
    dwell = run.t < P.t_dwell
    assert np.all(run["P_b"][dwell] == P.P_d) and np.all(run["u"][dwell] == 0.0)


def test_command_is_held_for_a_sampling_period(fsmc_runs):
    u = fsmc_runs[0.5]["u"]
    blocks = u[: len(u) - len(u) % 10].reshape(-1, 10)  # 1 ms grid, 100 Hz controller
    assert np.all(blocks == blocks[:, :1])


def test_stiff_solvers_agree_on_the_active_rig(fsmc_runs):
    other = simulate(P.replace(v_max=0.5), "active", solver="BDF", rtol=1e-8)
    assert np.max(np.abs(other["P_b"] - fsmc_runs[0.5]["P_b"])) < 10.0  # Pa


def test_ideal_fast_loop_holds_a_fraction_of_a_kpa():
    b = flow_gain_b(P.C_2, P.k, P.k_v, P.R, P.T, annulus_area(P.D_bore, P.d_rod))
    ideal = P.replace(v_max=0.5, q_z=0.0, q_p=0.0, b_min=b, b_max=b, f_s=1000.0)
    run = simulate(ideal, "active", valve="static", delay_samples=0, velocity="true")
    assert largest_variation(run) < 1e3

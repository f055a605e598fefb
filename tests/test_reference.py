"""The monolithic reference: calibration targets, solver independence, equilibrium start."""

import itertools

import numpy as np
import pytest

from pncw_cosim.params import SETTING_VELOCITIES, default_parameters
from pncw_cosim.physics.drive import ServoGains, paper_motion
from pncw_cosim.studies.calibration import velocity_sweep
from pncw_cosim.studies.reference import simulate_conventional

P = default_parameters()


@pytest.fixture(scope="module")
def sweep():
    return velocity_sweep(P, SETTING_VELOCITIES)


@pytest.fixture(scope="module")
def fast_run():
    return simulate_conventional(P.replace(v_max=0.5))


def test_calibration_targets_at_the_highest_velocity(sweep):
    v, rise, drop = sweep[-1]
    assert v == 0.5
    assert rise == pytest.approx(60e3, rel=0.10)
    assert drop == pytest.approx(40e3, rel=0.10)


def test_variation_grows_with_velocity_and_downward_exceeds_upward(sweep):
    rises = [rise for _, rise, _ in sweep]
    drops = [drop for _, _, drop in sweep]
    assert all(a < b for a, b in itertools.pairwise(rises))
    assert all(a < b for a, b in itertools.pairwise(drops))
    assert all(rise > drop for _, rise, drop in sweep)


@pytest.mark.parametrize("solver", ["Radau", "BDF"])
def test_independent_stiff_solvers_agree(fast_run, solver):
    other = simulate_conventional(P.replace(v_max=0.5), solver=solver, rtol=1e-8)
    assert np.max(np.abs(other["P_b"] - fast_run["P_b"])) < 20.0  # Pa
    assert np.max(np.abs(other["z"] - fast_run["z"])) < 1e-6  # m


def test_equilibrium_start_has_no_transient(fast_run):
    dwell = fast_run.t < P.t_dwell
    assert np.max(np.abs(fast_run["P_b"][dwell] - P.P_d)) < 1e-6
    assert np.max(np.abs(fast_run["z"][dwell] - P.z_top)) < 1e-12


def test_drive_tracks_the_profile_and_returns_to_the_top(fast_run):
    assert np.max(np.abs(fast_run["z"] - fast_run["z_ref"])) < 1e-3
    # a PD servo without integral action stops where stiction holds it: |error| <= F_fm1/K_p
    stick_band = P.F_fm1 / ServoGains.from_params(P).K_p
    assert abs(fast_run["z"][-1] - P.z_top) <= stick_band * (1 + 1e-6)
    assert fast_run["z"].min() == pytest.approx(P.z_bottom, abs=1e-3)


def test_pressure_rises_going_down_and_drops_going_up(fast_run):
    m = fast_run.metrics
    assert m["down"].pressure_rise > 10 * m["down"].pressure_drop
    assert m["up"].pressure_drop > 10 * m["up"].pressure_rise
    assert m["down"].force_variation == pytest.approx(
        m["down"].pressure_rise * np.pi / 4 * (0.08**2 - 0.03**2), rel=1e-12
    )


def test_laminar_region_error_is_negligible(fast_run):
    finer = simulate_conventional(P.replace(v_max=0.5, r_lam=0.99999))
    for stroke in ("down", "up"):
        a, b = fast_run.metrics[stroke], finer.metrics[stroke]
        assert abs(a.pressure_rise - b.pressure_rise) < 100.0  # Pa, against a 60 kPa figure
        assert abs(a.pressure_drop - b.pressure_drop) < 100.0
    assert np.max(np.abs(finer["P_b"] - fast_run["P_b"])) < 200.0


def test_finite_tank_stays_close_to_the_ideal_tank(fast_run):
    finite = simulate_conventional(P.replace(v_max=0.5), tank="finite")
    assert np.max(np.abs(finite["P_tank"] - P.P_t)) < 5e3
    assert np.max(np.abs(finite["P_tank"] - P.P_t)) > 10.0  # the tank pressure does move
    assert finite.metrics["down"].pressure_rise == pytest.approx(
        fast_run.metrics["down"].pressure_rise, rel=0.05
    )


@pytest.mark.parametrize("v", [0.4, 0.25])
def test_every_output_sample_is_filled_up_to_the_stop_time(v):
    run = simulate_conventional(P.replace(v_max=v))
    motion_stop = run.t[-1]
    assert abs(motion_stop - paper_motion(P.replace(v_max=v)).stop_time) <= 0.5e-3
    for name, signal in run.signals.items():
        assert np.all(np.isfinite(signal)), name
    assert np.all(run["P_b"] > 250e3) and np.all(run["P_b"] < 400e3)

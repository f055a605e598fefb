"""The FMUs' internal integration against scipy's stiff solvers, for steps up to 10 ms."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.drive import balance_force
from pncw_cosim.physics.integrators import (
    GAMMA,
    NEWTON_TOL,
    SLOW_CONTRACTION,
    IntegrationError,
    ReusingStepper,
    _solve_stage,
    _solve_stage3,
    _stages,
    _stages3,
    iteration_matrix_inverse,
)
from pncw_cosim.physics.plant import CylinderTankPlant
from pncw_cosim.physics.valve import spool_after, spool_integral, spool_rate, spool_zero_crossing

P = default_parameters()
PLANT = CylinderTankPlant(P)
ATOL = [1e-13, 1e-11, 1e-5]


def scipy_step(x, h, F_m, mdot_v):
    sol = solve_ivp(
        lambda t, y: PLANT.derivatives(y, F_m, mdot_v),
        (0.0, h),
        x,
        method="Radau",
        rtol=1e-11,
        atol=ATOL,
    )
    return sol.y[:, -1]


@pytest.mark.parametrize("h", [1e-3, 2e-3, 5e-3, 10e-3])
def test_plant_steps_match_scipy_with_motion_friction_and_an_end_stop(h):
    x = ref = PLANT.initial_state(P.z_top)
    worst, top = 0.0, 0.0
    for k in range(round(0.6 / h)):
        t = k * h
        F_m = balance_force(P) + 300.0 * math.sin(2 * math.pi * 2.0 * t)
        mdot_v = 2e-3 * math.sin(2 * math.pi * 3.0 * t)
        x, ref = PLANT.step(x, h, F_m, mdot_v), scipy_step(ref, h, F_m, mdot_v)
        worst = max(worst, abs(x[2] - ref[2]))
        top = max(top, x[0])
    assert worst < 100.0  # Pa, over a run that swings P_b by several kPa
    assert top > P.L  # the run does reach the end stop


@pytest.mark.parametrize("h", [1e-3, 10e-3])
def test_stiff_relaxation_to_the_tank_pressure(h):
    F_hold = balance_force(P) + 2e3 * PLANT.A_b
    x = ref = np.array([0.05, 0.0, P.P_t + 2e3])
    for _ in range(30):
        x, ref = PLANT.step(x, h, F_hold, 0.0), scipy_step(ref, h, F_hold, 0.0)
        assert abs(x[2] - ref[2]) < 2.0  # Pa
    assert abs(x[2] - P.P_t) < 1.0 and abs(x[1]) < 1e-6  # settled, and held by stiction


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_failed_newton_is_reported_not_returned():
    stepper = ReusingStepper([1.0], 1.0)
    with pytest.raises(IntegrationError):
        stepper.advance(lambda y: [1e300 * y[0] ** 3], [1.0], 1.0)


@pytest.mark.parametrize("u,x0", [(2.5, 0.0), (-4.0, 0.6), (9.0, -0.2)])
def test_spool_closed_form_matches_scipy(u, x0):
    h = 7e-3
    sol = solve_ivp(
        lambda t, y: [spool_rate(y[0], u, P.f_v, P.u_max), y[0]],
        (0, h),
        [x0, 0.0],
        rtol=1e-12,
        atol=1e-14,
    )
    assert spool_after(x0, u, h, P.f_v, P.u_max) == pytest.approx(sol.y[0, -1], abs=1e-10)
    assert spool_integral(x0, u, h, P.f_v, P.u_max) == pytest.approx(sol.y[1, -1], abs=1e-12)


def test_spool_zero_crossing_time():
    tau = spool_zero_crossing(0.6, -4.0, 0.01, P.f_v, P.u_max)
    assert 0.0 < tau < 0.01
    assert spool_after(0.6, -4.0, tau, P.f_v, P.u_max) == pytest.approx(0.0, abs=1e-12)
    assert spool_zero_crossing(0.6, 4.0, 0.01, P.f_v, P.u_max) is None


def test_reusing_the_iteration_matrix_converges_to_the_same_steps():
    fresh, reusing = CylinderTankPlant(P), CylinderTankPlant(P)
    fresh.stepper.reuse = 1  # a new matrix every substep
    x = y = fresh.initial_state(P.z_top)
    # both stop Newton within 1e-10 of the state scale; the dynamics carry those differences
    # on, but they stay far below the integrator's own error against scipy (tens of Pa)
    bound = (1e-9, 1e-7, 0.01)  # m, m/s, Pa
    for k in range(300):
        F_m = balance_force(P) + 300.0 * math.sin(2 * math.pi * 2.0 * k * 1e-3)
        x, y = fresh.step(x, 1e-3, F_m, 1e-3), reusing.step(y, 1e-3, F_m, 1e-3)
        assert all(abs(a - b) <= lim for a, b, lim in zip(x, y, bound, strict=True)), k
    assert reusing.stepper.age > 1  # the matrix was reused


def test_three_state_stage_solver_is_the_general_one_written_out():
    f = lambda y: PLANT.derivatives(y, balance_force(P) + 250.0, 1e-3)  # noqa: E731
    x, h = [0.1, 0.05, P.P_d + 3e3], 1e-3
    fx, gh = f(x), GAMMA * h
    Minv = iteration_matrix_inverse(f, x, fx, h, PLANT.scale)
    tol = [NEWTON_TOL * s for s in PLANT.scale]
    guess = [a + gh * b for a, b in zip(x, fx, strict=True)]
    assert _solve_stage3(f, x, gh, guess, Minv, tol) == _solve_stage(f, x, gh, guess, Minv, tol)
    assert _stages3(f, x, gh, fx, Minv, tol) == _stages(f, x, gh, fx, Minv, tol)


@pytest.mark.parametrize("rate", [0.3, 0.95])
def test_newton_stops_on_its_error_estimate_and_refuses_slow_contraction(rate):
    # Y = b - gh*lam*Y with a deliberately poor iteration matrix: the iteration contracts at
    # `rate`; a small correction then does not mean a small error
    lam, gh, b = 50.0, 1e-3, 1.0
    exact = b / (1.0 + gh * lam)
    Minv = [[(1.0 - rate) / (1.0 + gh * lam)]]
    f = lambda y: [-lam * y[0]]  # noqa: E731
    if rate > SLOW_CONTRACTION:
        with pytest.raises(IntegrationError):
            _solve_stage(f, [b], gh, [0.0], Minv, [1e-4])
    else:
        assert abs(_solve_stage(f, [b], gh, [0.0], Minv, [1e-4])[0] - exact) <= 1e-4

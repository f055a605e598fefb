"""Friction, eq. (2), with stiction at zero velocity."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.friction import friction_force, sliding_friction

P = default_parameters()
ARGS = (P.F_fm1, P.F_fm2, P.F_f1, P.F_f2, P.v_c1, P.v_c2)


def friction(z_dot, F_applied):
    return friction_force(z_dot, F_applied, *ARGS, P.v_s)


@pytest.mark.parametrize("F_applied", [-89.0, -30.0, 0.0, 45.0, 89.9])
def test_stiction_holds_the_static_force_at_rest(F_applied):
    assert friction(0.0, F_applied) == F_applied


@pytest.mark.parametrize("F_applied,limit", [(150.0, 90.0), (-400.0, -90.0)])
def test_break_away_beyond_the_static_limits(F_applied, limit):
    assert friction(0.0, F_applied) == limit
    assert F_applied - friction(0.0, F_applied) != 0.0


@pytest.mark.parametrize("v", [P.v_s, -P.v_s])
def test_continuous_at_the_edge_of_the_stick_band(v):
    inside = friction(v * (1 - 1e-9), 20.0)
    assert inside == pytest.approx(friction(v, 20.0), abs=1e-6)


def test_sliding_friction_opposes_motion_and_tends_to_coulomb():
    assert sliding_friction(1.0, *ARGS) == pytest.approx(P.F_f1, rel=1e-9)
    assert sliding_friction(-1.0, *ARGS) == pytest.approx(P.F_f2, rel=1e-9)
    assert sliding_friction(1e-12, *ARGS) == pytest.approx(P.F_fm1, rel=1e-9)
    assert sliding_friction(-1e-12, *ARGS) == pytest.approx(P.F_fm2, rel=1e-9)


def test_a_mass_inside_the_static_band_comes_to_rest_without_chatter():
    F_applied = 40.0

    def rhs(t, y):
        return [(F_applied - friction(y[0], F_applied)) / P.M]

    sol = solve_ivp(
        rhs,
        (0, 0.2),
        [0.02],
        method="Radau",
        rtol=1e-8,
        atol=1e-12,
        t_eval=np.linspace(0.1, 0.2, 50),
    )
    assert np.all(np.abs(sol.y[0]) < 1e-7)
    # no chatter: friction stays at the holding force instead of banging between the limits
    held = np.array([friction(v, F_applied) for v in sol.y[0]])
    assert np.max(np.abs(held - F_applied)) < 1e-6

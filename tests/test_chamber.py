"""Chamber-B pressure dynamics, eq. (3), against closed forms."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pncw_cosim.physics.chamber import pressure_rate
from pncw_cosim.physics.geometry import annulus_area, chamber_volume

K, R, T = 1.4, 287.0, 293.15
A_B = annulus_area(0.08, 0.03)
V_B0 = 5e-4


def test_annulus_area_fixes_the_paper_force_criterion():
    # equations.md: 15 kPa * A_b = 64.8 N
    assert pytest.approx(64.8, abs=0.05) == 15e3 * A_B


def test_closed_chamber_at_rest_keeps_its_pressure_exactly():
    assert pressure_rate(320e3, 1e-3, A_B, 0.0, 0.0, K, R, T) == 0.0
    sol = solve_ivp(
        lambda t, y: [pressure_rate(y[0], 1e-3, A_B, 0.0, 0.0, K, R, T)],
        (0, 5),
        [320e3],
        method="Radau",
    )
    assert np.all(sol.y[0] == 320e3)


def z_of_t(t):
    """A prescribed piston motion from 0.19 m down to 0.01 m and half way back."""
    return 0.1 + 0.09 * math.cos(math.pi * t)


def z_dot_of_t(t):
    return -0.09 * math.pi * math.sin(math.pi * t)


def test_closed_chamber_compression_is_adiabatic():
    def rhs(t, y):
        V = chamber_volume(z_of_t(t), V_B0, A_B)
        return [pressure_rate(y[0], V, A_B, z_dot_of_t(t), 0.0, K, R, T)]

    t = np.linspace(0, 1.5, 31)
    sol = solve_ivp(rhs, (0, 1.5), [320e3], method="Radau", t_eval=t, rtol=1e-9, atol=1e-3)
    V = np.array([chamber_volume(z_of_t(ti), V_B0, A_B) for ti in t])
    invariant = sol.y[0] * V**K
    assert np.max(np.abs(invariant / invariant[0] - 1.0)) < 1e-3
    assert sol.y[0].max() > 500e3  # the test compresses for real


def test_mass_inflow_raises_pressure_at_the_isothermal_rate_times_k():
    mdot = 1e-3
    assert pressure_rate(320e3, 1e-3, A_B, 0.0, mdot, K, R, T) == pytest.approx(
        K * R * T * mdot / 1e-3, rel=1e-12
    )

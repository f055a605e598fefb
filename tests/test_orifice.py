"""Orifice flow, eqs. (4)/(8), against closed forms."""

import itertools
import math

import pytest

from pncw_cosim.physics.orifice import FlowFunction, choked_flow_function, critical_pressure_ratio

K, R, T = 1.4, 287.0, 293.15
FLOW = FlowFunction(K, R, 0.999)


def test_choked_coefficient_closed_form():
    assert choked_flow_function(K, R) == pytest.approx(0.040418, abs=5e-7)


@pytest.mark.parametrize("P_down", [0.0, 100e3, 250e3, 300e3])
def test_choked_mass_flow_equals_closed_form(P_down):
    CA, P_up = 1.3e-5, 600e3
    expected = CA * P_up / math.sqrt(T) * math.sqrt(K / R * (2 / (K + 1)) ** ((K + 1) / (K - 1)))
    assert FLOW.mass_flow(P_up, P_down, CA, T) == pytest.approx(expected, rel=1e-9)


def test_subsonic_branch_matches_equation_4():
    r = 0.8
    expected = math.sqrt(2 * K / (R * (K - 1)) * (r ** (2 / K) - r ** ((K + 1) / K)))
    assert FLOW(r) == pytest.approx(expected, rel=1e-12)


def test_critical_ratio_of_air():
    assert critical_pressure_ratio(K) == pytest.approx(0.528282, abs=1e-6)


@pytest.mark.parametrize("point", ["c_r", "r_lam"])
def test_flow_function_continuous_at_branch_points(point):
    r0 = getattr(FLOW, point)
    eps = 1e-12
    assert FLOW(r0 - eps) == pytest.approx(FLOW(r0 + eps), rel=1e-8)


def test_flow_function_non_increasing_and_zero_at_equal_pressures():
    ratios = [i / 10000 for i in range(10001)]
    values = [FLOW(r) for r in ratios]
    assert all(a >= b for a, b in itertools.pairwise(values))
    assert FLOW(1.0) == 0.0


def test_laminar_region_has_finite_slope_at_equilibrium():
    h = 1e-7
    slope = (FLOW(1.0 - h) - FLOW(1.0)) / h
    assert slope == pytest.approx(FLOW(FLOW.r_lam) / (1.0 - FLOW.r_lam), rel=1e-6)
    assert math.isfinite(slope)


@pytest.mark.parametrize("P_1,P_2", [(320e3, 300e3), (600e3, 101e3), (320e3, 319.99e3)])
def test_swapping_nodes_flips_the_sign(P_1, P_2):
    forward = FLOW.mass_flow(P_1, P_2, 1e-5, T)
    assert forward > 0.0
    assert FLOW.mass_flow(P_2, P_1, 1e-5, T) == -forward


def test_no_flow_between_equal_pressures():
    assert FLOW.mass_flow(320e3, 320e3, 1e-5, T) == 0.0

"""Piston-load dynamics, eq. (1), and the end stops."""

import pytest

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.drive import balance_force
from pncw_cosim.physics.geometry import annulus_area
from pncw_cosim.physics.piston import acceleration, end_stop_force, pneumatic_force

P = default_parameters()
A_B = annulus_area(P.D_bore, P.d_rod)


def test_balanced_mass_at_rest_does_not_accelerate():
    F_p = pneumatic_force(P.P_d, P.P_e, A_B)
    F_m = P.M * P.g - F_p
    z_ddot, F_f = acceleration(0.1, 0.0, F_m, F_p, P)
    assert z_ddot == 0.0 and F_f == 0.0
    assert balance_force(P) == pytest.approx(F_m, rel=1e-15)  # the drive's and FMU's balance


def test_free_sliding_follows_newton():
    F_p = pneumatic_force(P.P_d, P.P_e, A_B)
    z_ddot, _ = acceleration(0.1, 0.3, 500.0, F_p, P, with_friction=False)
    expected = (500.0 + F_p - P.M * P.g - P.beta * 0.3) / P.M
    assert z_ddot == pytest.approx(expected, rel=1e-12)


def test_end_stops_act_only_beyond_the_stroke_and_only_push():
    assert end_stop_force(0.0, -1.0, P.L, P.k_stop, P.c_stop) == 0.0
    assert end_stop_force(P.L, 1.0, P.L, P.k_stop, P.c_stop) == 0.0
    assert end_stop_force(-1e-4, 0.0, P.L, P.k_stop, P.c_stop) == pytest.approx(1e3)
    assert end_stop_force(P.L + 1e-4, 0.0, P.L, P.k_stop, P.c_stop) == pytest.approx(-1e3)
    # leaving the stop fast: the damper would pull, the contact does not
    assert end_stop_force(-1e-6, 1.0, P.L, P.k_stop, P.c_stop) == 0.0

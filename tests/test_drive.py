"""Motion profile and position servo of the linear-motor drive."""

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.drive import ServoGains, TrapezoidalMove, paper_motion, servo_force

P = default_parameters()


@pytest.mark.parametrize("v_max", [0.1, 0.3, 0.5, 2.0])
def test_move_reaches_its_end_point_at_rest(v_max):
    move = TrapezoidalMove(0.19, 0.01, v_max, 5.0, 0.5)
    z, v, a = move.reference(move.t_end)
    assert z == pytest.approx(0.01, abs=1e-12)
    assert v == 0.0 and a == 0.0
    z, v, _ = move.reference(move.t_end - 1e-9)
    assert abs(v) < 1e-8 and z == pytest.approx(0.01, abs=1e-12)
    t = np.linspace(move.t_start, move.t_end, 20001)
    refs = np.array([move.reference(ti) for ti in t])
    assert np.max(np.abs(refs[:, 1])) <= min(v_max, math.sqrt(0.18 * 5.0)) + 1e-12
    # position is the integral of velocity, velocity the integral of acceleration
    z_int = 0.19 + cumulative_trapezoid(refs[:, 1], t, initial=0.0)
    assert np.max(np.abs(z_int - refs[:, 0])) < 1e-6


def test_triangular_profile_when_the_limit_is_not_reached():
    move = TrapezoidalMove(0.0, 0.1, 10.0, 5.0, 0.0)
    assert move.t_cruise == 0.0
    assert move.v_peak == pytest.approx(math.sqrt(0.5))


def test_paper_motion_timing_and_stroke_windows():
    motion = paper_motion(P.replace(v_max=0.5))
    down, up = motion.moves
    assert down.t_start == 0.5 and up.t_start == pytest.approx(down.t_end + 0.5)
    assert motion.stop_time == pytest.approx(up.t_end + 0.5)
    assert down.duration == pytest.approx(0.18 / 0.5 + 0.5 / 5.0)
    windows = motion.stroke_windows()
    assert [w[0] for w in windows] == ["down", "up"]
    assert windows[0][1:] == (down.t_start, up.t_start)
    assert windows[1][1:] == (up.t_start, motion.stop_time)


def test_servo_holds_the_balance_at_rest_and_respects_its_limit():
    gains = ServoGains.from_params(P)
    A_b = math.pi / 4 * (0.08**2 - 0.03**2)
    expected = P.M * P.g - (P.P_d - P.P_e) * A_b
    assert servo_force(0.19, 0.0, 0.0, 0.19, 0.0, gains) == pytest.approx(expected, rel=1e-12)
    assert servo_force(0.19, 0.0, 0.0, 0.0, 0.0, gains) == P.F_m_max
    assert servo_force(0.0, 0.0, 0.0, 0.19, 0.0, gains) == -P.F_m_max


def test_servo_error_dynamics_have_the_documented_bandwidth():
    gains = ServoGains.from_params(P)
    poles = np.roots([P.M, gains.K_d, gains.K_p])
    omega_n = math.sqrt(abs(poles[0] * poles[1]))
    assert omega_n == pytest.approx(2 * math.pi * P.f_drive, rel=1e-9)
    zeta = -np.real(poles).sum() / (2 * omega_n)
    assert zeta == pytest.approx(P.zeta_drive, rel=1e-6)

"""A drive that follows a machine's trajectory: the spline against scipy's, the checks, the
trajectory file, and the drilling cycle co-simulated from a file and from the Trajectory FMU."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest
from fmi_host import ROOT
from scipy.interpolate import CubicSpline

from pncw_cosim.components.base import ComponentError
from pncw_cosim.components.trajectory_file import load_trajectory
from pncw_cosim.master import SetupError, load_scenario, run_scenario
from pncw_cosim.params import default_parameters
from pncw_cosim.physics.trajectory import TrajectoryError, check_trajectory, sampled_trajectory
from pncw_cosim.studies.cnc_cycle import csv_text, cycle

P = default_parameters()
CNC = ROOT / "scenarios" / "cnc_cycle.toml"
MOVING, AT_REST = ("rapid down", "feed", "rapid up"), ("dwell", "settle")


# --- the spline -------------------------------------------------------------------------------


def test_the_spline_is_scipy_s_clamped_cubic_spline():
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.001, 0.02, 60))])
    z = 0.1 + 0.05 * np.sin(7 * t) + rng.normal(0, 1e-3, t.size)
    ours = sampled_trajectory(list(t), list(z))
    theirs = CubicSpline(t, z, bc_type="clamped")
    for time in rng.uniform(0, t[-1], 500):
        position, velocity, acceleration = ours.reference(time)
        assert position == pytest.approx(float(theirs(time)), abs=1e-12)
        assert velocity == pytest.approx(float(theirs(time, 1)), rel=1e-8, abs=1e-9)
        assert acceleration == pytest.approx(float(theirs(time, 2)), rel=1e-8, abs=1e-7)


def test_the_spline_passes_through_the_samples_and_rests_at_the_ends():
    t, z = [0.0, 0.1, 0.25, 0.3], [0.19, 0.15, 0.12, 0.12]
    trajectory = sampled_trajectory(t, z)
    for ti, zi in zip(t, z, strict=True):
        assert trajectory.reference(ti)[0] == pytest.approx(zi, abs=1e-15)
    assert trajectory.reference(0.0)[1:] == (0.0, 0.0)
    assert trajectory.reference(5.0) == (0.12, 0.0, 0.0)  # held after the end
    end = trajectory.reference(0.3 - 1e-9)
    assert abs(end[1]) < 1e-6  # clamped: at rest at the end


@pytest.mark.parametrize(
    "t,z,message",
    [
        ([0.0], [0.19], "at least 2 samples"),
        ([0.1, 0.2], [0.19, 0.19], "expected t = 0"),
        ([0.0, 0.2, 0.2], [0.19, 0.18, 0.17], "sample 3: t = 0.2 s does not follow"),
        ([0.0, 0.1], [0.19, math.nan], "sample 2"),
    ],
)
def test_bad_samples_are_refused_naming_them(t, z, message):
    with pytest.raises(TrajectoryError, match=message):
        sampled_trajectory(t, z)


# --- the checks ---------------------------------------------------------------------------


def _fast_move(distance: float, duration: float, start: float = 0.2):
    """Samples of a cosine move of the given distance [m] and duration [s] from z_top."""
    t = np.linspace(0.0, duration, 101)
    z = P.z_top - distance * (1 - np.cos(np.pi * t / duration)) / 2
    return sampled_trajectory(list(t), list(z))


def test_a_feasible_move_passes():
    check_trajectory(_fast_move(0.1, 0.5), P)


def test_leaving_the_stroke_is_refused_at_its_first_time():
    trajectory = _fast_move(0.25, 1.0)  # 0.19 m down by 0.25 m: below 0 at t = 0.62 s
    crossing = np.arccos(1 - 2 * P.z_top / 0.25) / np.pi  # z = 0 there
    with pytest.raises(TrajectoryError, match=r"leaves the stroke \[0, L\]") as caught:
        check_trajectory(trajectory, P)
    time = float(str(caught.value).split("t = ")[1].split(" s")[0])
    assert time == pytest.approx(crossing, abs=2e-6)  # the crossing itself, to 6 digits
    assert trajectory.reference(time + 1e-6)[0] < 0.0 < trajectory.reference(time - 1e-5)[0]


def test_an_excursion_between_the_samples_is_found():
    # every sample within the stroke; the spline overshoots below 0 after t = 1 s
    trajectory = sampled_trajectory([0.0, 0.5, 1.0, 3.0], [P.z_top, 0.1, 0.002, 0.002])
    fine = [(trajectory.reference(k * 1e-4)[0], k * 1e-4) for k in range(30001)]
    lowest, when = min(fine)
    first = next(time for z, time in fine if z < 0.0)
    with pytest.raises(TrajectoryError, match=r"leaves the stroke") as caught:
        check_trajectory(trajectory, P)
    found = re.search(r"at t = (\S+) s .* \(z = (\S+) m at t = (\S+) s\)", str(caught.value))
    start, z, at = map(float, found.groups())
    assert start == pytest.approx(first, abs=1e-4)  # the first time below 0, not a sample's
    assert z == pytest.approx(lowest, abs=1e-7) and at == pytest.approx(when, abs=1e-4)


def test_the_check_s_work_follows_the_samples_not_the_duration(monkeypatch):
    # a 10^5 s move from z_top up past L, through L at half time (a 1 ms grid: 10^8 points)
    above = 2 * P.L - P.z_top
    trajectory = sampled_trajectory([0.0, 1e5], [P.z_top, above])
    calls = []
    for name in ("reference", "on_segment"):
        original = getattr(type(trajectory), name)

        def counted(self, *args, original=original):
            calls.append(args)
            return original(self, *args)

        monkeypatch.setattr(type(trajectory), name, counted)
    with pytest.raises(TrajectoryError, match=r"at t = 50000 s the position leaves"):
        check_trajectory(trajectory, P)
    assert 0 < len(calls) < 200  # the segments' ends and turns, one bisection


def test_a_force_beyond_the_motor_s_limit_is_refused():
    # 0.1 m in 0.1 s: peak acceleration 0.05*pi^2/0.01 = 49 m/s2, M*a = 4.7 kN > 2 kN
    with pytest.raises(TrajectoryError, match="exceeds the motor's limit F_m_max = 2000 N"):
        check_trajectory(_fast_move(0.1, 0.1), P)


def test_a_start_away_from_the_rest_position_is_refused():
    trajectory = sampled_trajectory([0.0, 1.0], [0.1, 0.1])
    with pytest.raises(TrajectoryError, match=r"at t = 0 s the position 0\.1 m is not the rest"):
        check_trajectory(trajectory, P)


# --- the trajectory file ------------------------------------------------------------------


def test_a_file_with_a_header_and_comments_loads(tmp_path):
    path = tmp_path / "move.csv"
    path.write_text("# a move\ntime,position\n0,0.19\n\n0.5,0.15\n1.0,0.15\n")
    trajectory = load_trajectory(str(path), None)
    assert trajectory.t == (0.0, 0.5, 1.0) and trajectory.z == (0.19, 0.15, 0.15)
    assert load_trajectory("move.csv", str(tmp_path)).z == trajectory.z  # in the resources


@pytest.mark.parametrize(
    "text,message",
    [
        ("t,z\n0,0.19\n0.1,abc\n", "line 3"),
        ("t,z\n0,0.19\n", "at least 2 samples"),
        ("t,z\n0,0.19\n0.1,0.18\n0.1,0.17\n", "line 4: expected a time after the previous"),
        ("t,z\n0.1,0.19\n0.2,0.18\n", "line 2: expected the first sample at time 0 s"),
        ("t,z\n0,0.19\n0.1,nan\n", "line 3: expected finite numbers"),
        ("t,z\n0,0.19\n0.1\n", "line 3: expected two or more comma-separated numbers"),
    ],
)
def test_a_bad_file_is_refused_naming_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ComponentError, match=message) as caught:
        load_trajectory(str(path), None)
    assert str(path) in str(caught.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ComponentError, match=r"trajectory_file \S+/nope\.csv: no such file"):
        load_trajectory("nope.csv", str(tmp_path))
    with pytest.raises(ComponentError, match="'trajectory_file' is empty"):
        load_trajectory("", str(tmp_path))


def test_the_shipped_cycle_is_the_generator_s(fmu_dir):
    assert (ROOT / "scenarios" / "cnc_cycle.csv").read_text() == csv_text()
    motion, segments = cycle()
    scenario = load_scenario(CNC, fmu_dir=fmu_dir)
    assert tuple(scenario.segments) == segments
    assert scenario.stop_time == motion.stop_time


# --- the cycle, co-simulated --------------------------------------------------------------


@pytest.fixture(scope="module")
def from_file(fmu_dir):
    return run_scenario(CNC, fmu_dir=fmu_dir)


def test_the_drive_follows_the_cycle(from_file):
    metrics = from_file.metrics
    assert list(metrics) == [name for name, _, _ in cycle()[1]]
    for name in MOVING:
        assert metrics[name]["following_error_mm"] <= 1.0, name
    for name in AT_REST:
        assert metrics[name]["following_error_mm"] <= 0.1, name
    samples = np.loadtxt(ROOT / "scenarios" / "cnc_cycle.csv", delimiter=",", skiprows=2)
    on_grid = np.isin(np.round(from_file.t, 9), np.round(samples[:, 0], 9))
    np.testing.assert_allclose(from_file["drive.z_ref"][on_grid], samples[:, 1], atol=1e-15)
    for name, entry in metrics.items():
        assert entry["air_supplied_NL"] >= 0 and entry["air_vented_NL"] >= 0, name


def _external(tmp_path, coupling: str):
    """The cycle played by the Trajectory FMU into the drive's inputs. In Gauss-Seidel the
    Trajectory is listed after the drive: the drive then reads its outputs at t."""
    text = CNC.read_text()
    text = text.replace(
        'parameters = { reference = 2, trajectory_file = "cnc_cycle.csv" }  # 2 = file',
        'parameters = { reference = 1 }  # 1 = inputs\n\n[instances.traj]\nfmu = "Trajectory"\n'
        'parameters = { trajectory_file = "cnc_cycle.csv" }',
    )
    text = text.replace('"drive", "plant"]', '"drive", "traj", "plant"]')
    text = text.replace('coupling = "gauss-seidel"', f'coupling = "{coupling}"')
    wiring = "".join(f'    "traj.{c} -> drive.{c}",\n' for c in ("z_cmd", "v_cmd", "a_cmd"))
    text = text.replace('    "ctrl.u -> valve.u",\n', '    "ctrl.u -> valve.u",\n' + wiring)
    path = tmp_path / f"cnc_external_{coupling}.toml"
    path.write_text(text)
    return path


def test_the_trajectory_fmu_gives_the_file_s_result(from_file, tmp_path, fmu_dir):
    external = run_scenario(_external(tmp_path, "gauss-seidel"), fmu_dir=fmu_dir)
    for key, values in from_file.columns.items():
        np.testing.assert_array_equal(external[key], values, err_msg=key)
    assert external.metrics == from_file.metrics


def test_an_infeasible_trajectory_is_refused_before_the_run(tmp_path, fmu_dir):
    too_low = tmp_path / "too_low.csv"
    too_low.write_text("t,z\n0,0.19\n0.5,0.19\n1.5,-0.01\n2.0,-0.01\n")
    scenario = tmp_path / "too_low.toml"
    text = CNC.read_text().replace(
        'trajectory_file = "cnc_cycle.csv"', 'trajectory_file = "too_low.csv"'
    )
    scenario.write_text(text)
    with pytest.raises(
        SetupError, match=r"at t = 1\.\d+ s the position leaves the stroke .* \(z = -[\d.e-]+ m"
    ) as caught:
        run_scenario(scenario, fmu_dir=fmu_dir)
    assert caught.value.result.t.size == 1  # not one step made
    command = [
        sys.executable,
        "-m",
        "pncw_cosim.cli",
        "run",
        str(scenario),
        "--fmu-dir",
        str(fmu_dir),
    ]
    command += ["--out", str(tmp_path / "out")]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    assert done.returncode == 2 and "leaves the stroke" in done.stderr


def test_the_rest_ripple_is_taken_over_the_last_segment():
    from pncw_cosim.metrics import rest_ripple

    t = np.arange(0, 3.0, 1e-3)
    P_b = P.P_d + np.where(t < 2.5, 5e3, 100.0) * np.sin(2 * np.pi * 20 * t)
    segments = [("move", 0.0, 2.5), ("settle", 2.5, 3.0)]
    # 2 x 100 Pa, less what 1 ms samples of a 20 Hz sine miss of its crests (0.2 %)
    assert rest_ripple(t, P_b, P, segments) == pytest.approx(200.0, rel=3e-3)
    assert rest_ripple(t, P_b, P) > 9e3  # the paper motion's last dwell starts at 1.92 s

"""Hostile input: files and values crafted to slip past a check (a spline that overflows,
numbers the reader cannot parse, names of megabytes, files that are no trajectory, a lock
file planted by another user) are refused in one line, before any step, or made harmless."""

from __future__ import annotations

import pytest
from test_bounds import DRIVE, STATUS_ERROR, cli, exit_initialisation, refused_in_one_line

from pncw_cosim.params import default_parameters
from pncw_cosim.physics.trajectory import TrajectoryError, check_trajectory, sampled_trajectory

# --- trajectories whose spline is not finite ------------------------------------------------

NOT_FINITE = "the spline through the samples is not finite"
OVERFLOWING = {
    "a position of 1e308": "t,z\n0,0.19\n1,1e308\n",
    "samples 5e-324 s apart": "t,z\n0,0.19\n5e-324,0.19\n1,0.19\n",
    "samples 1e-300 s apart": "0,0.19\n1e-300,0.2\n1,0.19\n",
}


@pytest.mark.parametrize("kind", OVERFLOWING)
def test_a_spline_that_is_not_finite_is_refused(kind):
    rows = [line.split(",") for line in OVERFLOWING[kind].splitlines() if line[0].isdigit()]
    t, z = ([float(row[k]) for row in rows] for k in (0, 1))
    with pytest.raises(TrajectoryError, match=NOT_FINITE):
        check_trajectory(sampled_trajectory(t, z), default_parameters())


@pytest.mark.parametrize("kind", OVERFLOWING)
def test_a_spline_that_is_not_finite_is_refused_through_the_cli(tmp_path, fmu_dir, kind):
    path = tmp_path / "overflow.csv"
    path.write_text(OVERFLOWING[kind])
    scenario = tmp_path / "drive.toml"
    scenario.write_text(DRIVE.format(path))
    done = cli(tmp_path, "run", str(scenario), "--fmu-dir", str(fmu_dir), "--out", "out")
    refused_in_one_line(done, f"trajectory_file {path}", NOT_FINITE, "at t = 0 s")


def test_a_spline_that_is_not_finite_is_refused_by_the_fmu(tmp_path, fmus):
    path = tmp_path / "overflow.csv"
    path.write_text(OVERFLOWING["a position of 1e308"])
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], str(path))
    assert status == STATUS_ERROR and f"{path}: " in log and NOT_FINITE in log

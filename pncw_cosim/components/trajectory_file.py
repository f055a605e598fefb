"""Trajectory files: a CSV of time [s] and position [m], named by a String parameter.

A name is looked up in the FMU's own resources folder (``pncw-cosim build`` embeds the shipped
trajectories there, ``export-ssp`` the scenario's), an absolute path is used as it is. Lines
starting with '#' and blank lines are skipped; a first row that is not numeric is a header;
columns past the second are ignored.
"""

from __future__ import annotations

import csv
from pathlib import Path

from ..physics.parameters import Parameters
from ..physics.trajectory import (
    SampledTrajectory,
    TrajectoryError,
    check_trajectory,
    sampled_trajectory,
)
from .base import ComponentError

SHIPPED = ("cnc_cycle.csv",)  # the trajectories every drive FMU carries in its resources


def resolve(name: str, resources: str | None) -> Path:
    """The file a trajectory_file parameter names (ComponentError when there is none)."""
    if not name:
        raise ComponentError(
            "parameter 'trajectory_file' is empty: expected a CSV of time [s] and position "
            f"[m], a name in the FMU's resources (shipped: {', '.join(SHIPPED)}) or an "
            "absolute path"
        )
    path = Path(name)
    if not path.is_absolute():
        if resources is None:
            raise ComponentError(f"trajectory_file '{name}': no resources folder to look in")
        path = Path(resources) / name
    if not path.is_file():
        raise ComponentError(
            f"trajectory_file '{name}': no such file ({path}); expected a name in the FMU's "
            "resources or an absolute path"
        )
    return path


def load_trajectory(name: str, resources: str | None) -> SampledTrajectory:
    """The trajectory of a trajectory_file parameter; ComponentError naming the file and the
    line (or the sample) that is wrong."""
    path = resolve(name, resources)
    t: list[float] = []
    z: list[float] = []
    header = False
    try:
        with path.open(newline="") as handle:
            for number, row in enumerate(csv.reader(handle), start=1):
                if not "".join(row).strip() or row[0].lstrip().startswith("#"):
                    continue
                values = _numbers(row[:2])
                if values is None and not (t or header):
                    header = True  # the first row that is not a comment may name the columns
                    continue
                if values is None:
                    raise ComponentError(
                        f"trajectory_file '{name}', line {number}: {row[:2]} is not two "
                        "numbers (time [s], position [m])"
                    )
                t.append(values[0])
                z.append(values[1])
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ComponentError(f"trajectory_file '{name}': not a readable CSV ({exc})") from None
    try:
        return sampled_trajectory(t, z)
    except TrajectoryError as exc:
        raise ComponentError(f"trajectory_file '{name}': {exc}") from None


def _numbers(cells: list[str]) -> tuple[float, float] | None:
    """Two numbers (finite or not: the trajectory's check names a non-finite sample)."""
    try:
        return float(cells[0]), float(cells[1])
    except (ValueError, IndexError):
        return None


def checked_trajectory(name: str, resources: str | None, p: Parameters) -> SampledTrajectory:
    """The trajectory of a trajectory_file parameter, checked against the drive (stroke,
    force limit, start): ComponentError naming the file and the first violating time."""
    trajectory = load_trajectory(name, resources)
    try:
        check_trajectory(trajectory, p)
    except TrajectoryError as exc:
        raise ComponentError(f"trajectory_file '{name}': {exc}") from None
    return trajectory

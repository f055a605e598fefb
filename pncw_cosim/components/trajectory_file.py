"""Trajectory files: a CSV of time [s] and position [m], named by a String parameter.

A name is looked up in the FMU's own resources folder (``pncw-cosim build`` embeds the shipped
trajectories there, ``export-ssp`` the scenario's) and may not lead out of it; an absolute
path is used as it is. Lines starting with '#' and blank lines are skipped; a first row that
is not numeric is a header; columns past the second are ignored.

Bounds: a regular file (symbolic links followed; no FIFO, device or folder) of at most
MAX_BYTES with at most MAX_SAMPLES samples. Messages name the file, the line and what was
expected, never the line's text: a parameter may name any file the process can read.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ..files import FileRefused, cut, read_regular_file
from ..physics.parameters import Parameters
from ..physics.trajectory import (
    SampledTrajectory,
    TrajectoryError,
    check_trajectory,
    sampled_trajectory,
)
from .base import ComponentError

SHIPPED = ("cnc_cycle.csv",)  # the trajectories every drive FMU carries in its resources
MAX_SAMPLES = 1_000_000  # 2000 s at 2 ms (the drilling cycle has 1 413)
MAX_BYTES = 64 * 2**20  # 10^6 rows of up to 67 characters (two full-precision numbers: 48)
MAX_SHOWN = 120  # characters of a name or path quoted in a message
EXPECTED_ROW = "expected two or more comma-separated numbers (time s, position m)"


def shown(text: str, limit: int = MAX_SHOWN) -> str:
    """text cut to limit characters (its head and tail), for a message."""
    return cut(text, limit)


def resolve(name: str, resources: str | None) -> Path:
    """The file a trajectory_file parameter names, links resolved (ComponentError when it is
    empty, leads out of the resources folder or does not exist)."""
    if not name:
        raise ComponentError(
            "parameter 'trajectory_file' is empty: expected a CSV of time [s] and position "
            f"[m], a name in the FMU's resources (shipped: {', '.join(SHIPPED)}) or an "
            "absolute path"
        )
    if "\0" in name:
        raise ComponentError(f"trajectory_file '{shown(name)}': a file name has no NUL")
    if Path(name).is_absolute():
        return Path(name).resolve()
    if resources is None:
        raise ComponentError(f"trajectory_file '{shown(name)}': no resources folder to look in")
    folder = Path(resources).resolve()
    path = (folder / name).resolve()
    if not path.is_relative_to(folder):
        raise ComponentError(
            f"trajectory_file '{shown(name)}' leads out of the FMU's resources folder: "
            "expected a name in it or an absolute path"
        )
    return path


def read_bounded(path: Path, what: str) -> bytes:
    """The bytes of a regular file of at most MAX_BYTES (a FIFO refused at once, without
    blocking); ComponentError naming the file."""
    where = f"{what} {shown(str(path))}"
    try:
        return read_regular_file(path, MAX_BYTES)
    except FileRefused as exc:
        hint = "; expected a name in the FMU's resources or an absolute path"
        raise ComponentError(f"{where}: {exc.problem}{hint if exc.opening else ''}") from None


def load_trajectory(name: str, resources: str | None) -> SampledTrajectory:
    """The trajectory of a trajectory_file parameter; ComponentError naming the file and the
    line that is wrong (never its text)."""
    return _load(resolve(name, resources))


def _load(path: Path) -> SampledTrajectory:
    return parsed_trajectory(read_bounded(path, "trajectory_file"), path)


def parsed_trajectory(data: bytes, path: Path) -> SampledTrajectory:
    """The trajectory of a file's bytes (read by :func:`read_bounded`); ComponentError naming
    the file and the line that is wrong (never its text)."""
    where = f"trajectory_file {shown(str(path))}"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ComponentError(f"{where}: byte {exc.start} is not UTF-8 text") from None
    t, z = _samples(text, where)
    try:
        return sampled_trajectory(t, z)
    except TrajectoryError as exc:  # only the count is left to refuse: no file text in it
        raise ComponentError(f"{where}: {exc}") from None


def _samples(text: str, where: str) -> tuple[list[float], list[float]]:
    """The (times, positions) of a trajectory file's text, each row checked as it is read:
    two finite numbers, times from 0 on and increasing, at most MAX_SAMPLES."""
    t: list[float] = []
    z: list[float] = []
    header = False
    rows = csv.reader(io.StringIO(text, newline=""))
    isfinite = math.isfinite
    try:
        for row in rows:
            try:
                time, position = float(row[0]), float(row[1])
            except (ValueError, IndexError):
                if not "".join(row).strip() or row[0].lstrip().startswith("#"):
                    continue
                if not (t or header):
                    header = True  # the first row that is not a comment may name the columns
                    continue
                raise ComponentError(f"{where} line {rows.line_num}: {EXPECTED_ROW}") from None
            if not (
                (time > t[-1] if t else time == 0.0)
                and isfinite(time)
                and isfinite(position)
                and len(t) < MAX_SAMPLES
            ):
                problem = _sample_problem(time, position, t)
                raise ComponentError(f"{where} line {rows.line_num}: {problem}")
            t.append(time)
            z.append(position)
    except csv.Error:
        raise ComponentError(f"{where} line {rows.line_num}: {EXPECTED_ROW}") from None
    return t, z


def _sample_problem(time: float, position: float, before: list[float]) -> str:
    """What is wrong with a sample (time, position) after the times `before`."""
    if len(before) >= MAX_SAMPLES:
        return f"more than {MAX_SAMPLES} samples, expected at most {MAX_SAMPLES}"
    if not (math.isfinite(time) and math.isfinite(position)):
        return "expected finite numbers (time s, position m)"
    if not before:
        return "expected the first sample at time 0 s"
    return "expected a time after the previous sample's"


def checked_trajectory(name: str, resources: str | None, p: Parameters) -> SampledTrajectory:
    """The trajectory of a trajectory_file parameter, checked against the drive (stroke,
    force limit, start): ComponentError naming the file and the first violating time."""
    path = resolve(name, resources)
    trajectory = _load(path)
    try:
        check_trajectory(trajectory, p)
    except TrajectoryError as exc:
        raise ComponentError(f"trajectory_file {shown(str(path))}: {exc}") from None
    return trajectory

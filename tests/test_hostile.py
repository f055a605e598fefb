"""Hostile input: files and values crafted to slip past a check (a spline that overflows,
numbers the reader cannot parse, names of megabytes, files that are no trajectory, a lock
file planted by another user) are refused in one line, before any step, or made harmless."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
from fmi_host import ROOT
from test_bounds import (
    DRIVE,
    SECRET,
    STATUS_ERROR,
    cli,
    exit_initialisation,
    refused_in_one_line,
)

from pncw_cosim.master.scenario import MAX_EXPECTED, MAX_MESSAGE, MAX_NAME_SHOWN, ScenarioError
from pncw_cosim.params import default_parameters
from pncw_cosim.physics.trajectory import TrajectoryError, check_trajectory, sampled_trajectory

ACTIVE = ROOT / "scenarios" / "active.toml"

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


# --- SSP archives with values the reader cannot parse ---------------------------------------


@pytest.fixture(scope="module")
def archive(tmp_path_factory, fmu_dir) -> Path:
    """The active scenario exported by the command line."""
    out = tmp_path_factory.mktemp("ssp") / "rig.ssp"
    command = [sys.executable, "-m", "pncw_cosim.cli", "export-ssp", str(ACTIVE)]
    command += ["--out", str(out), "--fmu-dir", str(fmu_dir)]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return out


def _rewritten(archive: Path, target: Path, member: str, edit: Callable[[bytes], bytes]) -> Path:
    """A copy of the archive with one member's bytes edited."""
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(target, "w") as out:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == member:  # stored: a long repeated value is no zip bomb
                out.writestr(info, edit(data), compress_type=zipfile.ZIP_STORED)
            else:
                out.writestr(info, data)
    return target


def _fmu_edited(member: str, edit: Callable[[bytes], bytes]) -> Callable[[bytes], bytes]:
    """An edit of an FMU's bytes that edits one member inside it."""

    def in_fmu(data: bytes) -> bytes:
        out = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(data)) as source, zipfile.ZipFile(out, "w") as target:
            for info in source.infolist():
                inner = source.read(info)
                target.writestr(info, edit(inner) if info.filename == member else inner)
        return out.getvalue()

    return in_fmu


def _replaced(old: str, new: str) -> Callable[[bytes], bytes]:
    def edit(data: bytes) -> bytes:
        assert old.encode() in data
        return data.replace(old.encode(), new.encode(), 1)

    return edit


REAL = '<ssv:Real value="0.5" unit="m/s" />'
UNPARSABLE = {
    "Integer --5": ("resources/drive.ssv", _replaced(REAL, '<ssv:Integer value="--5"/>')),
    "Integer ²": ("resources/drive.ssv", _replaced(REAL, '<ssv:Integer value="²"/>')),
    "Integer of 5000 digits": (
        "resources/drive.ssv",
        _replaced(REAL, f'<ssv:Integer value="{"7" * 5000}"/>'),
    ),
    "Integer of 3 MB": (
        "resources/drive.ssv",
        _replaced(REAL, f'<ssv:Integer value="{"7" * 3 * 2**20}"/>'),
    ),
    "startTime zero": ("SystemStructure.ssd", _replaced('startTime="0.0"', 'startTime="zero"')),
    "a malformed modelDescription.xml": (
        "resources/LinearMotor.fmu",
        _fmu_edited("modelDescription.xml", lambda data: data[: len(data) // 2]),
    ),
}
NAMED = {
    "Integer --5": ("ssv:Integer/@value", "'--5'"),
    "Integer ²": ("ssv:Integer/@value", "'²'"),
    "Integer of 5000 digits": ("ssv:Integer/@value", "'777"),
    "Integer of 3 MB": ("ssv:Integer/@value", "..."),
    "startTime zero": ("ssd:DefaultExperiment/@startTime", "'zero'"),
    "a malformed modelDescription.xml": ("[@name='drive']/@source", "readable modelDescription"),
}


@pytest.mark.parametrize("kind", UNPARSABLE)
def test_a_value_the_ssp_reader_cannot_parse_is_refused_in_one_line(archive, tmp_path, kind):
    member, edit = UNPARSABLE[kind]
    edited = _rewritten(archive, tmp_path / "edited.ssp", member, edit)
    done = cli(tmp_path, "run", str(edited), "--out", "out")
    line = refused_in_one_line(done, str(edited), *NAMED[kind])
    assert "Traceback" not in done.stderr and SECRET not in line


# --- names of megabytes ---------------------------------------------------------------------

HUGE = "n" * 2**20  # a name of 1 MiB
PREFIX = "pncw-cosim: error: "


def _one_bounded_line(done: subprocess.CompletedProcess) -> str:
    """The one line a refused command printed: exit 2, at most MAX_MESSAGE characters."""
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert len(lines[0]) <= len(PREFIX) + MAX_MESSAGE, len(lines[0])
    return lines[0]


HUGE_IN_SSP = {
    "a connector in a connection": (
        "SystemStructure.ssd",
        'endConnector="u" />',
        f'endConnector="{HUGE * 3}" />',
    ),
    "an unknown SSD element": (
        "SystemStructure.ssd",
        "<ssd:System ",
        f"<ssd:{HUGE}/><ssd:System ",
    ),
    "a metric role": ("SystemStructure.ssd", 'role="pressure"', f'role="{HUGE * 3}"'),
    "a record variable": (
        "SystemStructure.ssd",
        'Record variable="plant.z"',
        f'Record variable="plant.{HUGE * 3}"',
    ),
    "an .ssv parameter name": ("resources/drive.ssv", 'name="v_max"', f'name="{HUGE * 3}"'),
}


@pytest.mark.parametrize("kind", HUGE_IN_SSP)
def test_a_huge_name_in_an_ssp_gives_a_bounded_line(archive, tmp_path, kind):
    member, old, new = HUGE_IN_SSP[kind]
    edited = _rewritten(archive, tmp_path / "edited.ssp", member, _replaced(old, new))
    line = _one_bounded_line(cli(tmp_path, "run", str(edited), "--out", "out"))
    assert str(edited) in line


def test_a_huge_scenario_key_gives_a_bounded_line(tmp_path, fmu_dir):
    scenario = tmp_path / "huge.toml"
    scenario.write_text(f"{'k' * 900_000} = 1\n" + ACTIVE.read_text())
    done = cli(tmp_path, "run", str(scenario), "--out", "out", "--fmu-dir", str(fmu_dir))
    line = _one_bounded_line(done)
    assert str(scenario) in line and "kkk ... kkk" in line


def test_a_huge_study_axis_name_gives_a_bounded_line(tmp_path, fmu_dir):
    study = tmp_path / "huge.toml"
    axis = f'[[axes]]\nname = "{"a" * 900_000}"\nsets = ["valve.k_v"]\nvalues = [1, 2]\n'
    chart = '[chart]\nkind = "histogram"\nmetric = "peak_kPa"\nx = "other"\n'
    study.write_text(f'scenario = "{ACTIVE}"\n{axis}{chart}')
    done = cli(tmp_path, "sweep", str(study), "--out", "out", "--fmu-dir", str(fmu_dir))
    line = _one_bounded_line(done)
    assert str(study) in line and "chart.x" in line


def test_a_scenario_error_is_bounded_however_long_its_parts():
    error = ScenarioError("p" * 10**6, "k" * 10**6, "v" * 10**6, "e" * 10**6)
    message = str(error)
    assert len(message) <= MAX_MESSAGE and "\n" not in message
    assert message.startswith("ppp") and "key 'kkk" in message and "expected eee" in message


# --- export-ssp embeds trajectory files only ------------------------------------------------


def _export(tmp_path: Path, fmu_dir: Path, trajectory: Path, umask: int = 0o022):
    command = [sys.executable, "-m", "pncw_cosim.cli", "export-ssp", "cnc_cycle"]
    command += [f"--set=drive.trajectory_file={trajectory}", "--out", "out.ssp"]
    command += ["--fmu-dir", str(fmu_dir)]
    return subprocess.run(
        command,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        check=False,
        preexec_fn=lambda: os.umask(umask),
    )


def test_export_ssp_refuses_to_embed_a_file_that_is_no_trajectory(tmp_path, fmu_dir):
    shadow = tmp_path / "shadow"
    shadow.write_text(f"root:{SECRET}:19000:0:99999:7:::\n")
    shadow.chmod(0o600)
    done = _export(tmp_path, fmu_dir, shadow)
    line = refused_in_one_line(done, f"trajectory_file {shadow}", "trajectory files only")
    assert SECRET not in done.stdout + done.stderr and "expected" in line
    assert not (tmp_path / "out.ssp").exists()


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_export_ssp_embeds_a_trajectory_under_the_user_s_umask(tmp_path, fmu_dir, umask, mode):
    trajectory = tmp_path / "mine.csv"
    trajectory.write_bytes((ROOT / "scenarios" / "cnc_cycle.csv").read_bytes())
    done = _export(tmp_path, fmu_dir, trajectory, umask)
    assert done.returncode == 0, done.stderr
    archive = tmp_path / "out.ssp"
    assert archive.stat().st_mode & 0o777 == mode
    with zipfile.ZipFile(archive) as ssp, ssp.open("resources/drive.fmu") as fmu:
        embedded = zipfile.ZipFile(io.BytesIO(fmu.read())).read("resources/mine.csv")
    assert embedded == trajectory.read_bytes()


# --- the native runtime's start-up lock in a shared temporary folder ------------------------

PLANT = """
import fcntl, os, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from fmpy import extract
from fmi_host import load
fmu, folder, kind, target = Path(sys.argv[2]), sys.argv[3], sys.argv[4], Path(sys.argv[5])
extract(fmu, folder)
name = Path(os.environ["TMPDIR"]) / f"pncw-cosim-python-{os.getpid()}.lock"
if kind == "a dangling link":
    name.symlink_to(target)
else:  # another user's file, held locked by them
    name.write_text("")
    os.chown(name, int(sys.argv[6]), int(sys.argv[6]))
    held = open(name)
    fcntl.flock(held, fcntl.LOCK_EX)
inst = load(fmu, "probe", folder=folder)
inst.fmu.freeInstance()
print(name)
"""
OTHER_USER = 12345


@pytest.mark.skipif(os.geteuid() != 0, reason="planting another user's file needs root")
@pytest.mark.parametrize("kind", ["a dangling link", "another user's locked file"])
def test_a_planted_lock_file_neither_blocks_nor_creates_a_file(tmp_path, fmus, kind):
    """The runtime's lock file is named after the process in TMPDIR, where anyone may plant
    the name first: the FMU still instantiates at once (the subprocess's timeout bounds it),
    nothing is created where a link points and the planted name is left alone."""
    temporary, target = tmp_path / "tmp", tmp_path / "created-through-the-link"
    temporary.mkdir()
    command = [sys.executable, "-c", PLANT, str(ROOT / "tests"), str(fmus["Trajectory"])]
    command += [str(tmp_path / "fmu"), kind, str(target), str(OTHER_USER)]
    env = {**os.environ, "TMPDIR": str(temporary)}
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    planted = Path(done.stdout.strip().splitlines()[-1])
    assert not target.exists()
    assert (
        planted.is_symlink() if kind == "a dangling link" else planted.stat().st_uid == OTHER_USER
    )
    assert [p.name for p in temporary.iterdir()] == [planted.name]  # its own lock: removed


def test_the_docs_state_the_message_bounds():
    text = (ROOT / "docs" / "cosim.md").read_text()
    assert f"the key to {MAX_NAME_SHOWN}" in text and f"expected to {MAX_EXPECTED}," in text
    assert f"the whole message to {MAX_MESSAGE}:" in text

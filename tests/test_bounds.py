"""Bounded input: scenario, study and trajectory files that are no regular file, too large, too
deeply nested, not UTF-8, or lead out of an FMU's resources are refused at once in one line
that names the file and never quotes it. Every case that could block, or grow without bound
should the check regress, runs in a subprocess under a memory limit and a timeout: a
regression fails the test instead of exhausting the machine."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from fmi_host import ROOT

from pncw_cosim.components.trajectory_file import MAX_BYTES, MAX_SAMPLES
from pncw_cosim.master.scenario import (
    MAX_TOML_BYTES,
    MAX_TOML_NESTING,
    ScenarioError,
    read_toml,
)

MEMORY = 1 << 30  # bytes of address space per probe: a drilling-cycle run needs under 0.5 GiB
TIMEOUT = 120  # s per probe (a refusal takes a few seconds, mostly imports)
SECRET = "SECRET-on-line-two-0123456789"
STATUS_OK, STATUS_ERROR = 0, 3
LINE = "expected two or more comma-separated numbers (time s, position m)"


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def bounded(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        command,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        preexec_fn=_limited,
        cwd=cwd,
        check=False,
    )


def cli(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return bounded([sys.executable, "-m", "pncw_cosim.cli", *args], tmp_path)


def refused_in_one_line(done: subprocess.CompletedProcess, *needles: str) -> str:
    """The one line a refused command printed, checked for exit code 2 and the needles."""
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr[-2000:]
    assert len(lines[0]) < 600
    for needle in needles:
        assert needle in lines[0]
    return lines[0]


# --- scenario and study files ---------------------------------------------------------------

NOT_REGULAR = "not a regular file"
DEEP = f"nested deeper than {MAX_TOML_NESTING} levels"


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _folder(path: Path) -> Path:
    path.mkdir()
    return path


def _written(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


SCENARIO = (ROOT / "scenarios" / "active.toml").read_bytes()
BAD_TOML = {  # name -> (the file, made in a folder; what the message says)
    "/dev/zero": (lambda d: Path("/dev/zero"), NOT_REGULAR),
    "a FIFO": (lambda d: _fifo(d / "fifo.toml"), NOT_REGULAR),
    "a folder": (lambda d: _folder(d / "folder.toml"), NOT_REGULAR),
    "1 MiB + 1": (
        lambda d: _written(d / "big.toml", SCENARIO.ljust(MAX_TOML_BYTES + 1, b"#")),
        f"{MAX_TOML_BYTES + 1} bytes: expected at most {MAX_TOML_BYTES} bytes",
    ),
    "nested arrays": (lambda d: _written(d / "arr.toml", b"a = " + b"[" * 10**5), DEEP),
    "nested inline tables": (lambda d: _written(d / "tab.toml", b"a = " + b"{b = " * 10**5), DEEP),
    "a dotted key": (lambda d: _written(d / "key.toml", b"a" + b".a" * 10**5 + b" = 1"), DEEP),
    "latin-1": (
        lambda d: _written(d / "latin1.toml", "description = 'café'\n".encode("latin-1")),
        "byte 18 is not UTF-8",
    ),
    "UTF-16": (
        lambda d: _written(d / "utf16.toml", "description = 'x'\n".encode("utf-16")),
        "byte 0 is not UTF-8",
    ),
    "binary": (lambda d: _written(d / "binary.toml", bytes(range(256)) * 4), "byte 128"),
}


@pytest.mark.parametrize("kind", BAD_TOML)
def test_a_bad_scenario_file_is_refused_at_once(tmp_path, fmu_dir, kind):
    make, expected = BAD_TOML[kind]
    path = make(tmp_path)
    done = cli(tmp_path, "run", str(path), "--fmu-dir", str(fmu_dir), "--out", "out")
    refused_in_one_line(done, str(path), expected)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["/dev/zero", "a FIFO", "nested arrays", "latin-1"])
def test_a_bad_study_file_is_refused_at_once(tmp_path, fmu_dir, kind):
    make, expected = BAD_TOML[kind]
    path = make(tmp_path)
    done = cli(tmp_path, "sweep", str(path), "--fmu-dir", str(fmu_dir), "--out", "out")
    refused_in_one_line(done, str(path), expected)


STUDY = 'scenario = "{}"\n[[axes]]\nname = "V"\nsets = ["plant.V_t"]\nvalues = [0.01]\n'


@pytest.mark.parametrize("kind", ["/dev/zero", "a FIFO", "a folder"])
def test_a_study_naming_a_scenario_that_is_no_regular_file_is_refused(tmp_path, fmu_dir, kind):
    scenario = BAD_TOML[kind][0](tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(scenario))
    done = cli(tmp_path, "sweep", str(study), "--fmu-dir", str(fmu_dir), "--out", "out")
    refused_in_one_line(done, str(study), "scenario")


def test_the_bounds_themselves_are_allowed(tmp_path):
    exactly = _written(tmp_path / "exactly.toml", SCENARIO.ljust(MAX_TOML_BYTES, b"#"))
    assert read_toml(exactly)["instances"]
    deep = MAX_TOML_NESTING
    nested = _written(tmp_path / "nested.toml", b"a = " + b"[" * deep + b"]" * deep)
    assert read_toml(nested)["a"]
    key = _written(tmp_path / "key.toml", b".".join([b"a"] * deep) + b" = 1")
    assert read_toml(key)["a"]
    text = b'd = "' + b"[" * 100 + b'"  # ' + b"{" * 100 + b"\ne = '''" + b"[" * 100 + b"'''\n"
    assert read_toml(_written(tmp_path / "strings.toml", text))["d"] == "[" * 100
    with pytest.raises(ScenarioError, match=DEEP):
        read_toml(
            _written(tmp_path / "deeper.toml", b"a = " + b"[" * (deep + 1) + b"]" * (deep + 1))
        )
    with pytest.raises(ScenarioError, match=DEEP):
        read_toml(_written(tmp_path / "deeper_key.toml", b".".join([b"a"] * (deep + 1)) + b" = 1"))
    bom = _written(tmp_path / "bom.toml", "description = 'é'\n".encode("utf-8-sig"))
    assert read_toml(bom) == {"description": "é"}


# --- trajectory files through the CLI -------------------------------------------------------

DRIVE = """stop_time = 0.01
order = ["drive"]
[instances.drive]
fmu = "LinearMotor"
parameters = {{ reference = 2, trajectory_file = "{}" }}
"""


@pytest.fixture(scope="module")
def too_many(tmp_path_factory) -> Path:
    """A feasible trajectory of MAX_SAMPLES + 1 samples (a hold at z_top every 2 ms)."""
    path = tmp_path_factory.mktemp("too_many") / "too_many.csv"
    path.write_text("".join(f"{k * 0.002!r},0.19\n" for k in range(MAX_SAMPLES + 1)))
    return path


def _trajectory(tmp_path: Path, kind: str, too_many: Path) -> tuple[str, str]:
    """(trajectory_file value, what the refusal says) of a bad trajectory file."""
    secret = tmp_path / "secret.csv"
    if kind == "secret beside":
        secret.write_text(f"t,z\n{SECRET},0.19\n")
        return "secret.csv", f"{secret} line 2: {LINE}"
    if kind == "secret absolute":
        secret.write_text(f"0,0.19\n{SECRET}\n")
        return str(secret), f"{secret} line 2: {LINE}"
    if kind == "secret number":
        secret.write_text(f"0,0.19\n0.1,{SECRET}\n")
        return str(secret), f"{secret} line 2: {LINE}"
    if kind == "a 10 MB value":
        secret.write_text(f"0,0.19\n0.1,{'9' * 10**7}{SECRET}\n")
        return str(secret), f"{secret} line 2: {LINE}"
    if kind == "a FIFO":
        return str(_fifo(tmp_path / "fifo.csv")), NOT_REGULAR
    if kind == "a FIFO beside":
        fifo = _fifo(tmp_path / "fifo.csv")
        return "fifo.csv", f"{fifo}: {NOT_REGULAR}"
    if kind == "a long name":
        return "x" * 10**5, "trajectory_file /"
    if kind == "/dev/zero":
        return "/dev/zero", NOT_REGULAR
    if kind == "200 MB":
        big = tmp_path / "big.csv"
        with big.open("wb") as handle:
            handle.truncate(200 * 2**20)  # sparse: nothing written
        return str(big), f"{200 * 2**20} bytes: expected at most {MAX_BYTES} bytes"
    assert kind == "10^6 + 1 samples"
    return str(too_many), f"line {MAX_SAMPLES + 1}: more than {MAX_SAMPLES} samples"


TRAJECTORIES = [
    "secret beside",
    "secret absolute",
    "secret number",
    "a 10 MB value",
    "a FIFO",
    "a FIFO beside",
    "a long name",
    "/dev/zero",
    "200 MB",
    "10^6 + 1 samples",
]


@pytest.mark.parametrize("kind", TRAJECTORIES)
def test_a_bad_trajectory_file_is_refused_through_the_cli(tmp_path, fmu_dir, too_many, kind):
    name, expected = _trajectory(tmp_path, kind, too_many)
    scenario = tmp_path / "drive.toml"
    scenario.write_text(DRIVE.format(name))
    done = cli(tmp_path, "run", str(scenario), "--fmu-dir", str(fmu_dir), "--out", "out")
    refused_in_one_line(done, expected)
    assert SECRET not in done.stderr + done.stdout


def test_a_long_hold_in_two_samples_runs(tmp_path, fmu_dir):
    (tmp_path / "hold.csv").write_text("0,0.19\n100000,0.19\n")  # 10^5 s in two samples
    scenario = tmp_path / "drive.toml"
    scenario.write_text(DRIVE.format("hold.csv"))
    done = cli(tmp_path, "run", str(scenario), "--fmu-dir", str(fmu_dir), "--out", "out")
    assert done.returncode == 0, done.stderr[-2000:]


# --- trajectory files through the FMU -------------------------------------------------------

PROBE = """
import json, sys
from pathlib import Path
from fmpy import extract
from fmpy.fmi1 import FMICallException
sys.path.insert(0, sys.argv[1])
from fmi_host import load
fmu, folder, name = Path(sys.argv[2]), sys.argv[3], sys.argv[4]
extract(fmu, folder)
inst = load(fmu, "probe", folder=folder)
inst.fmu.setupExperiment(startTime=0.0)
inst.fmu.setString([inst.vr["trajectory_file"]], [name])
inst.fmu.enterInitializationMode()
try:
    inst.fmu.exitInitializationMode()
    status = 0
except FMICallException as exc:
    status = exc.status
print(json.dumps({"status": status, "messages": inst.messages()}))
"""


def exit_initialisation(tmp_path: Path, fmu: Path, name: str) -> tuple[int, str]:
    """(status of fmi2ExitInitializationMode, the FMU's log) with trajectory_file = name,
    the FMU extracted to tmp_path/fmu, in a bounded subprocess."""
    folder = tmp_path / "fmu"
    command = [sys.executable, "-c", PROBE, str(ROOT / "tests"), str(fmu), str(folder), name]
    done = bounded(command, tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert SECRET not in done.stdout + done.stderr
    return report["status"], "\n".join(report["messages"])


def _outside(tmp_path: Path) -> Path:
    """A readable file beside the FMU's folder: tmp_path/etc/passwd."""
    (tmp_path / "etc").mkdir()
    (tmp_path / "etc" / "passwd").write_text(f"t,z\n{SECRET}\n")
    return tmp_path / "etc" / "passwd"


LEADS_OUT = "leads out of the FMU's resources folder"


def test_a_name_may_not_leave_the_fmu_s_resources(tmp_path, fmus):
    _outside(tmp_path)  # resources = tmp_path/fmu/resources: ../../etc/passwd is this file
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], "../../etc/passwd")
    assert status == STATUS_ERROR and LEADS_OUT in log and "'../../etc/passwd'" in log


def test_a_link_in_the_resources_may_not_lead_out(tmp_path, fmus):
    outside = _outside(tmp_path)
    (tmp_path / "fmu" / "resources").mkdir(parents=True)
    (tmp_path / "fmu" / "resources" / "link.csv").symlink_to(outside)
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], "link.csv")
    assert status == STATUS_ERROR and LEADS_OUT in log


@pytest.mark.parametrize("kind", ["secret absolute", "a FIFO", "10^6 + 1 samples"])
def test_a_bad_trajectory_file_is_refused_by_the_fmu(tmp_path, fmus, too_many, kind):
    name, expected = _trajectory(tmp_path, kind, too_many)
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], name)
    assert status == STATUS_ERROR and expected in log


def test_a_link_to_a_fifo_is_refused(tmp_path, fmus):
    link = tmp_path / "link.csv"
    link.symlink_to(_fifo(tmp_path / "fifo"))
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], str(link))
    assert status == STATUS_ERROR and f"{tmp_path / 'fifo'}: {NOT_REGULAR}" in log


def test_the_fmu_checks_a_long_hold_in_two_samples(tmp_path, fmus):
    (tmp_path / "hold.csv").write_text("0,0.19\n100000,0.19\n")
    status, log = exit_initialisation(tmp_path, fmus["Trajectory"], str(tmp_path / "hold.csv"))
    assert status == STATUS_OK, log


def test_the_docs_state_the_bounds():
    cosim, fmus = ((ROOT / "docs" / name).read_text() for name in ("cosim.md", "fmus.md"))
    assert MAX_TOML_BYTES == 2**20 and "at most 1 MiB" in cosim
    assert f"nested at\n  most {MAX_TOML_NESTING} deep" in cosim
    assert MAX_BYTES == 64 * 2**20 and "At most 64 MiB" in fmus and "at most 64 MiB" in cosim
    assert MAX_SAMPLES == 10**6 and "10⁶ samples" in fmus and "10⁶ samples" in cosim

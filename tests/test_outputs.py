"""Nothing of the user's is lost when a command writes its results: every command checks
where it writes before it works, never writes onto what this tool did not write, and a
complete result is replaced only whole, by a complete one, whatever instant a process dies
at; without matplotlib every command runs and says once that it skips its figures."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fmi_host import ROOT

from pncw_cosim.cli import main
from pncw_cosim.master import STOP, Interrupted, outputs, run_scenario
from pncw_cosim.master.outputs import MARKER, RUN_NAMES, OutputError, check_output_folder
from pncw_cosim.master.results import write_results

ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
CLI = [sys.executable, "-m", "pncw_cosim.cli"]


def tree(folder: Path) -> dict[str, str]:
    """Every file's and folder's relative path -> its content's hash ("dir" for folders)."""
    return {
        str(p.relative_to(folder)): "dir"
        if p.is_dir()
        else hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
    }


def user_tree(folder: Path) -> Path:
    (folder / "sub").mkdir(parents=True)
    (folder / "notes.txt").write_text("the user's notes\n")
    (folder / "sub" / "data.bin").write_bytes(os.urandom(256))
    return folder


# --- 1. never onto what this tool did not write ------------------------------------------

COMMANDS = {
    "run": ["run", "conventional", "--no-plots"],
    "paper": ["paper", "--no-plots"],
    "sweep": ["sweep", "conventional_sizing", "--no-plots"],
    "reference-sweep": ["reference-sweep", "--velocities", "0.5", "--no-plots"],
}


def _refused(capsys, args: list[str], needle: str) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.mark.parametrize("command", COMMANDS)
def test_a_folder_of_user_files_and_its_parent_are_left_byte_identical(
    command, tmp_path, capsys, monkeypatch
):
    user = user_tree(tmp_path / "mydata")
    fmu_dir = tmp_path / "no-fmus"
    extra = [] if command == "reference-sweep" else ["--fmu-dir", str(fmu_dir)]
    before = tree(tmp_path)
    for out in (user, tmp_path, user / "sub"):
        _refused(capsys, [*COMMANDS[command], "--out", str(out), *extra], str(out))
    monkeypatch.chdir(user / "sub")
    for out, what in ((".", "the working folder"), ("..", "a parent of the working folder")):
        _refused(capsys, [*COMMANDS[command], "--out", out, *extra], what)
    _refused(capsys, [*COMMANDS[command], "--out", "/", *extra], "a parent of the working")
    _refused(capsys, [*COMMANDS[command], "--out", str(Path.home()), *extra], "home folder")
    assert tree(tmp_path) == before and not fmu_dir.exists()  # nothing built, nothing run


def test_export_ssp_replaces_only_an_archive_it_wrote(fmu_dir, tmp_path, capsys):
    user = user_tree(tmp_path / "mydata")
    before = tree(tmp_path)
    for out in (user / "notes.txt", user, user / "notes.txt" / "rig.ssp"):
        _refused(capsys, ["export-ssp", "conventional", "--out", str(out)], str(out))
    assert tree(tmp_path) == before
    archive = tmp_path / "rig.ssp"
    for _ in range(2):  # the second replaces the first: it is ours
        assert (
            main(["export-ssp", "conventional", "--out", str(archive), "--fmu-dir", str(fmu_dir)])
            == 0
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mydata", "rig.ssp"]  # no temp


def test_an_archive_that_cannot_be_written_leaves_no_temporary_file(fmu_dir, tmp_path, monkeypatch):
    import zipfile

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(zipfile.ZipFile, "writestr", full)
    from pncw_cosim.master import export_ssp

    with pytest.raises(OutputError, match=r"could not write .*rig\.ssp: No space left"):
        export_ssp("conventional", tmp_path / "rig.ssp", fmu_dir=fmu_dir)
    assert list(tmp_path.iterdir()) == []


def test_a_run_folder_holding_a_user_file_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / MARKER).write_text('{"written_by": "pncw-cosim", "kind": "run"}')
    (out / "results.csv").write_text("time\n0\n")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"holds notes\.txt, which pncw-cosim did not write"):
        check_output_folder(out, "run")
    (out / "notes.txt").unlink()
    check_output_folder(out, "run")
    with pytest.raises(OutputError, match="a run folder of pncw-cosim"):
        check_output_folder(out, "paper")  # a run folder is no paper folder


def test_a_study_folder_of_an_older_version_resumes(tmp_path):
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "cases.parquet").write_bytes(b"PAR1")
    check_output_folder(tmp_path / "study", "sweep")  # no marker: its table says what it is


# --- 3. every command checks where it writes, before it works ----------------------------

ALL_COMMANDS = {
    **COMMANDS,
    "export-ssp": ["export-ssp", "conventional"],
    "build": ["build", "CylinderTank"],
}


@pytest.mark.parametrize("command", ALL_COMMANDS)
def test_a_place_below_a_file_is_refused_before_any_work(command, tmp_path, capsys):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "out"
    _refused(capsys, [*ALL_COMMANDS[command], "--out", str(out)], "is a file, expected a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def _read_only(folder: Path, command: list[str]) -> subprocess.CompletedProcess:
    """The command run with folder mounted read-only (a private mount namespace: a real
    read-only file system, which root cannot write either)."""
    script = 'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" && exec "$@"'
    return subprocess.run(
        ["unshare", "-m", "sh", "-c", script, str(folder), *CLI, *command],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )


def _can_mount_read_only(tmp_path: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = tmp_path / "probe"
    probe.mkdir()
    proc = subprocess.run(
        [
            "unshare",
            "-m",
            "sh",
            "-c",
            'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0"',
            probe,
        ],
        capture_output=True,
    )
    probe.rmdir()
    return proc.returncode == 0


@pytest.mark.parametrize("command", ALL_COMMANDS)
def test_a_read_only_place_is_refused_before_any_work(command, tmp_path):
    if not _can_mount_read_only(tmp_path):
        pytest.skip("no private mount namespace here")
    locked = tmp_path / "locked"
    locked.mkdir()
    fmu_dir = tmp_path / "no-fmus"
    out = locked / ("rig.ssp" if command == "export-ssp" else "out")
    extra = [] if command in ("reference-sweep", "build") else ["--fmu-dir", str(fmu_dir)]
    proc = _read_only(locked, [*ALL_COMMANDS[command], "--out", str(out), *extra])
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--out {out}: " in lines[0] and "not writable" in lines[0]
    assert "Read-only file system" in lines[0] and not proc.stdout
    assert not fmu_dir.exists() and list(locked.iterdir()) == []


# --- 2. a complete result is replaced only by a complete one -----------------------------

FAKE = """
import os, signal, sys
from pathlib import Path
from types import SimpleNamespace
import numpy as np
from pncw_cosim.master import outputs
from pncw_cosim.master.results import mark_superseded, write_results
from pncw_cosim.master.runner import RunResult

out, label, rows, kill_at, exchange, scenario_file = sys.argv[1:]
rows, kill_at = int(rows), int(kill_at)
scenario = SimpleNamespace(
    path=Path(scenario_file), instances={}, coupling="jacobi", base_step=1e-3, order=[],
    connections=[], stop_time=None, motion={}, record=[], segments=[], description="",
)
t = np.arange(rows) * 1e-3
result = RunResult(scenario, t, {"plant.P_b": 3.2e5 + t}, {"plant.P_b": "Pa"}, {"plant": {}})
if exchange == "0":
    outputs._renameat2 = None  # the fallback of systems without the exchange
count = 0
def hook(operation):
    global count
    count += 1
    if count == kill_at:
        os.kill(os.getpid(), signal.SIGKILL)
outputs.HOOK = hook
if label == "mark":
    mark_superseded(Path(out))
else:
    write_results(result, Path(out), plots=False, overrides={"label": label})
"""


def _fake_write(out: Path, label: str, rows: int, kill_at: int = 0, exchange: bool = True):
    args = [out, label, rows, kill_at, int(exchange), ROOT / "scenarios" / "conventional.toml"]
    command = [sys.executable, "-c", FAKE, *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, env=ENV, timeout=60)


def _whole(folder: Path) -> str:
    """The label of the complete run the folder holds whole (assertion error otherwise)."""
    names = {p.name for p in folder.iterdir()}
    assert names == {MARKER, "results.csv", "units.json", "parameters.json", "summary.json"}
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] is True
    rows = (folder / "results.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == pytest.approx(summary["stop_time_s"])
    assert json.loads((folder / MARKER).read_text())["kind"] == "run"
    return summary["overrides"]["label"]


def _leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_a_kill_after_any_file_operation_leaves_the_old_or_the_new_result_whole(tmp_path, exchange):
    out = tmp_path / "run"
    assert _fake_write(out, "old", 500).returncode == 0
    killed_at = []
    for n in range(1, 40):
        proc = _fake_write(out, "new", 800, kill_at=n, exchange=exchange)
        if proc.returncode == 0:
            break  # the write has fewer operations than n: all were tried
        assert proc.returncode == -signal.SIGKILL, proc.stderr
        killed_at.append(n)
        if out.exists():
            label = _whole(out)
        else:  # only between the fallback's two renames: the old one waits beside
            assert not exchange
            (old,) = [p for p in tmp_path.iterdir() if p.name.endswith("-old")]
            label = _whole(old)
        outputs.recover(out)  # what the next write into out does first
        assert _whole(out) == label and _leftovers(out) == []
        if label == "new":  # back to the old result for the next instant
            shutil.rmtree(out)
            assert _fake_write(out, "old", 500).returncode == 0
    assert len(killed_at) >= 6 and _whole(out) == "new"


def test_a_kill_while_an_old_run_is_marked_superseded_leaves_it_whole(tmp_path):
    out = tmp_path / "run"
    assert _fake_write(out, "old", 500).returncode == 0
    for n in (1, 2):  # after writing the temporary file, after moving it onto summary.json
        assert _fake_write(out, "mark", 0, kill_at=n).returncode == -signal.SIGKILL
        check_output_folder(out, "run")  # a killed mark's temporary file is no user file
        outputs.recover(out)
        assert _whole(out) == "old"  # and nothing else is left in it
    assert "a newer run" in json.loads((out / "summary.json").read_text())["superseded"]


def _complete_and_incomplete(tmp_path):
    from types import SimpleNamespace

    import numpy as np

    from pncw_cosim.master.runner import RunResult

    scenario = SimpleNamespace(
        path=ROOT / "scenarios" / "conventional.toml",
        instances={},
        coupling="jacobi",
        base_step=1e-3,
        order=[],
        connections=[],
        stop_time=None,
        motion={},
        record=[],
    )

    def result(rows: int, complete: bool):
        t = np.arange(rows) * 1e-3
        res = RunResult(scenario, t, {"a.x": t}, {"a.x": "1"}, {}, complete=complete)
        return res

    return result


def test_an_incomplete_run_goes_beside_a_complete_one_or_nowhere(tmp_path):
    make = _complete_and_incomplete(tmp_path)
    out = tmp_path / "run"
    assert write_results(make(50, True), out, plots=False, overrides={"label": "old"}) == out
    before = tree(out)
    assert write_results(make(1, False), out, plots=False, reason="interrupted") is None
    beside = write_results(make(20, False), out, plots=False, reason="interrupted")
    assert beside.parent == tmp_path and beside.name.startswith("run.incomplete-")
    assert json.loads((beside / "summary.json").read_text())["complete"] is False
    assert tree(out) == before and _whole(out) == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", beside.name]


def test_a_full_disk_names_the_file_and_leaves_the_old_result(tmp_path, monkeypatch):
    make = _complete_and_incomplete(tmp_path)
    out = tmp_path / "run"
    write_results(make(50, True), out, plots=False, overrides={"label": "old"})
    before = tree(out)

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("pncw_cosim.master.results.write_signals", full)
    with pytest.raises(OutputError, match=r"could not write .*run/results\.csv: No space left"):
        write_results(make(60, True), out, plots=False)
    monkeypatch.setattr("pncw_cosim.master.outputs.os.replace", full)
    from pncw_cosim.master.results import mark_superseded

    with pytest.raises(OutputError, match=r"could not write .*run/summary\.json"):
        mark_superseded(out)
    assert tree(out) == before and _leftovers(out) == []


# --- real runs stopped at several instants ------------------------------------------------

SLOW = ["--set", "motion.v_max=0.01"]  # the active rig, about 40 s of simulated time


@pytest.fixture
def complete_run(fmu_dir, tmp_path):
    out = tmp_path / "run"
    run_scenario("conventional", out=out, fmu_dir=fmu_dir, plots=True)
    assert {p.name for p in out.iterdir()} <= RUN_NAMES  # the names a run writes are known
    assert {"pressure.png", MARKER} <= {p.name for p in out.iterdir()}
    return out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_a_rerun_stopped_at_any_instant_never_takes_the_complete_run_s_place(
    complete_run, fmu_dir, signum
):
    out = complete_run
    results = (out / "results.csv").read_bytes()
    for delay in (0.0, 0.3, "running"):
        command = ["run", "active", "--out", str(out), "--fmu-dir", str(fmu_dir), *SLOW]
        proc = subprocess.Popen([*CLI, *command], stderr=subprocess.PIPE, text=True, env=ENV)
        if delay == "running":
            assert proc.stderr.readline().startswith("t = ")
        else:
            time.sleep(delay)
        proc.send_signal(signum)
        err = proc.stderr.read()
        proc.wait(timeout=120)
        assert (out / "results.csv").read_bytes() == results, err  # the old one, whole
        summary = json.loads((out / "summary.json").read_text())
        assert summary["complete"] is True and summary["stop_time_s"] < 3.0
        beside = [p for p in out.parent.iterdir() if p.name.startswith("run.incomplete-")]
        if signum != signal.SIGKILL and delay == "running":
            assert proc.returncode == 128 + signum and len(beside) == 1
            assert f"{beside[0]}/" in err and "keeps the complete earlier run" in err
            assert "superseded" not in summary  # a stopped rerun leaves it current
            assert json.loads((beside[0] / "summary.json").read_text())["complete"] is False
            shutil.rmtree(beside[0])
        elif signum == signal.SIGKILL and delay == "running":
            assert "superseded" in summary and not beside
    outputs.recover(out)
    assert _leftovers(out) == [] and (out / "results.csv").read_bytes() == results


# --- paper: resume, and a complete paper.json replaced only by a complete one -------------


def _paper_scenarios(folder: Path, velocities: str) -> Path:
    folder.mkdir()
    shutil.copy(ROOT / "scenarios" / "conventional.toml", folder)
    (folder / "paper.toml").write_text(f'methods = ["conventional"]\nvelocities = [{velocities}]\n')
    return folder


def test_paper_keeps_complete_runs_and_its_complete_table(fmu_dir, tmp_path):
    from pncw_cosim.studies.paper import run_paper

    scenarios = _paper_scenarios(tmp_path / "scenarios", "0.4, 0.5")
    out, said = tmp_path / "paper", []
    run_paper(out, scenarios, fmu_dir, progress=said.append, plots=False)
    paper = (out / "paper.json").read_bytes()
    csv = out / "runs" / "conventional_v0.4" / "results.csv"
    stat = csv.stat()
    said.clear()
    leftover = out / ".paper.json.99999999.tmp"  # of a killed paper: a pid that is gone
    leftover.write_text("{")
    check_output_folder(out, "paper")  # no user file
    rows = run_paper(out, scenarios, fmu_dir, progress=said.append, plots=False)
    assert not leftover.exists()
    assert sum("kept the complete run" in s for s in said) == 2 and len(rows) == 2
    assert (out / "paper.json").read_bytes() == paper and csv.stat().st_ino == stat.st_ino
    # another scenario text: the runs are not the same; interrupted in its second run
    text = (scenarios / "conventional.toml").read_text()
    (scenarios / "conventional.toml").write_text(text + "\n# changed\n")

    def stop_in_the_second(text: str) -> None:
        said.append(text)
        if text.startswith("[2/2]"):
            STOP.signal = signal.SIGINT

    try:
        with pytest.raises(Interrupted) as info:
            run_paper(out, scenarios, fmu_dir, progress=stop_in_the_second, plots=False)
    finally:
        STOP.signal = None
    assert info.value.paper_written == out / "paper.incomplete.json"
    assert (out / "paper.json").read_bytes() == paper  # untouched, not marked superseded
    partial = json.loads((out / "paper.incomplete.json").read_text())
    assert partial["complete"] is False and partial["runs"] == "1 of 2"
    said.clear()
    run_paper(out, scenarios, fmu_dir, progress=said.append, plots=False)
    assert sum("kept the complete run" in s for s in said) == 1  # v = 0.4 from the last try
    assert json.loads((out / "paper.json").read_text())["complete"] is True
    assert not (out / "paper.incomplete.json").exists()


def test_a_killed_paper_leaves_its_table_marked_superseded(fmu_dir, tmp_path):
    scenarios = _paper_scenarios(tmp_path / "scenarios", "0.5")
    out = tmp_path / "paper"
    args = ["paper", "--out", str(out), "--scenarios", str(scenarios), "--fmu-dir", str(fmu_dir)]
    assert main([*args, "--no-plots"]) == 0
    (scenarios / "conventional.toml").write_text(
        (scenarios / "conventional.toml").read_text() + "\n# changed\n"
    )
    script = (
        "import os, signal, sys\n"
        "from pncw_cosim.master import outputs\n"
        "from pncw_cosim.cli import main\n"
        "def hook(op):\n"
        "    if op == 'mkdir staging':\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "outputs.HOOK = hook\n"
        "main(sys.argv[1:])\n"
    )
    proc = subprocess.run([sys.executable, "-c", script, *args], env=ENV, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    document = json.loads((out / "paper.json").read_text())
    assert document["complete"] and "a newer run into this folder started" in document["superseded"]


# --- 4. a plain install (no matplotlib) runs every command --------------------------------

NO_MATPLOTLIB = (
    "import sys\n"
    "class NoMatplotlib:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name.partition('.')[0] == 'matplotlib':\n"
    "            raise ImportError('No module named ' + repr(name))\n"
    "sys.meta_path.insert(0, NoMatplotlib())\n"
    "from pncw_cosim.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)
SKIPPED = "figures skipped: pip install 'pncw-cosim[plot]'"


def _without_matplotlib(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-c", NO_MATPLOTLIB, *args]
    return subprocess.run(command, capture_output=True, text=True, env=ENV, timeout=300)


def test_without_matplotlib_run_and_paper_skip_figures_in_one_line(fmu_dir, tmp_path):
    run = _without_matplotlib(
        "run", "conventional", "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir)
    )
    assert run.returncode == 0, run.stderr
    lines = run.stderr.splitlines()
    assert lines[0] == SKIPPED and run.stderr.count("figures skipped") == 1
    assert {p.name for p in (tmp_path / "r").iterdir()} == RUN_NAMES - {
        "pressure.png",
        "motion.png",
        "motor_force.png",
    }
    scenarios = _paper_scenarios(tmp_path / "scenarios", "0.5")
    paper = _without_matplotlib(
        "paper",
        "--out",
        str(tmp_path / "p"),
        "--scenarios",
        str(scenarios),
        "--fmu-dir",
        str(fmu_dir),
    )
    assert paper.returncode == 0, paper.stderr
    assert paper.stderr.splitlines()[0] == SKIPPED and paper.stderr.count("figures skipped") == 1
    assert json.loads((tmp_path / "p" / "paper.json").read_text())["complete"]
    assert not list((tmp_path / "p").glob("*.png"))
    ref = _without_matplotlib(
        "reference-sweep", "--velocities", "0.5", "--out", str(tmp_path / "ref")
    )
    assert ref.returncode == 0 and ref.stderr.splitlines()[0] == SKIPPED, ref.stderr
    assert (tmp_path / "ref" / "reference_sweep.json").exists()


FULL_DISK = (
    FAKE.split("if exchange ==")[0]
    + """
from pncw_cosim.master.outputs import OutputError
old = RunResult(scenario, t[:500], {"plant.P_b": t[:500]}, {"plant.P_b": "Pa"}, {"plant": {}})
write_results(old, Path(out), plots=False, overrides={"label": "old"})
try:
    write_results(result, Path(out), plots=False, overrides={"label": "new"})
except OutputError as exc:
    print(exc)
import json
summary = json.loads((Path(out) / "summary.json").read_text())
print(summary["overrides"]["label"], sorted(p.name for p in Path(out).parent.iterdir()))
"""
)


def test_a_full_disk_names_the_file_it_could_not_write(tmp_path):
    """On a real full file system (a 256 kB tmpfs in a private mount namespace)."""
    if not _can_mount_read_only(tmp_path):
        pytest.skip("no private mount namespace here")
    disk = tmp_path / "disk"
    disk.mkdir()
    script = 'mount -t tmpfs -o size=256k tmpfs "$0" && exec "$@"'
    args = [disk / "run", "new", 40000, 0, 1, ROOT / "scenarios" / "conventional.toml"]
    command = [sys.executable, "-c", FULL_DISK, *map(str, args)]
    proc = subprocess.run(
        ["unshare", "-m", "sh", "-c", script, str(disk), *command],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    error, kept = proc.stdout.strip().splitlines()
    assert error == f"could not write {disk / 'run' / 'results.csv'}: No space left on device"
    assert kept == "old ['run']"  # the older result, and no temporary folder


def test_paper_refuses_a_run_folder_holding_a_user_file_before_any_run(tmp_path, capsys):
    scenarios = _paper_scenarios(tmp_path / "scenarios", "0.5")
    run = tmp_path / "paper" / "runs" / "conventional_v0.5"
    user_tree(run)
    outputs.write_marker(tmp_path / "paper", "paper")  # an earlier paper's folder
    fmu_dir = tmp_path / "no-fmus"
    before = tree(tmp_path)
    args = ["paper", "--out", str(tmp_path / "paper"), "--scenarios", str(scenarios)]
    _refused(capsys, [*args, "--fmu-dir", str(fmu_dir)], f"--out {run}: ")
    assert tree(tmp_path) == before and not fmu_dir.exists()


def test_a_symbolic_link_as_a_run_folder_is_refused(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(OutputError, match="is a symbolic link"):
        check_output_folder(tmp_path / "link", "run")

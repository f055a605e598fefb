"""Nothing lost on interruption: a run stopped by SIGINT or SIGTERM writes what it computed,
marked incomplete, with the metrics of every stroke that finished, and leaves no temporary
folder; the CLI prints one line and exits 130 / 143. So do paper and sweep (the table of the
cases that finished), whenever the signals come, to the process or to its whole group, and
no process of the command's group is left."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from fmi_host import ROOT

from pncw_cosim.master import STOP, Interrupted, run_scenario

SCENARIO = ROOT / "scenarios" / "active.toml"
SLOW = {"motion.v_max": 0.01}  # 18 s strokes: about 40 s of simulated time


def _leftovers(out: Path, pid_marker: str = "") -> list[Path]:
    staging = list(out.parent.glob(f".{out.name}.*"))
    runs = [p for p in Path(tempfile.gettempdir()).glob("pncw-run-*") if pid_marker in p.name]
    return staging + runs


def test_a_run_stopped_at_a_macro_step_keeps_what_it_computed(fmu_dir, tmp_path):
    out = tmp_path / "run"

    def progress(text: str) -> None:
        if text.startswith("t = ") and float(text.split()[2]) > 22.0:
            STOP.signal = signal.SIGINT  # what the CLI's handler does, and nothing more

    try:
        with pytest.raises(Interrupted) as info:
            run_scenario(SCENARIO, out=out, fmu_dir=fmu_dir, overrides=SLOW, progress=progress)
    finally:
        STOP.signal = None
    err = info.value
    assert 22.0 < err.time < 40.0 and "interrupted by SIGINT" in str(err)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "interrupted by SIGINT" in summary["reason"]
    assert list(summary["strokes"]) == ["down"]  # the down stroke had finished, the up not
    assert summary["overrides"] == SLOW
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[0]) == pytest.approx(err.time)
    assert not _leftovers(out, f"pncw-run-{os.getpid()}-")  # this process's, not others'


def _slow_cli_run(out: Path, fmu_dir: Path) -> subprocess.Popen:
    """`pncw-cosim run` of the slow active scenario, returned once its loop is running (its
    first progress line has come)."""
    args = [
        "pncw-cosim",
        "run",
        str(SCENARIO),
        "--out",
        str(out),
        "--fmu-dir",
        str(fmu_dir),
        "--set",
        "motion.v_max=0.01",
        "--no-plots",
    ]
    proc = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    assert first.startswith("t = "), first
    return proc


@pytest.mark.skipif(shutil.which("pncw-cosim") is None, reason="console script not installed")
@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_the_cli_stops_on_a_signal_with_one_line(fmu_dir, tmp_path, signum, code):
    out = tmp_path / "run"
    proc = _slow_cli_run(out, fmu_dir)
    proc.send_signal(signum)
    time.sleep(0.05)
    proc.send_signal(signum)  # a second one changes nothing
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == code
    lines = [ln for ln in rest.splitlines() if not ln.startswith("t = ")]
    assert len(lines) == 1 and "interrupted by SIG" in lines[0] and str(out) in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    assert not _leftovers(out, f"pncw-run-{proc.pid}-")


@pytest.mark.skipif(shutil.which("pncw-cosim") is None, reason="console script not installed")
def test_a_killed_rerun_leaves_the_older_run_whole_and_not_looking_current(fmu_dir, tmp_path):
    out = tmp_path / "run"
    run_scenario(ROOT / "scenarios" / "conventional.toml", out=out, fmu_dir=fmu_dir, plots=False)
    assert "superseded" not in json.loads((out / "summary.json").read_text())
    proc = _slow_cli_run(out, fmu_dir)
    proc.kill()  # SIGKILL: nothing can be written any more
    proc.wait(timeout=60)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and "a newer run into this folder started" in summary["superseded"]
    assert (out / "results.csv").stat().st_size > 0  # the older results are whole


# --- every way a terminal interrupts: each command, SIGINT and SIGTERM, to the process alone
# and to its whole process group (as Ctrl-C does), in each phase; the child runs in its own
# session so that its group is signalled and then listed

SIGNALS = [(signal.SIGINT, True), (signal.SIGTERM, False)]  # (signal, to the whole group)
#: the progress lines of run, paper and sweep
PROGRESS = re.compile(
    r"t = |cases \[|\[\d+/\d+\] |      done in |building |warning: |\d+ cases to ru"
)
#: what the command prints when it has finished (before a late signal's line)
CLOSING = ("results written to", "cases run (", "paper.json, report.md")
#: a study of the conventional rig: tank volume by pipe diameter, N cases
STUDY = """
description = "a grid over the tank and its pipe"
scenario = "{scenario}"
[overrides]
"plant.tank_model" = 1
[[axes]]
name = "V_t"
unit = "m3"
sets = ["plant.V_t"]
values = [0.01, 0.04, 0.16]
[[axes]]
name = "d"
unit = "m"
sets = ["plant.A_t"]
as = "diameter"
start = 0.004
stop = 0.006
count = {count}
"""


def _start(*args: str, driver: str | None = None) -> subprocess.Popen:
    """`python -m pncw_cosim ARGS` (or a driver script around it) in a new session."""
    command = ["-c", driver] if driver else ["-m", "pncw_cosim"]
    return subprocess.Popen(
        [sys.executable, *command, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for(proc: subprocess.Popen, prefix: str) -> None:
    """Read stderr up to a line that starts with prefix."""
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if line.startswith(prefix):
            return
    pytest.fail(f"no line {prefix!r} before the end: {''.join(seen)[-2000:]}")


def _caught(pid: int, signum: int) -> bool:
    """Whether the process has a handler for signum (the SigCgt mask of /proc/PID/status)."""
    status = Path(f"/proc/{pid}/status").read_text()
    mask = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:")).split()[1], 16)
    return bool(mask >> (signum - 1) & 1)


def _send(proc: subprocess.Popen, signum: int, group: bool) -> None:
    with contextlib.suppress(ProcessLookupError):
        (os.killpg if group else os.kill)(proc.pid, signum)


def _storm(proc: subprocess.Popen, signum: int, group: bool) -> tuple[int, str]:
    """Send the signal, then again every 0.1 s until the process has exited (a second, a
    third... Ctrl-C, and ones while it shuts down); its exit code and the rest of stderr."""
    rest: list[str] = []
    reader = threading.Thread(target=lambda: rest.extend(proc.stderr), daemon=True)
    reader.start()
    deadline = time.monotonic() + 180
    while proc.poll() is None and time.monotonic() < deadline:
        _send(proc, signum, group)
        time.sleep(0.1)
    code = proc.wait(timeout=10)
    reader.join(timeout=10)
    return code, "".join(rest)


def _group_members(pgid: int) -> list[str]:
    """The processes (not zombies) of the process group pgid: /proc/*/stat's pgrp field."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            state, _, pgrp = stat.read_text().rsplit(")", 1)[1].split()[:3]
            if int(pgrp) == pgid and state != "Z":
                members.append(stat.parent.name)
    return members


def _assert_nothing_left(proc: subprocess.Popen) -> None:
    """No process of the command's group is left (within 15 s of its exit)."""
    deadline = time.monotonic() + 15
    while _group_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = []
    for pid in _group_members(proc.pid):
        with contextlib.suppress(OSError):
            left.append(Path(f"/proc/{pid}/cmdline").read_bytes()[:200])
    assert not left


def _lines(stderr: str) -> list[str]:
    """The lines of stderr that are not progress."""
    return [ln for ln in stderr.splitlines() if ln.strip() and not PROGRESS.match(ln)]


def _one_line(rest: str, signum: int) -> str:
    """The command's only line on stderr besides progress: its interruption, no traceback."""
    assert "Traceback" not in rest, rest[-3000:]
    lines = _lines(rest)
    assert len(lines) == 1, rest[-3000:]
    assert lines[0].startswith(f"pncw-cosim: interrupted by {signal.Signals(signum).name}")
    return lines[0]


def _table(out: Path) -> dict:
    from pncw_cosim.sweep.table import ResultTable

    return ResultTable(out).rows


def _paper_scenarios(tmp_path: Path, methods: list[str], velocities: list[float]) -> Path:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for method in methods:
        shutil.copy(ROOT / "scenarios" / f"{method}.toml", folder)
    (folder / "paper.toml").write_text(f"methods = {methods}\nvelocities = {velocities}\n")
    return folder


def _study(tmp_path: Path, cases: int) -> Path:
    path = tmp_path / "study.toml"
    scenario = ROOT / "scenarios" / "conventional.toml"
    path.write_text(STUDY.format(scenario=scenario, count=cases // 3))
    return path


def _commands(tmp_path: Path, fmu_dir: Path) -> dict[str, list[str]]:
    """Each long-running command, slow enough to be interrupted while it steps."""
    paper = ["--scenarios", str(_paper_scenarios(tmp_path, ["active"], [0.01]))]
    return {
        "run": ["run", str(SCENARIO), "--set", "motion.v_max=0.01"],
        "paper": ["paper", *paper],
        "sweep": ["sweep", str(_study(tmp_path, 24)), "--workers", "2"],
    }


@pytest.mark.parametrize("command", ["run", "paper", "sweep"])
@pytest.mark.parametrize("signum,group", SIGNALS)
def test_a_signal_while_the_program_starts_ends_it_with_one_line(
    fmu_dir, tmp_path, command, signum, group
):
    out = tmp_path / "out"
    args = [*_commands(tmp_path, fmu_dir)[command], "--out", str(out), "--fmu-dir", str(fmu_dir)]
    proc = _start(*args, "--no-plots")
    deadline = time.monotonic() + 30
    while not _caught(proc.pid, signal.SIGTERM):  # the entry's handlers are in place
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.001)
    code, rest = _storm(proc, signum, group)  # while the command line is still imported
    assert code == 128 + signum, rest[-3000:]
    _one_line(rest, signum)
    _assert_nothing_left(proc)


@pytest.mark.parametrize("command", ["run", "paper", "sweep"])
@pytest.mark.parametrize("signum,group", [*SIGNALS, (signal.SIGINT, False), (signal.SIGTERM, True)])
def test_signals_while_stepping_keep_what_finished(fmu_dir, tmp_path, command, signum, group):
    out = tmp_path / "out"
    args = [*_commands(tmp_path, fmu_dir)[command], "--out", str(out), "--fmu-dir", str(fmu_dir)]
    proc = _start(*args, "--no-plots")
    _wait_for(proc, "cases [" if command == "sweep" else "t = ")
    code, rest = _storm(proc, signum, group)
    assert code == 128 + signum, rest[-3000:]
    line = _one_line(rest, signum)
    assert str(out) in line
    if command == "sweep":
        rows = _table(out)
        assert 1 <= len(rows) < 24, line
        assert all(r["status"] == "done" for r in rows.values()), rows
        assert f"{len(rows)} of 24 cases finished" in line and "the same command goes on" in line
    else:
        run = out if command == "run" else out / "runs" / "active_v0.01"
        assert json.loads((run / "summary.json").read_text())["complete"] is False
    if command == "paper":
        assert json.loads((out / "paper.json").read_text())["complete"] is False
    _assert_nothing_left(proc)


@pytest.mark.parametrize("signum,group", SIGNALS)
def test_signals_while_the_fmus_are_built_stop_the_run_before_it_starts(tmp_path, signum, group):
    out, fmus = tmp_path / "out", tmp_path / "fmus"  # an empty FMU folder: all are built
    proc = _start("run", str(SCENARIO), "--out", str(out), "--fmu-dir", str(fmus), "--no-plots")
    _wait_for(proc, "building ")
    code, rest = _storm(proc, signum, group)  # to the group: the build's compilers too
    assert code == 128 + signum, rest[-3000:]
    _one_line(rest, signum)
    assert not out.exists()  # nothing was computed, nothing written
    _assert_nothing_left(proc)


#: the command line with a signal sent by the process to itself (or its group) from the
#: progress line that ends the work (its stepping loop, or its last case or run): the signal
#: comes while the results are written, at no race with the end of the process
LATE_SIGNAL = """
import os, signal, sys
import pncw_cosim.cli as cli
shown, progress = [], cli._Progress.__call__
def hooked(self, text):
    progress(self, text)
    shown.append(text)
    if sum({marker!r} in t for t in shown) == {count}:
        (os.killpg if {group} else os.kill)(0 if {group} else os.getpid(), {signum})
cli._Progress.__call__ = hooked
from pncw_cosim.__main__ import main
sys.exit(main())
"""


@pytest.mark.parametrize("command", ["run", "paper", "sweep"])
@pytest.mark.parametrize("signum,group", SIGNALS)
def test_a_signal_after_the_work_keeps_it_complete_and_says_so(
    fmu_dir, tmp_path, command, signum, group
):
    out = tmp_path / "out"
    args, marker, count = {
        "run": (["run", str(ROOT / "scenarios" / "conventional.toml")], "(100 %)", 1),
        "paper": (
            ["paper", "--scenarios", str(_paper_scenarios(tmp_path, ["conventional"], [0.5, 0.3]))],
            "done in",
            2,
        ),
        "sweep": (["sweep", str(_study(tmp_path, 6)), "--workers", "2"], "(100 %)", 1),
    }[command]
    driver = LATE_SIGNAL.format(marker=marker, count=count, group=group, signum=int(signum))
    fmus = ["--fmu-dir", str(fmu_dir)]
    proc = _start(*args, "--out", str(out), *fmus, "--no-plots", driver=driver)
    _, rest = proc.communicate(timeout=180)
    assert proc.returncode == 128 + signum, rest[-3000:]
    lines = _lines(rest)
    assert "Traceback" not in rest and len(lines) == 2, rest
    assert any(closing in lines[0] for closing in CLOSING), rest
    name = signal.Signals(signum).name
    assert lines[-1] == (
        f"pncw-cosim: interrupted by {name} after the work had finished: "
        f"the results in {out}/ are complete"
    )
    if command == "sweep":
        rows = _table(out)
        assert len(rows) == 6 and all(r["status"] == "done" for r in rows.values())
    else:
        summary = out / ("summary.json" if command == "run" else "paper.json")
        assert json.loads(summary.read_text())["complete"] is True
    _assert_nothing_left(proc)


def test_main_called_from_python_gives_the_caller_its_handlers_back(tmp_path):
    from pncw_cosim.cli import main

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert {s: signal.getsignal(s) for s in before} == before
    assert STOP.signal is None

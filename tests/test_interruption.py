"""Nothing lost on interruption: a run stopped by SIGINT or SIGTERM writes what it computed,
marked incomplete, with the metrics of every stroke that finished, and leaves no temporary
folder; the CLI prints one line and exits 130 / 143."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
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

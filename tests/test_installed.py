"""pncw-cosim installed like any package, outside the checkout: the shipped scenarios are
found by name and the FMUs are built into a per-user cache folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from fmi_host import ROOT


def _run(command, **kw):
    return subprocess.run(command, capture_output=True, text=True, timeout=900, **kw)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh virtual environment outside the checkout with the project's wheel installed."""
    folder = tmp_path_factory.mktemp("installed")
    wheels = folder / "wheels"
    proc = _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)]
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    venv = folder / "venv"
    assert _run([sys.executable, "-m", "venv", str(venv)]).returncode == 0
    wheel = next(wheels.glob("pncw_cosim-*.whl"))
    proc = _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)])
    if proc.returncode != 0:
        pytest.skip(f"cannot install the wheel's dependencies here: {proc.stderr[-500:]}")
    return venv, folder


def test_the_installed_package_runs_a_shipped_scenario_by_name(installed):
    venv, folder = installed
    work = folder / "elsewhere"
    work.mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(folder / "cache")}
    env.pop("PYTHONPATH", None)
    exe = str(venv / "bin" / "pncw-cosim")
    proc = _run([exe, "run", "conventional", "--out", "run", "--no-plots"], cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert summary["complete"] and set(summary["strokes"]) == {"down", "up"}
    caches = list((folder / "cache" / "pncw-cosim").glob("fmus-*"))
    assert len(caches) == 1 and (caches[0] / "CylinderTank.fmu").exists()
    assert not (work / "fmus").exists()  # nothing dropped into the working folder
    proc = _run([exe, "paper", "--out", "paper", "--no-plots"], cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((work / "paper" / "paper.json").read_text())["complete"]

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
    # without the checkout on PYTHONPATH: its pncw_cosim.egg-info (left by the wheel's build)
    # would make pip take the wheel for installed already
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    command = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)]
    proc = _run(command, env=env)
    if proc.returncode != 0:
        pytest.skip(f"cannot install the wheel's dependencies here: {proc.stderr[-500:]}")
    return venv, folder


def _elsewhere(installed, name: str):
    """A working folder outside the checkout and the installed command's runner there."""
    venv, folder = installed
    work = folder / name
    work.mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(folder / "cache")}
    env.pop("PYTHONPATH", None)

    def pncw(*args):
        return _run([str(venv / "bin" / "pncw-cosim"), *args], cwd=work, env=env)

    return work, pncw


def _summary(pncw, work, scenario: str) -> dict:
    """Run a shipped scenario by name with the installed command; its summary.json."""
    proc = pncw("run", scenario, "--out", scenario, "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads((work / scenario / "summary.json").read_text())


def test_the_installed_package_runs_a_shipped_scenario_by_name(installed):
    folder = installed[1]
    work, pncw = _elsewhere(installed, "elsewhere")
    summary = _summary(pncw, work, "conventional")
    assert summary["complete"] and set(summary["strokes"]) == {"down", "up"}
    caches = list((folder / "cache" / "pncw-cosim").glob("fmus-*"))
    assert len(caches) == 1 and (caches[0] / "CylinderTank.fmu").exists()
    assert not (work / "fmus").exists()  # nothing dropped into the working folder
    proc = pncw("paper", "--out", "paper", "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((work / "paper" / "paper.json").read_text())["complete"]


def test_the_installed_package_carries_the_trajectory_and_the_studies(installed):
    venv = installed[0]
    work, pncw = _elsewhere(installed, "cycle")
    summary = _summary(pncw, work, "cnc_cycle")
    assert list(summary["strokes"]) == ["rapid down", "feed", "dwell", "rapid up", "settle"]
    shipped = list(venv.glob("lib/python*/site-packages/pncw_cosim/scenarios/studies/*.toml"))
    assert {p.name for p in shipped} == {
        p.name for p in (ROOT / "scenarios" / "studies").glob("*.toml")
    }

"""The benchmark's null FMUs: valid FMI 2.0 binaries that do nothing, in both importers.

The benchmark reads a master's own overhead off them (benchmarks/null_fmus.py); that figure
means something only if the same master runs them through the same scenario.
"""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from fmi_host import ROOT

from pncw_cosim.components import COMPONENTS
from pncw_cosim.master import run_scenario
from pncw_cosim.master.osp import osp_from_scenario, run_libcosim
from pncw_cosim.metrics import experiment_stop_time
from pncw_cosim.params import default_parameters

sys.path.insert(0, str(ROOT / "benchmarks"))
from null_fmus import build_null_fmus

STOP = experiment_stop_time(default_parameters())  # s: the 0.5 m/s paper motion

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def null_dir(tmp_path_factory, fmu_dir):
    dest = tmp_path_factory.mktemp("null")
    build_null_fmus(fmu_dir, dest, COMPONENTS)
    return dest


def test_our_master_runs_the_active_rig_on_null_fmus(null_dir):
    run = run_scenario(ROOT / "scenarios" / "active.toml", fmu_dir=null_dir, build=False)
    assert run.complete and run.timing["macro_steps"] == round(STOP / 1e-3)
    assert all(np.all(column == 0.0) for column in run.columns.values())  # zeros, every step


def test_libcosim_runs_the_active_rig_on_null_fmus(null_dir, tmp_path):
    pytest.importorskip("libcosimpy.CosimExecution")
    osp_from_scenario(ROOT / "scenarios" / "active.toml", null_dir, tmp_path)
    _, samples = run_libcosim(tmp_path, STOP, "plant", "P_b")
    assert len(samples) == round(STOP / 1e-3) and not np.any(samples)

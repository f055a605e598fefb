"""The co-simulation master: scenario validation, accuracy, failures, the console script."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from fmi_host import ROOT

import pncw_cosim
from pncw_cosim.master import RunError, ScenarioError, load_scenario, run_scenario
from pncw_cosim.params import default_parameters
from pncw_cosim.studies.reference import simulate

SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def runs(fmu_dir):
    return {
        m: run_scenario(SCENARIOS / f"{m}.toml", fmu_dir=fmu_dir)
        for m in ("conventional", "active")
    }


@pytest.mark.parametrize("method", ["conventional", "active"])
def test_cosimulation_matches_the_monolithic_reference_within_1_kpa(runs, method):
    run, ref = runs[method], simulate(default_parameters(), method)
    assert run.complete and run.t[-1] == pytest.approx(ref.t[-1])
    np.testing.assert_array_equal(run.t, np.arange(len(run.t)) * 1e-3)  # integer step grid
    assert np.max(np.abs(run["plant.P_b"] - ref["P_b"])) < 1e3


def test_paper_figures_from_the_cosimulation(runs):
    conv, act = runs["conventional"].metrics, runs["active"].metrics
    assert conv["down"]["pressure_rise_kPa"] == pytest.approx(60.0, rel=0.10)
    assert conv["up"]["pressure_drop_kPa"] == pytest.approx(40.0, rel=0.10)
    for stroke in act.values():
        assert max(stroke["pressure_rise_kPa"], stroke["pressure_drop_kPa"]) <= 15.0
        assert stroke["force_variation_N"] <= 64.8
    assert act["down"]["air_vented_NL"] > 0.1 and act["up"]["air_supplied_NL"] > 0.1


def test_run_scenario_is_exported_by_the_package():
    assert pncw_cosim.run_scenario is run_scenario


def test_results_written_to_the_output_folder(fmu_dir, tmp_path):
    run_scenario(
        SCENARIOS / "conventional.toml",
        fmu_dir=fmu_dir,
        out=tmp_path,
        overrides={"motion.v_max": 0.3},
    )
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["time", "plant.z", "plant.z_dot", "plant.P_b"]
    units = json.loads((tmp_path / "units.json").read_text())
    assert units["plant.P_b"] == "Pa" and units["time"] == "s"
    params = json.loads((tmp_path / "parameters.json").read_text())
    assert params["drive"]["v_max"] == {"value": 0.3, "unit": "m/s"}
    assert params["plant"]["A_t"]["unit"] == "m2"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] and 15 < summary["strokes"]["down"]["pressure_rise_kPa"] < 25
    for png in ("pressure.png", "motion.png", "motor_force.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def edited(tmp_path, name, old, new):
    text = (SCENARIOS / name).read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


BAD = [
    ("connections[0]", '"plant.P_b -> valve.P_b"', '"plunt.P_b -> valve.P_b"', "plunt"),
    ("connections[0]", '"plant.P_b -> valve.P_b"', '"plant.P_x -> valve.P_b"', "P_x"),
    ("connections[0]", '"plant.P_b -> valve.P_b"', '"plant.z -> valve.P_b"', "units"),
    ("connections[0]", '"plant.P_b -> valve.P_b"', '"valve.P_b -> plant.P_b"', "output"),
    ("instances.ctrl.step", "step = 0.01", "step = 0.0105", "multiple of base_step"),
    ("instances.ctrl.fmu", 'fmu = "FuzzySMC"', 'fmu = "FuzzySMX"', "pncw-cosim build"),
    (
        "instances.valve.parameters.k_vv",
        '[instances.valve]\nfmu = "ServoValve"',
        '[instances.valve]\nfmu = "ServoValve"\nparameters = { k_vv = 1.0 }',
        "a parameter of",
    ),
    (
        "instances.valve.colour",
        '[instances.valve]\nfmu = "ServoValve"',
        '[instances.valve]\nfmu = "ServoValve"\ncolour = "red"',
        "one of the keys",
    ),
    ("couplings", 'coupling = "gauss-seidel"', 'couplings = "gauss-seidel"', "one of the keys"),
    ("coupling", 'coupling = "gauss-seidel"', 'coupling = "newton"', "jacobi"),
    ("order", '"valve", "ctrl", "drive", "plant"', '"valve", "drive", "plant"', "each instance"),
    ("motion.speed", "v_max = 0.5", "speed = 0.5", "v_max"),
]


@pytest.mark.parametrize("key,old,new,needle", BAD)
def test_scenario_errors_name_the_file_key_and_value(fmu_dir, tmp_path, key, old, new, needle):
    path = edited(tmp_path, "active.toml", old, new)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, fmu_dir=fmu_dir)
    message = str(info.value)
    assert str(path) in message and f"key '{key}'" in message and needle in message


def test_a_failing_fmu_mid_run_ends_with_partial_results(fmu_dir, tmp_path):
    with (
        pytest.raises(RunError) as info,  # a valve 2000 times too large drives P_b below 0
        pytest.warns(UserWarning, match="valve.k_v = 0.005 m2/V is 2.14e"),
    ):
        run_scenario(
            SCENARIOS / "active.toml", fmu_dir=fmu_dir, out=tmp_path, overrides={"valve.k_v": 5e-3}
        )
    err = info.value
    assert err.instance == "plant" and 0.5 < err.time < 1.0
    # the plant refuses the valve's 1.5 kg/s, beyond what its input admits (1 kg/s)
    assert "input 'mdot_v'" in str(err) and "was refused" in str(err)
    assert f"t = {err.time:.6g} s" in str(err)
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) - 1 == len(err.result.t) and float(lines[-1].split(",")[0]) == err.time
    assert not json.loads((tmp_path / "summary.json").read_text())["complete"]


def test_console_script_runs_the_active_scenario_end_to_end(tmp_path):
    exe = shutil.which("pncw-cosim")
    if exe is None:
        pytest.skip("console script not installed")
    proc = subprocess.run(
        [exe, "run", str(SCENARIOS / "active.toml"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "down: rise" in proc.stdout
    assert (tmp_path / "results.csv").exists() and (tmp_path / "pressure.png").exists()
    bad = subprocess.run(
        [
            exe,
            "run",
            str(SCENARIOS / "active.toml"),
            "--out",
            str(tmp_path),
            "--set",
            "valve.k_v=5e-3",
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1 and "instance 'plant'" in bad.stderr
    lines = [line for line in bad.stderr.splitlines() if not line.startswith("t = ")]
    warning, reason = lines  # a one-line reason, after the warning about k_v
    assert warning.startswith("warning: valve.k_v = 0.005 m2/V is 2.14e+03 times its default")
    assert "(overrides in force: valve.k_v = 0.005 m2/V)" in reason
    assert reason.endswith("keeps the complete earlier run")  # the first run stays in place


def _run_in_process(args):
    scenario, fmu_dir = args
    return float(run_scenario(scenario, fmu_dir=fmu_dir).metrics["down"]["pressure_rise_kPa"])


def test_run_scenario_from_several_processes_at_once(tmp_path):
    jobs = [(SCENARIOS / "conventional.toml", tmp_path / "fmus")] * 2  # both build, locked
    spawn = multiprocessing.get_context("spawn")  # fresh interpreters, as separate users'
    with ProcessPoolExecutor(max_workers=2, mp_context=spawn) as pool:
        rises = list(pool.map(_run_in_process, jobs))
    assert rises[0] == rises[1] == pytest.approx(60.0, rel=0.10)


def test_one_override_syntax_with_bare_names_where_unambiguous(fmu_dir):
    conventional = SCENARIOS / "conventional.toml"
    bare = run_scenario(conventional, fmu_dir=fmu_dir, overrides={"A_t": 1.5e-5})
    dotted = run_scenario(conventional, fmu_dir=fmu_dir, overrides={"plant.A_t": 1.5e-5})
    np.testing.assert_array_equal(bare["plant.P_b"], dotted["plant.P_b"])
    assert bare.parameters["plant"]["A_t"]["value"] == 1.5e-5
    with pytest.raises(ScenarioError) as info:  # P_d is a parameter of plant and drive
        load_scenario(conventional, fmu_dir=fmu_dir, overrides={"P_d": 3e5})
    assert "plant.P_d" in str(info.value) and "drive.P_d" in str(info.value)
    with pytest.raises(ScenarioError, match="a parameter name that one instance has"):
        load_scenario(conventional, fmu_dir=fmu_dir, overrides={"no_such": 1.0})


@pytest.mark.parametrize("python", ["bogus", "bundled"])
def test_the_fmu_s_interpreter_choice_runs_or_fails_in_one_line(tmp_path, python):
    env = {**os.environ, "PNCW_COSIM_PYTHON": python}
    command = [sys.executable, "-m", "pncw_cosim.cli", "run", "active", "--no-plots"]
    proc = subprocess.run(
        [*command, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    if python == "bundled":  # the master unpacks the interpreter the FMU is told to run
        assert proc.returncode == 0, proc.stderr[-2000:]
        return
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    said = proc.stderr.strip().splitlines()[-1]
    assert "could not be instantiated" in said and "PNCW_COSIM_PYTHON = 'bogus'" in said

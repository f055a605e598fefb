"""The console script: the main job end to end, and clear errors on bad input."""

import json
import shutil
import subprocess

import pytest

EXE = shutil.which("pncw-cosim")
pytestmark = pytest.mark.skipif(EXE is None, reason="console script not installed")


def run(*args):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=300)


def test_reference_sweep_writes_table_results_and_figure(tmp_path):
    proc = run("reference-sweep", "--velocities", "0.3,0.5", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "| conventional | 0.5 | 60.0 | 40.0 |" in proc.stdout
    assert "[2/2]" in proc.stderr  # progress indication
    rows = json.loads((tmp_path / "reference_sweep.json").read_text())
    assert [r["velocity_m_s"] for r in rows] == [0.3, 0.5]
    down = [r["strokes"]["down"]["pressure_rise_kPa"] for r in rows]
    assert down[1] > down[0] and rows[1]["max_pressure_rise_kPa"] >= down[1]
    run_folder = tmp_path / "runs" / "conventional_v0.5"
    header = (run_folder / "results.csv").read_text().splitlines()[0]
    units = json.loads((run_folder / "units.json").read_text())
    assert header.startswith("time,z,z_dot,P_b")
    assert units["time"] == "s" and units["P_b"] == "Pa" and units["z_dot"] == "m/s"
    assert set(units) == set(header.split(","))
    summary = json.loads((run_folder / "summary.json").read_text())
    assert summary["strokes"] == rows[1]["strokes"]  # the run's metrics, the row's strokes
    assert (tmp_path / "conventional_pressure.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--set", "d_rod=0.09"], "parameter 'd_rod' = 0.09 m is invalid"),
        (["--set", "A_t=abc"], "parameter 'A_t' = 'abc' m2 is invalid"),
        (["--set", "Mass=1"], "parameter 'Mass'"),
        (["--velocities", "0.1,x"], "--velocities '0.1,x'"),
    ],
)
def test_bad_input_exits_non_zero_naming_it(args, needle):
    proc = run("reference-sweep", "--no-plots", *args)
    assert proc.returncode == 2
    assert needle in proc.stderr


def test_version_and_a_build_of_an_unknown_fmu():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("pncw-cosim ")
    proc = run("build", "Foo")
    assert proc.returncode == 2
    assert "pncw-cosim build: error: argument NAME: unknown FMU 'Foo'" in proc.stderr


def test_the_errors_are_importable_from_the_package():
    import pncw_cosim
    from pncw_cosim.master.runner import RunError
    from pncw_cosim.master.scenario import ScenarioError

    assert pncw_cosim.RunError is RunError and pncw_cosim.ScenarioError is ScenarioError


@pytest.mark.parametrize(
    "args,needle",
    [
        (["run", "scenarios/nope.toml"], "scenarios/nope.toml: no such scenario file"),
        (["run", "scenarios/active.toml", "--set", "motion.v_max"], "'motion.v_max' is not"),
        (["reference-sweep", "--set", "A_t=inf"], "expected a finite value in (0, inf) m2"),
    ],
)
def test_small_input_mistakes_get_one_clear_line(args, needle, tmp_path):
    proc = (
        run(*args, "--no-plots")
        if args[0] == "reference-sweep"
        else run(*args, "--out", str(tmp_path / "o"))
    )
    assert proc.returncode == 2 and needle in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_an_output_path_that_is_a_file_is_refused_before_the_run(tmp_path):
    target = tmp_path / "taken"
    target.write_text("")
    proc = run("run", "scenarios/active.toml", "--out", str(target))
    assert proc.returncode == 2 and "exists and is a file" in proc.stderr


def test_the_reference_sweep_takes_the_run_s_override_syntax():
    plain = run("reference-sweep", "--velocities", "0.5", "--no-plots", "--set", "A_t=1.5e-5")
    dotted = run(
        "reference-sweep", "--velocities", "0.5", "--no-plots", "--set", "plant.A_t=1.5e-5"
    )
    assert plain.returncode == dotted.returncode == 0, plain.stderr + dotted.stderr
    assert plain.stdout == dotted.stdout and "| conventional | 0.5 | 60.0 |" not in plain.stdout


def test_a_velocity_the_motion_never_reaches_is_warned_about(tmp_path):
    proc = run(
        "run",
        "conventional",
        "--out",
        str(tmp_path / "o"),
        "--no-plots",
        "--set",
        "motion.v_max=1e9",
    )
    assert proc.returncode == 0, proc.stderr
    assert (
        "warning: motion.v_max = 1e+09 m/s is above what the profile reaches: 0.949 m/s"
        in proc.stderr
    )

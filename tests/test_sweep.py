"""Design studies on Dask: cases equal to sequential runs, resumable, failures recorded,
bad studies refused before anything runs."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from fmi_host import ROOT

from pncw_cosim.master import STOP, Interrupted, ScenarioError, run_scenario
from pncw_cosim.sweep import load_study, run_sweep
from pncw_cosim.sweep.cases import run_case
from pncw_cosim.sweep.charts import exceedance
from pncw_cosim.sweep.engine import fmu_bundle
from pncw_cosim.sweep.table import ResultTable

SIX = """
description = "six cases"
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
count = 2
[chart]
kind = "contour"
x = "V_t"
y = "d"
metric = "peak_kPa"
level = 15.0
"""
CONVENTIONAL = ROOT / "scenarios" / "conventional.toml"


def _study(tmp_path, text: str, name: str = "study.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).format(scenario=CONVENTIONAL))
    return path


def _metrics(row: dict) -> dict:
    """The per-stroke metrics of a row ("down.pressure_rise_kPa", ...)."""
    return {k: v for k, v in row.items() if k.partition(".")[0] in ("down", "up")}


def test_a_study_on_two_processes_equals_sequential_runs_and_resumes(tmp_path, fmu_dir):
    study_file, out = _study(tmp_path, SIX), tmp_path / "out"
    finished = []

    def stop_after_first(text: str) -> None:  # Ctrl-C once the first cases have finished
        if text.startswith("cases ["):
            finished.append(text)
            STOP.signal = 2

    try:
        with pytest.raises(Interrupted):
            run_sweep(study_file, out, workers=2, fmu_dir=fmu_dir, progress=stop_after_first)
    finally:
        STOP.signal = None
    kept = ResultTable(out).rows  # a consistent table of what finished
    assert 1 <= len(kept) < 6 and all(r["status"] == "done" for r in kept.values())
    run = run_sweep(study_file, out, workers=2, fmu_dir=fmu_dir)
    assert run.skipped == len(kept) and run.ran == 6 - len(kept) and run.workers == 2
    rows = sorted(run.table.rows.values(), key=lambda r: r["case"])
    assert len(rows) == 6 and {r["worker_pid"] for r in rows} != {None}
    study = load_study(study_file, fmu_dir=fmu_dir)
    for case, row in zip(study.cases, rows, strict=True):
        alone = run_scenario(CONVENTIONAL, fmu_dir=fmu_dir, overrides=case.overrides).metrics
        expected = {
            f"{w}.{k}": v for w, e in alone.items() for k, v in e.items() if k != "window_s"
        }
        assert _metrics(row) == expected  # bit for bit: floats compared with ==
        assert (row["V_t"], row["d"]) == (case.values["V_t"], case.values["d"])
        assert row["plant.A_t"] == case.overrides["plant.A_t"]  # what the axis set
    assert (out / "study.png").is_file() and (out / "cases.csv").is_file()
    again = run_sweep(study_file, out, workers=2, fmu_dir=fmu_dir)
    assert again.ran == 0 and again.skipped == 6


FAILING = """
description = "one case cannot run"
scenario = "{scenario}"
keep_traces = true
[[axes]]
name = "L"
unit = "m"
sets = ["plant.L"]
values = [0.2, 0.15]  # 0.15 m is shorter than z_top = 0.19 m: the plant refuses it
"""


def test_a_failing_case_is_recorded_while_the_others_finish_on_a_given_scheduler(tmp_path, fmu_dir):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        run = run_sweep(
            _study(tmp_path, FAILING), tmp_path / "out", scheduler=address, fmu_dir=fmu_dir
        )
    rows = sorted(run.table.rows.values(), key=lambda r: r["case"])
    assert [r["status"] for r in rows] == ["done", "failed"] and run.failed == 1
    assert "z_top" in rows[1]["error"] and "0.15" in rows[1]["error"]
    assert math.isfinite(rows[0]["peak_kPa"])
    trace = (tmp_path / "out" / "traces" / "case-000000.csv").read_text().splitlines()
    assert trace[0].startswith("time,plant.z") and len(trace) == 2422


def test_an_unknown_parameter_is_refused_before_any_case_runs(tmp_path, fmu_dir):
    bad = _study(tmp_path, SIX.replace('sets = ["plant.V_t"]', 'sets = ["plant.V_tank"]'))
    with pytest.raises(ScenarioError, match=r"plant\.V_tank"):
        run_sweep(bad, tmp_path / "out", fmu_dir=fmu_dir)
    assert not (tmp_path / "out").exists()
    out_of_range = _study(tmp_path, SIX.replace("0.16]", "-0.16]"), "range.toml")
    with pytest.raises(ScenarioError, match=r"plant.V_t in \[0, inf\]"):
        load_study(out_of_range, fmu_dir=fmu_dir)


MONTE_CARLO = """
scenario = "{scenario}"
samples = 500
seed = 7
[[axes]]
name = "friction"
sets = ["plant.F_f1", "plant.F_f2"]
as = "factor"
distribution = "uniform"
low = 0.5
high = 1.5
"""


def test_random_axes_draw_reproducibly_and_set_what_they_say(tmp_path, fmu_dir):
    text = MONTE_CARLO
    study = load_study(_study(tmp_path, text), fmu_dir=fmu_dir)
    again = load_study(_study(tmp_path, text, "again.toml"), fmu_dir=fmu_dir)
    other = load_study(
        _study(tmp_path, text.replace("seed = 7", "seed = 8"), "o.toml"), fmu_dir=fmu_dir
    )
    factors = np.array([c.values["friction"] for c in study.cases])
    assert len(study.cases) == 500 and [c.values for c in again.cases] == [
        c.values for c in study.cases
    ]
    assert [c.values for c in other.cases] != [c.values for c in study.cases]
    assert factors.min() >= 0.5 and factors.max() <= 1.5 and abs(factors.mean() - 1.0) < 0.04
    case = study.cases[0]
    assert case.overrides["plant.F_f1"] == pytest.approx(60.0 * case.values["friction"])
    assert case.overrides["plant.F_f2"] == pytest.approx(-60.0 * case.values["friction"])


def test_a_diameter_axis_sets_the_area(tmp_path, fmu_dir):
    study = load_study(_study(tmp_path, SIX), fmu_dir=fmu_dir)
    for case in study.cases:
        assert case.overrides["plant.A_t"] == math.pi * case.values["d"] ** 2 / 4
        assert case.overrides["plant.tank_model"] == 1


def test_the_reference_engine_cross_checks_a_case(tmp_path, fmu_dir):
    study = load_study(_study(tmp_path, SIX), fmu_dir=fmu_dir)
    fmus, fmu_hash = fmu_bundle(study)
    case = study.cases[0]
    rows = {}
    for engine in ("cosim", "reference"):
        spec = {
            "index": 0,
            "key": engine,
            "values": case.values,
            "overrides": case.overrides,
            "fmu_hash": fmu_hash,
            "scenario": (CONVENTIONAL.name, CONVENTIONAL.read_text()),
            "engine": engine,
        }
        rows[engine] = run_case(spec, fmus)
    assert rows["cosim"]["status"] == rows["reference"]["status"] == "done"
    assert rows["reference"]["peak_kPa"] == pytest.approx(rows["cosim"]["peak_kPa"], abs=1.0)


def test_the_exceedance_interval_is_wilson_s():
    p, low, high = exceedance(np.r_[np.zeros(150), np.full(50, 20.0)], 15.0)
    assert (
        p == 0.25
        and low == pytest.approx(0.1947, abs=1e-3)
        and high == pytest.approx(0.3145, abs=1e-3)
    )


def test_the_command_line_refuses_a_bad_study_with_exit_code_2(tmp_path, fmu_dir):
    import subprocess
    import sys

    bad = _study(tmp_path, SIX.replace('sets = ["plant.V_t"]', 'sets = ["plant.V_tank"]'))
    out = tmp_path / "out"  # not the folder of the study file: that holds files of the user
    command = [sys.executable, "-m", "pncw_cosim.cli", "sweep", str(bad), "--out", str(out)]
    done = subprocess.run([*command, "--fmu-dir", str(fmu_dir)], capture_output=True, text=True)
    assert done.returncode == 2 and "plant.V_tank" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_motion_axis_sets_every_instance_that_has_the_parameter(tmp_path, fmu_dir):
    text = SIX.replace('sets = ["plant.V_t"]', 'sets = ["motion.v_max"]\nas = "factor"')
    text = text.replace("[0.01, 0.04, 0.16]", "[0.2, 1.0]")
    study = load_study(_study(tmp_path, text), fmu_dir=fmu_dir)
    assert [c.overrides["motion.v_max"] for c in study.cases[::2]] == pytest.approx([0.1, 0.5])
    too_fast = _study(tmp_path, text.replace("[0.2, 1.0]", "[-1.0]"), "fast.toml")
    with pytest.raises(ScenarioError, match=r"motion\.v_max in"):
        load_study(too_fast, fmu_dir=fmu_dir)


def test_ctrl_c_on_the_command_line_keeps_the_table_of_what_finished(tmp_path, fmu_dir):
    import signal
    import subprocess
    import sys

    many = _study(tmp_path, SIX.replace("count = 2", "count = 8"))  # 24 cases
    out = tmp_path / "out"
    command = [sys.executable, "-m", "pncw_cosim.cli", "sweep", str(many), "--out", str(out)]
    proc = subprocess.Popen(
        [*command, "--fmu-dir", str(fmu_dir), "--workers", "2", "--no-plots"],
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in proc.stderr:  # the first progress line: some cases have finished
        if line.startswith("cases ["):
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, rest
    assert "the same command goes on" in rest
    rows = ResultTable(out).rows
    assert 1 <= len(rows) < 24 and all(r["status"] == "done" for r in rows.values())

"""`pncw-cosim paper`: the main job, end to end through the console script."""

import json
import shutil
import subprocess

import pytest
from fmi_host import ROOT


def test_paper_command_reproduces_the_paper_s_findings(tmp_path, fmu_dir):
    exe = shutil.which("pncw-cosim")
    if exe is None:
        pytest.skip("console script not installed")
    out = tmp_path / "paper"
    proc = subprocess.run(
        [
            exe,
            "paper",
            "--out",
            str(out),
            "--scenarios",
            str(ROOT / "scenarios"),
            "--fmu-dir",
            str(fmu_dir),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr
    assert "[10/10] active, v = 0.5 m/s" in proc.stderr  # progress indication
    document = json.loads((out / "paper.json").read_text())
    assert document["complete"] and document["runs"] == "10 of 10"
    rows = document["rows"]
    conv = [r for r in rows if r["method"] == "conventional"]
    active = [r for r in rows if r["method"] == "active"]
    assert [r["velocity_m_s"] for r in conv] == [0.1, 0.2, 0.3, 0.4, 0.5]
    fastest = conv[-1]["strokes"]
    assert fastest["down"]["pressure_rise_kPa"] == pytest.approx(60.0, rel=0.10)
    assert fastest["up"]["pressure_drop_kPa"] == pytest.approx(40.0, rel=0.10)
    rises = [r["max_pressure_rise_kPa"] for r in conv]
    assert rises == sorted(rises) and len(set(rises)) == len(rises)
    for r in active:
        assert max(r["max_pressure_rise_kPa"], r["max_pressure_drop_kPa"]) <= 15.0
        assert r["max_force_variation_N"] <= 64.8
    report = (out / "report.md").read_text()
    assert "| conventional | 0.5 | 60.0 | 40.0 |" in report
    for name in ("fig9_conventional.png", "fig10_active.png"):
        assert (out / name).stat().st_size > 20_000
    assert (out / "runs" / "active_v0.3" / "results.csv").exists()


def test_paper_experiments_default_to_the_setting_velocities(tmp_path):
    from pncw_cosim.params import SETTING_VELOCITIES
    from pncw_cosim.studies.paper import experiments

    methods, velocities = experiments(ROOT / "scenarios")
    assert methods == ["conventional", "active"]
    assert tuple(velocities) == SETTING_VELOCITIES
    (tmp_path / "paper.toml").write_text('methods = ["active"]\nvelocities = [0.25]\n')
    assert experiments(tmp_path) == (["active"], [0.25])


def test_the_report_shows_the_paper_s_figures_where_it_gives_them():
    from pncw_cosim.studies.paper import LIMIT_CYCLE, PAPER, report

    def row(method, v, rise):
        strokes = {
            "down": {"pressure_rise_kPa": rise, "pressure_drop_kPa": 0.0, "force_variation_N": 1.0}
        }
        from pncw_cosim.metrics import experiment_row

        return experiment_row(strokes, method=method, velocity_m_s=v, fmus=["A", "B"])

    text = report(
        [row("conventional", 0.3, -0.04), row("conventional", 0.5, 60.0), row("active", 0.3, 5.0)]
    )
    assert "| conventional | 0.3 | 0.0 | 0.0 | 1.0 | - |" in text  # no -0.0, no figure
    assert f"| conventional | 0.5 | 60.0 | 0.0 | 1.0 | {PAPER['conventional']} |" in text
    assert f"| active | 0.3 | 5.0 | 0.0 | 1.0 | {PAPER['active']} |" in text
    assert "calibration target" in text and "conventional: A, B" in text and LIMIT_CYCLE in text


def test_both_figures_share_one_scale_rule():
    import numpy as np

    from pncw_cosim.report.plots import pressure_span

    runs = [(0.5, None, 320e3 + np.array([0.0, 60e3, -40e3]), None)]
    assert pressure_span(runs, 320e3) == 70e3  # 60 kPa * 1.15, up to 5 kPa
    quiet = [(0.5, None, 320e3 + np.array([0.0, 7.6e3]), None)]
    assert pressure_span(quiet, 320e3, band=15e3) == 20e3  # the band sets it

"""What a new user meets first: the run's progress line, the messages of two common mistakes
($PNCW_COSIM_LOOP, --set of a scenario key) and the fmpy snippet of fmus/*/README.md."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import numpy as np
from fmpy.util import read_csv

from pncw_cosim.cli import main
from pncw_cosim.master import _stepping
from pncw_cosim.master.stepping import choice

ROOT = Path(__file__).resolve().parents[1]


def _generate_docs():
    spec = importlib.util.spec_from_file_location(
        "generate_docs", ROOT / "scripts" / "generate_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_progress_counts_from_the_first_step_and_never_says_inf(monkeypatch):
    """The set-up before the first step is not in the rate; until a rate exists, "…"."""
    import pncw_cosim.master as master

    clock = iter([100.0, 100.6, 101.2])  # 100 s of set-up before the first report
    monkeypatch.setattr(master.time, "perf_counter", lambda: next(clock))
    lines: list[str] = []
    report = _stepping(lines.append, 2.0)
    report(0, 2000)  # the loop starts: no rate yet, nothing printed
    report(0, 2000)  # still nothing stepped after 0.6 s: "…", not inf
    report(1200, 2000)  # 1.2 s simulated in 1.2 s of stepping
    assert lines[0].endswith("…x real time, … s left") and "inf" not in lines[0]
    assert lines[1].endswith("1.0x real time, 0.8 s left"), lines[1]


def test_a_bad_loop_variable_is_one_plain_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PNCW_COSIM_LOOP", "c")
    assert main(["run", "active", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "pncw-cosim: error: PNCW_COSIM_LOOP = 'c': expected one of compiled, python"
    assert not (tmp_path / "out").exists()


def test_the_loop_variable_is_read_in_any_case(monkeypatch):
    monkeypatch.setenv("PNCW_COSIM_LOOP", "Python")
    assert choice() == "python"
    assert choice("COMPILED") == "compiled"


def test_set_of_a_scenario_key_is_refused_naming_set(tmp_path, capsys):
    assert main(["run", "active", "--set", "fmi=3", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pncw-cosim: error: --set: 'fmi=3': 'fmi' is a key of the scenario")
    assert "3.0" not in err


def test_the_readme_snippet_is_generated_and_reproduces_out_csv(fmus, tmp_path, monkeypatch):
    """fmus/CylinderTank/README.md's Python, pasted in a folder with the FMU and in.csv."""
    name = "CylinderTank"
    readme = (ROOT / "fmus" / name / "README.md").read_text()
    snippet = _generate_docs().fmu_snippet(name)
    assert f"```python\n{snippet}```" in readme
    for file in ("in.csv", "out.csv"):
        shutil.copy(ROOT / "fmus" / name / file, tmp_path / file)
    shutil.copy(fmus[name], tmp_path / f"{name}.fmu")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(snippet, "README.md", "exec"), scope)  # the snippet as pasted
    result, expected = scope["result"], read_csv("out.csv")
    for key in expected.dtype.names[1:]:
        np.testing.assert_allclose(result[key].astype(float), expected[key], rtol=0, atol=1e-9)

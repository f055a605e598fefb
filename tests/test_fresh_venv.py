"""The FMUs run in a fresh virtual environment holding only fmpy (and its numpy): they
need nothing of the host's Python but the interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from fmi_host import NAMES, ROOT

from pncw_cosim.studies.reference_results import CASES

CHECK = textwrap.dedent("""
    import csv, json, sys
    import numpy as np
    from fmpy import simulate_fmu

    def table(path):
        rows = list(csv.reader(open(path)))
        return {n: np.array([float(r[j]) for r in rows[1:]]) for j, n in enumerate(rows[0])}

    fmu_dir, ref_dir, cases = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    for name, stop in cases.items():
        inp, out = table(f"{ref_dir}/{name}/in.csv"), table(f"{ref_dir}/{name}/out.csv")
        signal = np.zeros(len(inp["time"]), dtype=[(k, float) for k in inp])
        for k, v in inp.items():
            signal[k] = v
        res = simulate_fmu(f"{fmu_dir}/{name}.fmu", stop_time=stop, output_interval=1e-3,
                           input=signal if len(inp) > 1 else None, output=list(out)[1:])
        for k in list(out)[1:]:
            scale = max(np.abs(out[k]).max(), 1.0)
            assert np.allclose(res[k].astype(float), out[k], rtol=1e-9, atol=1e-6 * scale), k
        print("ok", name)
""")


def run(python, *args, **kw):
    """The fresh interpreter without the checkout on its path (nor the metadata a wheel's
    build leaves there)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run(
        [str(python), *args], capture_output=True, text=True, timeout=600, env=env, **kw
    )


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True, timeout=300)
    python = folder / "bin" / "python"
    proc = run(python, "-m", "pip", "install", "--quiet", "fmpy")
    if proc.returncode != 0:
        pytest.skip(f"cannot install fmpy into a fresh venv: {proc.stderr[-500:]}")
    return python


def test_fresh_venv_runs_the_fmus_with_fmpy_alone(venv, fmus):
    listing = run(venv, "-m", "pip", "list", "--format=freeze").stdout.lower()
    assert "pncw" not in listing and "pythonfmu" not in listing and "scipy" not in listing
    cases = json.dumps({name: CASES[name][1] for name in NAMES})
    proc = run(venv, "-c", CHECK, str(fmus["CylinderTank"].parent), str(ROOT / "fmus"), cases)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("ok ") == len(NAMES) and "Warning" not in proc.stdout

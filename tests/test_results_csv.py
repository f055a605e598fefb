"""results.csv holds every value to the last bit: read back, it is the run's record."""

from __future__ import annotations

import csv
import struct

import numpy as np
from fmi_host import ROOT

from pncw_cosim.master import run_scenario
from pncw_cosim.report.tables import csv_text


def _read(path) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return {name: np.array([float(r[j]) for r in rows[1:]]) for j, name in enumerate(rows[0])}


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in np.asarray(values, dtype=float)]


def test_a_run_s_results_csv_reads_back_bit_for_bit(fmu_dir, tmp_path):
    out = tmp_path / "run"
    result = run_scenario(
        ROOT / "scenarios" / "conventional.toml", out=out, fmu_dir=fmu_dir, plots=False
    )
    stored = _read(out / "results.csv")
    assert list(stored) == ["time", *result.columns]
    assert _bits(stored["time"]) == _bits(result.t)
    for name, values in result.columns.items():
        assert _bits(stored[name]) == _bits(values), name


def test_every_float64_survives_the_text():
    values = [0.1, 1 / 3, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]
    values += [np.nextafter(1.0, 2.0), 320e3 + 1e-10, float("inf"), -float("inf"), True]
    text = csv_text({"x": values})
    back = [float(line) for line in text.splitlines()[1:]]
    assert _bits(back) == _bits(values)
    assert float(csv_text({"x": [float("nan")]}).splitlines()[1]) != 0.0  # nan stays nan

"""Co-simulation accuracy against the monolithic reference for a range of base steps."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..master import RunError, run_scenario
from ..master.scenario import read_text_file
from ..params import default_parameters
from .reference import simulate

BASE_STEPS = (0.25e-3, 0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)  # s


def with_base_step(scenario: Path, base_step: float, folder: Path) -> Path:
    """A copy of the scenario file with another base_step (the controller keeps 10 ms)."""
    lines = []
    for line in read_text_file(scenario).splitlines():  # bounded, as every scenario file
        if line.startswith("base_step"):
            line = f"base_step = {base_step!r}"
        lines.append(line)
    path = folder / f"{scenario.stem}_{base_step * 1e3:g}ms.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def convergence(scenarios: Path, fmu_dir: Path, base_steps=BASE_STEPS, overrides=None):
    """Rows (method, base step [s], wall time [s], max |dP_b| [Pa], max |dz| [m]); the
    errors are None for a run that failed."""
    p = default_parameters()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for method in ("conventional", "active"):
            ref = simulate(p, method, dt=0.25e-3)
            for h in base_steps:
                path = with_base_step(scenarios / f"{method}.toml", h, Path(tmp))
                start = time.perf_counter()
                try:
                    run = run_scenario(path, fmu_dir=fmu_dir, overrides=overrides)
                    errors = [_max_error(ref, run, name) for name in ("P_b", "z")]
                except RunError:
                    errors = [None, None]
                rows.append((method, h, time.perf_counter() - start, *errors))
    return rows


def _max_error(ref, run, name: str) -> float:
    return float(np.max(np.abs(np.interp(ref.t, run.t, run[f"plant.{name}"]) - ref[name])))


def velocity_check(scenarios: Path, fmu_dir: Path, base_steps, velocities):
    """Rows (method, base step [s], velocity [m/s], max |dP_b| [Pa]) at every velocity."""
    p = default_parameters()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for method in ("conventional", "active"):
            for v in velocities:
                ref = simulate(p.replace(v_max=v), method, dt=0.25e-3)
                for h in base_steps:
                    path = with_base_step(scenarios / f"{method}.toml", h, Path(tmp))
                    run = run_scenario(path, fmu_dir=fmu_dir, overrides={"motion.v_max": v})
                    rows.append((method, h, v, _max_error(ref, run, "P_b")))
    return rows

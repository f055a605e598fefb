"""Reference results of the five components, in the manner of the Modelica Reference-FMUs.

For each FMU an input signal (``in.csv``) and the outputs the library computes for it
(``out.csv``), stepped as ``fmpy.simulate_fmu`` steps a co-simulation FMU: inputs applied at
t_k, a step of h, outputs recorded at t_k+1 (feedthrough outputs still see the inputs of
t_k). ``scripts/make_reference_results.py`` writes them to ``fmus/<Name>/``; the tests run
the built FMUs on ``in.csv`` and compare with ``out.csv``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..components import FMUS, component, declared_options
from ..components.base import DEFAULT_STEP as STEP
from ..components.base import RESOURCES
from ..components.timing import TICKS_PER_SECOND
from ..params import default_parameters
from ..physics.drive import balance_force
from ..report.tables import write_csv
from ..shipped import shipped_scenarios


def _signals(name: str, t: np.ndarray, p) -> dict[str, np.ndarray]:
    """Input signals that exercise each component (SI units)."""
    if name == "CylinderTank":
        return {
            "F_m": balance_force(p) + 300.0 * np.sin(2 * math.pi * 2.0 * t),
            "mdot_v": 2e-3 * np.sin(2 * math.pi * 3.0 * t),
        }
    if name == "ServoValve":
        return {
            "u": 4.0 * np.sin(2 * math.pi * 5.0 * t),
            "P_b": p.P_d + 20e3 * np.sin(2 * math.pi * 2.0 * t),
        }
    if name == "FuzzySMC":
        return {
            "P_b": p.P_d + 10e3 * np.sin(2 * math.pi * 1.5 * t),
            "z": p.z_top - 0.05 * (1.0 - np.cos(2 * math.pi * t)),
        }
    if name == "LinearMotor":
        # the profile (the default reference); the commands at their start values, unused
        return {
            "z": p.z_top - 0.02 * t,
            "z_dot": np.full_like(t, -0.02),
            "z_cmd": np.full_like(t, p.z_top),
            "v_cmd": np.zeros_like(t),
            "a_cmd": np.zeros_like(t),
        }
    if name == "Trajectory":
        return {}  # it has no inputs: it plays the shipped drilling cycle
    raise ValueError(f"unknown component {name!r}")


#: name -> (options other than the FMU's defaults, stop time [s]): the registry's cases
CASES = {fmu.name: (dict(fmu.reference_options), fmu.reference_stop_s) for fmu in FMUS}


def _options(name: str, changed: dict) -> dict:
    """The options the FMU's slave gives its model: its declared defaults, the changes, and
    the shipped files as its resources folder."""
    return {**declared_options(name), **changed, RESOURCES: str(shipped_scenarios())}


def reference_result(name: str) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(inputs, outputs) of one component on its reference signal, time included."""
    changed, stop = CASES[name]
    p = default_parameters()
    ticks = round(STEP * TICKS_PER_SECOND)  # the times the FMUs' own clocks give
    t = np.arange(round(stop / STEP) + 1) * ticks / TICKS_PER_SECOND
    inputs = {"time": t, **_signals(name, t, p)}
    model = component(name).MODEL(p, _options(name, changed))
    at = [{k: float(v[i]) for k, v in inputs.items() if k != "time"} for i in range(t.size)]
    model.reset(at[0])
    rows = [model.outputs(t[0], at[0])]
    for k in range(t.size - 1):
        model.step(t[k], STEP, at[k])
        rows.append(model.outputs(t[k + 1], at[k]))
    outputs = {"time": t, **{key: np.array([float(r[key]) for r in rows]) for key in rows[0]}}
    return inputs, outputs


def write_reference_csv(path: Path, table: dict[str, np.ndarray]) -> None:
    """in.csv / out.csv as fmpy reads them: a header row, every value to the last digit."""
    write_csv(path, table)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return {name: np.array([float(r[j]) for r in rows[1:]]) for j, name in enumerate(rows[0])}

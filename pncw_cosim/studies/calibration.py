"""Calibration of the values the paper leaves out, against the paper's conventional result.

Targets (Tsai & Shih, Section 5, Fig. 9): with the conventional method at the highest
setting velocity (0.5 m/s here), the peak pressure rise in the downward stroke is 60 kPa and
the peak drop in the upward stroke is 40 kPa. Two unknowns are fitted to these two targets:
the effective area A_t of the chamber-to-tank connection (it sets the level of both) and
the dead volume V_b0 (it sets their ratio: the smaller chamber at the bottom of the stroke
stiffens the compression of the downward stroke). Friction does not enter: the drive holds
the motion, so friction moves the motor force, not the pressure (see the sensitivity table).

``python scripts/calibrate.py`` reruns the fit, writes ``pncw_cosim/calibration.json`` and
``docs/calibration.md`` (values, achieved figures and sensitivity table).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterable

import numpy as np
from scipy.optimize import least_squares

from ..params import (
    CALIBRATION_FILE,
    PARAMETERS_BY_NAME,
    SETTING_VELOCITIES,
    ParameterSet,
    default_parameters,
)
from .reference import simulate, simulate_conventional

TARGET_VELOCITY = max(SETTING_VELOCITIES)  # m/s: the highest, where the paper gives figures
TARGET_RISE_DOWN = 60e3  # Pa
TARGET_DROP_UP = 40e3  # Pa
CALIBRATED = ("A_t", "V_b0")
SENSITIVITY_NAMES = ("A_t", "V_b0", "F_fm1", "F_fm2", "F_f1", "F_f2", "beta", "T", "f_drive")


def conventional_figures(p: ParameterSet, v: float = TARGET_VELOCITY) -> tuple[float, float]:
    """(peak rise in the downward stroke, peak drop in the upward stroke) [Pa] at velocity v."""
    metrics = simulate_conventional(p.replace(v_max=v)).metrics
    return metrics["down"].pressure_rise, metrics["up"].pressure_drop


def fit(p: ParameterSet | None = None, log: Callable[[str], None] = print) -> dict[str, float]:
    """Fit A_t and V_b0 so that the 0.5 m/s conventional run gives 60 / 40 kPa."""
    p = p if p is not None else default_parameters()

    def residual(logs):
        trial = p.replace(**dict(zip(CALIBRATED, np.exp(logs), strict=True)))
        rise, drop = conventional_figures(trial)
        log(
            f"  A_t = {trial.A_t:.5e} m2, V_b0 = {trial.V_b0:.5e} m3 -> "
            f"rise {rise / 1e3:.3f} kPa, drop {drop / 1e3:.3f} kPa"
        )
        return [rise / TARGET_RISE_DOWN - 1.0, drop / TARGET_DROP_UP - 1.0]

    start = np.log([p[name] for name in CALIBRATED])
    sol = least_squares(residual, start, x_scale=1.0, diff_step=1e-4, xtol=1e-10, ftol=1e-10)
    if not sol.success or max(abs(r) for r in sol.fun) > 1e-4:
        raise RuntimeError(f"calibration did not converge: {sol.message}, residual {sol.fun}")
    return dict(zip(CALIBRATED, (float(x) for x in np.exp(sol.x)), strict=True))


def sensitivity(
    p: ParameterSet, names: Iterable[str] = SENSITIVITY_NAMES, step: float = 0.10
) -> list[tuple[str, float, float]]:
    """(name, change of the 60 kPa figure, change of the 40 kPa figure) [Pa] per +10 %."""
    base_rise, base_drop = conventional_figures(p)
    rows = []
    for name in names:
        rise, drop = conventional_figures(p.replace(**{name: p[name] * (1.0 + step)}))
        rows.append((name, rise - base_rise, drop - base_drop))
    return rows


def velocity_sweep(
    p: ParameterSet, velocities: Iterable[float] = SETTING_VELOCITIES
) -> list[tuple[float, float, float]]:
    """(v [m/s], rise down [Pa], drop up [Pa]) of the conventional run per setting velocity."""
    return [(v, *conventional_figures(p, v)) for v in velocities]


def store_calibration(values: dict[str, float]) -> None:
    """Merge ``values`` into calibration.json (the one place calibrated values live)."""
    data = json.loads(CALIBRATION_FILE.read_text())
    for name, value in values.items():
        data["values"][name] = {"value": value, "unit": PARAMETERS_BY_NAME[name].unit}
    CALIBRATION_FILE.write_text(json.dumps(data, indent=2) + "\n")


# --- baseline controller gains -------------------------------------------------------------

BASELINE_GAINS = {"pi": ("K_pi_p", "K_pi_i"), "smc": ("K_smc", "Phi_smc")}
BASELINE_GRIDS = {
    "pi": ((2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4), (1.25e-3, 2.5e-3, 5e-3, 1e-2, 2e-2, 4e-2)),
    "smc": ((0.5, 1.0, 2.0, 4.0, 8.0), (2.5e3, 5e3, 1e4, 2e4, 4e4)),
}
STABLE_RESIDUAL = 1e3  # Pa: peak-to-peak of P_b in the last 0.2 s that counts as settled


def active_peak(p: ParameterSet, law: str, v: float = TARGET_VELOCITY) -> tuple[float, float]:
    """(largest |P_b - P_d| while moving, peak-to-peak of P_b in the last 0.2 s) [Pa]."""
    run = simulate(p.replace(v_max=v), "active", law=law)
    peak = max(max(m.pressure_rise, m.pressure_drop) for m in run.metrics.values())
    tail = run["P_b"][run.t > run.t[-1] - 0.2]
    return peak, float(np.ptp(tail))


def tune_baseline(p: ParameterSet, law: str, log: Callable[[str], None] = print):
    """Gains of a baseline law: the grid point with the smallest 0.5 m/s peak among those
    that still settle with both gains doubled (a 6 dB gain margin on the full rig)."""
    names = BASELINE_GAINS[law]
    best = None
    for a, b in itertools.product(*BASELINE_GRIDS[law]):
        gains = {names[0]: float(a), names[1]: float(b)}
        peak, residual = active_peak(p.replace(**gains), law)
        if residual > STABLE_RESIDUAL or (best is not None and peak >= best[0]):
            continue
        doubled = {names[0]: 2 * gains[names[0]]}
        doubled[names[1]] = 2 * gains[names[1]] if law == "pi" else gains[names[1]]
        margin_peak, margin_residual = active_peak(p.replace(**doubled), law)
        log(
            f"  {law} {gains}: peak {peak / 1e3:.2f} kPa; doubled: peak "
            f"{margin_peak / 1e3:.2f} kPa, residual {margin_residual / 1e3:.2f} kPa"
        )
        if margin_residual <= STABLE_RESIDUAL and margin_peak < 2 * peak:
            best = (peak, gains)
    if best is None:
        raise RuntimeError(f"no {law} gains on the grid meet the 6 dB margin")
    return best[1]

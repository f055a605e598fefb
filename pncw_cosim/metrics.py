"""Metrics of a run, computed from recorded signals (the master and the reference share them).

The experiment is the paper's motion (:func:`~pncw_cosim.physics.drive.paper_motion`): its
strokes are the windows the metrics are taken over, its end is a run's default stop time.
The master asks this module, never the physics, about both.

"Pressure variation" (docs/model.md) is P_b - P_d while the mass moves, from the start of a
stroke's motion until the next motion starts: its peak above P_d (rise) and below P_d (drop)
per stroke. The force variation is the same deviation times A_b.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .params import ANR_PRESSURE, ANR_TEMPERATURE
from .physics.drive import MotionProfile, paper_motion
from .physics.geometry import annulus_area


@dataclass(frozen=True)
class StrokeMetrics:
    """Metrics of one stroke (SI units)."""

    pressure_rise: float  # Pa, max(P_b - P_d) in the window, >= 0
    pressure_drop: float  # Pa, max(P_d - P_b) in the window, >= 0
    force_variation: float  # N, max |P_b - P_d| * A_b
    motor_force_peak: float  # N, max |F_m|
    motor_force_rms: float  # N

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


Window = tuple[str, float, float]  # (name, from [s], to [s])

#: the signals a run's metrics are computed from (:func:`run_summary`), each with its unit
SIGNAL_UNITS = {
    "pressure": "Pa",  # chamber B
    "motor_force": "N",
    "supply_mass": "kg",  # cumulative
    "vented_mass": "kg",
    "position": "m",
    "reference": "m",
}


def finished_windows(t, motion: MotionProfile) -> list[Window]:
    """The stroke windows the samples at times t [s] cover to their end (all of them for a
    complete run; those that finished for a run that stopped early)."""
    return _covered(t, motion.stroke_windows())


def _covered(t, windows) -> list[Window]:
    last = float(np.asarray(t)[-1]) + 1e-9
    return [w for w in windows if w[2] <= last]


def stroke_metrics(t, P_b, F_m, p, motion) -> dict[str, StrokeMetrics]:
    """Per-stroke metrics ("down", "up") of signals sampled at times t [s], for every stroke
    the samples cover to its end."""
    return window_metrics(t, P_b, F_m, p, finished_windows(t, motion))


def window_metrics(t, P_b, F_m, p, windows) -> dict[str, StrokeMetrics]:
    """Metrics of signals sampled at times t [s] over each (name, from, to) window."""
    t, P_b, F_m = np.asarray(t), np.asarray(P_b), np.asarray(F_m)
    A_b = annulus_area(p.D_bore, p.d_rod)
    result = {}
    for name, t_from, t_to in windows:
        window = (t >= t_from) & (t <= t_to)
        if not window.any():
            raise ValueError(f"no samples in the {name} window [{t_from:g}, {t_to:g}] s")
        dev = P_b[window] - p.P_d
        force = F_m[window]
        result[name] = StrokeMetrics(
            pressure_rise=max(float(dev.max()), 0.0),
            pressure_drop=max(float(-dev.min()), 0.0),
            force_variation=float(np.abs(dev).max() * A_b),
            motor_force_peak=float(np.abs(force).max()),
            motor_force_rms=float(np.sqrt(np.mean(force**2))),
        )
    return result


def normal_litres(mass: float, R: float) -> float:
    """Air mass [kg] as normal litres (ISO 8778 ANR: 100 kPa, 20 degC)."""
    return mass / (ANR_PRESSURE / (R * ANR_TEMPERATURE)) * 1e3


def experiment_stop_time(p) -> float:
    """The end of the experiment's motion, its last dwell included [s]."""
    return paper_motion(p).stop_time


def experiment_warnings(p) -> list[str]:
    """What a user should know about the experiment's motion before the run."""
    for move in paper_motion(p).moves:
        if move.v_peak < p.v_max * (1.0 - 1e-9):
            distance = abs(move.z_end - move.z_start)
            return [
                f"motion.v_max = {p.v_max:g} m/s is above what the profile reaches: "
                f"{move.v_peak:.3g} m/s over {distance:g} m at a_max = {p.a_max:g} m/s2"
            ]
    return []


def run_summary(t, signals: dict, p, motion: MotionProfile | None = None, windows=None) -> dict:
    """Per-stroke metrics of a run for summary.json (units in the key names); per window
    when windows [(name, from, to)] are given (a scenario's segments).

    signals: "pressure" (chamber B, Pa) and "motor_force" (N) are required;
    "supply_mass" and "vented_mass" (cumulative kg) give the compressed-air use, "position"
    and "reference" (m) the following error.
    """
    t = np.asarray(t)
    if windows is None:
        windows = (motion if motion is not None else paper_motion(p)).stroke_windows()
    windows = _covered(t, windows)
    metrics = window_metrics(t, signals["pressure"], signals["motor_force"], p, windows)
    summary = {}
    for (name, t_from, t_to), m in zip(windows, metrics.values(), strict=True):
        entry = {
            "pressure_rise_kPa": m.pressure_rise / 1e3,
            "pressure_drop_kPa": m.pressure_drop / 1e3,
            "force_variation_N": m.force_variation,
            "motor_force_peak_N": m.motor_force_peak,
            "motor_force_rms_N": m.motor_force_rms,
            "window_s": [t_from, t_to],
        }
        window = (t >= t_from) & (t <= t_to)
        if "position" in signals and "reference" in signals:
            error = (
                np.asarray(signals["reference"])[window] - np.asarray(signals["position"])[window]
            )
            entry["following_error_mm"] = float(np.abs(error).max() * 1e3)
        for role, key in (("supply_mass", "air_supplied_NL"), ("vented_mass", "air_vented_NL")):
            if role in signals:
                mass = np.asarray(signals[role])[window]
                entry[key] = normal_litres(float(mass[-1] - mass[0]), p.R)
        summary[name] = entry
    return summary


def rest_ripple(t, P_b, p, windows=None) -> float:
    """Peak-to-peak chamber pressure [Pa] over the experiment's last dwell, the mass at rest
    after its last stroke: the amplitude of a limit cycle the controller keeps up. With a
    scenario's windows [(name, from, to)] (its segments), over the last of them."""
    t, P_b = np.asarray(t), np.asarray(P_b)
    start = windows[-1][1] if windows else paper_motion(p).moves[-1].t_end
    window = t >= start
    if not window.any():
        raise ValueError("no samples in the last dwell")
    return float(P_b[window].max() - P_b[window].min())


def experiment_row(strokes: dict, **labels) -> dict:
    """One row of a table of experiments (paper.json, reference_sweep.json): the labels
    (method, velocity, ...), the largest of each metric over the strokes, and the strokes.

    A name means one thing everywhere: ``pressure_rise_kPa`` is one stroke's rise (in
    summary.json and under ``strokes``); ``max_pressure_rise_kPa`` is the largest over all.
    """
    largest = {
        f"max_{key}": max(s[key] for s in strokes.values())
        for key in ("pressure_rise_kPa", "pressure_drop_kPa", "force_variation_N")
    }
    return {**labels, **largest, "strokes": strokes}

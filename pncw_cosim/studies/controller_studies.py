"""Studies of the active method on the monolithic reference: error budget, law comparison."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..params import ParameterSet
from ..physics.choices import CONTROL_LAWS
from ..physics.drive import paper_motion
from ..physics.geometry import annulus_area
from ..physics.valve import flow_gain_b
from .reference import ReferenceResult, simulate


def largest_variation(run: ReferenceResult) -> float:
    """Largest |P_b - P_d| [Pa] while the mass moves, over all strokes."""
    return max(max(m.pressure_rise, m.pressure_drop) for m in run.metrics.values())


def error_budget(p: ParameterSet, v: float = 0.5) -> list[tuple[str, float]]:
    """(step, largest variation [Pa]) from the ideal loop to the full rig, at velocity v.

    The ideal loop has perfect sensors, an instant valve, the true velocity, no computation
    delay and b_hat equal to the plant's b; each later step adds one imperfection of the
    rig, the last step is the default (full-rig) configuration.
    """
    b = flow_gain_b(p.C_2, p.k, p.k_v, p.R, p.T, annulus_area(p.D_bore, p.d_rod))
    exact = p.replace(v_max=v, q_z=0.0, q_p=0.0, b_min=b, b_max=b)
    ideal = {"valve": "static", "delay_samples": 0, "velocity": "true"}
    steps = [
        ("ideal loop, sampled at 1 kHz", exact.replace(f_s=1000.0), ideal),
        ("ideal loop, sampled at 100 Hz (the rig's rate)", exact, ideal),
        ("+ valve spool dynamics (90 Hz)", exact, {**ideal, "valve": "dynamic"}),
        (
            "+ one-sample computation delay",
            exact,
            {**ideal, "valve": "dynamic", "delay_samples": 1},
        ),
        ("+ velocity estimated from sampled position (LS fit)", exact, {}),
        ("+ position quantisation", exact.replace(q_z=p.q_z), {}),
        ("+ pressure-sensor resolution", exact.replace(q_z=p.q_z, q_p=p.q_p), {}),
        ("+ flow-gain mismatch b_hat != b (full rig)", p.replace(v_max=v), {}),
    ]
    return [(name, largest_variation(simulate(q, "active", **kw))) for name, q, kw in steps]


def law_comparison(
    p: ParameterSet, velocities: Iterable[float], laws: Iterable[str] = CONTROL_LAWS.keys
) -> list[tuple[str, float, ReferenceResult]]:
    """(law, velocity, run) on the full rig for each law and velocity."""
    return [
        (law, v, simulate(p.replace(v_max=v), "active", law=law))
        for law in laws
        for v in velocities
    ]


def limit_cycle(p: ParameterSet, v: float = 0.1) -> list[tuple[str, float, float]]:
    """(configuration, peak-to-peak [Pa], dominant frequency [Hz]) of P_b in the middle of
    the upward stroke at velocity v: the paper's gains, without the derivative input
    (G_v -> 0), and without the computation delay."""
    cases = [
        ("paper's gains (G_v = 1.5 per bar/s)", p, {}),
        ("derivative input off (G_v = 0)", p.replace(G_v=1e-12), {}),
        ("paper's gains, no computation delay", p, {"delay_samples": 0}),
    ]
    rows = []
    for name, q, kw in cases:
        run = simulate(q.replace(v_max=v), "active", **kw)
        up = paper_stroke_middle(run, q.replace(v_max=v))
        signal = run["P_b"][up] - run["P_b"][up].mean()
        spectrum = np.abs(np.fft.rfft(signal))
        freqs = np.fft.rfftfreq(signal.size, run.t[1] - run.t[0])
        dominant = float(freqs[1:][np.argmax(spectrum[1:])]) if np.ptp(signal) > 1.0 else 0.0
        rows.append((name, float(np.ptp(signal)), dominant))
    return rows


def paper_stroke_middle(run: ReferenceResult, p: ParameterSet) -> np.ndarray:
    """Mask of the middle half of the upward stroke's motion."""
    up = paper_motion(p).moves[1]
    quarter = up.duration / 4
    return (run.t >= up.t_start + quarter) & (run.t <= up.t_end - quarter)

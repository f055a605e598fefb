"""Monolithic reference simulator: the whole rig as one ODE solved by scipy's stiff solvers.

This is the truth the co-simulation is measured against, so it shares no fixed-step
integrator with it: ``scipy.integrate.solve_ivp`` (LSODA by default, Radau or BDF) at tight
tolerance, restarted at every instant where an input jumps: the corners of the motion
profile and, for the active method, every sampling instant of the 100 Hz controller, where
the controller takes its samples and the held valve command changes. The solution is
sampled on the uniform output grid t_k = k*dt.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..components import COMPONENTS, component
from ..metrics import StrokeMetrics, stroke_metrics
from ..params import ParameterSet, default_parameters
from ..physics.controller import PressureController
from ..physics.rig import Rig

SOLVERS = ("Radau", "BDF", "LSODA")
#: absolute tolerances per state: z [m], z_dot [m/s], P_b [Pa], x_v [1], P_t [Pa]
ATOL = {"z": 1e-9, "z_dot": 1e-8, "P_b": 1e-3, "x_v": 1e-9, "P_t": 1e-3}
OUTPUT_NAMES = ("z_ref", "v_ref", "F_m", "F_p", "F_f", "mdot_t", "mdot_v", "x_v", "P_t")


def signal_units() -> dict[str, str]:
    """The unit of every reference signal: they are named as the FMUs' outputs."""
    return {
        v.name: v.unit
        for name in COMPONENTS
        for v in component(name).VARIABLES
        if v.causality == "output"
    }


@dataclass
class ReferenceResult:
    """Signals of a reference run on the output grid (SI units) and its per-stroke metrics."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, StrokeMetrics] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.t if name == "t" else self.signals[name]


def output_grid(stop_time: float, dt: float) -> np.ndarray:
    """t_k = k*dt for k = 0..n, the last point the one nearest the stop time."""
    n = round(stop_time / dt)
    return np.arange(n + 1) * dt


def _edges(rig: Rig, t_end: float, sample_time: float | None) -> tuple[list[float], set]:
    """Restart instants (breakpoints and sampling instants, merged) and the sampling set."""
    points = {round(t, 12) for t in rig.motion.breakpoints()}
    ticks = set()
    if sample_time is not None:
        n = int(np.floor(t_end / sample_time + 1e-9))
        ticks = {round(k * sample_time, 12) for k in range(n + 1)}
        points |= ticks
    points.add(round(t_end, 12))
    return sorted(t for t in points if t <= t_end), ticks


def integrate(
    rig: Rig,
    dt: float,
    solver: str = "LSODA",
    rtol: float = 1e-9,
    controller: PressureController | None = None,
):
    """Integrate ``rig`` from its initial state to its stop time; states on the grid k*dt.

    Returns (t, X, U) with X of shape (n_states, n_points) and U the valve command in force
    at each output instant. With a controller, it samples the state at each of its
    instants and its returned command is held until the next one.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver {solver!r} is invalid: expected one of {SOLVERS}")
    t_grid = output_grid(rig.motion.stop_time, dt)
    atol = [ATOL[name] for name in rig.state_names]
    X = np.full((len(atol), len(t_grid)), np.nan)
    U = np.zeros(len(t_grid))
    x = np.asarray(rig.initial_state(), dtype=float)
    X[:, 0] = x
    sample_time = controller.T_s if controller is not None else None
    edges, ticks = _edges(rig, max(rig.motion.stop_time, t_grid[-1]), sample_time)
    if controller is not None:
        controller.reset(x[2], x[0])
    for a, b in itertools.pairwise(edges):
        if a in ticks:
            rig.u = controller.sample(x[2], x[0], x[1])
        U[(t_grid >= a - 1e-12) & (t_grid < b - 1e-12)] = rig.u
        inside = (t_grid > a) & (t_grid <= b)
        t_eval = t_grid[inside]
        if not t_eval.size or t_eval[-1] != b:
            t_eval = np.append(t_eval, b)  # the restart instant lies between samples
        sol = solve_ivp(
            rig.derivatives, (a, b), x, method=solver, t_eval=t_eval, rtol=rtol, atol=atol
        )
        if not sol.success:
            raise RuntimeError(
                f"reference solver {solver} failed in [{a:g}, {b:g}] s: {sol.message}"
            )
        X[:, inside] = sol.y[:, : inside.sum()]
        x = sol.y[:, -1]
    U[-1] = rig.u
    if np.isnan(X).any():
        raise RuntimeError("reference solver left output samples unfilled")
    return t_grid, X, U


def simulate(
    p: ParameterSet | None = None,
    method: str = "conventional",
    *,
    tank: str = "ideal",
    valve: str = "dynamic",
    law: str = "fsmc",
    delay_samples: int = 1,
    velocity: str = "estimated",
    noise_seed: int = 0,
    dt: float = 1e-3,
    solver: str = "LSODA",
    rtol: float = 1e-9,
) -> ReferenceResult:
    """One experiment with the paper's motion: ``conventional`` (tank only) or ``active``.

    For the active method ``law``, ``delay_samples``, ``velocity`` and ``noise_seed`` (of the
    pressure sensor's noise, p.sigma_p) configure the sampled controller and ``valve`` the
    spool model ("dynamic": 90 Hz first order; "static").
    """
    p = p if p is not None else default_parameters()
    rig = Rig(p, method, tank=tank, valve=valve)
    controller = None
    if method == "active":
        controller = PressureController(
            p, law, delay_samples=delay_samples, velocity=velocity, noise_seed=noise_seed
        )
    t, X, U = integrate(rig, dt, solver, rtol, controller)
    signals = {name: X[i] for i, name in enumerate(rig.state_names)}
    outs = []
    for i, ti in enumerate(t):
        rig.u = U[i]
        outs.append(rig.outputs(ti, X[:, i]))
    for name in OUTPUT_NAMES:
        signals.setdefault(name, np.array([getattr(o, name) for o in outs]))
    signals["P_tank"] = signals.pop("P_t")  # named as the CylinderTank FMU names it
    signals["u"] = U
    metrics = stroke_metrics(t, signals["P_b"], signals["F_m"], p, rig.motion)
    return ReferenceResult(t, signals, metrics)


def simulate_conventional(p: ParameterSet | None = None, **options) -> ReferenceResult:
    """The conventional experiment (tank connected, no valve) with the paper's motion."""
    return simulate(p, "conventional", **options)

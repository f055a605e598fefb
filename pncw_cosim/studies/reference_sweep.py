"""The conventional method on the monolithic reference at several setting velocities.

``pncw-cosim reference-sweep`` runs it: the same rows as paper.json and, per velocity, the
same run folder as a co-simulation (results.csv, units.json, summary.json).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path

from ..files import own_folder, replace_file
from ..metrics import experiment_row, run_summary
from ..params import ParameterSet
from ..report.plots import figures_wanted
from ..report.tables import markdown_table, write_signals
from .calibration import TARGET_DROP_UP, TARGET_RISE_DOWN, TARGET_VELOCITY
from .reference import signal_units, simulate_conventional

RECORDED = ("z", "z_dot", "P_b", "F_m", "F_p", "F_f", "mdot_t", "P_tank", "z_ref", "v_ref")


def reference_sweep(
    p: ParameterSet,
    velocities: Iterable[float],
    out: Path | None = None,
    tank: str = "ideal",
    plots: bool = True,
    progress: Callable[[str], None] = print,
) -> list[dict]:
    """Rows (metrics.experiment_row) of the conventional reference per velocity; with out,
    every run's folder under out/runs/, reference_sweep.json and a figure."""
    velocities = list(velocities)
    rows, traces = [], []
    units = signal_units()
    for i, v in enumerate(velocities, 1):
        progress(f"[{i}/{len(velocities)}] conventional reference, v = {v:g} m/s ...")
        q = p.replace(v_max=v)
        result = simulate_conventional(q, tank=tank)
        signals = {"pressure": result["P_b"], "motor_force": result["F_m"]}
        strokes = run_summary(result.t, signals, q)
        rows.append(experiment_row(strokes, method="conventional", velocity_m_s=v))
        traces.append((v, result.t, result["P_b"], result["z"]))
        if out is not None:
            folder = own_folder(own_folder(out / "runs") / f"conventional_v{v:g}")
            write_signals(folder, result.t, {n: result[n] for n in RECORDED}, units)
            summary = {"engine": "reference", "velocity_m_s": v, "strokes": strokes}
            replace_file(folder / "summary.json", json.dumps(summary, indent=2) + "\n")
    if out is not None:
        replace_file(out / "reference_sweep.json", json.dumps(rows, indent=2) + "\n")
        if figures_wanted(plots):  # matplotlib missing: a warning, the rest written
            from ..report.plots import pressure_by_velocity

            title = "Conventional method (monolithic reference)"
            pressure_by_velocity(traces, p.P_d, out / "conventional_pressure.png", title)
    return rows


def sweep_table(rows: list[dict]) -> str:
    """The sweep as a Markdown table beside the paper's figures (the calibration targets)."""
    header = [
        "method",
        "v [m/s]",
        "peak rise, down [kPa]",
        "peak drop, up [kPa]",
        "force variation [N]",
    ]
    cells = [
        [
            r["method"],
            f"{r['velocity_m_s']:g}",
            f"{r['strokes']['down']['pressure_rise_kPa']:.1f}",
            f"{r['strokes']['up']['pressure_drop_kPa']:.1f}",
            f"{r['max_force_variation_N']:.1f}",
        ]
        for r in rows
    ]
    cells.append(
        [
            "paper, conventional (calibration target)",
            f"{TARGET_VELOCITY:g}",
            f"{TARGET_RISE_DOWN / 1e3:g}",
            f"{TARGET_DROP_UP / 1e3:g}",
            "-",
        ]
    )
    return markdown_table(header, cells)

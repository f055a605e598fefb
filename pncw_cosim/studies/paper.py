"""The paper's experiments: both methods at every setting velocity, and the comparison.

``pncw-cosim paper --out DIR`` writes paper.json, report.md, the figures in the manner of the
paper's Figs. 9 and 10, and every run's results under runs/.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from ..master import RunError, ScenarioError, run_scenario
from ..master.scenario import read_toml
from ..metrics import experiment_row
from ..params import SETTING_VELOCITIES, default_parameters
from ..report.tables import markdown_table
from .calibration import TARGET_VELOCITY

#: what Tsai & Shih (Section 5) report per method: the conventional figures at the highest
#: velocity only (this model's calibration targets), the active bound at every velocity
ACTIVE_BAND = 15e3  # Pa
PAPER = {
    "conventional": "60 kPa rise going down, 40 kPa drop going up: the calibration target",
    "active": "within ±15 kPa, force variation < 64.8 N",
}
LIMIT_CYCLE = (
    "The active rows' ripple at rest is the fuzzy SMC's bounded limit cycle: with the paper's "
    "gains and the one-sample computation delay its dS/dt channel has a loop gain above 1 "
    "(docs/controller.md)."
)


def experiments(scenarios: Path) -> tuple[list[str], list[float]]:
    """The methods of scenarios/paper.toml and its velocities (default: the project's)."""
    path = scenarios / "paper.toml"
    if not path.exists():
        raise ScenarioError(
            path, None, None, "no such file: the folder given by --scenarios holds paper.toml"
        )
    data = read_toml(path)  # bounded, as every scenario file
    methods = data.get("methods")
    velocities = data.get("velocities", list(SETTING_VELOCITIES))
    if not methods or any(m not in PAPER for m in methods):
        raise ScenarioError(path, "methods", methods, f"a list of {sorted(PAPER)}")
    if not velocities or any(not isinstance(v, (int, float)) or v <= 0 for v in velocities):
        raise ScenarioError(path, "velocities", velocities, "positive velocities in m/s")
    return methods, [float(v) for v in velocities]


def run_paper(out: Path, scenarios: Path, fmu_dir=None, progress=print, plots=True) -> list:
    """Run both methods at the paper's velocities; write paper.json, report.md, figures.

    Interrupted (or failed), it keeps the runs that finished and writes paper.json and
    report.md for them, marked incomplete, then lets the error go on.
    """
    methods, velocities = experiments(scenarios)
    out.mkdir(parents=True, exist_ok=True)
    rows, traces = [], {m: [] for m in methods}
    jobs = [(m, v) for m in methods for v in velocities]
    try:
        for i, (method, v) in enumerate(jobs, 1):
            start = time.perf_counter()
            progress(f"[{i}/{len(jobs)}] {method}, v = {v:g} m/s ...")
            result = run_scenario(
                scenarios / f"{method}.toml",
                out=out / "runs" / f"{method}_v{v:g}",
                fmu_dir=fmu_dir,
                overrides={"motion.v_max": v},
                progress=progress,
                plots=False,
            )
            fmus = sorted({inst.fmu for inst in result.scenario.instances.values()})
            rows.append(experiment_row(result.metrics, method=method, velocity_m_s=v, fmus=fmus))
            traces[method].append((v, result.t, result["plant.P_b"], result["plant.z"]))
            progress(f"      done in {time.perf_counter() - start:.1f} s")
    except RunError as exc:
        _write(out, rows, len(jobs), str(exc))
        raise
    _write(out, rows, len(jobs))
    if plots:
        from ..report.plots import pressure_by_velocity

        set_point = default_parameters().P_d
        for method, (filename, title) in FIGURES.items():
            if traces.get(method):
                band = ACTIVE_BAND if method == "active" else None
                pressure_by_velocity(traces[method], set_point, out / filename, title, band)
    return rows


def _write(out: Path, rows: list[dict], planned: int, reason: str | None = None) -> None:
    """paper.json and report.md of the runs that finished (complete: all that were planned)."""
    complete = reason is None and len(rows) == planned
    document = {
        "complete": complete,
        "reason": reason,
        "runs": f"{len(rows)} of {planned}",
        "rows": rows,
    }
    (out / "paper.json").write_text(json.dumps(document, indent=2) + "\n")
    text = report(rows)
    if not complete:
        text += f"\nIncomplete: {len(rows)} of {planned} runs finished ({reason}).\n"
    (out / "report.md").write_text(text)


FIGURES = {
    "conventional": ("fig9_conventional.png", "Conventional method (cf. the paper's Fig. 9)"),
    "active": ("fig10_active.png", "Active method, fuzzy SMC (cf. the paper's Fig. 10)"),
}


def _fixed(x: float) -> str:
    """x to one decimal, never "-0.0"."""
    text = f"{x:.1f}"
    return "0.0" if text == "-0.0" else text


def _paper_figure(row: dict) -> str:
    if row["method"] == "conventional" and row["velocity_m_s"] != TARGET_VELOCITY:
        return "-"  # the paper gives the highest velocity's figures only
    return PAPER[row["method"]]


def report(rows: list[dict]) -> str:
    """report.md: the runs beside the paper's figures."""
    set_point = default_parameters().P_d
    velocities = ", ".join(f"{v:g}" for v in sorted({r["velocity_m_s"] for r in rows}))
    header = ["method", "v [m/s]", "rise [kPa]", "drop [kPa]", "force variation [N]", "paper"]
    cells = [
        [
            r["method"],
            f"{r['velocity_m_s']:g}",
            _fixed(r["max_pressure_rise_kPa"]),
            _fixed(r["max_pressure_drop_kPa"]),
            _fixed(r["max_force_variation_N"]),
            _paper_figure(r),
        ]
        for r in rows
    ]
    uses = {r["method"]: ", ".join(r.get("fmus", [])) for r in rows}
    lines = [
        "# Paper vs this model",
        "",
        "Co-simulation of the FMUs of `scenarios/conventional.toml` and `scenarios/active.toml`",
        "(" + "; ".join(f"{method}: {fmus}" for method, fmus in uses.items()) + "),",
        f"largest pressure rise and drop of P_b about the {set_point / 1e3:g} kPa set-point while",
        "the mass moves, over both strokes; force variation = largest |P_b - P_d| * A_b.",
        f"Setting velocities {velocities} m/s: this project's choice, the paper names no values.",
        f"The conventional figures at {TARGET_VELOCITY:g} m/s are the calibration targets (A_t and",
        "V_b0 are fitted to them, docs/model.md); the other rows are predictions.",
        "",
        markdown_table(header, cells),
        "",
        LIMIT_CYCLE,
    ]
    return "\n".join(lines) + "\n"

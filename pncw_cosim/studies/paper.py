"""The paper's experiments: both methods at every setting velocity, and the comparison.

``pncw-cosim paper --out DIR`` writes paper.json, report.md, the figures in the manner of the
paper's Figs. 9 and 10, and every run's results under runs/.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import numpy as np

from ..files import own_folder
from ..master import RunError, ScenarioError, prepare_scenario, run_scenario
from ..master.outputs import check_output_folder, recover, write_file, write_marker
from ..master.results import mark_superseded, run_identity, unmark_superseded
from ..master.scenario import read_toml
from ..metrics import experiment_row
from ..params import SETTING_VELOCITIES, default_parameters
from ..report.plots import figures_wanted
from ..report.tables import markdown_table
from ..shipped import EXPERIMENTS_FILE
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
    path = scenarios / EXPERIMENTS_FILE
    if not path.exists():
        raise ScenarioError(
            path,
            None,
            None,
            f"no such file: the folder given by --scenarios holds {EXPERIMENTS_FILE}",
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

    Everything is checked before the first run: out is new, empty or a paper folder of this
    tool, and so is every run folder under it. A run that is complete on disk with the
    identity this run would have (scenario file, FMUs, overrides: ``run_identity``) is kept,
    not run again. paper.json is replaced only by a complete table: interrupted (or failed)
    beside a complete one, the table of what finished goes to paper.incomplete.json and
    report.incomplete.md (the exception's ``paper_written`` names it), then the error goes on.
    """
    out = Path(out)
    methods, velocities = experiments(scenarios)
    jobs = [(m, v) for m in methods for v in velocities]
    folders = {job: out / "runs" / f"{job[0]}_v{job[1]:g}" for job in jobs}
    check_output_folder(out, "paper")
    if (out / "runs").is_symlink():  # the runs would land where the link points
        own_folder(out / "runs")
    for folder in folders.values():
        check_output_folder(folder, "run")
    out.mkdir(parents=True, exist_ok=True)
    recover(out)  # temporary files of a killed earlier paper
    write_marker(out, "paper")
    previous = mark_superseded(out, name=PAPER_JSON)
    rows, traces = [], {m: [] for m in methods}
    replaced = False
    try:
        try:
            for i, (method, v) in enumerate(jobs, 1):
                start = time.perf_counter()
                progress(f"[{i}/{len(jobs)}] {method}, v = {v:g} m/s ...")
                path, folder = scenarios / f"{method}.toml", folders[(method, v)]
                metrics, trace, fmus, how = _run_or_keep(path, folder, fmu_dir, v, progress)
                rows.append(experiment_row(metrics, method=method, velocity_m_s=v, fmus=fmus))
                traces[method].append(trace)
                progress(f"      {how or f'done in {time.perf_counter() - start:.1f} s'}")
        except RunError as exc:
            exc.paper_written = _write(out, rows, len(jobs), str(exc))
            replaced = exc.paper_written.name == PAPER_JSON
            raise
        _write(out, rows, len(jobs))
        replaced = True
    finally:
        if not replaced:
            with contextlib.suppress(OSError):
                unmark_superseded(out, previous, name=PAPER_JSON)
    if figures_wanted(plots):
        from ..report.plots import pressure_by_velocity

        set_point = default_parameters().P_d
        for method, (filename, title) in FIGURES.items():
            if traces.get(method):
                band = ACTIVE_BAND if method == "active" else None
                pressure_by_velocity(traces[method], set_point, out / filename, title, band)
    return rows


def _run_or_keep(path: Path, folder: Path, fmu_dir, v: float, progress):
    """(metrics, trace, FMU names, None or how it was kept) of one run: kept from folder when a
    complete run of the same identity is there, else run into it. trace: (v, t, P_b, z)."""
    overrides = {"motion.v_max": v}
    scenario = prepare_scenario(path, fmu_dir=fmu_dir, overrides=overrides, progress=progress)
    fmus = sorted({inst.fmu for inst in scenario.instances.values()})
    kept = _kept(folder, run_identity(scenario))
    if kept is not None:
        metrics, (t, P_b, z) = kept
        return metrics, (v, t, P_b, z), fmus, f"kept the complete run in {folder}/ (the same)"
    result = run_scenario(
        path, out=folder, fmu_dir=fmu_dir, overrides=overrides, progress=progress, plots=False
    )
    trace = (v, result.t, result["plant.P_b"], result["plant.z"])
    return result.metrics, trace, fmus, None


def _kept(folder: Path, identity: str):
    """(metrics, (t, P_b, z)) of the complete run of this identity in folder, else None."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
        if summary.get("complete") is not True or summary.get("identity") != identity:
            return None
        with (folder / "results.csv").open() as handle:
            names = handle.readline().strip().split(",")
            columns = [names.index(n) for n in ("time", "plant.P_b", "plant.z")]
            values = np.loadtxt(handle, delimiter=",", usecols=columns, ndmin=2)
    except (OSError, ValueError, AttributeError):
        return None
    t, P_b, z = values.T
    if not t.size or abs(t[-1] - summary.get("stop_time_s", -1.0)) > 1e-9:
        return None  # not whole
    return summary["strokes"], (t, P_b, z)


def _write(out: Path, rows: list[dict], planned: int, reason: str | None = None) -> Path:
    """paper.json and report.md of the runs that finished (complete: all that were planned);
    an incomplete table beside a complete paper.json goes to paper.incomplete.json and
    report.incomplete.md. Returns the JSON file written."""
    complete = reason is None and len(rows) == planned
    document = {
        "complete": complete,
        "reason": reason,
        "runs": f"{len(rows)} of {planned}",
        "rows": rows,
    }
    text = report(rows)
    if not complete:
        text += f"\nIncomplete: {len(rows)} of {planned} runs finished ({reason}).\n"
    beside = not complete and _complete(out / PAPER_JSON)
    names = (INCOMPLETE_JSON, INCOMPLETE_REPORT) if beside else (PAPER_JSON, "report.md")
    write_file(out / names[0], json.dumps(document, indent=2) + "\n")
    write_file(out / names[1], text)
    if complete:  # an older interrupted table is out of date now
        for name in (INCOMPLETE_JSON, INCOMPLETE_REPORT):
            (out / name).unlink(missing_ok=True)
    return out / names[0]


PAPER_JSON, INCOMPLETE_JSON, INCOMPLETE_REPORT = (
    "paper.json",
    "paper.incomplete.json",
    "report.incomplete.md",
)


def _complete(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("complete") is True
    except (OSError, ValueError, AttributeError):
        return False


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

"""Run the three shipped design studies and regenerate docs/studies.md's figures and numbers.

Usage: python scripts/run_studies.py [--out results/studies] [--workers N]

Each study runs as `pncw-cosim sweep scenarios/studies/<name>.toml --out <out>/<name>`
would (resumable: a rerun reuses finished cases); its chart is copied to
docs/figures/study_<name>.png and the figures drawn from its table are written between the
markers of docs/studies.md.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path

import numpy as np

from pncw_cosim.params import default_parameters
from pncw_cosim.report.docgen import replace_section
from pncw_cosim.report.tables import markdown_table
from pncw_cosim.sweep import run_sweep
from pncw_cosim.sweep.charts import exceedance, study_rows

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"
DOC = ROOT / "docs" / "studies.md"
FIGURES = ROOT / "docs" / "figures"
FMUS = ROOT / "fmus"


def sizing(rows: list[dict]) -> str:
    p = default_parameters()
    d_cal = math.sqrt(4 * p.A_t / math.pi)
    volumes = sorted({r["V_t"] for r in rows})
    table = []
    for volume in volumes:
        here = sorted((r for r in rows if r["V_t"] == volume), key=lambda r: r["d"])
        holding = [r for r in here if r["peak_kPa"] <= 15.0]
        smallest = f"{holding[0]['d'] * 1e3:.1f} mm" if holding else "none up to 10 mm"
        near = min(here, key=lambda r: abs(r["d"] - d_cal))  # the grid's nearest to the rig
        table.append([f"{volume * 1e3:.3g} L", f"{near['peak_kPa']:.0f}", smallest])
    near_d = min({r["d"] for r in rows}, key=lambda d: abs(d - d_cal))
    header = ["tank V_t", f"peak at d = {near_d * 1e3:g} mm [kPa]", "smallest d holding 15 kPa"]
    return (
        f"The calibrated connection (A_t = {p.A_t:.3g} m², the rig of the paper) is "
        f"d = {d_cal * 1e3:.2f} mm. {len(rows)} cases.\n\n" + markdown_table(header, table)
    )


def robustness(rows: list[dict]) -> str:
    peak = np.array([r["peak_kPa"] for r in rows])
    p, low, high = exceedance(peak, 15.0)
    lines = [
        f"{len(rows)} cases: median peak {np.median(peak):.1f} kPa, 95th percentile "
        f"{np.percentile(peak, 95):.1f} kPa, largest {peak.max():.1f} kPa; "
        f"P(peak > 15 kPa) = {p:.3f} (95 % Wilson interval {low:.3f}-{high:.3f}).",
        "",
    ]
    axes = ["k_v_factor", "friction_factor", "P_s", "sigma_p"]
    table = [[a, f"{np.corrcoef([r[a] for r in rows], peak)[0, 1]:+.2f}"] for a in axes]
    lines.append(markdown_table(["axis", "correlation with the peak"], table))
    lines.append("")
    kv = np.array([r["k_v_factor"] for r in rows])
    bands = [(0.5, 1.0), (1.0, 1.2), (1.2, 1.35), (1.35, 1.5)]
    table = []
    for a, b in bands:
        inside = (kv >= a) & (kv < b) if b < 1.5 else (kv >= a)
        share, median = np.mean(peak[inside] > 15), np.median(peak[inside])
        table.append([f"{a:g}-{b:g}", str(int(inside.sum())), f"{share:.2f}", f"{median:.1f}"])
    header = ["k_v factor (b / b_datasheet)", "cases", "P(peak > 15 kPa)", "median peak [kPa]"]
    lines.append(markdown_table(header, table))
    return "\n".join(lines)


def gains(rows: list[dict]) -> str:
    paper = next(r for r in rows if r["G_e"] == 4e-5 and r["G_v"] == 1.5e-5)
    best_peak = min(rows, key=lambda r: r["peak_kPa"])
    best_cycle = min(rows, key=lambda r: r["limit_cycle_kPa"])

    def where(r):
        return f"G_e = {r['G_e']:.3g} 1/Pa, G_v = {r['G_v']:.3g} s/Pa"

    return (
        f"{len(rows)} cases. At the paper's gains ({where(paper)}): peak "
        f"{paper['peak_kPa']:.1f} kPa, limit cycle {paper['limit_cycle_kPa']:.1f} kPa peak to "
        f"peak. Smallest peak {best_peak['peak_kPa']:.1f} kPa at {where(best_peak)}; smallest "
        f"limit cycle {best_cycle['limit_cycle_kPa']:.1f} kPa at {where(best_cycle)}."
    )


SUMMARIES = {
    "conventional_sizing": sizing,
    "active_robustness": robustness,
    "gain_map": gains,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "studies")
    parser.add_argument("--workers", type=int)
    args = parser.parse_args()
    doc = DOC.read_text()
    for name, summarise in SUMMARIES.items():
        path, out = STUDIES / f"{name}.toml", args.out / name
        run = run_sweep(path, out, workers=args.workers, fmu_dir=FMUS, progress=print)
        print(f"{name}: {run.ran} run, {run.skipped} reused, {run.failed} failed")
        rows = study_rows(run.study, run.table, run.fmu_hash)
        shutil.copyfile(out / f"{name}.png", FIGURES / f"study_{name}.png")
        doc = replace_section(doc, name, summarise(rows))
    DOC.write_text(doc)
    print(f"wrote {DOC} and docs/figures/study_*.png")


if __name__ == "__main__":
    main()

"""Regenerate docs/controller.md's tables and figure from the monolithic reference.

Usage: python scripts/controller_report.py
"""

from __future__ import annotations

from pathlib import Path

from pncw_cosim.params import PARAMETERS_BY_NAME, SETTING_VELOCITIES, default_parameters
from pncw_cosim.physics.fuzzy import rule_table_markdown
from pncw_cosim.report.docgen import replace_section
from pncw_cosim.report.plots import pressure_by_velocity
from pncw_cosim.report.tables import markdown_table
from pncw_cosim.studies.calibration import BASELINE_GAINS
from pncw_cosim.studies.controller_studies import (
    error_budget,
    largest_variation,
    law_comparison,
    limit_cycle,
)

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "controller.md"
FIGURE = ROOT / "docs" / "figures" / "active_fsmc.png"
LAW_NAMES = {"fsmc": "fuzzy SMC (paper)", "smc": "boundary-layer SMC", "pi": "PI"}


def gains_section(p) -> str:
    rows = [
        [
            f"`{name}`",
            f"{p[name]:g}",
            PARAMETERS_BY_NAME[name].unit,
            PARAMETERS_BY_NAME[name].description,
        ]
        for names in BASELINE_GAINS.values()
        for name in names
    ]
    return markdown_table(["parameter", "value", "unit", "meaning"], rows)


def budget_section(p) -> str:
    rows = [[name, f"{peak / 1e3:.2f}"] for name, peak in error_budget(p)]
    return markdown_table(["configuration at 0.5 m/s", "largest abs(P_b - P_d) [kPa]"], rows)


def comparison_section(p, runs) -> str:
    rows = []
    for law, v, run in runs:
        force = max(m.force_variation for m in run.metrics.values())
        verdict = "yes" if largest_variation(run) <= 15e3 else "no"
        down, up = run.metrics["down"], run.metrics["up"]
        figures = [down.pressure_rise, down.pressure_drop, up.pressure_rise, up.pressure_drop]
        rows.append(
            [
                LAW_NAMES[law],
                f"{v:g}",
                *(f"{x / 1e3:.2f}" for x in figures),
                f"{force:.1f}",
                verdict,
            ]
        )
    header = [
        "law",
        "v [m/s]",
        "down: rise [kPa]",
        "down: drop [kPa]",
        "up: rise [kPa]",
        "up: drop [kPa]",
        "force variation [N]",
        "within 15 kPa",
    ]
    return markdown_table(header, rows)


def main() -> None:
    p = default_parameters()
    doc = DOC.read_text()
    doc = replace_section(doc, "rules", rule_table_markdown())
    doc = replace_section(doc, "gains", gains_section(p))
    print("error budget ...")
    doc = replace_section(doc, "budget", budget_section(p))
    print("limit cycle ...")
    rows = [[name, f"{ptp / 1e3:.2f}", f"{freq:.0f}"] for name, ptp, freq in limit_cycle(p)]
    header = ["fuzzy SMC at 0.1 m/s, upward stroke", "P_b peak-to-peak [kPa]", "frequency [Hz]"]
    doc = replace_section(doc, "limitcycle", markdown_table(header, rows))
    print("law comparison ...")
    runs = law_comparison(p, SETTING_VELOCITIES)
    doc = replace_section(doc, "comparison", comparison_section(p, runs))
    FIGURE.parent.mkdir(exist_ok=True)
    fsmc = [(v, r.t, r["P_b"], r["z"]) for law, v, r in runs if law == "fsmc"]
    pressure_by_velocity(fsmc, p.P_d, FIGURE, "Active method, fuzzy SMC (monolithic reference)")
    DOC.write_text(doc)
    print(f"wrote {DOC} and {FIGURE}")


if __name__ == "__main__":
    main()

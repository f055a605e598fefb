"""Regenerate docs/cosim.md's convergence table: max |dP_b| against the reference per base step.

Usage: python scripts/cosim_convergence.py
"""

from __future__ import annotations

from pathlib import Path

from pncw_cosim.components import COMPONENTS
from pncw_cosim.fmu.build import ensure_built
from pncw_cosim.params import SETTING_VELOCITIES
from pncw_cosim.report.docgen import replace_section
from pncw_cosim.report.tables import markdown_table
from pncw_cosim.studies.convergence import convergence, velocity_check

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    fmu_dir = ROOT / "fmus"
    ensure_built(fmu_dir, COMPONENTS)
    rows = []
    for method, h, wall, dP, dz in convergence(ROOT / "scenarios", fmu_dir):
        shown = ["failed"] * 2 if dP is None else [f"{dP / 1e3:.3f}", f"{dz * 1e3:.3f}"]
        rows.append([method, f"{h * 1e3:g}", *shown, f"{wall:.2f}"])
        print(rows[-1])
    header = ["method", "base step [ms]", "max abs(dP_b) [kPa]", "max abs(dz) [mm]", "wall [s]"]
    table = markdown_table(header, rows)
    doc = ROOT / "docs" / "cosim.md"
    text = replace_section(doc.read_text(), "convergence", table)
    rows = [
        [m, f"{h * 1e3:g}", f"{v:g}", f"{e / 1e3:.3f}"]
        for m, h, v, e in velocity_check(
            ROOT / "scenarios", fmu_dir, (1e-3, 2e-3), SETTING_VELOCITIES
        )
    ]
    header = ["method", "base step [ms]", "v [m/s]", "max abs(dP_b) [kPa]"]
    doc.write_text(replace_section(text, "velocities", markdown_table(header, rows)))


if __name__ == "__main__":
    main()

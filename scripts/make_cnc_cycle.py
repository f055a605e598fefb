"""Rewrite scenarios/cnc_cycle.csv, the drilling cycle's trajectory, and print its segments
(the [[segments]] of scenarios/cnc_cycle.toml).

Usage: python scripts/make_cnc_cycle.py
"""

from __future__ import annotations

from pathlib import Path

from pncw_cosim.studies.cnc_cycle import cycle, write_csv

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    path = write_csv(ROOT / "scenarios" / "cnc_cycle.csv")
    motion, segments = cycle()
    print(f"{path}: stop time {motion.stop_time:g} s")
    for name, start, end in segments:
        print(f'[[segments]]\nname = "{name}"\nfrom = {start:g}\nto = {end:g}')

"""Write the components' reference results to fmus/<Name>/in.csv and out.csv.

Usage: python scripts/make_reference_results.py
"""

from __future__ import annotations

from pathlib import Path

from pncw_cosim.studies.reference_results import CASES, reference_result, write_reference_csv

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    for name in CASES:
        folder = ROOT / "fmus" / name
        folder.mkdir(parents=True, exist_ok=True)
        inputs, outputs = reference_result(name)
        write_reference_csv(folder / "in.csv", inputs)
        write_reference_csv(folder / "out.csv", outputs)
        print(f"wrote {folder}/in.csv and out.csv ({len(inputs['time'])} rows)")


if __name__ == "__main__":
    main()

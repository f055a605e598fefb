"""Retune the baseline controllers (PI, boundary-layer SMC) on the calibrated plant.

Usage: python scripts/tune_baselines.py

Grid search on the full rig (all imperfections) at 0.5 m/s: the gains with the smallest
peak pressure variation that still settle with the gains doubled (6 dB gain margin).
Writes the gains to pncw_cosim/calibration.json.
"""

from __future__ import annotations

from pncw_cosim.params import default_parameters
from pncw_cosim.studies.calibration import BASELINE_GAINS, store_calibration, tune_baseline


def main() -> None:
    p = default_parameters()
    for law in BASELINE_GAINS:
        print(f"tuning {law} ...")
        gains = tune_baseline(p, law)
        print(f"{law}: {gains}")
        store_calibration(gains)


if __name__ == "__main__":
    main()

"""Run FMUs in this process (the compiled-physics tests start it in a subprocess per variant:
FMUs of one build share a private package name) and print, as JSON, every signal as hex floats:
``reference FOLDER NAME...`` each FMU on its reference input (with its instantiation messages),
``paper FOLDER METHOD:V...`` the rig's scenario METHOD at the setting velocity V [m/s]."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from pncw_cosim.studies.reference_results import CASES, read_csv

ROOT = Path(__file__).resolve().parents[1]


def run(path: Path, name: str) -> dict:
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    outputs = list(read_csv(ROOT / "fmus" / name / "out.csv"))[1:]
    signal = np.zeros(len(inputs["time"]), dtype=[(k, float) for k in inputs])
    for key, values in inputs.items():
        signal[key] = values
    messages: list[str] = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode(errors="replace"))

    result = simulate_fmu(
        str(path),
        stop_time=CASES[name][1],
        output_interval=1e-3,
        input=signal,
        start_values=dict(CASES[name][0]),
        output=outputs,
        debug_logging=True,
        logger=logger,
    )
    return {
        "outputs": {key: [float(v).hex() for v in result[key]] for key in outputs},
        "messages": messages,
    }


def paper_run(folder: Path, method: str, v: float) -> dict:
    from pncw_cosim.master import run_scenario

    result = run_scenario(
        ROOT / "scenarios" / f"{method}.toml",
        fmu_dir=folder,
        overrides={"motion.v_max": v},
        build=False,
        plots=False,
    )
    signals = {"time": result.t, **result.columns}
    return {key: [float(v).hex() for v in values] for key, values in signals.items()}


if __name__ == "__main__":
    mode, folder, *names = sys.argv[1:]
    if mode == "reference":
        found = {name: run(Path(folder) / f"{name}.fmu", name) for name in names}
    else:
        runs = [(run.partition(":")[0], float(run.partition(":")[2])) for run in names]
        found = {f"{m}:{v}": paper_run(Path(folder), m, v) for m, v in runs}
    print(json.dumps(found))

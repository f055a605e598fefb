"""Benchmark: two builds of the native FMUs side by side (say, before and after a runtime change).

Usage: python benchmarks/fast_path.py --before DIR --after DIR [--reps N] [--json PATH]

Each DIR holds the five FMUs of one build (`python build_fmus.py --out DIR`, run in a
checkout of the revision to compare). Measured in one run, the two builds interleaved (one
run of each per round, so that a change of the machine's load hits both alike):

- the active rig at 1 ms through our master in this process (run_scenario's steps without
  its results): CPU time of the whole run and of the stepping loop (between the first and
  the last progress call), wall time of the loop, per macro step;
- each FMU alone in a C host with no Python (benchmarks/step_host.c, the bundled
  interpreter), on its reference input: the median set, doStep and get of a step, and the
  host process's CPU time per step.

Reported as min / median / max over the rounds and the ratio before / after of the medians.
Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.parse
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmpy import read_model_description  # noqa: E402

from pncw_cosim.components import COMPONENTS  # noqa: E402
from pncw_cosim.master import prepare_scenario  # noqa: E402
from pncw_cosim.master.experiment import stop_time_of  # noqa: E402
from pncw_cosim.master.runner import run_scenario_object  # noqa: E402
from pncw_cosim.studies.reference_results import CASES  # noqa: E402

ACTIVE = ROOT / "scenarios" / "active.toml"
HOST = ROOT / "benchmarks" / "step_host.c"


def spread(values: list[float]) -> dict:
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


class LoopClock:
    """The progress callback (every 100 macro steps): this process's CPU time per macro step
    between its first and its last call, the stepping loop alone."""

    def __init__(self):
        self.first = self.last = None

    def __call__(self, k: int, n: int) -> None:
        mark = (k, time.process_time())
        self.first = self.first or mark
        self.last = mark

    def us_per_step(self) -> float:
        return (self.last[1] - self.first[1]) / (self.last[0] - self.first[0]) * 1e6


def rig(folders: dict[str, Path], reps: int) -> dict:
    """label -> CPU (the whole run; the loop alone) and loop wall time per macro step of the
    active rig; the first round (imports, extraction) dropped."""
    measures = ("cpu", "loop_cpu", "loop")
    found = {label: {m: [] for m in measures} for label in folders}
    for round_ in range(reps + 1):
        for label, folder in folders.items():
            clock = LoopClock()
            cpu = time.process_time()
            scenario = prepare_scenario(ACTIVE, fmu_dir=folder, build=False)
            run = run_scenario_object(scenario, stop_time_of(scenario), clock)
            cpu = time.process_time() - cpu
            if round_:
                steps = run.timing["macro_steps"]
                found[label]["cpu"].append(cpu / steps * 1e6)
                found[label]["loop_cpu"].append(clock.us_per_step())
                found[label]["loop"].append(run.timing["loop_s"] / steps * 1e6)
    return {label: {k: spread(v) for k, v in runs.items()} for label, runs in found.items()}


def compile_host(folder: Path) -> Path:
    import fmpy

    exe = folder / "step_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    cc = shutil.which("cc") or shutil.which("gcc")
    command = [cc, "-O2", "-Wall", "-I", str(headers), "-o", str(exe), str(HOST), "-ldl"]
    subprocess.run(command, check=True)
    return exe


def host_arguments(fmu: Path, folder: Path, name: str) -> list[str]:
    """step_host's arguments for the FMU extracted to folder, on its reference input."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    md = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    reference = ROOT / "fmus" / name
    inputs = (reference / "in.csv").read_text().splitlines()[0].split(",")[1:]
    outputs = (reference / "out.csv").read_text().splitlines()[0].split(",")[1:]
    outputs = [o for o in outputs if variables[o].type == "Real"]
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    options = [  # the Real ones are the defaults (h_max)
        f"{variables[k].valueReference}={v}"
        for k, v in CASES[name][0].items()
        if variables[k].type == "Integer"
    ]
    return [
        str(binary),
        "file://" + urllib.parse.quote(str(folder / "resources")),
        md.guid,
        str(reference / "in.csv"),
        "0.001",
        ",".join(str(variables[i].valueReference) for i in inputs),
        ",".join(str(variables[o].valueReference) for o in outputs),
        *options,
    ]


def per_fmu(folders: dict[str, Path], reps: int, scratch: Path) -> dict:
    """name -> label -> measure -> spread, from the C host, the builds interleaved."""
    exe = compile_host(scratch)
    environment = {"PATH": "/usr/bin:/bin", "TMPDIR": str(scratch)}
    found: dict = {}
    for name in COMPONENTS:
        arguments = {
            label: host_arguments(folder / f"{name}.fmu", scratch / label / name, name)
            for label, folder in folders.items()
        }
        for _ in range(reps):
            for label in folders:
                proc = subprocess.run(
                    [str(exe), *arguments[label]],
                    capture_output=True,
                    text=True,
                    env=environment,
                    timeout=600,
                )
                if proc.returncode:
                    raise SystemExit(f"step_host {name} ({label}): {proc.stderr[-2000:]}")
                for line in proc.stdout.splitlines():
                    key, value = line.split(": ")
                    runs = found.setdefault(name, {}).setdefault(label, {})
                    runs.setdefault(key, []).append(float(value))
    return {
        name: {label: {k: spread(v) for k, v in runs.items()} for label, runs in labels.items()}
        for name, labels in found.items()
    }


def table(results: dict) -> str:
    before, after = results["labels"]
    lines = [f"| measure | {before} | {after} | {before} / {after} |", "| --- | --- | --- | --- |"]

    def row(what: str, a: dict, b: dict) -> None:
        def text(s):
            return f"{s['median']:.2f} ({s['min']:.2f}-{s['max']:.2f})"

        lines.append(f"| {what} | {text(a)} | {text(b)} | {a['median'] / b['median']:.2f} |")

    for key, what in (
        ("cpu", "rig, CPU per macro step, whole run [us]"),
        ("loop_cpu", "rig, CPU per macro step, loop [us]"),
        ("loop", "rig, wall per macro step, loop [us]"),
    ):
        row(what, results["rig"][before][key], results["rig"][after][key])
    for name, labels in results["per_fmu"].items():
        keys = ("doStep_median", "set_median", "get_median", "cpu_per_step", "get_repeated")
        for key in (f"{k}_us" for k in (*keys, "set_repeated")):
            what = f"{name} {key[:-3].replace('_', ' ')} [us]"
            row(what, labels[before][key], labels[after][key])
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True)
    parser.add_argument("--after", type=Path, required=True)
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    folders = {"before": args.before.resolve(), "after": args.after.resolve()}
    with tempfile.TemporaryDirectory(prefix="pncw-fast-path-") as scratch:
        results = {
            "labels": list(folders),
            "rig": rig(folders, args.reps),
            "per_fmu": per_fmu(folders, args.reps, Path(scratch)),
        }
    print(table(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()

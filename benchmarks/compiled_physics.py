"""The compiled physics against the interpreted, in one process: CPU time per step of each
component model on its FMU's reference input (no FMI layer), interleaved rounds, min/median/max.

``python benchmarks/compiled_physics.py [--rounds N]`` (needs Cython and a C compiler: the
modules come from the build cache, compiled once). The compiled modules are loaded as an FMU
loads them: under a private package name, before the interpreted ones.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import statistics
import sys
import tempfile
import time
from pathlib import Path

from pncw_cosim.components import FMUS
from pncw_cosim.fmu import build, compiled
from pncw_cosim.fmu.compiled_choice import choose
from pncw_cosim.studies.reference_results import declared_options, read_csv

ROOT = Path(__file__).resolve().parents[1]
PRIVATE = "pncw_cosim_" + "b" * 12


def compiled_library(folder: Path) -> str:
    """The library's embedded files and the compiled physics under PRIVATE in folder; the
    loader's line."""
    for relative in build.embedded_files():
        target = folder / PRIVATE / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((build.LIBRARY / relative).read_bytes())
    for name, data in compiled.carried(PRIVATE).items():
        target = folder / name.removeprefix("resources/")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    package = folder / PRIVATE
    spec = importlib.util.spec_from_file_location(
        PRIVATE, package / "__init__.py", submodule_search_locations=[str(package)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[PRIVATE] = module
    spec.loader.exec_module(module)
    return choose(PRIVATE, folder / PRIVATE)


def stepper(package: str, fmu):
    """A function running the component's model once over its reference input."""
    params = importlib.import_module(f"{package}.params")
    component = importlib.import_module(f"{package}.components.{fmu.module}")
    options = {**declared_options(fmu.name), **fmu.reference_options}
    options["resources"] = str(ROOT / "scenarios")  # the shipped trajectory files
    model = component.MODEL(params.default_parameters(), options)
    columns = read_csv(ROOT / "fmus" / fmu.name / "in.csv")
    names = [n for n in columns if n != "time"]
    rows = [{n: float(columns[n][k]) for n in names} for k in range(len(columns["time"]))]
    h = 1e-3

    def run() -> int:
        model.reset(rows[0])
        for k, inputs in enumerate(rows):
            model.step(k * h, h, inputs)
            model.outputs((k + 1) * h, inputs)
        return len(rows)

    return run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    if compiled.unavailable():
        print(f"no compiled physics: {compiled.unavailable()}")
        return 1
    with tempfile.TemporaryDirectory() as scratch:
        print(compiled_library(Path(scratch)))
        print("| model | interpreted [us/step] | compiled [us/step] | ratio |")
        print("| --- | --- | --- | --- |")
        for fmu in FMUS:
            runs = {"interpreted": stepper("pncw_cosim", fmu), "compiled": stepper(PRIVATE, fmu)}
            times: dict[str, list[float]] = {k: [] for k in runs}
            for _ in range(args.rounds):  # interleaved: both see the same load
                for kind, run in runs.items():
                    start = time.thread_time()
                    steps = run()
                    times[kind].append((time.thread_time() - start) / steps * 1e6)
            cells = [
                f"{statistics.median(t):.2f} ({min(t):.2f}-{max(t):.2f})" for t in times.values()
            ]
            ratio = statistics.median(times["interpreted"]) / statistics.median(times["compiled"])
            print(f"| {fmu.name} | {cells[0]} | {cells[1]} | {ratio:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: compiled speed (the master's compiled loop, the FMUs' fast path and compiled
physics) against today's path, interleaved in one run.

Usage: python benchmarks/speed.py [--reps N] [--baseline REV] [--what LIST]

"Today" is revision REV (default: main) exported with git archive, its FMUs built by its own
code: the rig stepped by this master's Python loop (unchanged from REV) on them, and REV's
own `pncw-cosim paper`. "Now" is this checkout: its FMUs (with whatever fast path and
compiled physics it has) and the compiled loop. Every comparison runs its configurations
interleaved (one of each per round, so that a change of the machine's load hits all alike)
and keeps CPU time (the process's, FMUs included) and wall time with min, median and max:

- rig: the active rig at 1 ms, the stepping loop: today, now with the Python loop, now with
  the compiled loop; and the master alone (null FMUs, benchmarks/null_fmu.c) in both loops;
- fmus: each FMU's calls in a bare C host (benchmarks/dostep_host.c), today and now;
- paper: `pncw-cosim paper --no-plots` end to end in a child, today, now with the Python
  loop and now with the compiled loop;
- study: design-study cases (active rig, one override each) one after another in this
  process, as a worker runs them: cases per minute per worker;
- limit: each model's step called directly from Python (no FMI layer, no master) in this
  process, weighted by the rig's decimations: what the physics costs per macro step;
- profile: where an active run's time goes now (py-spy's samples of a child, own time).

Writes benchmarks/speed.json and the "Compiled speed" section of docs/performance.md. Not
part of the test suite; needs git, gcc and (for the profile) py-spy on PATH or in PY_SPY.
"""

from __future__ import annotations

import argparse
import collections
import importlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.parse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from null_fmus import build_null_fmus  # noqa: E402

from pncw_cosim.components import COMPONENTS, FMUS  # noqa: E402
from pncw_cosim.fmu.build import ensure_built  # noqa: E402
from pncw_cosim.fmu.native_build import fmi_headers  # noqa: E402
from pncw_cosim.master import load_scenario, run_scenario  # noqa: E402
from pncw_cosim.master.runner import run_scenario_object  # noqa: E402
from pncw_cosim.report.docgen import replace_section  # noqa: E402
from pncw_cosim.report.tables import markdown_table  # noqa: E402
from pncw_cosim.studies.reference_results import CASES, declared_options, read_csv  # noqa: E402

WORK = ROOT / "benchmarks" / ".speed"  # today's source and FMUs, this checkout's, the host
ACTIVE = ROOT / "scenarios" / "active.toml"
OUT_JSON = ROOT / "benchmarks" / "speed.json"
OUT_DOC = ROOT / "docs" / "performance.md"
COMMAND = "python benchmarks/speed.py"
WHAT = ("rig", "fmus", "paper", "study", "limit", "profile")


def stats(values) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def run(command, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(command, check=True, capture_output=True, text=True, **kw)


def source_revision(rev: str | None = None) -> str:
    """This checkout's revision (-dirty with uncommitted changes), or rev's short hash."""
    git = ["git", "-C", str(ROOT)]
    command = (
        [*git, "describe", "--always", "--dirty"]
        if rev is None
        else [*git, "rev-parse", "--short", rev]
    )
    return run(command).stdout.strip()


def prepare(baseline: str) -> dict[str, Path]:
    """today's source (git archive of baseline) with its FMUs, this checkout's FMUs, their
    null twins: the folders."""
    today = WORK / "today"
    shutil.rmtree(today, ignore_errors=True)
    (today / "src").mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", baseline], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(today / "src")], input=archive, check=True)
    env = {**os.environ, "PYTHONPATH": str(today / "src")}
    command = [sys.executable, "-m", "pncw_cosim.fmu.build", "--dest", str(today / "fmus")]
    run(command, cwd=today / "src", env=env)
    now = WORK / "now"
    ensure_built(now, COMPONENTS)
    build_null_fmus(now, WORK / "null", COMPONENTS)
    return {"today": today / "fmus", "now": now, "null": WORK / "null", "src": today / "src"}


def child_env(source: Path, **extra: str) -> dict:
    """A child's environment: source first on PYTHONPATH, then the rest of this process's
    PYTHONPATH (e.g. a Cython there: without it a child's FMU build would differ and
    rebuild the FMUs interpreted), this checkout left out."""
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    rest = [p for p in rest if Path(p).resolve() != ROOT]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(source), *rest]), **extra}


def _fingerprint(folder: Path) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in folder.glob("*.fmu")}


def rig(folders: dict, reps: int) -> dict:
    """The active rig's stepping loop in each configuration, interleaved."""
    configs = {
        "today (Python loop)": (folders["today"], "python"),
        "now, Python loop": (folders["now"], "python"),
        "now, compiled loop": (folders["now"], "compiled"),
        "master alone, Python loop": (folders["null"], "python"),
        "master alone, compiled loop": (folders["null"], "compiled"),
    }
    scenarios = {d: load_scenario(ACTIVE, fmu_dir=d) for d in {d for d, _ in configs.values()}}
    stop = 2.42  # s: the paper motion at 0.5 m/s (the scenario's metrics' stop time)
    samples = collections.defaultdict(list)
    for r in range(reps + 1):  # the first round pays the imports and the loop's build
        for label, (folder, loop) in configs.items():
            result = run_scenario_object(scenarios[folder], stop, loop=loop)
            assert result.timing["loop"] == loop, (label, result.timing)
            if r:
                samples[label].append(result.timing)
    out = {}
    for label, timings in samples.items():
        steps = timings[0]["macro_steps"]
        cpu = [t["loop_cpu_s"] for t in timings]
        wall = [t["loop_s"] for t in timings]
        out[label] = {
            "macro_steps": steps,
            "simulated_s": steps * 1e-3,
            "loop_cpu_s": stats(cpu),
            "loop_wall_s": stats(wall),
            "cpu_us_per_step": statistics.median(cpu) / steps * 1e6,
            "rtf_cpu": steps * 1e-3 / statistics.median(cpu),
            "rtf_cpu_range": [steps * 1e-3 / max(cpu), steps * 1e-3 / min(cpu)],
            "rtf_wall": steps * 1e-3 / statistics.median(wall),
        }
    return out


def _host(folder: Path) -> Path:
    exe = folder / "dostep_host"
    source = ROOT / "benchmarks" / "dostep_host.c"
    run(["gcc", "-O2", "-I", str(fmi_headers()), "-o", str(exe), str(source), "-ldl"])
    return exe


def _host_command(host: Path, folder: Path, name: str, reps: int) -> list[str]:
    """dostep_host's command for the FMU extracted to folder, on its reference input."""
    from fmpy import read_model_description

    md = read_model_description(str(folder / "modelDescription.xml"))
    variables = {v.name: v for v in md.modelVariables}
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    in_names = [k for k in inputs if k != "time"]
    out_names = [k for k in expected if k != "time" and variables[k].type == "Real"]
    options = [
        f"{variables[k].valueReference}={v}"
        for k, v in CASES[name][0].items()
        if variables[k].type == "Integer"
    ]
    return [
        str(host),
        str(folder / "binaries" / "linux64" / f"{name}.so"),
        "file://" + urllib.parse.quote(str(folder / "resources")),
        md.guid,
        str(ROOT / "fmus" / name / "in.csv"),
        "0.001",
        str(CASES[name][1]),
        ",".join(str(variables[k].valueReference) for k in in_names),
        ",".join(str(variables[k].valueReference) for k in out_names),
        str(reps),
        *options,
    ]


def fmus(folders: dict, reps: int) -> dict:
    """Each FMU's calls in the C host, today's and now's FMUs interleaved per FMU."""
    from fmpy import extract

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        host = _host(Path(tmp))
        for name in COMPONENTS:
            rows = collections.defaultdict(list)
            for _ in range(reps):
                for label in ("today", "now"):
                    folder = Path(tmp) / label / name
                    if not folder.exists():
                        extract(str(folders[label] / f"{name}.fmu"), str(folder))
                    lines = run(_host_command(host, folder, name, 3)).stdout.split("\n")
                    rows[label] += [list(map(float, ln.split())) for ln in lines if ln]
            out[name] = {
                label: {
                    key: stats([r[i] for r in values])
                    for i, key in enumerate(("all_us", "set_us", "doStep_us", "get_us"))
                }
                for label, values in rows.items()
            }
    return out


PAPER_IN_A_CHILD = """
import resource, sys
from pncw_cosim.cli import main

code = main(sys.argv[1:])
usage = resource.getrusage(resource.RUSAGE_SELF)
print("cpu_s", usage.ru_utime + usage.ru_stime)
sys.exit(code)
"""


def paper(folders: dict, reps: int) -> dict:
    """`pncw-cosim paper --no-plots` in a child: today's code and FMUs, now's in both loops."""
    configs = {
        "today": (folders["src"], folders["today"], {}),
        "now, Python loop": (ROOT, folders["now"], {"PNCW_COSIM_LOOP": "python"}),
        "now, compiled loop": (ROOT, folders["now"], {"PNCW_COSIM_LOOP": "compiled"}),
    }
    samples = collections.defaultdict(list)
    for _ in range(reps):
        for label, (source, fmu_dir, extra) in configs.items():
            env = child_env(source, **extra)
            before = _fingerprint(fmu_dir)
            with tempfile.TemporaryDirectory() as tmp:
                args = ["paper", "--out", tmp, "--scenarios", str(ROOT / "scenarios")]
                args += ["--fmu-dir", str(fmu_dir), "--no-plots"]
                start = time.perf_counter()
                proc = run([sys.executable, "-c", PAPER_IN_A_CHILD, *args], cwd=source, env=env)
                wall = time.perf_counter() - start
            if _fingerprint(fmu_dir) != before:  # its build differs: it measured a build
                raise RuntimeError(f"{label}: the paper job rebuilt the FMUs in {fmu_dir}")
            cpu = float(
                next(ln.split()[1] for ln in proc.stdout.splitlines() if ln[:6] == "cpu_s ")
            )
            samples[label].append((wall, cpu))
    return {
        label: {"wall_s": stats([w for w, _ in s]), "cpu_s": stats([c for _, c in s])}
        for label, s in samples.items()
    }


def study(folders: dict, reps: int, cases: int = 8) -> dict:
    """Design-study cases one after another in this process (a worker's work, without
    Dask's scheduling, about 3 ms a case): today's FMUs in the Python loop, now's compiled."""
    configs = {"today": (folders["today"], "python"), "now": (folders["now"], "compiled")}
    samples = collections.defaultdict(list)
    values = [2e-5 + 4e-5 * i / (cases - 1) for i in range(cases)]
    saved = os.environ.get("PNCW_COSIM_LOOP")
    try:
        for r in range(reps + 1):
            for label, (folder, loop) in configs.items():
                os.environ["PNCW_COSIM_LOOP"] = loop
                wall, cpu, parts = time.perf_counter(), time.process_time(), [0.0, 0.0]
                for value in values:
                    overrides = {"ctrl.G_e": value, "motion.v_max": 0.5}
                    result = run_scenario(
                        ACTIVE, fmu_dir=folder, build=False, overrides=overrides, plots=False
                    )
                    parts[0] += result.timing["setup_s"]
                    parts[1] += result.timing["loop_s"]
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                if r:
                    samples[label].append((wall / cases, cpu / cases, *parts))
    finally:
        os.environ.pop("PNCW_COSIM_LOOP", None)
        if saved is not None:
            os.environ["PNCW_COSIM_LOOP"] = saved
    out = {}
    for label, s in samples.items():
        wall, cpu = [w for w, *_ in s], [c for _, c, *_ in s]
        setup, loop = sum(x[2] for x in s), sum(x[3] for x in s)
        out[label] = {
            "case_wall_s": stats(wall),
            "case_cpu_s": stats(cpu),
            # of a case's wall time: unpacking and setting up the FMUs, the stepping loop
            "setup_share": setup / (sum(wall) * cases),
            "loop_share": loop / (sum(wall) * cases),
            "cases_per_min_wall": 60 / statistics.median(wall),
            "cases_per_min_cpu": 60 / statistics.median(cpu),
        }
    return out


def limit(reps: int) -> dict:
    """Each model's step and outputs called from Python on its FMU's reference input (no
    FMI layer, no master), interpreted and, where the compiled physics is built (its
    benchmark's loader, benchmarks/compiled_physics.py), compiled, interleaved: CPU
    microseconds per step, and the rig's per macro step (the instances' decimations)."""
    packages = {"interpreted": "pncw_cosim"}
    scratch = Path(tempfile.mkdtemp())
    try:
        import compiled_physics

        from pncw_cosim.fmu import compiled

        if compiled.unavailable() is None:
            compiled_physics.compiled_library(scratch)
            packages["compiled"] = compiled_physics.PRIVATE
    except ImportError:
        pass  # no compiled physics in this checkout
    times = collections.defaultdict(list)
    for fmu in FMUS:
        runs = {kind: _stepper(package, fmu) for kind, package in packages.items()}
        for _ in range(reps):
            for kind, step in runs.items():
                start = time.process_time()
                steps = step()
                times[kind, fmu.name].append((time.process_time() - start) / steps * 1e6)
    shutil.rmtree(scratch, ignore_errors=True)
    per_model = {
        kind: {fmu.name: stats(times[kind, fmu.name]) for fmu in FMUS} for kind in packages
    }
    scenario = load_scenario(ACTIVE, fmu_dir=WORK / "now")
    rig_us = {
        kind: sum(us[i.fmu]["median"] / i.decimation for i in scenario.instances.values())
        for kind, us in per_model.items()
    }
    return {"per_model_us": per_model, "rig_us_per_macro_step": rig_us}


def _stepper(package: str, fmu):
    """A function stepping the component's model (from package) over its reference input
    once; returns the steps."""
    params = importlib.import_module(f"{package}.params")
    module = importlib.import_module(f"{package}.components.{fmu.module}")
    options = {**declared_options(fmu.name), **fmu.reference_options}
    options["resources"] = str(ROOT / "scenarios")  # the shipped trajectory files
    model = module.MODEL(params.default_parameters(), options)
    columns = read_csv(ROOT / "fmus" / fmu.name / "in.csv")
    names = [n for n in columns if n != "time"]
    rows = [{n: float(columns[n][k]) for n in names} for k in range(len(columns["time"]))]

    def run() -> int:
        model.reset(rows[0])
        for k, inputs in enumerate(rows):
            model.step(k * 1e-3, 1e-3, inputs)
            model.outputs((k + 1) * 1e-3, inputs)
        return len(rows)

    return run


PROFILED = """
import sys
from pncw_cosim.master import load_scenario
from pncw_cosim.master.runner import run_scenario_object
scenario = load_scenario(sys.argv[1], fmu_dir=sys.argv[2])
for _ in range(int(sys.argv[3])):
    run_scenario_object(scenario, 2.42)
"""


def profile(folders: dict, runs: int = 6, top: int = 16) -> dict:
    """py-spy's samples (--native) of a child stepping the active rig now (compiled loop),
    those inside the stepping loop: the share by the innermost Python function (native
    frames below it, CPython's own included, count as its own time) and by its file; a
    sample with no Python frame inside the loop counts for the C library it is in."""
    spy = os.environ.get("PY_SPY") or shutil.which("py-spy")
    if spy is None:
        return {"skipped": "py-spy not found (PY_SPY or PATH)"}
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "samples.txt"
        command = [spy, "record", "--native", "-r", "400", "-f", "raw", "-o", str(raw), "--"]
        command += [sys.executable, "-c", PROFILED, str(ACTIVE), str(folders["now"]), str(runs)]
        # (py-spy 0.4.2 may end with "No child process" after writing its samples)
        subprocess.run(command, cwd=ROOT, env=child_env(ROOT), capture_output=True)
        functions, files, total = collections.Counter(), collections.Counter(), 0
        for line in raw.read_text().splitlines():
            stack, _, count = line.rpartition(" ")
            frames = stack.split(";")
            inside = [i for i, f in enumerate(frames) if f.startswith("pncw_loop_run ")]
            if not inside:
                continue  # set-up, initialisation, imports: outside the stepping loop
            n, frames = int(count), frames[inside[0] :]
            total += n
            own = [f for f in frames if ".py:" in f or ".cpython-" in f]  # compiled modules
            function, where = _frame(own[-1] if own else frames[-1])
            functions[f"{function} ({where})"] += n
            files[where] += n
    return {
        "samples": total,
        "functions": [[name, n / total] for name, n in functions.most_common(top)],
        "files": [[name, n / total] for name, n in files.most_common(top)],
    }


def _frame(frame: str) -> tuple[str, str]:
    """(function, place): the place a file below the package (its hash-named copy inside an
    FMU cut away) or a C library's name."""
    function, _, where = frame.partition(" (")
    where = where.rstrip(")").rpartition(":")[0] if ".py:" in where else where.rstrip(")")
    if ".cpython-" in where:  # a compiled module (Cython): no symbols, named by its file
        return "(compiled)", f"{Path(where).name.partition('.cpython-')[0]} (compiled module)"
    parts = Path(where).parts
    for anchor in ("physics", "components", "fmu", "master"):
        if anchor in parts:
            return function, "/".join(parts[parts.index(anchor) :])
    return function, Path(where).name


def render(results: dict) -> str:
    lines = [
        "## Compiled speed",
        "",
        f"Generated by `{COMMAND}` on {results['machine']}: revision {results['revision']} "
        f'("now": {results["combination"]}) against {results["baseline"]} ("today"), '
        f"{results['reps']} repetitions, the configurations of each table interleaved; "
        "CPU time of the process (FMUs included), median (min–max); the machine's load "
        f"average {_loads(results)} during the run (other jobs on its 2 cores).",
        "",
    ]
    if "rig" in results:
        lines += ["Active rig, 1 ms, 2.42 s simulated, the stepping loop:", ""]
        rows = [
            [
                label,
                _s(r["loop_cpu_s"], 3),
                f"{r['cpu_us_per_step']:.1f}",
                f"{r['rtf_cpu']:.0f} ({r['rtf_cpu_range'][0]:.0f}–{r['rtf_cpu_range'][1]:.0f})",
                f"{r['rtf_wall']:.0f}",
            ]
            for label, r in results["rig"].items()
        ]
        header = [
            "configuration",
            "loop CPU [s]",
            "CPU [us/step]",
            "real-time factor (CPU)",
            "real-time factor (wall)",
        ]
        lines += [markdown_table(header, rows), ""]
    if "fmus" in results:
        lines += [
            "Each FMU alone in a bare C host (benchmarks/dostep_host.c), reference "
            "inputs, 1 ms steps, CPU time per call (the process's CPU clock read around "
            "each, the cost of a read subtracted; a call cheaper than that read's noise "
            "would come out below zero and is shown as 0.00) and per step of the three:",
            "",
        ]
        rows = [
            [
                name,
                label,
                _s(v["doStep_us"], 2, 0.0),
                _s(v["set_us"], 2, 0.0),
                _s(v["get_us"], 2, 0.0),
                _s(v["all_us"], 2, 0.0),
            ]
            for name, entry in results["fmus"].items()
            for label, v in entry.items()
        ]
        header = ["FMU", "build", "doStep [us]", "setReal [us]", "getReal [us]", "step [us]"]
        lines += [markdown_table(header, rows), ""]
    if "paper" in results:
        lines += ["`pncw-cosim paper --no-plots` (ten runs) end to end, in a child:", ""]
        rows = [
            [label, _s(v["cpu_s"], 2), _s(v["wall_s"], 2)] for label, v in results["paper"].items()
        ]
        lines += [markdown_table(["configuration", "CPU [s]", "wall [s]"], rows), ""]
    if "study" in results:
        lines += [
            "Design-study cases (active rig, 2.42 s each) one after another in one "
            "process, as a worker runs them (Dask adds about 3 ms a case):",
            "",
        ]
        rows = [
            [
                label,
                f"{v['setup_share'] * 100:.0f} / {v['loop_share'] * 100:.0f} %",
                _s(v["case_cpu_s"], 3),
                f"{v['cases_per_min_cpu']:.0f}",
                f"{v['cases_per_min_wall']:.0f}",
            ]
            for label, v in results["study"].items()
        ]
        lines += [
            markdown_table(
                [
                    "FMUs and loop",
                    "set-up / loop share of the wall time",
                    "CPU per case [s]",
                    "cases/min (CPU)",
                    "cases/min (wall)",
                ],
                rows,
            ),
            "",
        ]
    if "limit" in results:
        lim = results["limit"]
        kinds = list(lim["per_model_us"])
        lines += [
            "The limit: each model's step and outputs called directly from Python (no FMI "
            "layer, no master), CPU per step:",
            "",
        ]
        names = list(lim["per_model_us"][kinds[0]])
        rows = [[name, *(_s(lim["per_model_us"][k][name], 2) for k in kinds)] for name in names]
        rows.append(
            [
                "the rig per macro step (controller every 10th)",
                *(f"{lim['rig_us_per_macro_step'][k]:.1f}" for k in kinds),
            ]
        )
        header = ["model", *(f"{k} [us]" for k in kinds)]
        lines += [markdown_table(header, rows), ""]
    if "profile" in results and "files" in results["profile"]:
        prof = results["profile"]
        lines += [
            f"Where the compiled loop's time goes now (py-spy --native, {prof['samples']} "
            "samples inside the loop; the innermost Python function's or compiled module's "
            "own time, the interpreter's C frames below it included), by file and by "
            "function:",
            "",
            "```",
            *[f"{share * 100:5.1f} %  {name}" for name, share in prof["files"]],
            "",
            *[f"{share * 100:5.1f} %  {name}" for name, share in prof["functions"]],
            "```",
            "",
        ]
    lines += targets(results)
    notes = ROOT / "benchmarks" / "speed_notes.md"  # the reading of these figures, by hand
    if notes.is_file():
        lines += ["", notes.read_text().strip()]
    return "\n".join(lines).rstrip() + "\n"


def _met(value: float, goal: float, more: bool = True) -> str:
    return "met" if (value >= goal if more else value <= goal) else "not met"


def targets(results: dict) -> list[str]:
    """The project's speed targets beside what this run measured (the parts it measured)."""
    out = ["Against the targets (CPU time medians):", ""]
    rig_rows = results.get("rig", {})
    now, today = rig_rows.get("now, compiled loop"), rig_rows.get("today (Python loop)")
    if now and today:
        ratio = today["loop_cpu_s"]["median"] / now["loop_cpu_s"]["median"]
        out += [
            f"- active rig, stepping loop >= 100x real time: {now['rtf_cpu']:.0f}x "
            f"({_met(now['rtf_cpu'], 100)}); >= 7x today's in the same run: {ratio:.1f}x "
            f"({_met(ratio, 7)})"
        ]
    if "fmus" in results:
        dostep = {n: e["now"]["doStep_us"]["median"] for n, e in results["fmus"].items()}
        plant = dostep.pop("CylinderTank", float("nan"))
        worst = max(dostep, key=dostep.get)
        out += [
            f"- doStep in a C host <= 3 us (plant): {plant:.1f} us ({_met(plant, 3, False)}); "
            f"<= 1 us (the others): at most {dostep[worst]:.1f} us, {worst} "
            f"({_met(dostep[worst], 1, False)})"
        ]
    if "paper" in results:
        paper = results["paper"]
        ratio = paper["today"]["cpu_s"]["median"] / paper["now, compiled loop"]["cpu_s"]["median"]
        out += [f"- `pncw-cosim paper` >= 3x faster: {ratio:.1f}x CPU ({_met(ratio, 3)})"]
    if "study" in results:
        study = results["study"]
        ratio = study["now"]["cases_per_min_cpu"] / study["today"]["cases_per_min_cpu"]
        out += [
            f"- design-study cases per minute per worker >= 5x: {ratio:.1f}x ({_met(ratio, 5)})"
        ]
    if "limit" in results and now:
        kinds = results["limit"]["rig_us_per_macro_step"]
        kind = "compiled" if "compiled" in kinds else "interpreted"
        lim = kinds[kind]
        out += [
            f"- the limit: the rig's models alone ({kind}) cost {lim:.1f} us per macro step, "
            f"the compiled loop's run {now['cpu_us_per_step']:.1f} us: "
            f"{now['cpu_us_per_step'] / lim:.2f} times the models alone"
        ]
    return out


def _loads(results: dict) -> str:
    loads = results.get("load_average") or [float("nan")]
    return f"{min(loads):.1f}–{max(loads):.1f}"


def _s(s: dict, digits: int, floor: float | None = None) -> str:
    """median (min–max); floor: values below it shown as it (a per-call time less than the
    noise of the clock read subtracted from it comes out below zero)."""
    low = (lambda v: v) if floor is None else (lambda v: max(v, floor))
    median, least, most = low(s["median"]), low(s["min"]), low(s["max"])
    return f"{median:.{digits}f} ({least:.{digits}f}–{most:.{digits}f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5, help="repetitions per timing (5)")
    parser.add_argument("--baseline", default="main", help="today's revision (main)")
    parser.add_argument("--what", default=",".join(WHAT), help="which measurements")
    parser.add_argument("--combination", default="this branch", help="what 'now' holds")
    args = parser.parse_args()
    what = args.what.split(",")
    folders = prepare(args.baseline)
    results = {
        "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()})",
        "revision": source_revision(),
        "baseline": f"{args.baseline} ({source_revision(args.baseline)})",
        "combination": args.combination,
        "reps": args.reps,
        "load_average": [os.getloadavg()[0]],
    }
    steps = {
        "rig": lambda: rig(folders, args.reps),
        "fmus": lambda: fmus(folders, args.reps),
        "paper": lambda: paper(folders, max(1, args.reps // 2)),
        "study": lambda: study(folders, max(1, args.reps // 2)),
        "limit": lambda: limit(args.reps),
        "profile": lambda: profile(folders),
    }
    for name in what:
        print(f"{name} ...", flush=True)
        results[name] = steps[name]()
        results["load_average"].append(os.getloadavg()[0])
        OUT_JSON.write_text(json.dumps(results, indent=2) + "\n")
    OUT_DOC.write_text(replace_section(OUT_DOC.read_text(), "speed", render(results)))
    print(render(results))
    os._exit(0)  # (as run.py: nothing to tear down that an exit could trip over)


if __name__ == "__main__":
    main()

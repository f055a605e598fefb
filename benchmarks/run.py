"""Benchmark: co-simulation speed and accuracy against the reference, the FMI floor, libcosim.

Usage: python benchmarks/run.py [--reps N]

Measures in one process on this machine and writes benchmarks/results.json and
docs/performance.md. Every timing is repeated (--reps), the runs of the FMU sets compared
interleaved (one of each per round, so that a change of the machine's load hits all alike),
and recorded as wall and CPU time (this process's, time.process_time) with min, median and
max. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import cProfile
import ctypes
import io
import json
import os
import platform
import pstats
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from null_fmus import build_null_fmus  # noqa: E402

from pncw_cosim.components import COMPONENTS  # noqa: E402
from pncw_cosim.fmu.build import ensure_built  # noqa: E402
from pncw_cosim.master import load_scenario, run_scenario  # noqa: E402
from pncw_cosim.master.osp import osp_from_scenario, run_libcosim  # noqa: E402
from pncw_cosim.params import default_parameters  # noqa: E402
from pncw_cosim.report.tables import markdown_table  # noqa: E402
from pncw_cosim.studies.convergence import convergence  # noqa: E402
from pncw_cosim.studies.reference import simulate  # noqa: E402
from pncw_cosim.studies.reference_results import CASES, read_csv  # noqa: E402

SCENARIOS = ROOT / "scenarios"
FMUS = ROOT / "fmus"
RUNTIMES = ("native", "pythonfmu")
#: per runtime: the FMUs and their pass-through twins (the native FMUs are the default build)
FMU_DIRS = {"native": FMUS, "pythonfmu": ROOT / "benchmarks" / ".pythonfmu"}
PASSTHROUGH_DIRS = {rt: ROOT / "benchmarks" / f".passthrough-{rt}" for rt in RUNTIMES}
PASSTHROUGH = PASSTHROUGH_DIRS["native"]
NULL = ROOT / "benchmarks" / ".null"  # null twins: the masters alone (null_fmus.py)
OUT_JSON = ROOT / "benchmarks" / "results.json"
OUT_DOC = ROOT / "docs" / "performance.md"
COMMAND = "python benchmarks/run.py"


def source_revision() -> str:
    """The git revision measured (with -dirty for uncommitted changes)."""
    command = ["git", "-C", str(ROOT), "describe", "--always", "--dirty"]
    proc = subprocess.run(command, capture_output=True, text=True)
    return proc.stdout.strip() or "unknown"


def stats(values):
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
    }


def timed(function):
    """(result, wall seconds, CPU seconds of this process) of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def timed_runs(scenario: Path, fmu_dirs: dict, reps: int, **kw) -> dict:
    """label -> (last run, wall, loop, CPU stats) of the scenario on each FMU folder, the
    folders' runs interleaved; the first round pays the one-off imports and is dropped."""
    rounds = []
    for _ in range(reps + 1):
        rounds.append(
            {
                label: timed(lambda d=folder: run_scenario(scenario, fmu_dir=d, build=False, **kw))
                for label, folder in fmu_dirs.items()
            }
        )
    out = {}
    for label in fmu_dirs:
        runs = [r[label] for r in rounds[1:]]
        wall = [run.timing["setup_s"] + run.timing["loop_s"] for run, _, _ in runs]
        loop = [run.timing["loop_s"] for run, _, _ in runs]
        cpu = [c for _, _, c in runs]
        out[label] = (runs[-1][0], stats(wall), stats(loop), stats(cpu))
    return out


def speed(reps: int, runtime: str) -> dict:
    out = {}
    fmus, passthrough = FMU_DIRS[runtime], PASSTHROUGH_DIRS[runtime]
    for method in ("conventional", "active"):
        folders = {"fmus": fmus, "floor": passthrough, "null": NULL}
        timings = timed_runs(SCENARIOS / f"{method}.toml", folders, reps)
        run, wall, loop, cpu = timings["fmus"]
        _, floor_wall, floor_loop, _ = timings["floor"]
        _, _, null_loop, _ = timings["null"]
        references = [timed(lambda m=method: simulate(default_parameters(), m)) for _ in range(3)]
        ref = references[-1][0]
        sim = float(run.t[-1])
        steps = run.timing["macro_steps"]
        out[method] = {
            "simulated_s": sim,
            "macro_steps": steps,
            "wall_s": wall,
            "loop_s": loop,
            "cpu_s": cpu,
            "real_time_factor": sim / wall["median"],
            "real_time_factor_range": [sim / wall["max"], sim / wall["min"]],
            "floor_wall_s": floor_wall,
            "floor_loop_s": floor_loop,
            "ratio_to_floor_wall": wall["median"] / floor_wall["median"],
            "ratio_to_floor_loop": loop["median"] / floor_loop["median"],
            "floor_us_per_macro_step": floor_loop["median"] / steps * 1e6,
            "master_us_per_macro_step": null_loop["median"] / steps * 1e6,
            "us_per_macro_step": loop["median"] / steps * 1e6,
            "reference_wall_s": stats([w for _, w, _ in references]),
            "reference_cpu_s": stats([c for _, _, c in references]),
            "max_dP_b_vs_reference_Pa": float(np.max(np.abs(run["plant.P_b"] - ref["P_b"]))),
        }
    return out


def per_fmu_cost(runtime: str, n: int = 2000) -> dict:
    """Microseconds per doStep (and per set/get) of each FMU alone, on its reference input."""
    sys.path.insert(0, str(ROOT / "tests"))
    from fmi_host import load

    out = {}
    for folder, label in ((FMU_DIRS[runtime], "real"), (PASSTHROUGH_DIRS[runtime], "passthrough")):
        for name in COMPONENTS:
            inst = load(folder / f"{name}.fmu", f"bench-{runtime}-{label}-{name}")
            inst.initialise(**CASES[name][0])
            inputs = read_csv(ROOT / "fmus" / name / "in.csv")
            keys = [k for k in inputs if k != "time"]
            vr_in = (ctypes.c_uint * len(keys))(*[inst.vr[k] for k in keys])
            val_in = (ctypes.c_double * len(keys))()
            outs = [
                v
                for v, t in inst.types.items()
                if t == "Real" and v not in keys and v in read_csv(ROOT / "fmus" / name / "out.csv")
            ]
            vr_out = (ctypes.c_uint * len(outs))(*[inst.vr[k] for k in outs])
            val_out = (ctypes.c_double * len(outs))()
            fmu, rows = inst.fmu, len(inputs["time"])
            t_set = t_step = t_get = 0.0
            for k in range(n):
                for j, key in enumerate(keys):
                    val_in[j] = inputs[key][k % rows]
                a = time.perf_counter()
                fmu.fmi2SetReal(fmu.component, vr_in, len(keys), val_in)
                b = time.perf_counter()
                fmu.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
                c = time.perf_counter()
                fmu.fmi2GetReal(fmu.component, vr_out, len(outs), val_out)
                d = time.perf_counter()
                t_set, t_step, t_get = t_set + b - a, t_step + c - b, t_get + d - c
            out.setdefault(name, {})[label] = {
                "set_us": t_set / n * 1e6,
                "doStep_us": t_step / n * 1e6,
                "get_us": t_get / n * 1e6,
            }
    return out


def bookkeeping(speed_rows: dict) -> dict:
    """Per macro step: the floor, the master alone (null FMUs) and what the pass-through
    FMUs' calls cost inside them (the difference), per call too."""
    out = {}
    for method, row in speed_rows.items():
        scenario = load_scenario(SCENARIOS / f"{method}.toml", fmu_dir=PASSTHROUGH)
        calls = sum(3 / inst.decimation for inst in scenario.instances.values())  # set, do, get
        inside = row["floor_us_per_macro_step"] - row["master_us_per_macro_step"]
        out[method] = {
            "floor_us": row["floor_us_per_macro_step"],
            "fmi_calls_us": inside,
            "master_us": row["master_us_per_macro_step"],
            "calls": calls,
            "us_per_call": inside / calls,
        }
    return out


def libcosim(reps: int) -> dict:
    """libcosim on the active rig and on its pass-through twin, against our Jacobi master."""
    out = {}
    stop = float(run_scenario(SCENARIOS / "active.toml", fmu_dir=FMUS, build=False).t[-1])
    with tempfile.TemporaryDirectory() as tmp:
        jacobi = Path(tmp) / "active.toml"
        jacobi.write_text(
            (SCENARIOS / "active.toml")
            .read_text()
            .replace('coupling = "gauss-seidel"', 'coupling = "jacobi"')
        )
        for label, fmu_dir in (("real", FMUS), ("passthrough", PASSTHROUGH), ("null", NULL)):
            walls, samples = [], None
            for i in range(reps):
                folder = Path(tmp) / f"{label}{i}"
                osp_from_scenario(SCENARIOS / "active.toml", fmu_dir, folder)
                wall, samples = run_libcosim(folder, stop, "plant", "P_b")
                walls.append(wall)
            ours, wall, loop, _ = timed_runs(jacobi, {label: fmu_dir}, reps)[label]
            steps = ours.timing["macro_steps"]
            entry = {
                "libcosim_wall_s": stats(walls),
                "libcosim_us_per_macro_step": statistics.median(walls) / steps * 1e6,
                "ours_jacobi_loop_s": loop,
                "ours_us_per_macro_step": loop["median"] / steps * 1e6,
            }
            if label == "real":
                diff = np.array(samples) - ours["plant.P_b"][1:]
                entry["max_dP_b_vs_ours_Pa"] = float(np.max(np.abs(diff)))
            out[label] = entry
    return out


def accuracy_against_cost() -> list:
    rows = convergence(SCENARIOS, FMUS)
    return [
        {"method": m, "base_step_ms": h * 1e3, "wall_s": w, "max_dP_b_Pa": dP, "max_dz_m": dz}
        for m, h, w, dP, dz in rows
    ]


PAPER_IN_A_CHILD = """
import resource, sys
from pncw_cosim.cli import main

code = main(sys.argv[1:])
usage = resource.getrusage(resource.RUSAGE_SELF)
print("peak_kib", usage.ru_maxrss)
print("cpu_s", usage.ru_utime + usage.ru_stime)
sys.exit(code)
"""


def _paper_in_a_child() -> dict[str, float]:
    """One `pncw-cosim paper` (no figures) in a child: its wall time, its own CPU time and
    peak resident memory (RUSAGE_CHILDREN would give the largest of every child)."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        args = ["paper", "--out", tmp, "--scenarios", str(SCENARIOS), "--fmu-dir", str(FMUS)]
        proc = subprocess.run(
            [sys.executable, "-c", PAPER_IN_A_CHILD, *args, "--no-plots"],
            check=True,
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        wall = time.perf_counter() - start
    found = dict(ln.split() for ln in proc.stdout.splitlines() if ln.startswith(("peak", "cpu")))
    return {"wall": wall, "cpu": float(found["cpu_s"]), "peak_kib": int(found["peak_kib"])}


def memory(reps: int = 3) -> dict:
    """The paper job, reps times: peak resident memory, wall and CPU time."""
    runs = [_paper_in_a_child() for _ in range(reps)]
    return {
        "paper_peak_rss_MiB": max(r["peak_kib"] for r in runs) / 1024,
        "paper_wall_s": stats([r["wall"] for r in runs]),
        "paper_cpu_s": stats([r["cpu"] for r in runs]),
    }


def profile_top(n: int = 12) -> list[str]:
    profiler = cProfile.Profile()
    profiler.enable()
    run_scenario(SCENARIOS / "active.toml", fmu_dir=FMUS, build=False)
    profiler.disable()
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(n)
    lines = [ln for ln in stream.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith("ncalls"))
    return [_short(ln) for ln in lines[start : start + n + 1]]


def _short(line: str) -> str:
    """Profile line with the temporary extraction folders and install prefixes cut away."""
    return re.sub(r"\S*/(pncw_cosim_[0-9a-f]+|site-packages|main)/", "", line)


def render(results: dict) -> str:
    lc, per_runtime = results["libcosim"], results["runtimes"]
    lines = [
        "# Performance",
        "",
        f"Generated by `{COMMAND}` on {results['machine']} (revision {results['revision']});",
        f"figures from one process run, {results.get('reps', '?')} repetitions per timing, the",
        "runs of the FMU sets compared interleaved (one of each per round); wall time and the",
        "process's CPU time, medians with min-max. On a machine loaded by other jobs the wall",
        "times grow and spread (the CPU times less): compare figures taken in one run. Both",
        "FMU runtimes side by side: native (the default: this project's C runtime, here in",
        "the benchmark's own Python) and pythonfmu's C++ wrapper.",
        "",
        "## The paper scenarios at the default step (1 ms)",
        "",
    ]
    rows = []
    for runtime, entry in per_runtime.items():
        for method, r in entry["speed"].items():
            w, f, c = r["wall_s"], r["floor_wall_s"], r.get("cpu_s")
            spread = f"{w['median']:.3f} ({w['min']:.3f}-{w['max']:.3f})"
            cpu = f"{c['median']:.3f} ({c['min']:.3f}-{c['max']:.3f})" if c else "-"
            low, high = r.get("real_time_factor_range", [r["real_time_factor"]] * 2)
            rows.append(
                [
                    runtime,
                    method,
                    f"{r['simulated_s']:g}",
                    spread,
                    cpu,
                    f"{r['real_time_factor']:.2f} ({low:.2f}-{high:.2f})",
                    f"{f['median']:.3f}",
                    f"{r['ratio_to_floor_wall']:.2f}",
                    f"{r['us_per_macro_step']:.0f}",
                    f"{r['floor_us_per_macro_step']:.0f}",
                    f"{r['ratio_to_floor_loop']:.2f}",
                    f"{r['reference_wall_s']['median']:.3f}",
                    f"{r['max_dP_b_vs_reference_Pa']:.0f}",
                ]
            )
    header = [
        "runtime",
        "scenario",
        "simulated [s]",
        "wall [s]",
        "CPU [s]",
        "real-time factor",
        "floor wall [s]",
        "ratio to floor",
        "loop [us/step]",
        "floor loop [us/step]",
        "loop ratio",
        "reference wall [s]",
        "max abs(dP_b) vs reference [Pa]",
    ]
    lines.append(markdown_table(header, rows))
    lines += [
        "",
        "Wall time is the whole `run_scenario` call (loading, instantiation, "
        "initialisation, stepping, metrics); the loop columns are the stepping loop "
        "alone. The floor is the same master, wiring and step grid with pass-through "
        "twins of the FMUs (same variables, built the same way, no physics).",
        "",
        "## Per FMU (alone, 1 ms steps, reference inputs)",
        "",
    ]
    rows = [
        [
            runtime,
            name,
            *(
                f"{c[kind][call]:.1f}"
                for kind in ("real", "passthrough")
                for call in ("doStep_us", "set_us", "get_us")
            ),
        ]
        for runtime, entry in per_runtime.items()
        for name, c in entry["per_fmu"].items()
    ]
    header = [
        "runtime",
        "FMU",
        "doStep [us]",
        "setReal [us]",
        "getReal [us]",
        "pass-through doStep [us]",
        "setReal [us]",
        "getReal [us]",
    ]
    lines.append(markdown_table(header, rows))
    lines += [
        "",
        "Per macro step: the floor; the master alone, stepping null FMUs (the "
        "pass-through twins' model descriptions over a C binary, `benchmarks/"
        "null_fmu.c`, that returns at once); the difference, spent inside the "
        "pass-through FMUs' calls (the runtime, the GIL, the slave's Python method), also "
        "per call:",
        "",
    ]
    rows = [
        [
            runtime,
            m,
            f"{b['floor_us']:.0f}",
            f"{b['master_us']:.0f}",
            f"{b['fmi_calls_us']:.0f}",
            f"{b['calls']:.1f}",
            f"{b['us_per_call']:.2f}",
        ]
        for runtime, entry in per_runtime.items()
        for m, b in entry["bookkeeping"].items()
    ]
    header = [
        "runtime",
        "scenario",
        "floor [us]",
        "master alone [us]",
        "inside the FMI calls [us]",
        "calls",
        "per call [us]",
    ]
    lines.append(markdown_table(header, rows))
    lines += ["", "## libcosim (libcosimpy), active rig, Jacobi coupling, same steps", ""]
    rows = [
        [
            label,
            f"{e['libcosim_wall_s']['median']:.3f}",
            f"{e['libcosim_us_per_macro_step']:.0f}",
            f"{e['ours_us_per_macro_step']:.0f}",
            f"{e['libcosim_us_per_macro_step'] / e['ours_us_per_macro_step']:.2f}",
            f"{e['max_dP_b_vs_ours_Pa']:.0f}" if "max_dP_b_vs_ours_Pa" in e else "-",
        ]
        for label, e in lc.items()
    ]
    lines.append(
        markdown_table(
            [
                "FMUs",
                "libcosim wall [s]",
                "libcosim [us/step]",
                "our master, loop [us/step]",
                "libcosim / ours",
                "max abs(dP_b) libcosim vs ours [Pa]",
            ],
            rows,
        )
    )
    lines += ["", "## Accuracy against cost", ""]
    rows = [
        [
            r["method"],
            f"{r['base_step_ms']:g}",
            f"{r['wall_s']:.2f}",
            "failed" if r["max_dP_b_Pa"] is None else f"{r['max_dP_b_Pa'] / 1e3:.3f}",
        ]
        for r in results["accuracy"]
    ]
    lines.append(
        markdown_table(
            ["scenario", "base step [ms]", "wall [s]", "max abs(dP_b) vs reference [kPa]"], rows
        )
    )
    mem = results["memory"]
    lines += [
        "",
        "## Memory",
        "",
        f"Peak resident memory of `pncw-cosim paper` (ten runs, no figures): "
        f"{mem['paper_peak_rss_MiB']:.0f} MiB; {_spread(mem['paper_wall_s'], 's wall')}, "
        f"{_spread(mem.get('paper_cpu_s'), 's CPU')} (median, min-max of the jobs).",
        "",
        "## Profile of an active run (top entries by own time)",
        "",
        "Now:",
        "",
        "```",
        *results["profile"],
        "```",
        "",
        "Before:",
        "",
        "```",
        *(ROOT / "benchmarks" / "profile_before.txt").read_text().splitlines(),
        "```",
        "",
        targets(results),
    ]
    return "\n".join(lines) + "\n\n" + _speed_section() + _sweep_section() + _twin_section()


def _spread(s, unit: str) -> str:
    """ "median (min-max) unit" of a stats entry (a bare number from older results)."""
    if s is None:
        return f"- {unit}"
    if not isinstance(s, dict):
        return f"{s:.1f} {unit}"
    return f"{s['median']:.1f} ({s['min']:.1f}-{s['max']:.1f}) {unit}"


def _speed_section() -> str:
    """The compiled-speed figures of benchmarks/speed.py, kept when this rewrites the
    document (that script measures them)."""
    from speed import OUT_JSON as SPEED_JSON
    from speed import render as render_speed

    if not SPEED_JSON.is_file():
        return ""
    text = render_speed(json.loads(SPEED_JSON.read_text()))
    return f"<!-- speed:begin -->\n{text}\n<!-- speed:end -->\n\n"


def _sweep_section() -> str:
    """The design-study figures of benchmarks/sweep_throughput.py, kept when this rewrites
    the document (that script measures them)."""
    from sweep_throughput import OUT_JSON as SWEEP_JSON
    from sweep_throughput import render as render_sweep

    text = (
        render_sweep(json.loads(SWEEP_JSON.read_text()))
        if SWEEP_JSON.is_file()
        else "## Design studies on Dask\n\nRun `python benchmarks/sweep_throughput.py`."
    )
    return f"<!-- sweep:begin -->\n{text}\n<!-- sweep:end -->\n"


def _twin_section() -> str:
    """The twin's real-time figures of benchmarks/twin_latency.py, kept likewise."""
    from twin_latency import BEGIN, END
    from twin_latency import OUT_JSON as TWIN_JSON
    from twin_latency import render as render_twin

    if not TWIN_JSON.is_file():
        return ""
    return f"\n{BEGIN}\n{render_twin(json.loads(TWIN_JSON.read_text()))}{END}\n"


def targets(results: dict) -> str:
    """The speed targets of the standalone-FMU issue beside the measured figures."""
    native, other = results["runtimes"]["native"], results["runtimes"]["pythonfmu"]
    act, act_p = native["speed"]["active"], other["speed"]["active"]
    bk, bk_p = native["bookkeeping"]["active"], other["bookkeeping"]["active"]
    physics = act["us_per_macro_step"] - act["floor_us_per_macro_step"]
    plant = native["per_fmu"]["CylinderTank"]["real"]["doStep_us"]
    lc = results["libcosim"]
    pt, null = lc["passthrough"], lc["null"]
    return f"""## Against the targets

- Per call inside the pass-through twins, the slave's Python included: target <= 1.5 us;
  native {bk["us_per_call"]:.2f} us (pythonfmu's wrapper {bk_p["us_per_call"]:.2f} us).
- The pass-through floor per macro step: target <= 45 us; native {bk["floor_us"]:.0f} us
  (pythonfmu {bk_p["floor_us"]:.0f} us), of which the master alone {bk["master_us"]:.0f} us.
- The active rig at the 1 ms default: target >= 6.5 times real time from the runtime alone;
  native {act["real_time_factor"]:.1f} (pythonfmu {act_p["real_time_factor"]:.1f}).
- At least 9 times real time: {"reached" if act["real_time_factor"] >= 9 else "not reached"}
  ({act["real_time_factor"]:.1f}) with the physics unchanged. The physics was not halved: it
  costs {physics:.0f} us per macro step over the floor; its largest item is the CylinderTank
  doStep, {plant:.0f} us per 1 ms step (the implicit integrator in Python; the profile
  above shows where the time goes).
- libcosim on the same native FMUs: {pt["libcosim_us_per_macro_step"]:.0f} us per macro step on
  the pass-through twins against our master's {pt["ours_us_per_macro_step"]:.0f} us; on null
  FMUs {null["libcosim_us_per_macro_step"]:.0f} us against {null["ours_us_per_macro_step"]:.0f} us.
- Default step: 1 ms is the largest step that keeps max |dP_b| <= 1 kPa at every setting
  velocity (docs/cosim.md); 2 ms passes at 0.5 m/s only.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5, help="repetitions per timing (5)")
    args = parser.parse_args()
    ensure_built(FMUS, COMPONENTS)
    for runtime in RUNTIMES:
        builds = [["--passthrough", "--dest", str(PASSTHROUGH_DIRS[runtime])]]
        if runtime != "native":
            builds.append(["--dest", str(FMU_DIRS[runtime])])
        for flags in builds:
            command = [sys.executable, "-m", "pncw_cosim.fmu.build", "--runtime", runtime, *flags]
            subprocess.run(command, check=True, capture_output=True)
    build_null_fmus(PASSTHROUGH, NULL, COMPONENTS)
    results = {
        "machine": f"{platform.node()} ({platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()})",
        "revision": source_revision(),
        "reps": args.reps,
    }
    results["runtimes"] = {}
    for runtime in RUNTIMES:
        print(f"{runtime} runtime: speed, per-FMU cost ...", flush=True)
        rows = speed(args.reps, runtime)
        results["runtimes"][runtime] = {
            "speed": rows,
            "per_fmu": per_fmu_cost(runtime),
            "bookkeeping": bookkeeping(rows),
        }
    results |= results["runtimes"]["native"]  # the default FMUs, as the rest measures them
    print("libcosim ...", flush=True)
    results["libcosim"] = libcosim(args.reps)
    print("accuracy against cost ...", flush=True)
    results["accuracy"] = accuracy_against_cost()
    print("memory ...", flush=True)
    results["memory"] = memory()
    results["profile"] = profile_top()
    OUT_JSON.write_text(json.dumps(results, indent=2) + "\n")
    OUT_DOC.write_text(render(results))
    print(f"wrote {OUT_JSON} and {OUT_DOC}", flush=True)
    # pythonfmu 0.7.0's binary corrupts the heap at interpreter exit (docs/fmus.md): end here
    os._exit(0)


if __name__ == "__main__":
    main()

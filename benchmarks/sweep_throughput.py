"""Benchmark: design-study throughput on Dask (cases per minute, parallel efficiency,
scheduler overhead per case, a 64-worker projection).

Usage: python benchmarks/sweep_throughput.py [--cases N] [--reps R]

Runs N active-method cases (the paper's motion at 0.5 m/s, G_e varied) in this process one
after another, then on a LocalCluster of 1 and of 2 worker processes, --reps times each, the
three measurements interleaved (one of each per round, so that a change of the machine's load
hits all alike); the rates are kept with their min, median and max (the headline figures are
the fastest round's), the in-process case with its CPU time; no-op tasks carrying the FMU
bundle measure the scheduler's cost per case. Writes benchmarks/sweep.json and the
"Design studies on Dask" section of docs/performance.md. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pncw_cosim.components import COMPONENTS  # noqa: E402
from pncw_cosim.fmu.build import ensure_built  # noqa: E402
from pncw_cosim.report.docgen import replace_section  # noqa: E402
from pncw_cosim.sweep import load_study, run_sweep  # noqa: E402
from pncw_cosim.sweep.cases import run_case  # noqa: E402
from pncw_cosim.sweep.engine import _client, _spec, fmu_bundle  # noqa: E402

FMUS = ROOT / "fmus"
OUT_JSON = ROOT / "benchmarks" / "sweep.json"
OUT_DOC = ROOT / "docs" / "performance.md"
COMMAND = "python benchmarks/sweep_throughput.py"
NO_OP_TASKS = 400
PROJECTED_WORKERS = 64


def _study_file(folder: Path, cases: int) -> Path:
    path = folder / "bench.toml"
    path.write_text(
        f'scenario = "{ROOT / "scenarios" / "active.toml"}"\n'
        '[overrides]\n"motion.v_max" = 0.5\n'
        '[[axes]]\nname = "G_e"\nsets = ["ctrl.G_e"]\n'
        f"start = 2e-5\nstop = 6e-5\ncount = {cases}\n"
    )
    return path


def sequential(study, fmus, fmu_hash) -> tuple[float, float]:
    """(wall, CPU) seconds per case in this process, no Dask (the FMUs' folder written
    beforehand)."""
    scenario = (study.scenario.name, study.scenario_text)
    run_case(_spec(study, study.cases[0], fmu_hash, scenario), fmus)  # warm: folder, imports
    started, cpu = time.perf_counter(), time.process_time()
    for case in study.cases:
        row = run_case(_spec(study, case, fmu_hash, scenario), fmus)
        assert row["status"] == "done", row["error"]
    count = len(study.cases)
    return (time.perf_counter() - started) / count, (time.process_time() - cpu) / count


def on_cluster(path: Path, folder: Path, workers: int) -> dict:
    """One run of the study on a new LocalCluster: wall time from the first case submitted,
    the time outside the cases (scheduling, transfers), start-up."""
    out = folder / f"w{workers}-{time.monotonic_ns()}"
    run = run_sweep(path, out, workers=workers, fmu_dir=FMUS)
    assert run.failed == 0 and run.ran == len(run.table.rows)
    inside = sum(row["wall_s"] for row in run.table.rows.values())
    outside = (run.wall_s * workers - inside) / run.ran  # per case, every worker's time
    return {
        "wall_s": run.wall_s,
        "setup_s": run.setup_s,
        "outside_s": outside,
        "inside_s": inside / run.ran,
    }


def _spread(values: list[float]) -> dict:
    ordered = sorted(values)
    return {"min": ordered[0], "median": statistics.median(ordered), "max": ordered[-1]}


def _echo(x, bundle):
    return x


def scheduler_cost(fmus: dict, workers: int) -> float:
    """Seconds per no-op task carrying the FMU bundle: the scheduler's and transfer's share."""
    from distributed import wait

    client, cluster = _client(None, workers)
    try:
        bundle = client.scatter([fmus], broadcast=True)[0]
        wait([client.submit(_echo, -1, bundle, pure=False)])
        started = time.perf_counter()
        wait([client.submit(_echo, i, bundle, pure=False) for i in range(NO_OP_TASKS)])
        return (time.perf_counter() - started) / NO_OP_TASKS
    finally:
        client.close()
        cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=40, help="cases per measurement (40)")
    parser.add_argument("--reps", type=int, default=3, help="repetitions, the fastest kept (3)")
    args = parser.parse_args()
    ensure_built(FMUS, COMPONENTS)
    with tempfile.TemporaryDirectory() as folder:
        path = _study_file(Path(folder), args.cases)
        study = load_study(path, fmu_dir=FMUS)
        fmus, fmu_hash = fmu_bundle(study)
        in_process, rounds = [], {1: [], 2: []}
        for rep in range(args.reps):
            print(f"round {rep + 1} of {args.reps}: in process, 1 and 2 workers ...", flush=True)
            in_process.append(sequential(study, fmus, fmu_hash))
            for workers in rounds:
                rounds[workers].append(on_cluster(path, Path(folder), workers))
        print("scheduler ...", flush=True)
        no_op = {w: scheduler_cost(fmus, w) for w in (1, 2)}
    per_case = min(wall for wall, _ in in_process)
    runs = {w: min(r, key=lambda run: run["wall_s"]) for w, r in rounds.items()}
    results = summarise(args.cases, per_case, runs, no_op)
    results["reps"] = args.reps
    results["in_process_cpu_s_per_case"] = _spread([cpu for _, cpu in in_process])
    results["cases_per_min_spread"] = {
        str(w): _spread([args.cases / run["wall_s"] * 60 for run in r]) for w, r in rounds.items()
    }
    OUT_JSON.write_text(json.dumps(results, indent=2) + "\n")
    OUT_DOC.write_text(replace_section(OUT_DOC.read_text(), "sweep", render(results)))
    print(render(results))


def summarise(cases: int, per_case: float, runs: dict, no_op: dict) -> dict:
    rate = {w: cases / r["wall_s"] * 60 for w, r in runs.items()}
    overhead = runs[1]["outside_s"]  # per case: a worker's time outside the case itself
    efficiency = rate[2] / (2 * rate[1])
    # a cluster of W workers: each case costs per_case + overhead on its worker; the
    # scheduler hands out at most 1/no_op[2] tasks per second
    case_cost = runs[1]["inside_s"] + max(overhead, 0.0)  # a worker's seconds per case
    projected = min(PROJECTED_WORKERS / case_cost, 1.0 / no_op[2]) * 60
    machine = f"{platform.node()} ({os.cpu_count()} cores, Python {platform.python_version()})"
    return {
        "machine": machine,
        "cases": cases,
        "in_process_s_per_case": per_case,
        "cases_per_min": {str(w): r for w, r in rate.items()},
        "cluster_start_s": {str(w): r["setup_s"] for w, r in runs.items()},
        "parallel_efficiency_2": efficiency,
        "efficiency_against_in_process_2": rate[2] / (2 * 60 / per_case),
        "in_worker_s_per_case": runs[1]["inside_s"],
        "overhead_s_per_case": overhead,
        "no_op_task_s": {str(w): t for w, t in no_op.items()},
        "projected_cases_per_min": {str(PROJECTED_WORKERS): projected},
    }


def _range(s: dict) -> str:
    return f"{s['median']:.3f} s ({s['min']:.3f}-{s['max']:.3f})"


def render(r: dict) -> str:
    rate, start = r["cases_per_min"], r["cluster_start_s"]
    projected = r["projected_cases_per_min"][str(PROJECTED_WORKERS)]
    spread = r.get("cases_per_min_spread", {})

    def rate_of(workers: str) -> str:
        s = spread.get(workers)
        rest = f" (min {s['min']:.0f}, median {s['median']:.0f})" if s else ""
        return f"{rate[workers]:.0f} cases/min{rest}"

    return "\n".join(
        [
            "## Design studies on Dask",
            "",
            f"Generated by `{COMMAND}` on {r['machine']}: {r['cases']} active-method cases "
            "(paper motion at 0.5 m/s, 2.42 s simulated each); wall-clock rates, the fastest "
            f"of {r.get('reps', 3)} rounds"
            + (
                " (in process, 1 and 2 workers interleaved in each round; min and median beside)."
                if spread
                else " per measurement (run one after another, on a quiet machine)."
            ),
            "",
            "| measure | value |",
            "| --- | --- |",
            f"| one case in this process, no Dask | {r['in_process_s_per_case']:.3f} s |",
            *(
                [f"| its CPU time (median, min-max) | {_range(r['in_process_cpu_s_per_case'])} |"]
                if "in_process_cpu_s_per_case" in r
                else []
            ),
            f"| one case inside a worker process (mean, 1 worker) | "
            f"{r['in_worker_s_per_case']:.3f} s |",
            f"| 1 worker (LocalCluster) | {rate_of('1')} |",
            f"| 2 workers | {rate_of('2')} |",
            f"| parallel efficiency at 2 workers (target >= 85 %) | "
            f"{100 * r['parallel_efficiency_2']:.0f} % |",
            f"| 2 workers against twice the in-process rate | "
            f"{100 * r['efficiency_against_in_process_2']:.0f} % |",
            f"| a worker's time per case outside the case (scheduling, transfers), 1 worker | "
            f"{1e3 * r['overhead_s_per_case']:.1f} ms |",
            f"| scheduler: one no-op task carrying the FMUs, 1 / 2 workers | "
            f"{1e3 * r['no_op_task_s']['1']:.2f} / {1e3 * r['no_op_task_s']['2']:.2f} ms |",
            f"| cluster start-up, 1 / 2 workers | {start['1']:.1f} / {start['2']:.1f} s |",
            f"| projected, {PROJECTED_WORKERS} workers | {projected:.0f} cases/min |",
            "",
            "Parallel efficiency is the 2-worker rate over twice the 1-worker rate. A case "
            "costs more inside a worker process than in this one (the first case imports the "
            "library and writes the FMUs; the worker's event loop shares the GIL): that, not "
            "the scheduler, separates the cluster from the in-process rate.",
            "",
            f"The projection: {PROJECTED_WORKERS} workers each spending a worker's cost per "
            "case (inside the case and outside it, as measured with 1 worker), capped by the "
            "rate at which the scheduler hands out no-op tasks; the FMUs reach each worker "
            "once (scattered, cached by hash), so a case sends only its overrides and returns "
            "one row.",
        ]
    )


if __name__ == "__main__":
    main()

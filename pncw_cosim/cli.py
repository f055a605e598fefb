"""Command-line interface: ``pncw-cosim``.

Exit codes: 0 success, 1 a run failed, 2 bad input (parameter, option or file), 130 / 143
interrupted by SIGINT / SIGTERM (the results so far written, marked incomplete; a signal
after the work had finished leaves its results complete and still gives 130 / 143).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

from .files import place_argument
from .fmu.build import add_build_arguments
from .master.scenario import SCHEMA, ScenarioError, available_names
from .master.schema import shown
from .params import (
    PARAMETERS_BY_NAME,
    SETTING_VELOCITIES,
    ParameterError,
    default_parameters,
)
from .physics.choices import TANK_MODELS
from .shipped import EXPERIMENTS_FILE
from .twin.errors import TwinInputError
from .version import __version__


def _assignments(items: list[str]):
    """(name, text, value) for each NAME=VALUE of --set; value None when not a number."""
    for item in items:
        name, sep, text = item.partition("=")
        try:
            value = float(text) if sep else None
        except ValueError:
            value = None
        yield name, (text if sep else item), value


def _parse_overrides(items: list[str]) -> dict[str, float]:
    """The reference's --set: NAME=VALUE, or instance.NAME=VALUE as for run (the reference has
    one set of parameters, so the instance part, e.g. plant or motion, is dropped)."""
    overrides = {}
    for key, text, value in _assignments(items):
        name = key.rpartition(".")[2]
        if value is None:
            unit = PARAMETERS_BY_NAME[name].unit if name in PARAMETERS_BY_NAME else ""
            raise ParameterError(name, text, unit, "a real number: NAME=VALUE, e.g. A_t=1.4e-5")
        overrides[name] = value
    return overrides


def _scheduler(text: str) -> str:
    from .sweep.engine import SchedulerAddressError, scheduler_address

    try:
        return scheduler_address(text)
    except SchedulerAddressError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--scheduler ")) from None


def _velocities(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        expected = "expected numbers in m/s separated by commas, e.g. 0.1,0.3,0.5"
        raise argparse.ArgumentTypeError(f"--velocities {text!r}: {expected}") from None
    if not values or any(not v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"--velocities {text!r}: expected positive m/s values")
    return values


def _positive_count(text: str) -> int:
    """A whole number of at least 1 (worker processes)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{shown(text)}: expected a whole number of at least 1")
    return value


def _scenario_overrides(items: list[str]) -> dict[str, float | str]:
    """--set of run and export-ssp: numbers, or a text for a String parameter (the scenario
    loader checks each against its variable)."""
    overrides: dict[str, float | str] = {}
    for item, (key, text, value) in zip(items, _assignments(items), strict=True):
        if "=" not in item or not key:
            raise ScenarioError(
                "--set",
                None,
                None,
                f"{item!r} is not instance.parameter=VALUE "
                "(e.g. plant.A_t=1.4e-5 or motion.v_max=0.3)",
            )
        if key in SCHEMA.keys:  # fmi, base_step, stop_time, ...: not a parameter
            raise ScenarioError(
                "--set",
                None,
                None,
                f"{shown(item)}: {shown(key)} is a key of the scenario file, set there "
                "(e.g. fmi = 3 at its top); --set takes instance.parameter=VALUE "
                "or motion.name=VALUE",
            )
        overrides[key] = text if value is None else value
    return overrides


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


class _Progress:
    """Progress on stderr: one line rewritten in place on a terminal, else a plain line
    every few seconds (a log file gets no carriage returns)."""

    def __init__(self, every: float = 5.0):
        self.tty, self.every, self.last = sys.stderr.isatty(), every, 0.0

    def __call__(self, text: str) -> None:
        if not text.startswith(("t = ", "cases [")):  # not a run's or a sweep's progress
            self.done()
            _stderr(text)
        elif self.tty:
            print(f"\r{text}\033[K", end="", file=sys.stderr, flush=True)
        elif time.monotonic() - self.last >= self.every or "(100 %)" in text:
            self.last = time.monotonic()
            _stderr(text)

    def done(self) -> None:
        if self.tty:
            print("\r\033[K", end="", file=sys.stderr, flush=True)


def _output_folder(args, kind: str) -> bool:
    """Check where the command writes (exit 2 before any work), then whether it can draw
    its figures (one line when matplotlib is missing); returns whether to draw them."""
    from .master.outputs import check_output_folder
    from .report.plots import figures_wanted

    if args.out is not None:
        check_output_folder(args.out, kind)
    return figures_wanted(not args.no_plots and args.out is not None, _stderr)


def cmd_run(args) -> None:
    from .master import RunError, run_scenario

    if args.out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        args.out = Path("results") / f"{Path(args.scenario).stem}-{stamp}"
    plots = _output_folder(args, "run")
    progress = _Progress()
    try:
        result = run_scenario(
            args.scenario,
            out=args.out,
            fmu_dir=args.fmu_dir,
            overrides=_scenario_overrides(args.overrides),
            progress=progress,
            plots=plots,
            force=args.force,
        )
    except RunError as exc:
        _say_where_kept(exc, args.out)
        raise
    finally:
        progress.done()
    for window, m in result.metrics.items():
        extra = "".join(
            f", {label} {m[key]:{spec}} {unit}"
            for key, label, spec, unit in (
                ("following_error_mm", "following error", ".3f", "mm"),
                ("air_supplied_NL", "air supplied", ".2f", "NL"),
            )
            if key in m
        )
        print(
            f"{window:>4}: rise {m['pressure_rise_kPa']:.2f} kPa, "
            f"drop {m['pressure_drop_kPa']:.2f} kPa, "
            f"force variation {m['force_variation_N']:.1f} N{extra}"
        )
    _stderr(f"results written to {args.out}/")


def _say_where_kept(exc, out: Path) -> None:
    """An interrupted run beside a complete earlier one: the line names where it went."""
    from .master import Interrupted

    written = getattr(exc, "written", out)
    if not isinstance(exc, Interrupted) or written == out:
        return
    at = f"{exc.what} at t = {exc.time:.6g} s"
    if written is None:
        exc.summary = f"{at}, before its first step: nothing written, {out}/ is unchanged"
    else:
        exc.summary = (
            f"{at}; the results so far are in {written}/ (complete: false), "
            f"{out}/ keeps the complete earlier run"
        )


def cmd_export_ssp(args) -> None:
    from .master import export_ssp

    written = export_ssp(
        args.scenario,
        args.out,
        fmu_dir=args.fmu_dir,
        overrides=_scenario_overrides(args.overrides),
        progress=_stderr,
    )
    _stderr(f"SSP archive written to {written} ({written.stat().st_size / 1e6:.1f} MB)")


def cmd_sweep(args) -> None:
    from .master.outputs import recover, write_marker
    from .sweep import run_sweep

    chart = _output_folder(args, "sweep")
    progress = _Progress()
    try:
        run = run_sweep(
            args.study,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            fmu_dir=args.fmu_dir,
            retry_failed=args.retry_failed,
            progress=progress,
            chart=chart,
        )
    finally:
        progress.done()
        if args.out.is_dir():  # the study's folder, for the checks of later commands
            recover(args.out)  # temporary files of killed earlier runs of the study
            write_marker(args.out, "sweep")
    rate = (
        f", {run.ran / run.wall_s * 60:.0f} cases/min on {run.workers} workers" if run.ran else ""
    )
    _stderr(
        f"{run.ran} cases run ({run.failed} failed), {run.skipped} finished before{rate}; "
        f"results in {args.out}/cases.parquet and cases.csv"
    )


def cmd_paper(args) -> None:
    from .master import Interrupted
    from .master.scenario import shipped_scenarios
    from .studies.paper import run_paper

    here = Path("scenarios")  # a checkout's own, where one runs from its root
    args.scenarios = args.scenarios or (here if (here / EXPERIMENTS_FILE).exists() else None)
    args.scenarios = args.scenarios or shipped_scenarios() or here
    plots = _output_folder(args, "paper")
    progress = _Progress()
    try:
        rows = run_paper(args.out, args.scenarios, args.fmu_dir, progress=progress, plots=plots)
    except Interrupted as exc:
        written = getattr(exc, "paper_written", None)
        if written is not None:
            kept = ", paper.json keeps the complete earlier one" * (written.name != "paper.json")
            exc.summary = (
                f"{exc.what}: the table of the runs that finished is in {written}{kept}; "
                "the same command goes on (complete runs are kept)"
            )
        raise
    finally:
        progress.done()
    from .studies.paper import report

    print(report(rows))
    figures = " and figures" if plots else ""
    _stderr(f"paper.json, report.md{figures} written to {args.out}/")


def cmd_twin(args) -> None:
    import os

    from .master import RunError
    from .twin import run_twin
    from .twin.link import Security
    from .twin.run import summary_line

    if args.out is None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        args.out = Path("results") / f"twin-{Path(args.scenario).stem}-{stamp}"
    security = Security(
        policy=args.security,
        mode=args.mode,
        certificate=args.certificate,
        private_key=args.private_key,
        server_certificate=args.server_certificate,
        user=args.user,
        password=os.environ.get("PNCW_OPCUA_PASSWORD") if args.user else None,
    )
    try:
        twin = _follow_machine(args, run_twin, security)
    except RunError as exc:
        _say_where_kept(exc, args.out)
        raise
    _stderr(summary_line(twin))
    _stderr(f"results written to {args.out}/")


def _follow_machine(args, run_twin, security):
    return run_twin(
        args.scenario,
        opcua=args.opcua,
        position=args.position,
        velocity=args.velocity,
        acceleration=args.acceleration,
        pressure=args.pressure,
        serve=None if args.no_serve else args.serve,
        out=args.out,
        duration=args.duration,
        name=args.name,
        security=security,
        threshold=args.threshold,
        hold=args.hold,
        tau=args.tau,
        fmu_dir=args.fmu_dir,
    )


def _add_twin_parser(sub) -> None:
    from .twin.signals import HOLD, TAU, THRESHOLD

    twin = sub.add_parser(
        "twin",
        help="follow a running machine over OPC UA in real time (digital twin)",
        description="Follow a machine's Z axis over OPC UA with a scenario's rig in real "
        "time (the drive's reference = inputs), publish the predicted chamber pressure, valve "
        "command, spool position, motor force and air supplied on an OPC UA server of its own, "
        "and with --pressure raise a CounterweightFault when the measured pressure parts from "
        "the prediction (docs/twin.md). Needs the [twin] extra.",
    )
    twin.add_argument("scenario", type=Path, help="scenario file, or a shipped one's name")
    twin.add_argument("--opcua", required=True, help="the machine's server, opc.tcp://HOST:PORT")
    twin.add_argument("--position", required=True, metavar="NODE", help="axis position node")
    twin.add_argument("--velocity", metavar="NODE", help="axis velocity (else derived)")
    twin.add_argument("--acceleration", metavar="NODE", help="axis acceleration (else derived)")
    twin.add_argument("--pressure", metavar="NODE", help="measured chamber pressure: the alarm")
    twin.add_argument("--serve", default="opc.tcp://127.0.0.1:4841", help="the twin's server")
    twin.add_argument("--no-serve", action="store_true", help="publish nothing")
    twin.add_argument("--out", type=place_argument, help="results folder")
    twin.add_argument(
        "--duration",
        type=float,
        help="seconds to follow, finite and bounded (default: 600, or until Ctrl-C)",
    )
    twin.add_argument("--name", help="the twin's object on its server (default: the scenario)")
    twin.add_argument(
        "--threshold", type=float, default=THRESHOLD, help=f"alarm threshold [Pa] ({THRESHOLD:g})"
    )
    twin.add_argument("--hold", type=float, default=HOLD, help=f"alarm hold time [s] ({HOLD:g})")
    twin.add_argument("--tau", type=float, default=TAU, help=f"residual filter [s] ({TAU:g})")
    twin.add_argument("--security", default="None", help="None or Basic256Sha256")
    twin.add_argument("--mode", default="SignAndEncrypt", help="Sign or SignAndEncrypt")
    twin.add_argument("--certificate", help="the client's certificate file (DER or PEM)")
    twin.add_argument("--private-key", help="the client's private key file (PEM)")
    twin.add_argument("--server-certificate", help="the server's certificate file")
    twin.add_argument("--user", help="user name (the password from $PNCW_OPCUA_PASSWORD)")
    _add_fmu_option(twin)
    twin.set_defaults(handler=cmd_twin)


def cmd_build(args) -> None:
    from .fmu.build import run_build

    run_build(args)


def _add_set_option(parser) -> None:
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="INSTANCE.PARAM=VALUE",
        help="override a parameter (SI units): instance.param=..., motion.v_max=..., or a bare "
        "name that one instance has",
    )


def _add_fmu_option(parser) -> None:
    parser.add_argument(
        "--fmu-dir",
        type=place_argument,
        help="FMU folder (default: fmus/ beside the scenarios/ folder of a checkout, else a "
        "per-user cache folder)",
    )


def _add_fmu_and_plot_options(parser) -> None:
    _add_fmu_option(parser)
    parser.add_argument("--no-plots", action="store_true", help="write no figures")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pncw-cosim",
        description="Pneumatic counterweight of a machine tool (Tsai & Shih): simulation tools.",
    )
    parser.add_argument("--version", action="version", version=f"pncw-cosim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser(
        "run",
        help="run one scenario file",
        description="Co-simulate a scenario file (scenarios/*.toml) and write "
        "results.csv, units.json, parameters.json, summary.json and PNG plots (with "
        "matplotlib).",
    )
    run.add_argument(
        "scenario",
        type=Path,
        help="scenario file or SSP archive, or the name of a shipped scenario: "
        + ", ".join(available_names()),
    )
    run.add_argument(
        "--out",
        type=place_argument,
        help="results folder (default: results/<scenario>-<date and time>)",
    )
    run.add_argument(
        "--force", action="store_true", help="run even when the results would exceed 1 GB"
    )
    _add_set_option(run)
    _add_fmu_and_plot_options(run)
    run.set_defaults(handler=cmd_run)
    export = sub.add_parser(
        "export-ssp",
        help="write a scenario as an SSP 1.0 archive",
        description="Write a scenario (with --set overrides) as an SSP 1.0 archive: "
        "SystemStructure.ssd, the FMUs, and for each instance whose parameters the "
        "scenario or --set changes a resources/<instance>.ssv of those (the others keep "
        "their FMU's start values), every FMU at the base step. OMSimulator, libcosim, "
        "ecos, FMPy and 'pncw-cosim run' read it.",
    )
    export.add_argument("scenario", type=Path, help="scenario file, or a shipped one's name")
    export.add_argument(
        "--out", type=place_argument, required=True, help="the archive to write (.ssp)"
    )
    _add_set_option(export)
    _add_fmu_option(export)
    export.set_defaults(handler=cmd_export_ssp)
    sweep = sub.add_parser(
        "sweep",
        help="run a design study (sweep or Monte Carlo) on Dask",
        description="Run a study file's cases (grid and random axes over a scenario's "
        "parameters) on a Dask LocalCluster of processes or an existing scheduler; one row "
        "per case in OUT/cases.parquet and cases.csv, the study's chart in OUT/. Rerun to "
        "go on: finished cases are skipped. Needs the [sweep] extra.",
    )
    sweep.add_argument(
        "study",
        type=Path,
        help="study file, or a shipped one's name: conventional_sizing, active_robustness, "
        "gain_map",
    )
    sweep.add_argument("--out", type=place_argument, required=True, help="results folder")
    sweep.add_argument(
        "--scheduler",
        type=_scheduler,
        help="address of a Dask scheduler, tcp://host:port or tls://host:port (TLS from Dask's "
        "configuration; docs/security.md)",
    )
    sweep.add_argument(
        "--workers",
        type=_positive_count,
        help="worker processes of the local cluster (default: cores)",
    )
    sweep.add_argument(
        "--retry-failed", action="store_true", help="run the cases that failed before again"
    )
    _add_fmu_and_plot_options(sweep)
    sweep.set_defaults(handler=cmd_sweep)
    paper = sub.add_parser(
        "paper",
        help="both methods at the paper's velocities",
        description="Run the conventional and the active method at 0.1-0.5 "
        "m/s; write paper.json, report.md and figures like Figs. 9 and 10.",
    )
    paper.add_argument("--out", type=place_argument, required=True, help="results folder")
    paper.add_argument(
        "--scenarios",
        type=Path,
        help="folder with paper.toml, conventional.toml and active.toml (default: ./scenarios "
        "when it has them, else the shipped scenarios)",
    )
    _add_fmu_and_plot_options(paper)
    paper.set_defaults(handler=cmd_paper)
    _add_twin_parser(sub)
    build = sub.add_parser(
        "build",
        help="build the FMUs",
        description="Build the co-simulation FMUs, FMI 2.0 (or 3.0 with --fmi 3), for "
        "linux64 and, where mingw-w64 and the Windows CPython are found, win64: the native "
        "runtime (a C binary and a bundled CPython, no Python needed on the host) wherever "
        "a C compiler is found, else pythonfmu's binaries.",
    )
    add_build_arguments(build)
    build.set_defaults(handler=cmd_build)
    ref = sub.add_parser(
        "reference-sweep",
        help="conventional method, monolithic reference, at the paper's velocities",
        description="Run the monolithic scipy reference of the conventional rig (tank "
        "connected) at each setting velocity and print peak pressure variations beside "
        "the paper's figures.",
    )
    ref.add_argument(
        "--velocities",
        type=_velocities,
        default=list(SETTING_VELOCITIES),
        help="setting velocities in m/s, comma-separated (default: "
        + ",".join(f"{v:g}" for v in SETTING_VELOCITIES)
        + ")",
    )
    ref.add_argument("--out", type=place_argument, help="folder for CSV, JSON and PNG results")
    ref.add_argument(
        "--tank",
        choices=TANK_MODELS.keys,
        default="ideal",
        help="; ".join(f"{key}: {text}" for key, text in TANK_MODELS.items),
    )
    ref.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="INSTANCE.PARAM=VALUE",
        help="override a parameter (SI units): as for run (plant.A_t=...) or a bare name",
    )
    ref.add_argument("--no-plots", action="store_true", help="write no PNG figure")
    ref.set_defaults(handler=cmd_reference)
    return parser


def cmd_reference(args) -> None:
    from .master.outputs import recover, write_marker

    p = default_parameters().replace(**_parse_overrides(args.overrides))
    plots = _output_folder(args, "reference-sweep")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        recover(args.out)
        write_marker(args.out, "reference-sweep")
    from .studies.reference_sweep import reference_sweep, sweep_table

    rows = reference_sweep(p, args.velocities, args.out, args.tank, plots, _stderr)
    print(sweep_table(rows))
    if args.out is not None:
        _stderr(f"results written to {args.out}/")


def main(argv: list[str] | None = None, *, caught: list[int] | None = None) -> int:
    """Run a command line; returns its exit code (the module's docstring lists them).

    SIGINT and SIGTERM only ask the command to stop (:func:`_stop_on_signals`); any number of
    them, at any time, ends it with one line and exit 128 + the first one's number. Without
    ``argv`` this is the program's own command line (the console script, ``python -m``): the
    handlers then stay until the process exits, and a signal while it shuts down changes
    nothing. Given ``argv`` (called from Python), the caller's handlers come back afterwards.
    ``caught``: the signals the console script's entry caught before this module was imported.
    """
    from .master import STOP

    program = argv is None
    previous = _stop_on_signals(caught)
    args = None
    try:
        args = build_parser().parse_args(argv)
        code = _run_command(args)
    finally:
        _release_signals(previous, program)
        stopped, STOP.signal = STOP.signal, None  # a later run in this process starts afresh
    if stopped is not None and code == 0:  # the work was done when the signal came
        out = getattr(args, "out", None)
        what = f"the results in {out}/ are complete" if out else "its output is complete"
        _stderr(f"pncw-cosim: {_signal_name(stopped)} after the work had finished: {what}")
        return 128 + stopped
    return code


def _run_command(args) -> int:
    """The command's exit code; its errors and its interruption as one line on stderr."""
    from .master import STOP, Interrupted, RunError, SetupError

    warnings.simplefilter("ignore", UserWarning)  # the run's warnings reach stderr as progress
    if STOP.signal is not None:  # a signal while the program started: nothing has begun
        _stderr(f"pncw-cosim: {_signal_name(STOP.signal)} while starting; nothing done")
        return 128 + STOP.signal
    try:
        _check_loop_variable()
        args.handler(args)
    except Interrupted as exc:
        _stderr(f"pncw-cosim: {_interrupted_text(exc, args)}")
        return 128 + exc.signal
    except Exception as exc:
        if STOP.signal is not None:  # e.g. a compiler of the FMU build got the same Ctrl-C
            out = getattr(args, "out", None)
            kept = f"; what had finished is in {out}/" if out and Path(out).exists() else ""
            _stderr(f"pncw-cosim: {_signal_name(STOP.signal)}{kept}")
            return 128 + STOP.signal
        bad_input = (ParameterError, ScenarioError, SetupError, OSError, TwinInputError, _LoopError)
        if isinstance(exc, bad_input):
            _stderr(f"pncw-cosim: error: {exc}")
            return 2
        if isinstance(exc, (RunError, RuntimeError)):  # SweepError too
            _stderr(f"pncw-cosim: run failed: {exc}")
            return 1
        raise
    return 0


def _check_loop_variable() -> None:
    """$PNCW_COSIM_LOOP checked before any work: one line naming it (ParameterError: exit 2)."""
    from .master.stepping import choice

    try:
        choice()
    except ValueError as exc:
        raise _LoopError(str(exc)) from None


class _LoopError(ValueError):
    """A bad $PNCW_COSIM_LOOP: its message is the whole line."""


def _signal_name(signum: int) -> str:
    return f"interrupted by {signal.Signals(signum).name}"


def _interrupted_text(exc, args) -> str:
    """What an interruption kept: a study says it itself; a run that had not begun nothing."""
    summary = getattr(exc, "summary", None)
    if summary:
        return summary
    if exc.result is None and args.command in ("run", "twin"):
        return f"{exc.what} before the run's first step; nothing written"
    out = getattr(args, "out", None)
    when = f" at t = {exc.time:.6g} s" if exc.result is not None else ""
    kept = f"; the results so far are in {out}/ (complete: false)" if out else ""
    return f"{exc.what}{when}{kept}"


def _stop_on_signals(caught: list[int] | None = None) -> dict:
    """SIGINT and SIGTERM ask the run to stop at its next macro step. The handler only sets a
    flag: the FMUs run in this interpreter, and a handler that raised would fire inside a
    slave's code. Installed from the main thread only (elsewhere signals cannot be caught).
    A signal in ``caught`` (recorded before) counts as the first; returns the old handlers."""
    from .master import STOP

    if threading.current_thread() is not threading.main_thread():
        return {}

    def request_stop(signum, frame) -> None:
        if STOP.signal is None:
            STOP.signal = signum

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    if caught and STOP.signal is None:  # read after the handler is in place: none is lost
        STOP.signal = caught[0]
    return previous


def _release_signals(previous: dict, program: bool) -> None:
    """The program's handlers stay until it exits, ignoring signals from now on (a handler set
    back to the default would let a late signal kill the process); a caller's come back."""
    for signum, handler in previous.items():
        if program:
            handler = signal.SIG_IGN
        signal.signal(signum, signal.SIG_DFL if handler is None else handler)  # None: set in C


if __name__ == "__main__":
    sys.exit(main())

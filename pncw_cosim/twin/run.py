"""A twin run: the scenario's rig with its drive following the machine, on the master's one
run loop, written like any run (a stop by a signal keeps what was received and predicted,
marked incomplete)."""

from __future__ import annotations

import contextlib
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..master import STOP, RunError, prepare_scenario
from ..master.results import (
    check_output_folder,
    mark_superseded,
    unmark_superseded,
    write_results,
)
from ..master.runner import run_scenario_object
from ..master.scenario import resolve_scenario
from .checks import check_alarm, check_duration, check_node_id
from .errors import TwinInputError
from .follow import PREDICTIONS, RESIDUALS, TIMING, Publisher
from .link import Link, Machine, Security, check_url, cut, is_loopback
from .progress import Progress
from .rest import RestStartSource, start_at_rest
from .server import Published, TwinServer
from .signals import HOLD, TAU, THRESHOLD, ResidualWatch

#: how long the first usable position sample is waited for [s]
FIRST_SAMPLE_WAIT = 3.0
#: the twin's server unless told otherwise
DEFAULT_SERVE = "opc.tcp://127.0.0.1:4841"
#: how long a twin follows unless told [s] (or until Ctrl-C): many cycles; the run is
#: recorded in memory (the loop's log of 25 outputs alone 0.2 MB a second at the 1 ms step)
DEFAULT_DURATION = 600.0
#: the extra columns of a twin's results.csv: name, unit
TWIN_COLUMNS = (
    ("twin.P_measured", "Pa"),
    ("twin.residual", "Pa"),
    ("twin.residual_filtered", "Pa"),
    ("twin.fault", "1"),
)


@dataclass
class TwinRun:
    """What a twin run did: the recorded run, the real-time figures, the alarm, the link."""

    result: object
    timing: dict = field(default_factory=dict)
    alarm: dict | None = None
    link: dict = field(default_factory=dict)
    written: Path | None = None
    origin: float | None = None  # machine time of step 0 [s since 1970]


def _stderr(message: str) -> None:
    print(f"pncw-cosim twin: {message}", file=sys.stderr, flush=True)


def run_twin(
    scenario,
    *,
    opcua: str,
    position: str,
    velocity: str | None = None,
    acceleration: str | None = None,
    pressure: str | None = None,
    serve: str | None = DEFAULT_SERVE,
    out=None,
    duration: float | None = None,
    name: str | None = None,
    security: Security | None = None,
    threshold: float = THRESHOLD,
    hold: float = HOLD,
    tau: float = TAU,
    fmu_dir=None,
    say=_stderr,
) -> TwinRun:
    """Follow a machine over OPC UA with a scenario's rig for duration [s] (default:
    DEFAULT_DURATION; a signal stops it sooner); returns a TwinRun. Bad input at start (the
    server, a node, an option): TwinInputError, one line. Stopped by a signal: Interrupted,
    with the run so far written to out (marked incomplete) and its TwinRun as ``exc.twin``."""
    check_url(opcua, "--opcua")
    if duration is not None:
        duration = check_duration(duration)
    check_alarm(threshold, hold, tau)
    for option, node in (
        ("--position", position),
        ("--velocity", velocity),
        ("--acceleration", acceleration),
        ("--pressure", pressure),
    ):
        if node is not None:
            check_node_id(option, node)
    if serve is not None:
        check_url(serve, "--serve")
        if not is_loopback(serve):
            say(f"warning: --serve {cut(serve)} off this machine without security (None)")
    security = security or Security()
    security.check()
    if security.policy == "None" and not is_loopback(opcua):
        say(f"warning: --opcua {cut(opcua)} off this machine without security (None)")
    if out is not None:
        out = check_output_folder(Path(out), "run", "--out")
    sc = _scenario(scenario, fmu_dir)
    stop = duration if duration is not None else DEFAULT_DURATION
    drive = _instance(sc, "LinearMotor")
    columns = _prediction_columns(sc)
    nodes = {"position": ("--position", position)}
    for quantity, option, node in (
        ("velocity", "--velocity", velocity),
        ("acceleration", "--acceleration", acceleration),
        ("pressure", "--pressure", pressure),
    ):
        if node is not None:
            nodes[quantity] = (option, node)
    machine = Machine(opcua, nodes, security, say)
    # the twin's server on a loop of its own: its clients never delay the machine's samples
    link, server_link = Link(), Link() if serve is not None else None
    server = None
    try:
        if serve is not None:  # first: a --serve that cannot listen is said before connecting
            published = [
                Published(n, sc.unit(*columns[n].split(".")), d)
                for n, *_, d in PREDICTIONS
                if n in columns
            ]
            published += [Published(n, u, d) for n, u, d in TIMING]
            if pressure is not None:
                published += [Published(n, u, d) for n, u, d in RESIDUALS]
            server = TwinServer(serve, name or Path(sc.path).stem, published)
            server_link.call(server.start(), 30.0, interruptible=True)
            say(f"serving the predictions at {cut(serve)} (object {cut(server.instance)})")
        link.call(machine.open(), 30.0, interruptible=True)
        link.call(machine.subscribe(), 30.0, interruptible=True)
        _first_position(machine, position)
        link.submit(machine.follow())
        say(f"following {cut(opcua)}: {', '.join(f'{q} {cut(n)}' for q, (_, n) in nodes.items())}")
        rest = start_at_rest(sc, machine, say)
        return _run(
            sc,
            stop,
            machine,
            server_link,
            server,
            drive,
            columns,
            pressure,
            out,
            say,
            (threshold, hold, tau),
            rest,
        )
    finally:
        if server is not None and hasattr(server, "server"):
            with contextlib.suppress(Exception):
                server_link.call(server.stop(), 5.0)
        with contextlib.suppress(Exception):
            link.call(machine.close(), 5.0)
        link.close()
        if server_link is not None:
            server_link.close()


def _first_position(machine, node: str) -> None:
    """Wait for the first usable position sample (a subscription sends the current value
    at once, a machine at rest too): without one the rig has no start, TwinInputError."""
    samples = machine.samples["position"]
    deadline = time.monotonic() + FIRST_SAMPLE_WAIT
    while not samples.times and time.monotonic() < deadline and STOP.signal is None:
        time.sleep(0.02)
    if not samples.times and STOP.signal is None:
        rejected = ", ".join(f"{n} {why}" for why, n in samples.rejected.items()) or "none"
        raise TwinInputError(
            f"--position {cut(node)}: no usable sample in {FIRST_SAMPLE_WAIT:g} s (rejected: "
            f"{rejected}); expected a finite number in [{samples.low:g}, {samples.high:g}] m "
            "stamped on the machine's clock"
        )


def _run(sc, stop, machine, server_link, server, drive, columns, pressure, out, say, alarm, rest):
    grid = max(inst.step for inst in sc.instances.values())
    source = RestStartSource(machine, drive, sc.base_step, grid, say, rest=rest)
    watch = ResidualWatch(sc.base_step, *alarm) if pressure is not None else None
    publisher = Publisher(source, server_link, server, columns, watch, say)
    overrides = {f"{drive}.reference": 1}
    previous = mark_superseded(out) if out is not None else None
    replaced = False  # whether out now holds this run (else an older one gets its note back)
    try:
        try:
            observers = [publisher, Progress(source, publisher, machine, say)]
            result = run_scenario_object(sc, stop, source=source, observers=observers)
        except RunError as exc:
            if exc.result is None:
                raise
            exc.twin = twin = _finish(exc.result, source, publisher, machine)
            if out is not None:
                count_link(twin, machine)
                twin.written = write_results(exc.result, out, False, str(exc), overrides)
                exc.written, replaced = twin.written, twin.written == out
            raise
        twin = _finish(result, source, publisher, machine)
        if out is not None:
            count_link(twin, machine)
            twin.written = write_results(result, out, plots=False, overrides=overrides)
            replaced = twin.written == out
    finally:
        if out is not None and not replaced:
            with contextlib.suppress(OSError):
                unmark_superseded(out, previous)
    return twin


def _finish(result, source, publisher, machine) -> TwinRun:
    """The twin's columns and summary entries added to the recorded run."""
    _drop_unfinished_row(result)
    rows = len(result.t)
    if publisher.watch is not None and hasattr(publisher, "log"):  # (else failed at start)
        for (column, unit), key in zip(TWIN_COLUMNS, publisher.log, strict=True):
            values = np.full(rows, np.nan)
            logged = publisher.log[key][: rows - 1]
            values[: len(logged)] = logged
            if len(logged) == rows - 1 and logged:
                values[-1] = logged[-1]
            result.columns[column] = values
            result.units[column] = unit
    good = np.zeros(rows)  # row k: the link was up for the step from t_k (the last: held)
    flags = source.good[:rows]
    good[: len(flags)] = flags
    if flags and len(flags) < rows:
        good[len(flags) :] = flags[-1]
    result.columns["twin.input_good"], result.units["twin.input_good"] = good, "1"
    result.metrics = None  # the offline cycle's stroke windows mean nothing on a machine's time
    timing = publisher.timing()
    twin = TwinRun(
        result,
        timing={
            "overruns": source.overruns,
            "batches": source.batches,
            "worst_lag_s": source.worst_lag,
            "latency_p50_s": timing["LatencyP50"],
            "latency_p99_s": timing["LatencyP99"],
            "latency_samples": publisher.latencies.count,
            "input_delay_s": source.delay,
            "batch_s": source.batch_period,
            "policy_when_behind": "catch up: every step computed, published late",
        },
        alarm=publisher.alarm,
        link={"steps_without_usable_pressure": publisher.watch.blind if publisher.watch else 0},
        origin=source.origin,
    )
    count_link(twin, machine)
    return twin


def summary_line(twin: TwinRun) -> str:
    """The run's figures in one line (a figure without samples: n/a)."""
    timing = twin.timing

    def ms(key: str) -> str:
        value = timing.get(key)
        return "n/a" if value is None or not math.isfinite(value) else f"{value * 1e3:.1f} ms"

    alarm = f"CounterweightFault at t = {twin.alarm['t_s']:.3f} s" if twin.alarm else "no alarm"
    link = twin.link
    return (
        f"twin: {timing['overruns']} overruns in {timing['batches']} batches, worst lag "
        f"{ms('worst_lag_s')}, latency p50 {ms('latency_p50_s')}, p99 {ms('latency_p99_s')}; "
        f"link lost {link['losses']} times, back {link['reconnections']}; {alarm}"
    )


def count_link(twin: TwinRun, machine) -> None:
    """The link's losses and reconnections so far into the TwinRun and its summary (again
    just before writing: a loss after the run's end counts too)."""
    twin.link.update(
        losses=machine.losses,
        reconnections=machine.reconnections,
        rejected_samples={q: dict(s.rejected) for q, s in machine.samples.items()},
    )
    twin.result.extra = {
        "twin": _json_safe(
            {
                "origin_machine_time_s": twin.origin,
                "timing": twin.timing,
                "alarm": twin.alarm,
                "link": twin.link,
            }
        )
    }


def _json_safe(value):
    """NaN (a figure without samples, e.g. no latency without a server) as None: null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    return value


def _drop_unfinished_row(result) -> None:
    """An interrupted run's last row holds NaN for the instances whose outputs of a step are
    recorded one row later (read before they step): that row is dropped, every row kept has
    all its values."""
    if result.complete or len(result.t) < 2:
        return
    if not any(np.isnan(column[-1]) for column in result.columns.values()):
        return
    result.t = result.t[:-1]
    result.columns = {name: column[:-1] for name, column in result.columns.items()}


def _scenario(path, fmu_dir):
    """The scenario with its drive switched to follow inputs (its reference = inputs), its
    time windows dropped (the twin's time is the machine's, not the scenario's)."""
    sc = prepare_scenario(resolve_scenario(path), fmu_dir=fmu_dir, progress=_stderr_plain)
    drive = _instance(sc, "LinearMotor")
    sc.instances[drive].parameters["reference"] = 1
    sc.overrides = {**sc.overrides, f"{drive}.reference": 1}
    sc.segments = []
    for model, variable in [(m, v) for _, v, m, _ in PREDICTIONS]:
        with contextlib.suppress(TwinInputError):
            pair = (_instance(sc, model), variable)
            if pair not in sc.record:
                sc.record.append(pair)
    return sc


def _stderr_plain(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _instance(sc, model: str) -> str:
    for name, inst in sc.instances.items():
        if inst.fmu == model:
            return name
    raise TwinInputError(f"scenario {cut(str(sc.path))}: no {model} instance; expected the rig's")


def _prediction_columns(sc) -> dict[str, str]:
    columns = {}
    for node, variable, model, _ in PREDICTIONS:
        with contextlib.suppress(TwinInputError):
            columns[node] = f"{_instance(sc, model)}.{variable}"
    return columns

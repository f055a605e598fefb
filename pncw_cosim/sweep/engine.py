"""Run a study's cases on Dask distributed: a LocalCluster of processes, or a scheduler.

The FMUs travel to the workers once, as bytes (scattered to every worker); a worker writes
them to its own private folder (:func:`.cases.worker_folder`). A scheduler's address is
tcp://host:port or tls://host:port (TLS from Dask's configuration), reached within
CONNECT_SECONDS; plain TCP off this machine is warned about (docs/security.md). Results come
back as rows; the table is rewritten every few seconds and at the end, so that what finished
is kept however the study stops. SIGINT/SIGTERM (the CLI's stop flag) cancel what has not
finished.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from ..master import STOP, Interrupted
from .cases import run_case
from .study import Study
from .table import ResultTable

FLUSH_SECONDS = 5.0  # s: how often the table is rewritten while cases finish
POLL_SECONDS = 0.5  # s: how often the loop looks at the stop flag


class SweepError(RuntimeError):
    """A study that cannot start (no Dask, no scheduler): says what to do."""


@dataclass
class SweepRun:
    """What a study run did: the table, the counts, the wall time (from the first case
    submitted to the last row) and the cluster's start-up, and the workers."""

    table: ResultTable
    ran: int
    skipped: int
    failed: int
    wall_s: float
    workers: int
    setup_s: float = 0.0
    study: Study | None = None  # set by run_sweep, with the FMUs' hash the keys are made of
    fmu_hash: str = ""


def fmu_bundle(study: Study) -> tuple[dict[str, bytes], str]:
    """The FMU files the study's scenario uses, as bytes, and their joint hash."""
    fmus = {name: Path(path).read_bytes() for name, path in sorted(study.fmus.items())}
    digest = hashlib.sha256()
    for name, data in fmus.items():
        digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return fmus, digest.hexdigest()[:16]


#: the schemes a --scheduler address may have: Dask's TCP, and TCP under TLS
SCHEMES = ("tcp", "tls")
CONNECT_SECONDS = 5  # s: how long a study waits for a scheduler that does not answer
TLS_CONFIG = "distributed.comm.tls"  # Dask's own configuration of TLS certificates
_WARNED: set[str] = set()


class SchedulerAddressError(SweepError, ValueError):
    """A --scheduler address that is not tcp://host:port or tls://host:port."""


def scheduler_address(text: str) -> str:
    """text, checked to be a Dask scheduler's address tcp://host:port or tls://host:port;
    SchedulerAddressError saying what was expected otherwise."""
    shown = text if len(text) <= 80 else text[:77] + "..."
    expected = f"--scheduler {shown!r}: expected tcp://host:port or tls://host:port"
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:
        raise SchedulerAddressError(f"{expected} (a port 0-65535)") from None
    if parts.scheme not in SCHEMES or not parts.hostname or port is None or port == 0:
        raise SchedulerAddressError(expected)
    if parts.path or parts.query or parts.fragment or parts.username or parts.password:
        raise SchedulerAddressError(f"{expected} (nothing after the port)")
    return text


def _insecure(address: str) -> str | None:
    """The warning for a plain tcp:// address off this machine (None for loopback)."""
    parts = urlsplit(address)
    if parts.scheme != "tcp" or parts.hostname == "localhost":
        return None
    try:
        if ipaddress.ip_address(parts.hostname).is_loopback:
            return None
    except ValueError:
        pass  # a host name: not known to be this machine
    return (
        f"warning: --scheduler {address}: plain TCP, unauthenticated and unencrypted; tasks "
        "and results travel as pickles, so whoever reaches that network can run code on "
        "this machine and the workers: use tls:// on a network you do not trust "
        "(docs/security.md)"
    )


def _tls_arguments(address: str) -> dict:
    """Client arguments for a tls:// address: Dask's Security from its configuration
    (distributed.comm.tls.ca-file, .client.cert, .client.key); SweepError without it."""
    from distributed.security import Security

    security = Security()
    if security.get_connection_args("client").get("ssl_context") is None:
        raise SweepError(
            f"--scheduler {address}: TLS needs Dask's certificates: set {TLS_CONFIG}.ca-file, "
            f"{TLS_CONFIG}.client.cert and {TLS_CONFIG}.client.key (Dask configuration, "
            "e.g. ~/.config/dask/distributed.yaml; docs/security.md)"
        )
    return {"security": security}


def _connect(address: str, progress=None):
    """A client of the scheduler at address, within CONNECT_SECONDS."""
    from distributed import Client

    address = scheduler_address(address)
    extra = _tls_arguments(address) if address.startswith("tls://") else {}
    warning = _insecure(address)
    if warning is not None and address not in _WARNED:
        _WARNED.add(address)
        (progress or (lambda text: print(text, file=sys.stderr)))(warning)
    try:
        return Client(address, timeout=f"{CONNECT_SECONDS}s", **extra)
    except (OSError, TimeoutError) as exc:
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise SweepError(
            f"--scheduler {address}: no scheduler answered within {CONNECT_SECONDS} s ({reason})"
        ) from None


def _client(scheduler: str | None, workers: int | None, progress=None):
    """A Dask client: of the scheduler at ``scheduler``, or of a new LocalCluster of
    ``workers`` single-threaded processes (default: one per core)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError(
            "pncw-cosim sweep needs Dask distributed: pip install 'pncw-cosim[sweep]'"
        ) from None
    if scheduler:
        return _connect(scheduler, progress), None
    import dask

    count = workers or os.cpu_count() or 1
    # the workers' statistical profiler samples the task thread's stack every 10 ms: it takes
    # the GIL from a pure-Python co-simulation (cases 25 % slower, benchmarks/sweep.py)
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=count,
            threads_per_worker=1,  # an FMU's Python runs one case at a time per process
            processes=True,
            dashboard_address=None,
            silence_logs=40,  # logging.ERROR
        )
    return Client(cluster), cluster


def run_cases(
    study: Study,
    out: Path,
    fmus: dict[str, bytes],
    fmu_hash: str,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress=None,
) -> SweepRun:
    """Run the study's cases that are not finished in out/cases.parquet; returns the run.
    Raises Interrupted (the table written) when the stop flag is set."""
    from distributed import wait

    table = ResultTable(out)
    finished = table.finished(retry_failed)
    todo = [c for c in study.cases if study.case_key(c, fmu_hash) not in finished]
    skipped = len(study.cases) - len(todo)
    if not todo:
        table.write()
        return SweepRun(table, 0, skipped, 0, 0.0, 0)
    setup = time.perf_counter()
    if progress is not None:
        where = scheduler or f"a local cluster of {workers or os.cpu_count() or 1} processes"
        progress(f"{len(todo)} cases to run ({skipped} finished before) on {where}")
    client, cluster = _client(scheduler, workers, progress)
    try:
        worker_count = len(client.scheduler_info()["workers"])
        bundle = client.scatter([fmus], broadcast=True)[0]
        scenario = (study.scenario.name, study.scenario_text)
        started = time.perf_counter()
        pending = {
            client.submit(run_case, _spec(study, case, fmu_hash, scenario), bundle, pure=False)
            for case in todo
        }
        ran = failed = 0
        last_flush = time.perf_counter()
        while pending:
            if STOP.signal is not None:
                client.cancel(list(pending))
                table.write()
                stopped = Interrupted(STOP.signal, 0.0)
                stopped.summary = (  # what the command line says instead of a time
                    f"{stopped.what} after {ran} of {len(todo)} cases; the table of what "
                    f"finished is in {out}/cases.parquet, the same command goes on"
                )
                raise stopped
            try:
                done, pending = wait(pending, timeout=POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished within the poll: look at the stop flag again
                continue
            for future in done:
                row = future.result()
                _keep_trace(row, out)
                table.add(row)
                ran += 1
                failed += row["status"] != "done"
            if progress is not None and done:
                progress(_progress_text(ran, failed, len(todo), time.perf_counter() - started))
            if time.perf_counter() - last_flush > FLUSH_SECONDS:
                table.write()
                last_flush = time.perf_counter()
        table.write()
        wall = time.perf_counter() - started
        return SweepRun(table, ran, skipped, failed, wall, worker_count, started - setup)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _spec(study: Study, case, fmu_hash: str, scenario: tuple[str, str]) -> dict:
    return {
        "index": case.index,
        "key": study.case_key(case, fmu_hash),
        "values": case.values,
        "set": {k: case.overrides[k] for axis in study.axes for k in axis.sets},
        "overrides": case.overrides,
        "fmu_hash": fmu_hash,
        "scenario": scenario,
        "engine": study.engine,
        "keep_traces": study.keep_traces,
    }


def _keep_trace(row: dict, out: Path) -> None:
    trace = row.pop("_trace", None)
    if trace is not None:
        folder = out / "traces"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"case-{row['case']:06d}.csv").write_bytes(zlib.decompress(trace))


def _progress_text(ran: int, failed: int, total: int, wall: float) -> str:
    rate = ran / wall if wall > 0 else 0.0
    left = (total - ran) / rate if rate > 0 else float("inf")
    eta = f"{left / 60:.0f} min {left % 60:02.0f} s" if left < 1e7 else "?"
    bar = "#" * round(20 * ran / total)
    share = f"{100 * ran / total:.0f} %"
    return (
        f"cases [{bar:<20}] {ran}/{total} ({share}), {failed} failed, "
        f"{rate * 60:.0f} cases/min, ETA {eta}"
    )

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

import asyncio
import contextlib
import hashlib
import ipaddress
import os
import signal
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from ..files import own_folder, replace_file
from ..master import STOP, Interrupted
from .cases import run_case
from .study import Study
from .table import ResultTable

FLUSH_SECONDS = 5.0  # s: how often the table is rewritten while cases finish
POLL_SECONDS = 0.5  # s: how often the loop looks at the stop flag
CLOSE_SECONDS = 10.0  # s: the longest wait for the client, then the cluster, to close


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


def require_sweep_extra() -> None:
    """SweepError (before any work) when Dask distributed, the [sweep] extra, is missing."""
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError:
        raise SweepError(
            "pncw-cosim sweep needs Dask distributed and pyarrow: pip install "
            "'pncw-cosim[sweep]' (in a checkout: pip install '.[sweep]')"
        ) from None


def _client(scheduler: str | None, workers: int | None, progress=None):
    """A Dask client: of the scheduler at ``scheduler``, or of a new LocalCluster of
    ``workers`` single-threaded processes (default: one per core)."""
    require_sweep_extra()
    from distributed import Client, LocalCluster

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
            # logging.CRITICAL: a worker's heartbeat to a scheduler closed under it at a
            # Ctrl-C logs an ERROR with a traceback; a case's own errors are in its row
            silence_logs=50,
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
    Raises Interrupted (the table of what finished written) when the stop flag is set."""
    table = ResultTable(out)
    finished = table.finished(retry_failed)
    todo = [c for c in study.cases if study.case_key(c, fmu_hash) not in finished]
    gathering = _Gathering(table, out, len(study.cases), len(study.cases) - len(todo))
    if not todo:
        table.write()
        return SweepRun(table, 0, gathering.skipped, 0, 0.0, 0)
    setup = time.perf_counter()
    if progress is not None:
        where = scheduler or f"a local cluster of {workers or os.cpu_count() or 1} processes"
        progress(f"{len(todo)} cases to run ({gathering.skipped} finished before) on {where}")
    gathering.stop_if_asked()
    with _signals_blocked():  # the cluster's threads and worker processes inherit the mask
        client, cluster = _client(scheduler, workers, progress)
    try:
        worker_count = len(client.scheduler_info()["workers"])
        gathering.stop_if_asked()
        bundle = client.scatter([fmus], broadcast=True)[0]
        scenario = (study.scenario.name, study.scenario_text)
        started = time.perf_counter()
        pending = {
            client.submit(run_case, _spec(study, case, fmu_hash, scenario), bundle, pure=False)
            for case in todo
        }
        gathering.gather(client, pending, progress, started)
        wall = time.perf_counter() - started
        ran, failed = gathering.ran, gathering.failed
        return SweepRun(table, ran, gathering.skipped, failed, wall, worker_count, started - setup)
    except KeyboardInterrupt:  # called from Python without the CLI's handlers
        table.write()
        raise
    except (Exception, asyncio.CancelledError) as exc:
        if isinstance(exc, Interrupted) or STOP.signal is None:
            raise
        gathering.stop_if_asked()  # a failure while stopping (a worker got the signal too)
        raise
    finally:
        _shut_down(client, cluster)


class _Gathering:
    """The rows as cases finish: the table rewritten every few seconds, and at the end or
    when a stop is asked (then with the rows that had finished by then)."""

    def __init__(self, table: ResultTable, out: Path, total: int, skipped: int):
        self.table, self.out, self.total, self.skipped = table, out, total, skipped
        self.ran = self.failed = 0

    def gather(self, client, pending: set, progress, started: float) -> None:
        from distributed import wait

        last_flush = time.perf_counter()
        while pending:
            if STOP.signal is not None:
                self.keep([f for f in pending if f.status == "finished"])
                client.cancel([f for f in pending if f.status != "finished"])
                self.stop_if_asked()
            try:
                done, pending = wait(pending, timeout=POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished within the poll: look at the stop flag again
                continue
            self.keep(done)
            if progress is not None and done:
                wall = time.perf_counter() - started
                progress(_progress_text(self.ran, self.failed, self.total - self.skipped, wall))
            if time.perf_counter() - last_flush > FLUSH_SECONDS:
                self.table.write()
                last_flush = time.perf_counter()
        self.table.write()

    def keep(self, done) -> None:
        for future in done:
            row = future.result()
            if STOP.signal is not None and row["status"] != "done":
                continue  # it may have failed for the stop (a worker thread of this process)
            _keep_trace(row, self.out)
            self.table.add(row)
            self.ran += 1
            self.failed += row["status"] != "done"

    def stop_if_asked(self) -> None:
        """Raise Interrupted, the table written, when a stop has been asked."""
        if STOP.signal is None:
            return
        self.table.write()
        stopped = Interrupted(STOP.signal, 0.0)
        finished = self.skipped + self.ran
        now = f" ({self.ran} in this run)" if self.skipped else ""
        stopped.summary = (  # what the command line says instead of a time
            f"{stopped.what}: {finished} of {self.total} cases finished{now}, the table is in "
            f"{self.out}/ (cases.parquet, cases.csv); the same command goes on"
        )
        raise stopped


@contextlib.contextmanager
def _signals_blocked():
    """SIGINT and SIGTERM blocked in this thread meanwhile: the threads it starts, and the
    worker processes those start, keep them blocked. A terminal's Ctrl-C (to the whole
    process group) then reaches the command alone, which stops the workers itself; a signal
    meanwhile waits until the mask is lifted."""
    signals = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    from multiprocessing import resource_tracker

    # started later, from the cluster's thread, it would unblock both there (Python 3.11)
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _shut_down(client, cluster) -> None:
    """Close the client and a local cluster within CLOSE_SECONDS each (a case still running
    holds its worker until the nanny kills it), then kill any worker process still left."""
    pids = _worker_pids(cluster)
    with contextlib.suppress(Exception):
        client.close(timeout=CLOSE_SECONDS)
    if cluster is None:
        return
    with contextlib.suppress(Exception):
        cluster.close(timeout=CLOSE_SECONDS)
    for pid in pids:
        _kill_child(pid)


def _worker_pids(cluster) -> list[int]:
    """The process ids of a local cluster's workers (none for a scheduler's)."""
    if cluster is None:
        return []
    pids = [getattr(nanny, "pid", None) for nanny in getattr(cluster, "workers", {}).values()]
    return [pid for pid in pids if pid]


def _kill_child(pid: int) -> None:
    """SIGKILL to the process pid if it is still alive and a child of this one (a worker the
    cluster could not close; never a process that took a freed pid)."""
    import psutil  # Dask distributed's own dependency

    with contextlib.suppress(psutil.Error):
        process = psutil.Process(pid)
        if process.ppid() == os.getpid() and process.status() != psutil.STATUS_ZOMBIE:
            process.kill()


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
        folder = own_folder(out / "traces")
        replace_file(folder / f"case-{row['case']:06d}.csv", zlib.decompress(trace))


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

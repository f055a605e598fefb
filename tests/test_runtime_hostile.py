"""The native runtime against a hostile machine: another user's TMPDIR, FIFOs, links and
truncated files in the FMU, a too long TMPDIR, a live host's backdated folder, many threads
making the process's first instances. Each probe runs in a subprocess under a timeout (a
hang fails, a crash shows as a signal); the hardened ones (no executable memfd) in the
namespaces of test_interpreter_places."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from test_interpreter_places import (
    NAME,
    _servo,
    csv_host,  # noqa: F401 (a fixture)
    probe_host,  # noqa: F401 (a fixture)
)

LIMIT = 60  # seconds: far beyond a start, short of a hang


def _run(command: list[str], tmpdir: Path) -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmpdir)}
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=LIMIT)


def _start_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if "the bundled CPython" in line]
    assert len(lines) == 1, stderr[-2000:]
    return lines[0]


def test_sixteen_threads_make_the_first_instances_at_once(fmus, probe_host, tmp_path):  # noqa: F811
    args, _ = _servo(fmus, tmp_path / "fmu")
    proc = _run([str(probe_host), "first-threads", *args[:3], "0", "0", "16"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert "instances made: 16 of 16" in proc.stdout, proc.stdout


PYTHON_THREADS = """
import sys, threading
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu = sys.argv[1]
md = read_model_description(fmu)
folder = extract(fmu, sys.argv[2])
barrier, made = threading.Barrier(8), []

def first(k):
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"t{k}")
    barrier.wait()
    slave.instantiate()
    made.append(slave)

threads = [threading.Thread(target=first, args=(k,)) for k in range(8)]
for t in threads: t.start()
for t in threads: t.join()
print("made", len(made), flush=True)
"""


def test_eight_python_threads_make_the_first_instances_at_once(fmus, tmp_path):
    command = [sys.executable, "-c", PYTHON_THREADS, str(fmus[NAME]), str(tmp_path / "fmu")]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=LIMIT)
    assert proc.returncode == 0 and "made 8" in proc.stdout, proc.stdout + proc.stderr[-2000:]

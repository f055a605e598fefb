"""The native runtime against a hostile machine: another user's TMPDIR, FIFOs, links and
truncated files in the FMU, a too long TMPDIR, a live host's backdated folder, many threads
making the process's first instances. Each probe runs in a subprocess under a timeout (a
hang fails, a crash shows as a signal); the hardened ones (no executable memfd) in the
namespaces of test_interpreter_places."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description
from test_interpreter_places import (
    HARDENED,
    NAME,
    _equals_reference,
    _hardened,
    _host,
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


@HARDENED
def test_a_tmpdir_owned_by_another_user_is_refused(fmus, csv_host, tmp_path):  # noqa: F811
    # its owner may rename our folder away and put theirs in its place, sticky bit or not
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chown(shared, 4242, 4242)
    shared.chmod(0o1777)
    args, out = _servo(fmus, tmp_path / "fmu")
    proc = _hardened([_host([str(csv_host), *args], shared)], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = _start_line(proc.stderr)
    assert f"TMPDIR {shared}: owned by uid 4242" in line, line
    assert "runs from the private folder /tmp/pncw-cosim-python-" in line, line
    assert list(shared.iterdir()) == []
    _equals_reference(out, fmus)


@HARDENED
def test_a_live_hosts_backdated_folder_is_not_reclaimed(
    fmus,
    csv_host,  # noqa: F811
    probe_host,  # noqa: F811
    tmp_path,
):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    args, out = _servo(fmus, tmp_path / "fmu")
    variables = {v.name: v for v in read_model_description(str(fmus[NAME])).modelVariables}
    refs = [str(variables[k].valueReference) for k in ("mdot_v", "u")]
    cycles = _host([str(probe_host), "cycles", *args[:3], *refs, "100000000"], tmpdir)
    prefix = f"{tmpdir}/pncw-cosim-python-"
    lines = [
        f"{cycles} > /dev/null 2>&1 &",
        "pid=$!",
        "i=0",
        f"while ! ls -d {prefix}*/lib-dynload > /dev/null 2>&1; do",
        "  i=$((i + 1)); [ $i -lt 600 ] || exit 9; sleep 0.05",
        "done",
        f"touch -h -d '-1 day' {prefix}* {prefix}*/*",  # times say nothing of a process
        _host([str(csv_host), *args], tmpdir),
        f"ls -d {prefix}$pid-* > {tmp_path / 'alive.txt'}",  # still there: its host lives
        "kill -9 $pid; wait $pid || true",
    ]
    proc = _hardened(lines, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    _equals_reference(out, fmus)
    alive = Path((tmp_path / "alive.txt").read_text().strip())
    assert alive.name.startswith("pncw-cosim-python-")
    assert (alive / "pncw-owner").read_text().split()[1].isdigit()  # its start ticks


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


# a file of the FMU's interpreter replaced: (shell line in resources/python, what the refusal says)
PLANTED = {
    "an extension module is a FIFO": ("mkfifo lib-dynload/x.so", "lib-dynload/x.so: a FIFO"),
    "a carried library is a FIFO": (
        "rm lib/libz.so.1 && mkfifo lib/libz.so.1",
        "libz.so.1: a FIFO",
    ),
    "the zip is a FIFO": ("rm python311.zip && mkfifo python311.zip", "python311.zip: a FIFO"),
    "a carried library links to a device": (
        "rm lib/libz.so.1 && ln -s /dev/zero lib/libz.so.1",
        "lib/libz.so.1: a symbolic link (not followed)",
    ),
    "an extension module is truncated": (
        "truncate -s 1000 lib-dynload/_bisect.cpython-311-x86_64-linux-gnu.so",
        "lib-dynload/_bisect.cpython-311-x86_64-linux-gnu.so: truncated (1000 bytes",
    ),
    "libpython is truncated": (
        "truncate -s 100000 libpython3.11.so.1.0",
        "libpython3.11.so.1.0: truncated (100000 bytes",
    ),
}


@pytest.mark.parametrize("case", PLANTED)
def test_a_planted_file_is_refused_by_name_without_hang_or_crash(fmus, csv_host, tmp_path, case):  # noqa: F811
    args, out = _servo(fmus, tmp_path / "fmu")
    python = tmp_path / "fmu" / "resources" / "python"
    plant, expected = PLANTED[case]
    subprocess.run(["sh", "-c", plant], cwd=python, check=True)
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = _run([str(csv_host), *args], tmpdir)
    if case == "an extension module is a FIFO":  # not needed: the copy in TMPDIR skips it
        assert proc.returncode == 0, proc.stderr[-2000:]
        line = _start_line(proc.stderr)
        assert f"runs from the private folder {tmpdir}/" in line, line
        assert f"not from memory: {python}/{expected}, expected a regular file" in line, line
        _equals_reference(out, fmus)
        return
    assert proc.returncode == 4, proc.stderr[-2000:]  # csv_host: fmi2Instantiate failed
    refusals = [line for line in proc.stderr.splitlines() if "no place can run" in line]
    assert len(refusals) == 1 and expected in refusals[0], proc.stderr[-2000:]
    assert f"the extraction folder: {python}/" in refusals[0], refusals[0]
    assert list(tmpdir.iterdir()) == []


def test_memfds_of_a_failed_memory_start_are_closed(fmus, csv_host, tmp_path):  # noqa: F811
    # few descriptors: the memory place runs out part-way, the private folder needs some
    args, out = _servo(fmus, tmp_path / "fmu")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    command = ["sh", "-c", 'ulimit -n 20 && exec "$@"', "sh", str(csv_host), *args]
    proc = _run(command, tmpdir)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = _start_line(proc.stderr)
    assert f"runs from the private folder {tmpdir}/" in line, line
    assert "not from memory: cannot copy" in line and "Too many open files" in line, line
    _equals_reference(out, fmus)


def _at(folder: Path, flags: int, data: bytes = b"") -> bytes:
    """Write data to (or read) folder/data, a path too long for open() itself."""
    dir_fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    fd = os.open("data", flags, 0o600, dir_fd=dir_fd)
    try:
        return os.write(fd, data) and b"" if data else os.read(fd, 100)
    finally:
        os.close(fd)
        os.close(dir_fd)


@HARDENED
def test_a_too_long_tmpdir_removes_no_folder_of_others(fmus, csv_host, tmp_path):  # noqa: F811
    # a template cut at PATH_MAX would name pncw-cosim-python-<digit>: never made, never removed
    root = tmp_path / "long"
    while len(str(root)) < 3800:
        root = root / ("d" * 200)
    root = root / ("e" * (4075 - len(str(root)) - 1))
    os.makedirs(root)
    for k in range(1, 10):
        (root / f"pncw-cosim-python-{k}").mkdir()
        _at(root / f"pncw-cosim-python-{k}", os.O_WRONLY | os.O_CREAT, b"kept")
    args, out = _servo(fmus, tmp_path / "fmu")
    proc = _hardened([_host([str(csv_host), *args], root)], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = _start_line(proc.stderr)
    assert "cannot make a private folder there: its path would be too long" in line, line
    assert "runs from the private folder /tmp/pncw-cosim-python-" in line, line
    for k in range(1, 10):
        assert _at(root / f"pncw-cosim-python-{k}", os.O_RDONLY) == b"kept"
    _equals_reference(out, fmus)


@HARDENED
@pytest.mark.parametrize("planted", ["mkfifo {tmpdir}", "echo hi > {tmpdir}"])
def test_a_tmpdir_not_a_folder_is_named_so(fmus, csv_host, tmp_path, planted):  # noqa: F811
    tmpdir = tmp_path / "tmp"
    subprocess.run(["sh", "-c", planted.format(tmpdir=tmpdir)], check=True)
    args, _ = _servo(fmus, tmp_path / "fmu")
    proc = _hardened([_host([str(csv_host), *args], tmpdir)], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    kind = "a FIFO" if "fifo" in planted else "a file"
    line = _start_line(proc.stderr)
    assert f"TMPDIR {tmpdir}: not a folder ({kind})" in line, line


@HARDENED
def test_a_fifo_for_the_owner_mark_neither_hangs_nor_is_trusted(fmus, csv_host, tmp_path):  # noqa: F811
    tmpdir = tmp_path / "tmp"
    planted = tmpdir / "pncw-cosim-python-999999-AAAAAA"
    planted.mkdir(parents=True)
    os.mkfifo(planted / "pncw-owner")
    args, out = _servo(fmus, tmp_path / "fmu")
    proc = _hardened([_host([str(csv_host), *args], tmpdir)], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"runs from the private folder {tmpdir}/" in _start_line(proc.stderr)
    assert (planted / "pncw-owner").exists()  # no sound mark: not judged, left alone
    _equals_reference(out, fmus)


# objects with the runtime's SONAME and a pncw_runtime_shared that is not ours
NAMESAKES = {
    "the layout without the magic": """
        #include <limits.h>
        #include <pthread.h>
        #include <stddef.h>
        typedef struct { int abi; size_t size; pthread_mutex_t lock; int state, kind; long ns;
                         void *libpython; char why[2048]; char folder[PATH_MAX]; } S;
        S pncw_runtime_shared = {1, sizeof(S), PTHREAD_MUTEX_INITIALIZER, 1, 2, 0,
                                 (void *)0x41414141, "", ""};
    """,
    "one byte": "char pncw_runtime_shared = 1;\n",
}


@pytest.mark.parametrize("case", NAMESAKES)
def test_a_namesakes_shared_state_is_not_trusted(fmus, csv_host, tmp_path, case):  # noqa: F811
    from test_standalone import CC

    source = tmp_path / "namesake.c"
    source.write_text(NAMESAKES[case])
    namesake = tmp_path / "libnamesake.so"
    soname = "-Wl,-soname,libpncw-cosim-runtime.so.1"
    subprocess.run([CC, "-shared", "-fPIC", soname, "-o", namesake, source], check=True)
    args, out = _servo(fmus, tmp_path / "fmu")
    env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path), "LD_PRELOAD": str(namesake)}
    proc = subprocess.run(
        [str(csv_host), *args], env=env, capture_output=True, text=True, timeout=LIMIT
    )
    assert proc.returncode == 0, proc.stderr[-2000:]  # this binary's own state served
    assert "runs from memory" in _start_line(proc.stderr)
    _equals_reference(out, fmus)


@pytest.mark.parametrize("tunables", ["", "glibc.rtld.nns=16"])
def test_no_static_tls_left_gives_one_cause_and_its_remedy(fmus, probe_host, tmp_path, tunables):  # noqa: F811
    args, _ = _servo(fmus, tmp_path / "fmu")
    command = [str(probe_host), "after-namespaces", *args[:3], "0", "0", "11"]
    env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path), "GLIBC_TUNABLES": tunables}
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=LIMIT)
    assert "namespaces made: 11" in proc.stdout, proc.stdout + proc.stderr[-2000:]
    if tunables:  # the remedy the refusal gives: the start succeeds
        assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
        return
    assert proc.returncode == 1, proc.stdout + proc.stderr[-2000:]  # the instance failed
    assert "no place can run" not in proc.stderr  # not blamed on every place
    expected = (
        "the bundled CPython cannot start in this process: the C library of its namespace "
        "finds no room left in the static TLS block"
    )
    assert expected in proc.stderr and "GLIBC_TUNABLES=glibc.rtld.nns=16" in proc.stderr


def test_too_many_extension_modules_are_named_so(fmus, csv_host, tmp_path):  # noqa: F811
    args, out = _servo(fmus, tmp_path / "fmu")
    dynload = tmp_path / "fmu" / "resources" / "python" / "lib-dynload"
    module = dynload / "_bisect.cpython-311-x86_64-linux-gnu.so"
    for k in range(260):  # beside the real ones, never imported
        os.link(module, dynload / f"extra{k}.cpython-311-x86_64-linux-gnu.so")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = _run([str(csv_host), *args], tmpdir)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = _start_line(proc.stderr)
    assert "not from memory: more than 256 extension modules in lib-dynload" in line, line
    _equals_reference(out, fmus)

"""The compiled stepping loop (stepping.c): its build, its cache and its ctypes binding.

The runner sets up a run as always (fmpy loads, instantiates, sets parameters and
initialises); a fixed-step Gauss-Seidel or Jacobi loop of FMI 2.0 slaves then steps in C,
on the runner's own buffers (inputs, the output block, the record) and through the FMI
functions fmpy resolved, the same calls in the same order as the Python loop, so the
results are bit for bit the same. It returns to Python every :data:`CHUNK` macro steps (and
where a progress observer wants a call), before a step when a stop is requested, and at the
first failing call, whose place (macro step, instance, call, status) the runner turns into
the Python loop's error.

Built with the system C compiler on first use and kept in the user's cache folder under the
digest of its source and flags (a file trusted by its SHA-256, :mod:`..fmu.trust`). Without
a compiler (or when the build fails) one line on stderr says so and runs step in Python.
``PNCW_COSIM_LOOP=python`` chooses the Python loop (the reference; also a choice for FMUs of
other makers), ``compiled`` (the default) this one where it is built.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

from ..fmu.native_build import compiler
from ..fmu.trust import Manifest, cache_folder, write_atomically

SOURCE = Path(__file__).with_name("stepping.c")
FLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC"]
#: the environment variable choosing the loop, and its values (the first: the default)
VARIABLE, CHOICES = "PNCW_COSIM_LOOP", ("compiled", "python")
#: macro steps between two returns to Python (signal handlers run there): a few ms
CHUNK = 1000
DONE, STOPPED, FAILED = 0, 1, 2
#: the calls of stepping.c's CALL_SET, CALL_GET and CALL_STEP (CALL_FINITE: a non-finite
#: output)
CALLS = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
FINITE = 3

_P = ctypes.POINTER


class CSlave(ctypes.Structure):
    _fields_ = [
        ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("decimation", ctypes.c_long),
        ("feedthrough", ctypes.c_int),
        ("due", ctypes.c_long),
        ("n_in", ctypes.c_size_t),
        ("n_out", ctypes.c_size_t),
        ("in_vr", ctypes.c_void_p),
        ("in_val", ctypes.c_void_p),
        ("in_src", ctypes.c_void_p),
        ("out_vr", ctypes.c_void_p),
        ("out_val", ctypes.c_void_p),
        ("pending", ctypes.c_void_p),
    ]


class CLoop(ctypes.Structure):
    _fields_ = [
        ("slaves", _P(CSlave)),
        ("n_slaves", ctypes.c_size_t),
        ("jacobi", ctypes.c_int),
        ("n", ctypes.c_long),
        ("h", ctypes.c_double),
        ("block", ctypes.c_void_p),
        ("block_len", ctypes.c_size_t),
        ("log", ctypes.c_void_p),
        ("k", ctypes.c_long),
        ("failed_slave", ctypes.c_long),
        ("failed_call", ctypes.c_int),
        ("failed_status", ctypes.c_int),
        ("failed_pending", ctypes.c_int),
    ]


def choice(value: str | None = None) -> str:
    """The loop asked for: value, else $PNCW_COSIM_LOOP, else "compiled" (in any case);
    ValueError with one line for anything else."""
    asked = value if value is not None else os.environ.get(VARIABLE) or CHOICES[0]
    if asked.strip().lower() not in CHOICES:
        origin = "loop" if value is not None else VARIABLE
        raise ValueError(f"{origin} = {asked[:40]!r}: expected one of {', '.join(CHOICES)}")
    return asked.strip().lower()


def digest() -> str:
    """What the built library depends on: its source, the flags, the machine."""
    text = SOURCE.read_bytes() + repr((FLAGS, platform.machine(), sys.platform)).encode()
    return hashlib.sha256(text).hexdigest()[:20]


@functools.cache
def library() -> ctypes.CDLL | None:
    """The compiled loop, built once per user and digest (None, said once, when it cannot
    be: no compiler, a failed build, a cache folder not the user's own)."""
    try:
        path = _built()
        lib = ctypes.CDLL(str(path))
    except (OSError, RuntimeError, ImportError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"pncw-cosim: no compiled stepping loop ({reason}): stepping in Python\n")
        return None
    lib.pncw_loop_run.argtypes = [_P(CLoop), ctypes.c_long, _P(ctypes.c_int)]
    lib.pncw_loop_run.restype = ctypes.c_int
    return lib


def _built() -> Path:
    """The library's path in the cache, compiled there when missing or not the bytes this
    tool wrote (concurrent builders serialised by a lock file)."""
    folder = cache_folder("master")
    name = f"stepping-{digest()}.so"
    if Manifest(folder).matches(name):
        return folder / name
    import fcntl  # here: the master stays importable where there is none (Windows)

    with open(folder / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        manifest = Manifest(folder)
        if not manifest.matches(name):
            write_atomically(folder / name, _compile(), 0o700)
            manifest.record(name, source=SOURCE.name)
    return folder / name


def _compile() -> bytes:
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) found")
    with tempfile.TemporaryDirectory(prefix="pncw_loop_") as tmp:
        target = Path(tmp) / "stepping.so"
        proc = subprocess.run(
            [cc, *FLAGS, str(SOURCE), "-o", str(target), "-lm"], capture_output=True, text=True
        )
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            raise RuntimeError(f"compiling {SOURCE.name} failed: {last[:200]}")
        return target.read_bytes()


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


class CompiledLoop:
    """A run's slaves (in the scenario's order) as stepping.c's Loop, stepped in chunks.

    slaves: the runner's FMI 2.0 slaves, with their buffers allocated and ``c_calls`` (the
    ctypes functions fmi2SetReal, fmi2GetReal, fmi2DoStep); recording: the run's record.
    """

    def __init__(self, lib, slaves, recording, n: int, h: float, jacobi: bool, stop_flag):
        self.lib, self.stop_flag, self.slaves = lib, stop_flag, slaves
        self._keep = []  # the ctypes arrays the C structures point into
        c_slaves = (CSlave * len(slaves))(*[self._slave(s) for s in slaves])
        self._keep.append(c_slaves)
        self.loop = CLoop(
            slaves=c_slaves,
            n_slaves=len(slaves),
            jacobi=int(jacobi),
            n=n,
            h=h,
            block=ctypes.addressof(recording.block),
            block_len=len(recording.block),
            log=recording.address,
            k=0,
        )
        self.pointer = ctypes.pointer(self.loop)

    def _slave(self, slave) -> CSlave:
        put, get, step = slave.c_calls
        size = ctypes.sizeof(ctypes.c_double)
        sources = (ctypes.c_void_p * max(len(slave.copies), 1))(
            *[ctypes.addressof(outputs) + index * size for _, outputs, index in slave.copies]
        )
        self._keep.append(sources)
        return CSlave(
            component=slave.fmu.component,
            set_real=_address(put),
            get_real=_address(get),
            do_step=_address(step),
            decimation=slave.decimation,
            feedthrough=int(slave.feedthrough),
            due=slave.due,
            n_in=len(slave.copies),
            n_out=len(slave.out_names),
            in_vr=ctypes.addressof(slave.in_vr),
            in_val=ctypes.addressof(slave.in_val),
            in_src=ctypes.addressof(sources),
            out_vr=ctypes.addressof(slave.out_vr),
            out_val=ctypes.addressof(slave.out_val),
            pending=ctypes.addressof(slave.pending),
        )

    @property
    def k(self) -> int:
        return self.loop.k

    def run(self, end: int) -> int:
        """Step from k to end: DONE, STOPPED (before step k) or FAILED (see failure)."""
        return self.lib.pncw_loop_run(self.pointer, end, ctypes.byref(self.stop_flag))

    def failure(self):
        """(slave, call, status, pending) of a FAILED run: call one of CALLS or "finite";
        pending: the values read were a multi-rate step's (held until it ends)."""
        loop = self.loop
        call = "finite" if loop.failed_call == FINITE else CALLS[loop.failed_call]
        slave = self.slaves[loop.failed_slave]
        return slave, call, loop.failed_status, bool(loop.failed_pending)


def chunk_end(k: int, n: int, stride: int) -> int:
    """Where the next chunk from k ends: after CHUNK steps, at n, or at the next macro step
    j with (j - 1) % stride == 0 (where a stepped observer acts)."""
    due = k + 1 + (-k) % stride  # the smallest j > k with j = 1 (mod stride)
    return min(n, k + CHUNK, due)

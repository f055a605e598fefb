"""The physics compiled from its own source, carried by each native FMU beside the interpreted
modules (docs/fmus.md, "Compiled physics").

The physics modules with a ``.pxd`` beside them (:data:`MODULES`) are translated by Cython in
pure-Python mode (the ``.pxd`` adds C types to the same ``.py``, which stays the one source and
runs interpreted everywhere else) and compiled by the system C compiler against the bundled
CPython's headers, without contraction into fused multiply-adds and without fast-math, so that
they compute what the interpreter computes, bit for bit. Built once per digest of the sources,
Cython's version, the compiler and the flags, in the user's build cache; stripped, reproducible.

Cython writes each module's full name into it (its cross-module imports name the modules they
take C functions and types from). The modules are compiled under :data:`PLACEHOLDER`, a package
name as long as an FMU's private one (pncw_cosim_<12 hex digits>), which :func:`carried` writes
over with the FMU's own: one compile serves every FMU.

Without Cython or a C compiler the FMUs carry the interpreted physics only (the build says so
in one line). An FMU loads its compiled modules only when they were built for the interpreter
it runs on (:mod:`.compiled_choice`).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from functools import cache
from pathlib import Path

from . import native_build
from .compiled_choice import INFO, PHYSICS_FOLDER
from .trust import cache_folder

PHYSICS = Path(__file__).resolve().parents[1] / "physics"
#: the package name compiled into the modules, written over with the FMU's private one
PLACEHOLDER = "pncw_cosim_" + "0" * 12
#: no fused multiply-add, no fast-math (the interpreter's arithmetic, bit for bit); plain
#: strings in the module (not compressed), so that the package name can be written over
CFLAGS = (
    "-O2",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fno-strict-aliasing",
    "-fvisibility=hidden",  # exported: PyInit_<module> only (no package name in a symbol)
    "-fwrapv",
    "-DNDEBUG",
    "-DCYTHON_COMPRESS_STRINGS=0",
)
#: Cython's options: a**b of C doubles is C's pow() (Python's for the positive bases the physics
#: raises to fractional powers), not a complex power
CYTHON_OPTIONS = ("-3", "-X", "cpow=True")
#: CPython's version-specific ABI (faster than the limited API's abi3 here: docs/performance.md)
ABI = "cpython-311-x86_64-linux-gnu"
SUFFIX = f".{ABI}.so"


def modules() -> tuple[str, ...]:
    """The physics modules compiled: those with a .pxd beside their .py."""
    return tuple(sorted(p.stem for p in PHYSICS.glob("*.pxd") if p.with_suffix(".py").is_file()))


def _cython_version() -> str | None:
    if importlib.util.find_spec("Cython") is None:
        return None
    from Cython import __version__

    return __version__


def unavailable() -> str | None:
    """Why no compiled physics can be built here (one line), or None."""
    if _cython_version() is None:
        return "no Cython (pip install cython)"
    if native_build.compiler() is None:
        return "no C compiler (cc or gcc)"
    python = native_build.bundled_python()
    if python is None or python.version != (3, 11) or not python.has_headers:
        return "no CPython 3.11 headers to compile against"
    return None


@cache
def digest(bundle: Path | None = None) -> str:
    """SHA-256 of everything the compiled modules are made of (names their cache folder), for
    the bundled interpreter at ``bundle`` (None: the build's; native_build.bundled_python)."""
    parts = [PLACEHOLDER, ABI, *CFLAGS, *CYTHON_OPTIONS, str(_cython_version())]
    cc = native_build.compiler()
    parts.append(native_build.compiler_identity(cc) if cc else "no compiler")
    python = native_build.bundled_python(bundle)
    parts.append(python.version_text if python is not None else "no python")
    for name in modules():
        for suffix in (".py", ".pxd"):
            parts.append(name + suffix)
            parts.append((PHYSICS / f"{name}{suffix}").read_bytes().hex())
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def identity(bundle: Path | None = None) -> bytes:
    """What the compiled modules add to the content hash of an FMU bundling the interpreter
    at ``bundle`` (None: the build's)."""
    problem = unavailable()
    return f"interpreted: {problem}".encode() if problem else f"compiled {digest(bundle)}".encode()


def compiled_modules() -> dict[str, bytes]:
    """Module name -> the compiled module's bytes (under :data:`PLACEHOLDER`), from the build
    cache or compiled now (RuntimeError when a step fails)."""
    folder = cache_folder("compiled") / digest()[:24]
    names = modules()
    found = _verified(folder, names)
    if found is None:  # missing, or damaged or replaced since: never used, compiled again
        _set_aside(folder)
        _compile_into(folder, names)
        found = _verified(folder, names)
    if found is None:
        raise RuntimeError(f"{folder}: the compiled physics do not match {DIGESTS} there")
    return found


#: the file beside the compiled modules recording each one's SHA-256
DIGESTS = "sha256.json"


def _read_plain(path: Path) -> bytes:
    """path's bytes if it is a regular file (a link is not followed); OSError otherwise."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    with os.fdopen(fd, "rb") as file:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(f"{path}: not a regular file")
        return file.read()


def _verified(folder: Path, names: tuple[str, ...]) -> dict[str, bytes] | None:
    """The modules in folder when it is a real folder and each matches its recorded SHA-256;
    None otherwise."""
    if folder.is_symlink() or not folder.is_dir():
        return None
    try:
        recorded = json.loads(_read_plain(folder / DIGESTS))
        found = {name: _read_plain(folder / f"{name}{SUFFIX}") for name in names}
    except (OSError, ValueError):
        return None
    if not isinstance(recorded, dict):
        return None
    for name, data in found.items():
        if recorded.get(f"{name}{SUFFIX}") != hashlib.sha256(data).hexdigest():
            return None
    return found


def _set_aside(folder: Path) -> None:
    """Rename whatever is at folder away (a link itself, never what it points to), then remove
    it."""
    if not os.path.lexists(folder):
        return
    aside = Path(tempfile.mkdtemp(dir=folder.parent, prefix=".aside-")) / folder.name
    with contextlib.suppress(FileNotFoundError):  # another process set it aside first
        os.replace(folder, aside)
    if aside.is_symlink() or aside.is_file():
        aside.unlink()
    shutil.rmtree(aside.parent, ignore_errors=True)


def _compile_into(folder: Path, names: tuple[str, ...]) -> None:
    """Compile the modules in a scratch folder, then move them into place at once."""
    with tempfile.TemporaryDirectory(dir=folder.parent, prefix=".compile-") as scratch:
        work = Path(scratch)
        package = work / PLACEHOLDER / "physics"
        package.mkdir(parents=True)
        (work / PLACEHOLDER / "__init__.py").write_bytes(b"")
        (package / "__init__.py").write_bytes(b"")
        for name in names:
            for suffix in (".py", ".pxd"):
                shutil.copyfile(PHYSICS / f"{name}{suffix}", package / f"{name}{suffix}")
        sources = [f"{PLACEHOLDER}/physics/{name}.py" for name in names]
        _run("Cython", [sys.executable, "-m", "cython", *CYTHON_OPTIONS, *sources], work)
        _run_all([_cc_command(f"{PLACEHOLDER}/physics/{name}", name) for name in names], work)
        built = work / "built"
        built.mkdir()
        for name in names:
            target = work / f"{name}{SUFFIX}"
            native_build._strip(target)
            os.replace(target, built / target.name)
        recorded = {
            f"{name}{SUFFIX}": hashlib.sha256((built / f"{name}{SUFFIX}").read_bytes()).hexdigest()
            for name in names
        }
        (built / DIGESTS).write_text(json.dumps(recorded, indent=2) + "\n")
        try:
            os.replace(built, folder)
        except OSError:
            if not folder.is_dir():
                raise  # not another process first (its modules would be the same)


def _cc_command(stem: str, name: str) -> list[str]:
    python = native_build.bundled_python()
    assert python is not None
    return [
        str(native_build.compiler()),
        *CFLAGS,
        "-I",
        str(python.include),
        f"{stem}.c",
        "-o",
        f"{name}{SUFFIX}",
    ]


def _run(what: str, command: list[str], cwd: Path) -> None:
    proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the physics ({what}) failed: {proc.stderr[-2000:]}")


def _run_all(commands: list[list[str]], cwd: Path) -> None:
    """The C compiles, as many at a time as the machine has processors."""
    pending = list(commands)
    running: list[subprocess.Popen] = []
    failures = []
    while pending or running:
        while pending and len(running) < (os.cpu_count() or 1):
            running.append(
                subprocess.Popen(
                    pending.pop(0), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE
                )
            )
        proc = running.pop(0)
        _, err = proc.communicate()
        if proc.returncode != 0:
            failures.append(err.decode(errors="replace")[-2000:])
    if failures:
        raise RuntimeError(f"compiling the physics (C) failed: {failures[0]}")


def carried(private: str) -> dict[str, bytes]:
    """The FMU's entries (below resources/) of the compiled physics for the private package
    ``private``: the modules, the package name written in, and their description; {} when
    they cannot be built here."""
    if unavailable() is not None:
        return {}
    if len(private) != len(PLACEHOLDER):
        raise ValueError(f"private package {private!r}: expected {len(PLACEHOLDER)} characters")
    folder = f"resources/{private}/{PHYSICS_FOLDER}"
    entries = {}
    for name, data in compiled_modules().items():
        entries[f"{folder}/{name}{SUFFIX}"] = data.replace(PLACEHOLDER.encode(), private.encode())
    info = {
        "abi": ABI,
        "suffix": SUFFIX,
        "modules": list(modules()),
        "cython": _cython_version(),
        "digest": digest(),
    }
    entries[f"resources/{private}/{INFO}"] = (json.dumps(info, indent=2) + "\n").encode()
    return entries

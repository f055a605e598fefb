"""What a native FMU carries beside its Python: the C runtime and a CPython to run it.

:func:`runtime_binary` compiles ``runtime/*.c`` with the system C compiler into the FMU's
``binaries/linux64/<modelIdentifier>.so``. :func:`bundled_interpreter` collects a CPython
3.11's runtime for hosts without Python: libpython (stripped), the standard-library modules the
FMUs import (compiled, in an uncompressed zip, so that reading it needs no zlib), the extension
modules they load, the libraries beyond glibc those need (``lib/``, in load order in
``libraries.txt``; see :mod:`.carried`), and the licences. The module list is measured, not
written down: a fresh interpreter runs every FMU's slave through the native runtime's Python
half and reports what it imported. The interpreter is the one running the build, or another
CPython 3.11 named with :func:`bundle_python` (``--bundle-python``); its facts (sysconfig,
version) come from running it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import marshal
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ..files import cut
from .carried import carried_libraries, glibc_floor
from .trust import scratch_folder

RUNTIME = Path(__file__).resolve().parent / "runtime"
#: the runtime's C, in rooms (runtime/contract.h: the contract with fmu/native.py)
C_SOURCES = (
    "fmi2_api.c",
    "fmi3_api.c",
    "slave_bridge.c",
    "interpreter.c",
    "platform_posix.c",
    "interpreter_win32.c",
    "platform_win32.c",
    "bundled.c",
    "keys_shim.c",
    "contract.h",
    "slave_bridge.h",
    "interpreter.h",
    "platform.h",
    "python_api.h",
    "glibc_compat.h",
)
#: the sources of one platform's runtime only (the other .c files serve both)
WIN32_SOURCES = ("interpreter_win32.c", "platform_win32.c")
POSIX_SOURCES = ("interpreter.c", "platform_posix.c", "bundled.c", "keys_shim.c")
#: the bundled interpreter's pthread keys handed to the host's libc (its own small library,
#: first in the interpreter's namespace): its source and its name in resources/python
KEYS_SHIM = "keys_shim.c"
KEYS_LIBRARY = "pncw-keys.so"
#: every runtime binary's SONAME: a binary finds the process's shared state by it
SONAME = "libpncw-cosim-runtime.so.1"
BOOTSTRAP = RUNTIME / "bootstrap.py"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
#: everything Py_Initialize reads besides frozen modules: the codecs
STARTUP_PACKAGES = ("encodings",)
#: extension modules never carried (the probe imports without them, so that what is imported
#: instead is measured): without _hashlib, which would bring OpenSSL's libcrypto (4.7 MB),
#: hashlib uses its own md5, sha and blake2 modules
NOT_CARRIED = ("_hashlib",)


def compiler() -> str | None:
    """The system C compiler (cc or gcc), or None."""
    return shutil.which("cc") or shutil.which("gcc")


def win64_compiler() -> str | None:
    """mingw-w64's cross compiler for win64 (Debian: gcc-mingw-w64-x86-64), or None."""
    return shutil.which(WIN64_COMPILER)


def win64_problem() -> str | None:
    """Why the runtime cannot be compiled for win64 here (one line), or None."""
    if win64_compiler() is None:
        return f"no mingw-w64 cross compiler ({WIN64_COMPILER}) found"
    return None


def fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"  # the FMI 2.0 and 3.0 headers fmpy ships


FACTS = r"""
import importlib.util, json, sys, sysconfig
paths = sysconfig.get_paths()
print(json.dumps({
    "implementation": sys.implementation.name,
    "version": list(sys.version_info[:2]),
    "version_text": sys.version,
    "magic": importlib.util.MAGIC_NUMBER.hex(),
    "shared": bool(sysconfig.get_config_var("Py_ENABLE_SHARED")),
    "libdir": sysconfig.get_config_var("LIBDIR") or "",
    "soname": sysconfig.get_config_var("INSTSONAME") or "",
    "include": paths["include"],
    "stdlib": paths["stdlib"],
}))
"""
#: the CPython the bundled files are taken from; None: the one running the build
_BUNDLE_PYTHON: list[Path | None] = [None]


class BundleRefused(OSError):
    """An interpreter --bundle-python names that cannot be bundled (CLI exit 2, one line)."""


@dataclass(frozen=True)
class Interpreter:
    """The facts of a CPython that the bundle is made of, as that interpreter reports them."""

    executable: Path
    implementation: str
    version: tuple[int, int]
    version_text: str
    magic: str
    shared: bool
    libdir: Path
    soname: str
    include: Path
    stdlib: Path

    @property
    def libpython(self) -> Path:
        return self.libdir / self.soname

    @property
    def has_libpython(self) -> bool:
        return self.shared and bool(self.soname) and self.libpython.is_file()

    @property
    def has_headers(self) -> bool:
        return (self.include / "Python.h").is_file()

    def problem(self) -> str | None:
        """What keeps it from being bundled, or None."""
        if (self.implementation, self.version) != ("cpython", (3, 11)):
            found = f"{self.implementation} {'.'.join(map(str, self.version))}"
            return f"is {found}: expected CPython 3.11"
        if not self.shared or not self.soname:
            return "has no shared libpython (Py_ENABLE_SHARED = 0)"
        if not self.has_libpython:
            return f"has no libpython file {cut(str(self.libpython), 120)}"
        if not self.has_headers:
            return f"has no headers ({cut(str(self.include), 120)}/Python.h missing)"
        if self.magic != importlib.util.MAGIC_NUMBER.hex():
            return "compiles modules to another bytecode format than the build's CPython 3.11"
        return None


@cache
def interpreter_facts(executable: Path) -> Interpreter:
    """Run ``executable`` to ask it for its facts; BundleRefused if it is no Python."""
    label = f"--bundle-python {cut(str(executable), 120)}"
    if not executable.is_file() or not os.access(executable, os.X_OK):
        raise BundleRefused(f"{label}: no executable file there (expected a CPython 3.11)")
    try:
        proc = subprocess.run(
            [str(executable), "-I", "-S", "-c", FACTS], capture_output=True, text=True, timeout=60
        )
        facts = json.loads(proc.stdout)
    except (OSError, subprocess.TimeoutExpired, ValueError):
        raise BundleRefused(
            f"{label}: not a Python interpreter (it did not run a -c line)"
        ) from None
    return Interpreter(
        executable=executable,
        implementation=facts["implementation"],
        version=tuple(facts["version"]),
        version_text=facts["version_text"],
        magic=facts["magic"],
        shared=facts["shared"],
        libdir=Path(facts["libdir"]),
        soname=facts["soname"],
        include=Path(facts["include"]),
        stdlib=Path(facts["stdlib"]),
    )


def bundle_problem(executable: Path) -> str | None:
    """Why the CPython at ``executable`` cannot be bundled (one line), or None."""
    executable = Path(executable).absolute()
    try:
        problem = interpreter_facts(executable).problem()
    except BundleRefused as exc:
        return str(exc)
    return None if problem is None else f"--bundle-python {cut(str(executable), 120)}: {problem}"


def bundle_python(executable: Path | None) -> None:
    """Bundle the CPython at ``executable`` (None: the one running the build) in the FMUs
    built from now on in this process; BundleRefused (one line) if it cannot be bundled."""
    if executable is not None:
        executable = Path(executable).absolute()
        problem = bundle_problem(executable)
        if problem is not None:
            raise BundleRefused(problem)
    if _BUNDLE_PYTHON[0] != executable:
        _BUNDLE_PYTHON[0] = executable
        if hasattr(runtime_binary, "cache_clear"):  # compiled against that one's headers
            runtime_binary.cache_clear()


def selected_bundle() -> Path | None:
    """The interpreter bundle_python chose (None: the one running the build)."""
    return _BUNDLE_PYTHON[0]


def bundled_python(executable: Path | None = None) -> Interpreter | None:
    """The facts of the interpreter at ``executable`` (default: the one the FMUs bundle), or
    None if the build's own reports none."""
    executable = executable or _BUNDLE_PYTHON[0]
    if executable is not None:
        return interpreter_facts(Path(executable).absolute())
    return _own_python()


def _own_python() -> Interpreter | None:
    try:
        return interpreter_facts(Path(sys.executable))
    except BundleRefused:
        return None


def python_headers() -> Path | None:
    """The bundled interpreter's C headers (the runtime's bundled.c is compiled against
    them), or None."""
    python = bundled_python()
    return python.include if python is not None and python.has_headers else None


def shared_libpython() -> Path | None:
    """The bundled interpreter's shared libpython, or None (Py_ENABLE_SHARED = 0)."""
    python = bundled_python()
    return python.libpython if python is not None and python.has_libpython else None


def bundle_refusal() -> str | None:
    """Why the interpreter the FMUs would bundle cannot be (one line), or None."""
    python = bundled_python()
    if python is None:
        return "reports no facts"
    return python.problem()


def can_bundle() -> bool:
    return bundle_refusal() is None


def source_identity(bundle: Path | None = None) -> bytes:
    """Everything the native parts of an FMU are made of, for the build's content hash:
    the runtime's sources and which interpreter is bundled, the one at ``bundle`` (None: the
    one running the build): its version, standard library and libpython file (not the
    executable's path: venvs of one interpreter give the same FMUs)."""
    parts = [(RUNTIME / name).read_bytes() for name in C_SOURCES]
    parts.append(BOOTSTRAP.read_bytes())
    python = bundled_python(bundle) if bundle is not None else _own_python()
    if python is not None and python.has_libpython and python.has_headers:
        info = python.libpython.stat()
        parts.append(
            f"{python.version_text}|{python.stdlib}|{python.libpython}|{info.st_size}|"
            f"{info.st_mtime_ns}".encode()
        )
    return b"\0".join(parts)


def _compiled(what: str, name: str, arguments: list[str]) -> bytes:
    """A shared object compiled with the system C compiler from arguments (sources, flags,
    libraries), stripped: its bytes (from the build cache when made before); RuntimeError
    naming ``what`` when it fails."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) found: build with --runtime pythonfmu")
    common = ["-O2", "-std=gnu11", "-Wall", "-Wextra", "-Wno-format-truncation"]

    def command(target: Path) -> list[str]:
        return [cc, *common, "-shared", "-fPIC", *arguments, "-o", str(target)]

    def make(target: Path) -> None:
        proc = subprocess.run(command(target), capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {what} failed: {proc.stderr[-2000:]}")
        _strip(target)

    return cached_binary(name, command(Path(name)), make)


@cache
def compiler_identity(cc: str) -> str:
    """What a compiler says of its version (part of a compiled binary's cache key)."""
    return subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.strip()


def cached_binary(name: str, command: list[str], make) -> bytes:
    """The bytes make(target) compiles with command, from the build cache (the private
    folder cache_folder("native")) where the same command, compiler and runtime sources made
    them before, else compiled now and kept there. An entry is named by the digest of what
    made it and of its own bytes, which are checked when read: a damaged or truncated entry is
    compiled again, never used. Each FMU build runs in a process of its own: without the
    cache every build would compile the runtimes anew (seconds each)."""
    from .trust import UntrustedFolder, cache_folder  # (trust imports POSIX-only modules)

    key = hashlib.sha256()
    for part in (*command, compiler_identity(command[0]), _runtime_sources_digest()):
        key.update(part.encode() + b"\0")
    stem = f"{name}-{key.hexdigest()[:32]}"
    try:
        folder = cache_folder("native")
    except (OSError, UntrustedFolder):
        folder = None  # no usable cache: compile in a temporary folder only
    if folder is not None:
        for entry in folder.glob(f"{stem}-*"):
            data = entry.read_bytes() if entry.is_file() and not entry.is_symlink() else b""
            if entry.name == f"{stem}-{hashlib.sha256(data).hexdigest()[:32]}":
                return data
    with tempfile.TemporaryDirectory(prefix="pncw_cc_", dir=scratch_folder("build")) as tmp:
        target = Path(tmp) / name
        make(target)
        data = target.read_bytes()
    if folder is not None:  # written whole under a name of its own, then renamed
        kept = folder / f"{stem}-{hashlib.sha256(data).hexdigest()[:32]}"
        partial = folder / f".{kept.name}.{os.getpid()}.partial"
        partial.write_bytes(data)
        os.replace(partial, kept)
    return data


@cache
def _runtime_sources_digest() -> str:
    """SHA-256 of the runtime's C and the FMI headers it includes."""
    digest = hashlib.sha256()
    files = sorted(RUNTIME.glob("*.[ch]")) + sorted(fmi_headers().glob("*.h"))
    headers = python_headers()  # the bundled CPython's, which bundled.c is compiled against
    files += [headers / "patchlevel.h"] if headers and (headers / "patchlevel.h").is_file() else []
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@cache
def runtime_binary() -> bytes:
    """The runtime compiled for this machine (once per process)."""
    arguments = [
        "-I",
        str(fmi_headers()),
        "-I",
        str(RUNTIME),
        "-fvisibility=hidden",  # exported: fmi2*, fmi3* and pncw_runtime_shared only
        f"-Wl,-soname,{SONAME}",
        *(
            str(RUNTIME / name)
            for name in C_SOURCES
            if name.endswith(".c") and name not in ("bundled.c", KEYS_SHIM, *WIN32_SOURCES)
        ),
    ]
    headers = python_headers()
    if headers is not None and can_bundle():
        arguments += [str(RUNTIME / "bundled.c"), "-I", str(headers)]
    else:
        arguments += ["-DPNCW_NO_BUNDLED_PYTHON"]
    # -z defs: no Python symbol is referenced at link time; -z nodelete: hosts that
    # dlclose the binary at every fmi2FreeInstance must not unload a running runtime
    arguments += ["-ldl", "-lpthread", "-Wl,-z,defs", "-Wl,-z,nodelete"]
    return _compiled("the native runtime", "runtime.so", arguments)


#: the mingw-w64 cross compiler of the win64 runtime
WIN64_COMPILER = "x86_64-w64-mingw32-gcc"


def win64_runtime_command(cc: str, target: Path) -> list[str]:
    """The command that cross-compiles the runtime into the win64 DLL at target: the fmi2*
    functions exported (fmi2Functions.h's dllexport), only system DLLs imported (libgcc and
    winpthreads linked statically), Windows 10 API, stripped, neither a link time stamp nor
    an image base derived from the path (the bytes depend on the sources only)."""
    sources = [
        str(RUNTIME / name)
        for name in C_SOURCES
        if name.endswith(".c") and name not in POSIX_SOURCES
    ]
    return [
        cc,
        *("-O2", "-std=gnu11", "-Wall", "-Wextra", "-Wno-format-truncation"),
        "-shared",
        "-D_WIN32_WINNT=0x0A00",
        "-I",
        str(fmi_headers()),
        "-I",
        str(RUNTIME),
        *sources,
        "-static-libgcc",
        "-static",
        "-lpthread",
        "-Wl,--no-insert-timestamp",
        "-Wl,--disable-auto-image-base",  # else a base from the output path's hash
        "-s",
        "-o",
        str(target),
    ]


@cache
def win64_runtime_binary() -> bytes:
    """The runtime cross-compiled for win64 (binaries/win64/<modelIdentifier>.dll), once per
    process; RuntimeError when the cross compiler is missing or fails."""
    cc = shutil.which(WIN64_COMPILER)
    if cc is None:
        raise RuntimeError(f"no mingw-w64 cross compiler ({WIN64_COMPILER}) found")

    def make(target: Path) -> None:
        proc = subprocess.run(win64_runtime_command(cc, target), capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the win64 runtime failed: {proc.stderr[-2000:]}")

    return cached_binary("runtime.dll", win64_runtime_command(cc, Path("runtime.dll")), make)


@cache
def keys_shim_binary() -> bytes:
    """The keys library (runtime/keys_shim.c) compiled for this machine (once per process)."""
    arguments = [
        "-fvisibility=hidden",  # exported: pthread_key_*, pthread_create, the configure
        str(RUNTIME / KEYS_SHIM),
        "-ldl",
        "-Wl,-z,defs",
    ]
    return _compiled("the keys library", KEYS_LIBRARY, arguments)


def win64_identity() -> bytes:
    """What the win64 binary is made of, for the build's content hash: its sources."""
    return b"\0".join((RUNTIME / n).read_bytes() for n in C_SOURCES if n not in POSIX_SOURCES)


def _strip(path: Path) -> None:
    strip = shutil.which("strip")
    if strip is not None:
        subprocess.run([strip, "--strip-unneeded", str(path)], check=True, capture_output=True)


PROBE = r"""
import importlib, importlib.util, json, sys
from pathlib import Path

library, pythonfmu, bootstrap = map(Path, sys.argv[1:4])
private = "pncw_cosim_probe"
for blocked in filter(None, sys.argv[4].split(",")):  # not carried: their fallbacks measured
    sys.modules[blocked] = None

def package(name, folder, run):
    spec = importlib.util.spec_from_file_location(
        name, folder / "__init__.py", submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    if run:
        spec.loader.exec_module(module)

package(private + "_pythonfmu", pythonfmu, False)
package(private, library, True)
spec = importlib.util.spec_from_file_location("pncw_probe_bootstrap", bootstrap)
spec.loader.exec_module(importlib.util.module_from_spec(spec))
slave = importlib.import_module(private + ".fmu.slave")
native = importlib.import_module(private + ".fmu.native")
names = importlib.import_module(private + ".components").COMPONENTS
for name in names:
    twin = importlib.import_module(private + ".fmu.passthrough").passthrough_class
    for factory in (slave.slave_class, twin):
        adapter = native.Adapter(factory(name)(instance_name="probe", resources=None), "", 1)
        vrs = memoryview(bytearray(4)).cast("I")
        out = memoryview(bytearray(8))
        adapter.setup_experiment(0, 0.0, 0.0, 0, 0.0)
        adapter.enter_initialization_mode()
        adapter.exit_initialization_mode()
        for step in range(3):
            adapter.get_real(vrs, out)
            adapter.set_real(memoryview(bytearray(4)), memoryview(bytearray(8)))
            adapter.do_step(step * 1e-2, 1e-2, 1)
        status, key = adapter.get_state()
        status, data = adapter.serialize_state(key)
        status, other = adapter.deserialize_state(data)
        adapter.set_state(other)
        adapter.deserialize_state(b"garbage")
        adapter.get_real(memoryview(bytearray(b"\xff\xff\xff\x7f")), out)
        adapter.take_log()
        adapter.reset()
        adapter.terminate()
found = {}
for name, module in sorted(sys.modules.items()):
    origin = getattr(getattr(module, "__spec__", None), "origin", None)
    if origin and origin not in ("built-in", "frozen"):
        found[name] = origin
print(json.dumps(found))
"""


def imported_modules() -> dict[str, Path]:
    """module name -> file of every module the FMUs' Python side imports (measured, in the
    bundled interpreter: it needs only its standard library)."""
    import pythonfmu

    library = Path(__file__).resolve().parents[1]
    command = [
        str(_probe_executable()),
        "-I",
        "-S",
        "-c",
        PROBE,
        str(library),
        str(Path(pythonfmu.__file__).parent),
        str(BOOTSTRAP),
        ",".join(NOT_CARRIED),
    ]
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"measuring the FMUs' imports failed: {proc.stderr[-2000:]}")
    return {name: Path(origin) for name, origin in json.loads(proc.stdout).items()}


def _probe_executable() -> Path:
    python = bundled_python()
    return python.executable if python is not None else Path(sys.executable)


def _zip_entry(stdlib: Path, source: Path) -> str:
    """The archive name of a compiled module: its path below the stdlib, .pyc."""
    return source.resolve().relative_to(stdlib).with_suffix(".pyc").as_posix()


def bundled_interpreter() -> dict[str, bytes]:
    """Archive name below resources/python -> bytes: libpython, python311.zip, lib-dynload,
    the libraries they need beyond glibc (lib/<SONAME>, listed in load order in
    libraries.txt), licences, and the runtime's keys library (once per process and
    interpreter)."""
    python = bundled_python()
    if python is None or not can_bundle():
        raise RuntimeError("the build interpreter has no shared libpython or no headers")
    return {**_bundle_of(python), KEYS_LIBRARY: keys_shim_binary()}


@cache
def _bundle_of(python: Interpreter) -> dict[str, bytes]:
    stdlib = python.stdlib.resolve()
    dynload = stdlib / "lib-dynload"
    modules = imported_modules()
    sources = {p.resolve() for p in modules.values() if p.suffix == ".py"}
    sources = {p for p in sources if p.is_relative_to(stdlib) and not p.is_relative_to(dynload)}
    for package in STARTUP_PACKAGES:
        sources |= {p.resolve() for p in (stdlib / package).rglob("*.py")}
    extensions = sorted({p.resolve() for p in modules.values() if p.suffix == ".so"})
    extensions = [p for p in extensions if p.name.split(".")[0] not in NOT_CARRIED]
    libraries = carried_libraries([python.libpython, *extensions])
    files: dict[str, bytes] = {"python311.zip": _stdlib_zip(stdlib, sorted(sources))}
    places = [(python.libpython, python.libpython.name)]
    places += [(path, f"lib-dynload/{path.name}") for path in extensions]
    places += [(path, f"lib/{soname}") for soname, path in libraries]
    with tempfile.TemporaryDirectory(prefix="pncw_bundle_") as tmp:
        for index, (path, name) in enumerate(places):
            copy = Path(tmp) / str(index)
            shutil.copyfile(path, copy)
            _strip(copy)
            files[name] = copy.read_bytes()
    files["libraries.txt"] = "".join(f"{soname}\n" for soname, _ in libraries).encode()
    files["licenses/CPython-LICENSE.txt"] = (stdlib / "LICENSE.txt").read_bytes()
    files["licenses/pythonfmu-LICENSE.txt"] = _pythonfmu_licence()
    licences = _package_copyrights([path for _, path in libraries])
    for soname, path in libraries:
        if path in licences:
            files[f"licenses/{soname}-copyright.txt"] = licences[path]
    return files


def bundle_info() -> dict[str, str]:
    """What build_info.json says of the bundled interpreter: its version, and the glibc it
    needs (the newest GLIBC_ symbol version any carried file requires) and which file
    requires it."""
    python = bundled_python()
    info = {"bundled_python": python.version_text.split()[0]}
    floor = glibc_floor(bundled_interpreter())
    if floor is not None:
        info |= {"bundled_glibc": floor[0], "bundled_glibc_set_by": floor[1]}
    return info


def _package_copyrights(paths: list[Path]) -> dict[Path, bytes]:
    """file -> the Debian copyright file of the package that installed it, for those files
    dpkg knows (none on a system without dpkg)."""
    query = shutil.which("dpkg-query")
    if query is None or not paths:
        return {}
    # dpkg records a library where its package put it: the folder it was found in (or its
    # real folder, /usr merged) and the file the SONAME link points to
    names = {
        str(folder / path.resolve().name): path
        for path in paths
        for folder in dict.fromkeys([path.parent, path.resolve().parent])
    }
    proc = subprocess.run([query, "-S", *names], capture_output=True, text=True)
    found: dict[Path, bytes] = {}
    for line in proc.stdout.splitlines():
        packages, _, name = line.partition(": ")
        copyright = Path("/usr/share/doc") / packages.split(",")[0].split(":")[0] / "copyright"
        if name in names and copyright.is_file():
            found.setdefault(names[name], copyright.read_bytes())
    return found


def _stdlib_zip(stdlib: Path, sources: list[Path]) -> bytes:
    """The compiled modules, stored (no compression: the archive is read before zlib)."""
    with tempfile.TemporaryDirectory(prefix="pncw_stdlib_") as tmp:
        archive = Path(tmp) / "python311.zip"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as zf:
            for source in sources:
                code = compile(
                    source.read_bytes(),
                    str(source.relative_to(stdlib)),
                    "exec",
                    dont_inherit=True,
                    optimize=0,
                )
                # a timestamp pyc with no timestamp: zipimport checks it only against a
                # source in the archive, and there is none
                data = importlib.util.MAGIC_NUMBER + bytes(12) + marshal.dumps(code)
                info = zipfile.ZipInfo(_zip_entry(stdlib, source), date_time=ZIP_DATE)
                zf.writestr(info, data)
        return archive.read_bytes()


def _pythonfmu_licence() -> bytes:
    from importlib.metadata import distribution

    dist = distribution("pythonfmu")
    for file in dist.files or ():
        if "licen" in file.name.lower():
            return Path(dist.locate_file(file)).read_bytes()
    return b"pythonfmu: MIT licence (https://pypi.org/project/pythonfmu/)\n"


def bundle_digest() -> str:
    """A short digest of the bundled interpreter (for docs and tests)."""
    digest = hashlib.sha256()
    for name, data in sorted(bundled_interpreter().items()):
        digest.update(name.encode() + b"\0" + data)
    return digest.hexdigest()[:12]

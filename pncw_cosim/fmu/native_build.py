"""What a native FMU carries beside its Python: the C runtime and a CPython to run it.

:func:`runtime_binary` compiles ``runtime/*.c`` with the system C compiler into the FMU's
``binaries/linux64/<modelIdentifier>.so``. :func:`bundled_interpreter` collects the build
interpreter's runtime for hosts without Python: libpython (stripped), the standard-library
modules the FMUs import (compiled, in an uncompressed zip, so that reading it needs no
zlib), the extension modules they load, and the licences. The module list is measured, not
written down: a fresh interpreter runs every FMU's slave through the native runtime's Python
half and reports what it imported.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import marshal
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from functools import cache
from pathlib import Path

RUNTIME = Path(__file__).resolve().parent / "runtime"
#: the runtime's C, in rooms (runtime/contract.h: the contract with fmu/native.py)
C_SOURCES = (
    "fmi2_api.c",
    "slave_bridge.c",
    "interpreter.c",
    "platform_posix.c",
    "bundled.c",
    "contract.h",
    "slave_bridge.h",
    "interpreter.h",
    "platform.h",
    "python_api.h",
    "glibc_compat.h",
)
#: every runtime binary's SONAME: a binary finds the process's shared state by it
SONAME = "libpncw-cosim-runtime.so.1"
BOOTSTRAP = RUNTIME / "bootstrap.py"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
#: everything Py_Initialize reads besides frozen modules: the codecs
STARTUP_PACKAGES = ("encodings",)


def compiler() -> str | None:
    """The system C compiler (cc or gcc), or None."""
    return shutil.which("cc") or shutil.which("gcc")


def fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"  # the FMI 2.0 headers fmpy ships


def python_headers() -> Path | None:
    include = Path(sysconfig.get_paths()["include"])
    return include if (include / "Python.h").exists() else None


def shared_libpython() -> Path | None:
    """The build interpreter's shared libpython, or None (Py_ENABLE_SHARED = 0)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    name = sysconfig.get_config_var("INSTSONAME") or ""
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    return path if name and path.exists() else None


def can_bundle() -> bool:
    return shared_libpython() is not None and python_headers() is not None


def source_identity() -> bytes:
    """Everything the native parts of an FMU are made of, for the build's content hash."""
    parts = [(RUNTIME / name).read_bytes() for name in C_SOURCES]
    parts.append(BOOTSTRAP.read_bytes())
    library = shared_libpython()
    if library is not None and can_bundle():
        info = library.stat()
        parts.append(f"{sys.version}|{library}|{info.st_size}|{info.st_mtime_ns}".encode())
    return b"\0".join(parts)


@cache
def runtime_binary() -> bytes:
    """The runtime compiled for this machine (once per process)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) found: build with --runtime pythonfmu")
    with tempfile.TemporaryDirectory(prefix="pncw_runtime_") as tmp:
        target = Path(tmp) / "runtime.so"
        command = [
            cc,
            "-O2",
            "-std=gnu11",
            "-Wall",
            "-Wextra",
            "-Wno-format-truncation",
            "-shared",
            "-fPIC",
            "-I",
            str(fmi_headers()),
            "-I",
            str(RUNTIME),
            "-fvisibility=hidden",  # exported: fmi2* and pncw_runtime_shared only
            f"-Wl,-soname,{SONAME}",
            *(
                str(RUNTIME / name)
                for name in C_SOURCES
                if name.endswith(".c") and name != "bundled.c"
            ),
        ]
        headers = python_headers()
        if headers is not None and can_bundle():
            command += [str(RUNTIME / "bundled.c"), "-I", str(headers)]
        else:
            command += ["-DPNCW_NO_BUNDLED_PYTHON"]
        # -z defs: no Python symbol is referenced at link time; -z nodelete: hosts that
        # dlclose the binary at every fmi2FreeInstance must not unload a running runtime
        command += ["-ldl", "-lpthread", "-Wl,-z,defs", "-Wl,-z,nodelete", "-o", str(target)]
        proc = subprocess.run(command, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the native runtime failed: {proc.stderr[-2000:]}")
        _strip(target)
        return target.read_bytes()


def _strip(path: Path) -> None:
    strip = shutil.which("strip")
    if strip is not None:
        subprocess.run([strip, "--strip-unneeded", str(path)], check=True, capture_output=True)


PROBE = r"""
import importlib, importlib.util, json, sys
from pathlib import Path

library, pythonfmu, bootstrap = map(Path, sys.argv[1:4])
private = "pncw_cosim_probe"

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
    """module name -> file of every module the FMUs' Python side imports (measured)."""
    import pythonfmu

    library = Path(__file__).resolve().parents[1]
    command = [
        sys.executable,
        "-I",
        "-S",
        "-c",
        PROBE,
        str(library),
        str(Path(pythonfmu.__file__).parent),
        str(BOOTSTRAP),
    ]
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"measuring the FMUs' imports failed: {proc.stderr[-2000:]}")
    return {name: Path(origin) for name, origin in json.loads(proc.stdout).items()}


def _stdlib() -> Path:
    return Path(sysconfig.get_paths()["stdlib"]).resolve()


def _zip_entry(stdlib: Path, source: Path) -> str:
    """The archive name of a compiled module: its path below the stdlib, .pyc."""
    return source.resolve().relative_to(stdlib).with_suffix(".pyc").as_posix()


@cache
def bundled_interpreter() -> dict[str, bytes]:
    """Archive name below resources/python -> bytes: libpython, python311.zip, lib-dynload,
    licences (once per process)."""
    library = shared_libpython()
    if library is None or python_headers() is None:
        raise RuntimeError("the build interpreter has no shared libpython or no headers")
    stdlib = _stdlib()
    dynload = stdlib / "lib-dynload"
    modules = imported_modules()
    sources = {p.resolve() for p in modules.values() if p.suffix == ".py"}
    sources = {p for p in sources if p.is_relative_to(stdlib) and not p.is_relative_to(dynload)}
    for package in STARTUP_PACKAGES:
        sources |= {p.resolve() for p in (stdlib / package).rglob("*.py")}
    extensions = sorted({p.resolve() for p in modules.values() if p.suffix == ".so"})
    files: dict[str, bytes] = {"python311.zip": _stdlib_zip(stdlib, sorted(sources))}
    with tempfile.TemporaryDirectory(prefix="pncw_bundle_") as tmp:
        for path in [library, *extensions]:
            copy = Path(tmp) / path.name
            shutil.copyfile(path, copy)
            _strip(copy)
            name = path.name if path == library else f"lib-dynload/{path.name}"
            files[name] = copy.read_bytes()
    files["licenses/CPython-LICENSE.txt"] = (stdlib / "LICENSE.txt").read_bytes()
    files["licenses/pythonfmu-LICENSE.txt"] = _pythonfmu_licence()
    return files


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

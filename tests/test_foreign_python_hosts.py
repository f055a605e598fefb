"""Native FMUs in C hosts that carry their own CPython (docs/fmus.md, "Runtimes"): a libpython
loaded and not started, one linked at build time, one started before the FMUs (with and
without PNCW_COSIM_PYTHON=bundled), one opened by soname after them; and hosts without Python
that keep values in pthread keys (in the main thread, and in a thread that runs the FMUs and
ends). Each host (tests/hosts/foreign_python_host.c) runs all five
FMUs on their reference inputs in one subprocess (a crash is a signal exit), for pyenv's
CPython 3.11, 3.12, 3.13 and Debian's 3.11 where present; every such run is made once per
session and asked by the tests about what they check."""

from __future__ import annotations

import functools
import json
import os
import re
import shutil
import signal
import subprocess
import urllib.parse
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmi_host import NAMES, ROOT, assert_equals_reference
from fmpy import read_model_description

from pncw_cosim.studies.reference_results import CASES, read_csv

HOST = Path(__file__).resolve().parent / "hosts" / "foreign_python_host.c"
CC = shutil.which("cc") or shutil.which("gcc")
PYENV = Path(os.environ.get("PYENV_ROOT") or "/root/.pyenv")
DEBIAN = Path("/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0")
INSTALLS = ("pyenv-3.11", "pyenv-3.12", "pyenv-3.13", "debian-3.11")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


@dataclass(frozen=True)
class Install:
    """A CPython installation with a shared libpython, as a host would carry it."""

    library: Path  # .../libpython3.X.so.1.0
    home: Path  # its PYTHONHOME (the prefix)
    executable: Path

    @functools.cached_property
    def version(self) -> str:
        """Its interpreter's sys.version, as its own executable reports it."""
        command = [str(self.executable), "-c", "import sys; print(sys.version)"]
        env = {"PATH": "/usr/bin:/bin", "PYTHONHOME": str(self.home)}
        return subprocess.run(command, capture_output=True, text=True, env=env).stdout.strip()


def _release(folder: Path) -> tuple[int, ...] | None:
    """3.12.1 -> (3, 12, 1); None for pyenv's other names (3.13.0t, 3.12-dev, miniconda...)."""
    return tuple(map(int, folder.name.split("."))) if re.fullmatch(r"[\d.]+", folder.name) else None


def find_install(label: str) -> Install | None:
    """The newest pyenv CPython 3.X (label pyenv-3.X), or Debian's 3.11, if installed."""
    if label == "debian-3.11":
        python = Path("/usr/bin/python3.11")
        found = DEBIAN.is_file() and python.is_file()
        return Install(DEBIAN, Path("/usr"), python) if found else None
    minor = label.removeprefix("pyenv-")
    found = []
    for library in PYENV.glob(f"versions/{minor}.*/lib/libpython{minor}.so.1.0"):
        prefix = library.parents[1]
        executable = prefix / "bin" / f"python{minor}"
        if _release(prefix) and executable.is_file():
            found.append((_release(prefix), Install(library, prefix, executable)))
    return max(found, key=lambda pair: pair[0])[1] if found else None


def _install(label: str) -> Install:
    install = find_install(label)
    if install is None:
        where = DEBIAN if label == "debian-3.11" else PYENV / "versions"
        pytest.skip(f"no {label} CPython with a shared libpython in {where}")
    return install


@pytest.fixture(scope="session")
def host_builder(tmp_path_factory):
    """Compiles the host: the one that dlopen's its libpython (once), one per libpython
    linked at build time (when first asked for)."""
    import fmpy

    folder = tmp_path_factory.mktemp("foreign-hosts")
    headers = Path(fmpy.__file__).parent / "c-code"
    base = [CC, "-O2", "-Wall", "-Wextra", "-I", str(headers)]

    @functools.cache
    def build(install: Install | None) -> Path:
        if install is None:
            exe = folder / "foreign_python_host"
            subprocess.run([*base, "-o", str(exe), str(HOST), "-ldl"], check=True)
            return exe
        libdir, stem = install.library.parent, install.library.name.split(".so")[0]
        exe = folder / f"foreign_python_host-{stem}-{install.home.name}"
        # -l:file: the library itself, no development symlink needed
        link = [f"-L{libdir}", f"-l:{install.library.name}", f"-Wl,-rpath,{libdir}"]
        command = [*base, "-DLINKED_PYTHON", "-o", str(exe), str(HOST), "-ldl", *link]
        subprocess.run(command, check=True)
        return exe

    return build


@dataclass
class Plan:
    """The five FMUs, extracted once: the plan's lines for the host, and what they compare."""

    lines: dict[str, list[str]]  # name -> the plan fields but the output file
    outputs: dict[str, list[str]]  # name -> the Real outputs the host records

    def write(self, folder: Path) -> Path:
        rows = []
        for name, fields in self.lines.items():
            rows.append("\t".join([*fields[:5], str(folder / name), *fields[5:]]))
        path = folder / "plan.txt"
        path.write_text("\n".join(rows) + "\n")
        return path


@pytest.fixture(scope="session")
def plan(fmus, tmp_path_factory) -> Plan:
    lines, outputs = {}, {}
    for name in NAMES:
        folder = tmp_path_factory.mktemp(f"extracted-{name}")
        with zipfile.ZipFile(fmus[name]) as archive:
            archive.extractall(folder)
        md = read_model_description(str(fmus[name]))
        variables = {v.name: v for v in md.modelVariables}
        inputs = read_csv(ROOT / "fmus" / name / "in.csv")
        expected = read_csv(ROOT / "fmus" / name / "out.csv")
        in_names = [k for k in inputs if k != "time"]
        outputs[name] = [k for k in expected if k != "time" and variables[k].type == "Real"]
        options, stop = CASES[name]
        lines[name] = [
            name,
            str(folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
            "file://" + urllib.parse.quote(str(folder / "resources")),
            md.guid,
            str(ROOT / "fmus" / name / "in.csv"),
            "0.001",
            str(stop),
            ",".join(str(variables[k].valueReference) for k in in_names),
            ",".join(str(variables[k].valueReference) for k in outputs[name]),
            *(
                f"{variables[k].valueReference}={v}"
                for k, v in options.items()
                if variables[k].type == "Integer"
            ),
        ]
    return Plan(lines, outputs)


@dataclass
class Run:
    """One host process: how it ended, its "key: value" lines, where its outputs are."""

    mode: str
    install: Install | None
    proc: subprocess.CompletedProcess
    folder: Path

    def values(self, key: str) -> list[str]:
        lines = self.proc.stdout.splitlines()
        return [line.partition(": ")[2] for line in lines if line.startswith(f"{key}: ")]

    def value(self, key: str) -> str:
        found = self.values(key)
        assert len(found) == 1, f"{key!r} printed {len(found)} times\n{self.transcript()}"
        return found[0]

    def transcript(self) -> str:
        code = self.proc.returncode
        end = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit status {code}"
        head = f"{self.mode} host, {self.install.library if self.install else 'no Python'}: {end}"
        return f"{head}\n{self.proc.stdout}{self.proc.stderr[-3000:]}"


@pytest.fixture(scope="session")
def run_host(host_builder, plan, tmp_path_factory):
    """mode, label[, forced, keys] -> the Run of that host with that libpython (each run once
    per session; label None: a host without Python, holding keys pthread keys (keyed,
    threaded); forced: PNCW_COSIM_PYTHON=bundled)."""

    @functools.cache
    def run(mode: str, label: str | None, forced: bool = False, keys: int = 0) -> Run:
        install = _install(label) if label else None
        folder = tmp_path_factory.mktemp(f"{mode}-{label}-{forced}-{keys}")
        (folder / "tmp").mkdir()
        env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(folder / "tmp")}
        if forced:
            env["PNCW_COSIM_PYTHON"] = "bundled"
        library = str(keys)  # keyed, threaded: the host's pthread keys
        if install:
            # the host's interpreter needs its home; the bundled one must ignore it
            env["PYTHONHOME"], library = str(install.home), str(install.library)
        if mode == "after":  # the bare soname, found where the host says
            env["LD_LIBRARY_PATH"], library = str(install.library.parent), install.library.name
        exe = host_builder(install if mode == "linked" else None)
        command = [str(exe), mode, library, str(plan.write(folder))]
        proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
        return Run(mode, install, proc, folder)

    return run


def _assert_ran(run: Run, plan: Plan, rounds: int) -> None:
    """Exit 0, and in every round every FMU's outputs equal its out.csv."""
    assert run.proc.returncode == 0, run.transcript()
    assert run.values("fmus") == [str(len(NAMES))] * rounds, run.transcript()
    for name, out_names in plan.outputs.items():
        expected = read_csv(ROOT / "fmus" / name / "out.csv")
        for number in range(1, rounds + 1):
            got = np.loadtxt(run.folder / f"{name}-{number}.csv", delimiter=",", ndmin=2)
            np.testing.assert_allclose(got[:, 0], expected["time"], rtol=0, atol=1e-12)
            for j, key in enumerate(out_names, start=1):
                assert_equals_reference(name, key, got[:, j], expected[key])


def _assert_own_python(run: Run) -> None:
    """The host's functions come from its own libpython, which no one started before the
    host, and its interpreter runs the line and says it is the host's version."""
    library = run.install.library.resolve()
    assert os.path.realpath(run.value("host-library")) == str(library), run.transcript()
    assert run.value("host-namespace") == "0", run.transcript()  # LM_ID_BASE
    assert run.value("host-initialized-before-start") == "0", run.transcript()
    assert {json.loads(v) for v in run.values("host-python")} == {run.install.version}
    assert set(run.values("host-math")) == {"1.4142135623730951"}
    assert set(run.values("host-gil-check")) == {"1"}, run.transcript()  # its own thread state
    assert run.value("host-finalize") == "0", run.transcript()


def _assert_bundled_ran_them(run: Run) -> None:
    """Before and after the host started its Python, the FMUs ran on the bundled one: no
    module of theirs in the host's interpreter, one namespace beside the host's."""
    assert run.values("host-fmu-modules") == ["0", "0"], run.transcript()
    assert run.values("maps-libc") == ["2", "2"], run.transcript()


@pytest.mark.parametrize("label", INSTALLS)
def test_a_host_with_its_libpython_loaded_not_started_runs_the_fmus_and_its_python(
    run_host, plan, label
):
    """Loaded with RTLD_GLOBAL, not started: the FMUs start the bundled interpreter in its own
    namespace and leave the host's alone; the host starts it after them and runs a line."""
    run = run_host("loaded", label)
    _assert_ran(run, plan, rounds=2)
    _assert_own_python(run)
    _assert_bundled_ran_them(run)


@pytest.mark.parametrize("label", INSTALLS)
def test_a_host_linked_against_libpython_runs_the_fmus_and_its_python(run_host, plan, label):
    """The same with libpython a DT_NEEDED of the host (-lpython3.X, rpath)."""
    run = run_host("linked", label)
    _assert_ran(run, plan, rounds=2)
    _assert_own_python(run)
    _assert_bundled_ran_them(run)


@pytest.mark.parametrize("label", INSTALLS)
def test_a_host_that_started_its_python_first_lends_it_to_the_fmus(run_host, plan, label):
    """Started, the GIL released: the FMUs run on it, no second libpython, no namespace."""
    run = run_host("started", label)
    _assert_ran(run, plan, rounds=1)
    assert json.loads(run.value("host-python")) == run.install.version, run.transcript()
    assert int(run.value("host-fmu-modules")) > 0, run.transcript()  # the FMUs' code is there
    assert run.value("host-gil-check") == "1", run.transcript()
    libraries = {os.path.realpath(p) for p in run.values("maps-libpython")}
    assert libraries == {str(run.install.library.resolve())}, run.transcript()  # no second one
    assert run.value("maps-libc") == "1", run.transcript()  # and no namespace of the FMUs'
    assert run.value("host-finalize") == "0", run.transcript()


@pytest.mark.parametrize("label", INSTALLS)
def test_a_host_python_started_first_is_passed_over_when_the_bundled_one_is_forced(
    run_host, plan, label
):
    """PNCW_COSIM_PYTHON=bundled: the bundled interpreter even beside a started one."""
    run = run_host("started", label, forced=True)
    _assert_ran(run, plan, rounds=1)
    assert json.loads(run.value("host-python")) == run.install.version, run.transcript()
    assert run.value("host-fmu-modules") == "0", run.transcript()
    assert run.value("host-gil-check") == "1", run.transcript()
    assert run.value("maps-libc") == "2", run.transcript()  # the bundled one's namespace
    assert run.value("host-finalize") == "0", run.transcript()


@pytest.mark.parametrize("label", INSTALLS)
def test_a_host_opening_its_libpython_by_soname_after_the_fmus_gets_its_own(run_host, plan, label):
    """dlopen("libpython3.X.so.1.0") after the FMUs ran gives the host's own file (through
    LD_LIBRARY_PATH), not started by them; the bundled one never answers to that name."""
    run = run_host("after", label)
    _assert_ran(run, plan, rounds=2)
    _assert_own_python(run)  # not the FMUs' private interpreter, started already
    _assert_bundled_ran_them(run)


@pytest.mark.parametrize("label", INSTALLS)
def test_five_fmu_binaries_beside_a_foreign_libpython_share_one_bundled_interpreter(
    run_host, plan, label
):
    """The five binaries find the first one's interpreter: one libc beside the host's, one
    bundled libpython, in both rounds."""
    run = run_host("loaded", label)
    _assert_ran(run, plan, rounds=2)
    assert run.values("maps-libc") == ["2", "2"], run.transcript()  # the host's, one namespace
    host = str(run.install.library.resolve())
    libraries = run.values("maps-libpython")  # each round's
    mine = sorted(os.path.realpath(p) == host for p in libraries)
    assert mine == [False, False, True, True], run.transcript()
    assert len(set(libraries)) == 2, run.transcript()  # the host's and one bundled


# 40, 200: beyond the first block of 32 per thread (blocks the thread's libc allocates)
@pytest.mark.parametrize("count", [1, 40, 200])
def test_a_host_keeping_values_in_pthread_keys_keeps_them_beside_the_fmus(run_host, plan, count):
    """The bundled interpreter's own libc shares the host's threads: its thread-specific
    values must not land in the host's keys, nor the host's in its (its keys are the host
    libc's: keys_shim.c)."""
    run = run_host("keyed", None, keys=count)
    _assert_ran(run, plan, rounds=2)
    assert run.value("host-keys-before") == f"{count} of {count} kept", run.transcript()
    assert run.value("host-new-key") == "empty", run.transcript()
    assert run.value("host-keys-after") == f"{count + 1} of {count + 1} kept", run.transcript()


@pytest.mark.parametrize("count", [40])  # the host's keys 32 to 39: a second-level block
def test_a_host_thread_that_ran_the_fmus_ends_with_its_key_values_destroyed_by_the_host(
    run_host, plan, count
):
    """A host's thread keeps values in keys beyond the first 32, runs the FMUs and ends: its
    libc (the host's) frees the thread's key blocks and calls each value's destructor, no
    block of another allocator among them; the main thread's values stay, and it runs the
    FMUs after."""
    run = run_host("threaded", None, keys=count)
    _assert_ran(run, plan, rounds=2)
    assert run.value("thread-keys") == f"{count} of {count} kept", run.transcript()
    assert run.value("thread-values-destroyed") == str(count), run.transcript()
    assert run.value("host-keys-before") == f"{count} of {count} kept", run.transcript()
    assert run.value("host-keys-after") == f"{count} of {count} kept", run.transcript()


NAMESPACE_THREAD_HOST = HOST.parent / "namespace_thread_host.c"


@pytest.mark.parametrize("count", [40, 200])
def test_a_thread_the_namespace_starts_uses_the_host_libcs_keys_and_ends_in_it(tmp_path, count):
    """A thread started in the namespace (by its Python or a carried library) is the host
    libc's (keys_shim.c's pthread_create): its key made there is the host's (numbered after
    the host's count), its value's destructor runs as it ends, and its key block (keys 32 and
    beyond) is freed by the allocator that made it, the host's keys untouched."""
    from pncw_cosim.fmu import native_build

    keys = tmp_path / native_build.KEYS_LIBRARY
    keys.write_bytes(native_build.keys_shim_binary())
    library, exe = tmp_path / "libnamespace_thread.so", tmp_path / "namespace_thread_host"
    source = str(NAMESPACE_THREAD_HOST)
    compile_library = [CC, "-O2", "-shared", "-fPIC", "-DTHREAD_LIBRARY", "-o", str(library)]
    subprocess.run([*compile_library, source, "-lpthread"], check=True)
    subprocess.run([CC, "-O2", "-o", str(exe), source, "-ldl", "-lpthread"], check=True)
    proc = subprocess.run(
        [str(exe), str(count), str(keys), str(library)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    lines = dict(line.split(": ", 1) for line in proc.stdout.splitlines())
    assert lines["made-before"] == "0"
    assert int(lines["namespace-key"]) >= count, proc.stdout  # one table: after the host's
    assert lines["namespace-destroyed"] == "1", proc.stdout
    assert lines["host-keys"] == f"{count} of {count} kept", proc.stdout

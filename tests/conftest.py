"""Fixtures shared by the test modules: the FMUs, built once per test run; a hermetic session.

Hermetic: before any test module is imported, TMPDIR (os.environ and tempfile.tempdir),
HOME, XDG_CACHE_HOME and XDG_CONFIG_HOME point at a folder of this session, so that this
process and every subprocess it starts (they inherit the environment) write their temporary
files (the native runtime's CPython copies where memory cannot serve, runs' scratch folders,
extracted FMUs) and caches there, never among other processes' files in the shared /tmp nor
in the user's ~/.cache. Each test gets a TMPDIR of its own below that. pytest's own basetemp
(tmp_path) stays where pytest keeps it. At the end the session folder is removed, and the
session fails when one of its processes left an entry in the real TMPDIR (one named after
its pid; new entries named after content, which any process may create, are listed) or
changed this checkout's folder in the user's real cache.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import pytest

#: what the project writes to a temporary folder or a cache: nothing of it may appear in the
#: real ones during the session
LEAK_PATTERNS = ("pncw-cosim*", "pncw-run*")

REAL_TMP = Path(tempfile.gettempdir())
#: the worker processes of pytest-xdist inherit the first process's hermetic variables: the
#: user's real cache is the one that process found, and the build cache (compiled runtimes and
#: physics, most of a minute of compiling) is that process's, shared by the run's workers
WORKER = os.environ.get("PYTEST_XDIST_WORKER")
RUN_CACHE = os.environ.get("PNCW_TEST_RUN_CACHE") if WORKER else None
REAL_CACHE = (
    Path(
        (WORKER and os.environ.get("PNCW_TEST_REAL_CACHE"))
        or os.environ.get("XDG_CACHE_HOME")
        or Path.home() / ".cache"
    )
    / "pncw-cosim"
)
os.environ["PNCW_TEST_REAL_CACHE"] = str(REAL_CACHE.parent)
STARTED = time.time()
# pytest's basetemp under the real temporary folder, as without this file (its numbered
# folders and their clean-up stay as they are)
os.environ.setdefault("PYTEST_DEBUG_TEMPROOT", str(REAL_TMP))
SESSION = Path(tempfile.mkdtemp(prefix="pytest-pncw-session-"))
for variable, folder in (
    ("TMPDIR", "tmp"),
    ("HOME", "home"),
    ("XDG_CACHE_HOME", "cache"),
    ("XDG_CONFIG_HOME", "config"),
):
    (SESSION / folder).mkdir()
    os.environ[variable] = str(SESSION / folder)
tempfile.tempdir = str(SESSION / "tmp")
if RUN_CACHE:
    os.environ["XDG_CACHE_HOME"] = RUN_CACHE
else:
    os.environ["PNCW_TEST_RUN_CACHE"] = str(SESSION / "cache")

from fmi_host import NAMES, build  # noqa: E402  (after the environment is set)
from win64 import win64_hosts, windows_python, wine  # noqa: E402, F401  (fixtures)

from pncw_cosim.fmu.build import library_hash  # noqa: E402
from pncw_cosim.fmu.platforms import fmu_file_name  # noqa: E402

#: the per-user FMU folder this checkout's runs would use (master.scenario.default_fmu_dir):
#: other checkouts' folders beside it are other processes' business
OUR_CACHE = REAL_CACHE / f"fmus-{library_hash()[:12]}"


def _snapshot(folder: Path) -> dict[str, float]:
    """The project's entries in folder owned by this user: name -> change time."""
    found = {}
    for pattern in LEAK_PATTERNS:
        for path in folder.glob(pattern):
            try:
                info = path.lstat()
            except FileNotFoundError:  # another process removed it meanwhile
                continue
            if info.st_uid == os.getuid():
                found[path.name] = info.st_ctime
    return found


def _tree(folder: Path) -> dict[str, int]:
    """Every entry below folder: relative path -> modification time (ns)."""
    if not folder.is_dir():
        return {}
    return {str(p.relative_to(folder)): p.lstat().st_mtime_ns for p in folder.rglob("*")}


BEFORE_TMP = _snapshot(REAL_TMP)
BEFORE_CACHE = (OUR_CACHE.exists(), _tree(OUR_CACHE))


def _record_children() -> set[int]:
    """The pids of the processes this one starts (subprocess, multiprocessing's spawn: Dask's
    workers); the C hosts keep the pid through their exec chain (unshare, sh, env)."""
    import multiprocessing.util
    import subprocess

    pids = {os.getpid()}
    popen_init, spawn = subprocess.Popen.__init__, multiprocessing.util.spawnv_passfds

    def recording_init(self, *args, **kwargs):
        popen_init(self, *args, **kwargs)
        pids.add(self.pid)

    def recording_spawn(*args, **kwargs):
        pid = spawn(*args, **kwargs)
        pids.add(pid)
        return pid

    subprocess.Popen.__init__ = recording_init
    multiprocessing.util.spawnv_passfds = recording_spawn
    return pids


SESSION_PIDS = _record_children()


def _pid_of(name: str) -> int | None:
    """The pid an entry is named after (pncw-run-<pid>-..., pncw-cosim-python-<pid>...)."""
    digits = next((part for part in name.replace(".", "-").split("-") if part.isdigit()), None)
    return None if digits is None else int(digits)


def _descends_from_session(pid: int) -> bool:
    while pid > 1:
        if pid in SESSION_PIDS:
            return True
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat.rpartition(")")[2].split()[1])  # the parent's pid
    return False


def leaked(folder: Path, before: dict[str, float]) -> tuple[list[str], list[str]]:
    """The project's entries in folder created since the session started: (those named after
    a process of this session, those named after content, which any process may create)."""
    new = [
        name
        for name, changed in _snapshot(folder).items()
        if (name not in before or before[name] != changed) and changed >= STARTED
    ]
    pids = {name: _pid_of(name) for name in new}
    ours = sorted(n for n in new if pids[n] is not None and _descends_from_session(pids[n]))
    unknown = sorted(n for n in new if pids[n] is None)
    return ours, unknown


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(SESSION, ignore_errors=True)
    ours, unknown = leaked(REAL_TMP, BEFORE_TMP)
    left = [str(REAL_TMP / name) for name in ours]
    if (OUR_CACHE.exists(), _tree(OUR_CACHE)) != BEFORE_CACHE:
        left.append(f"{OUR_CACHE} (created or changed)")
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    say = reporter.write_line if reporter else print
    if unknown:
        say(f"new in {REAL_TMP} during the session, by this or another process: {unknown}")
    if left:
        say(f"the test session left files outside its own folders: {', '.join(left)}", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(autouse=True)
def own_temporary_folder(tmp_path_factory, monkeypatch):
    """Every test's temporary files in a folder of its own (TMPDIR and tempfile)."""
    folder = tmp_path_factory.mktemp("TMPDIR")
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _built_once(tmp_path_factory, folder: str, **options) -> dict[str, Path]:
    """The registry's FMUs built into a folder of the test run, by the first of the run's
    worker processes (pytest-xdist) that asks, the others waiting for it: a build of the five
    two-platform FMUs costs most of a minute, once per run rather than once per worker."""
    import fcntl

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the run's folder, shared by its workers
    done = root / f"{folder}.built"
    with open(root / f"{folder}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        paths = build(root / folder, **options) if not done.exists() else None
        done.touch()
    return paths or {
        name: root / folder / fmu_file_name(name, options.get("fmi", 2)) for name in NAMES
    }


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the registry, built from this checkout into a folder of the test run:
    name -> path."""
    return _built_once(tmp_path_factory, "fmus")


@pytest.fixture(scope="session")
def fmus3(tmp_path_factory):
    """The registry's FMUs built as FMI 3.0 into a folder of the test run: name -> path."""
    return _built_once(tmp_path_factory, "fmus3", fmi=3)


@pytest.fixture(scope="session")
def fmu_dir(fmus):
    """The folder holding the session's FMUs."""
    return fmus["CylinderTank"].parent

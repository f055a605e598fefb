"""Fixtures shared by the test modules: the FMUs, built once per test run; a hermetic session.

Hermetic: before any test module is imported, TMPDIR (os.environ and tempfile.tempdir),
HOME, XDG_CACHE_HOME and XDG_CONFIG_HOME point at a folder of this session, so that this
process and every subprocess it starts (they inherit the environment) write their temporary
files (the native runtime's private CPython copies and lock files, runs' scratch folders,
extracted FMUs) and caches there, never among other processes' files in the shared /tmp nor
in the user's ~/.cache. Each test gets a TMPDIR of its own below that. pytest's own basetemp
(tmp_path) stays where pytest keeps it. At the end the session folder is removed, and the
session fails when it left anything in the real TMPDIR or the user's real cache.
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
REAL_CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pncw-cosim"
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

from fmi_host import build  # noqa: E402  (after the environment is set)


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
BEFORE_CACHE = (REAL_CACHE.exists(), _tree(REAL_CACHE))


def _ours(name: str) -> bool:
    """False for an entry named after a process (pncw-run-<pid>-..., pncw-cosim-python-<pid>)
    that is alive and none of this session's (another user of the shared folder)."""
    digits = next((part for part in name.replace(".", "-").split("-") if part.isdigit()), None)
    if digits is None:
        return True
    pid = int(digits)
    while pid > 1:
        if pid == os.getpid():
            return True
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return True  # gone: it may have been one of ours
        pid = int(stat.rpartition(")")[2].split()[1])  # the parent's pid
    return False


def leaked(folder: Path, before: dict[str, float]) -> list[str]:
    """The project's entries in folder created since the session started, by this session."""
    return sorted(
        name
        for name, changed in _snapshot(folder).items()
        if (name not in before or before[name] != changed) and changed >= STARTED and _ours(name)
    )


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(SESSION, ignore_errors=True)
    left = [str(REAL_TMP / name) for name in leaked(REAL_TMP, BEFORE_TMP)]
    if (REAL_CACHE.exists(), _tree(REAL_CACHE)) != BEFORE_CACHE:
        left.append(f"{REAL_CACHE} (created or changed)")
    if left:
        print(f"\nthe test session left files outside its own folders: {', '.join(left)}")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(autouse=True)
def own_temporary_folder(tmp_path_factory, monkeypatch):
    """Every test's temporary files in a folder of its own (TMPDIR and tempfile)."""
    folder = tmp_path_factory.mktemp("TMPDIR")
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the registry, built from this checkout into a folder of the session:
    name -> path."""
    return build(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmu_dir(fmus):
    """The folder holding the session's FMUs."""
    return fmus["CylinderTank"].parent

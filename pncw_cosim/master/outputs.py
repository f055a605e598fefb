"""Where the commands write: checked before any work, and never onto what this tool did not
write.

Every folder a command writes carries a marker, written first: ``.pncw-cosim.json``,
``{"written_by": "pncw-cosim", "kind": KIND, "version": VERSION}`` with KIND one of
``run``, ``paper``, ``sweep``, ``reference-sweep``. A folder of an older version (no marker)
is recognised by the file its kind always has (``SIGNATURE``). A run folder is replaced whole,
so it must also hold nothing but the names a run writes (``RUN_NAMES``).

Replacing a folder is atomic at every instant on Linux (``renameat2(RENAME_EXCHANGE)``: the
new folder and the old one swap names in one step); elsewhere it is two renames, and a
process killed between them leaves the old folder as ``.NAME.<pid>-old``, which the next
write into the same place puts back (:func:`recover`).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import zipfile
from pathlib import Path

from ..files import (
    PlaceError,
    check_parents,
    probe_writable,
    process_alive,
    refuse_protected,
    staged_name,
)
from ..version import __version__
from .ssp import SSD_NAME

MARKER = ".pncw-cosim.json"
KINDS = ("run", "paper", "sweep", "reference-sweep")
#: the file an unmarked folder of each kind (an older version's) always holds
SIGNATURE = {
    "run": "summary.json",
    "paper": "paper.json",
    "sweep": "cases.parquet",
    "reference-sweep": "reference_sweep.json",
}
#: everything a run writes into its folder (tests/test_outputs.py holds a run to it)
RUN_NAMES = frozenset(
    {
        MARKER,
        "results.csv",
        "units.json",
        "parameters.json",
        "summary.json",
        "pressure.png",
        "motion.png",
        "motor_force.png",
    }
)

#: called with a short name after every file operation of a write (tests kill the process
#: there to check that every instant leaves a whole result)
HOOK = None


def done(operation: str) -> None:
    if HOOK is not None:
        HOOK(operation)


OutputError = PlaceError  # a place a command cannot or must not write to (exit 2)


# --- checks before any work ------------------------------------------------------------


def check_output_folder(out: Path, kind: str = "run", option: str = "--out") -> Path:
    """OutputError unless a command may write a folder of ``kind`` at out: not a protected
    place (``.``, a parent of the working folder, the home folder, ``/``), missing or empty
    or a folder of that kind this tool wrote (for a run: holding only a run's files), and
    writable. Missing parents are created (as ``mkdir -p`` does)."""
    out = Path(out)
    refuse_protected(out, option)
    check_parents(out, option)
    if out.exists() and not out.is_dir():
        raise OutputError(
            f"{option} {out}: exists and is a file, expected a folder for the results"
        )
    if kind == "run" and out.is_symlink():  # the swap would replace the link, not its folder
        raise OutputError(f"{option} {out}: is a symbolic link, expected the folder itself")
    if kind == "run" and os.path.ismount(out):  # a mount point cannot be swapped for another
        raise OutputError(
            f"{option} {out}: is a mount point; expected a folder inside it, e.g. {out / 'run'}"
        )
    if out.is_dir():
        problem = foreign_content(out, kind)
        if problem:
            raise OutputError(f"{option} {out}: {problem}")
    # a run's folder is staged beside it; the others are written into
    probe_writable(out if out.is_dir() and kind != "run" else out.parent, out, option)
    return out


def check_output_file(out: Path, option: str = "--out") -> Path:
    """OutputError unless an SSP archive may be written at out: not a folder, missing or an
    archive this tool wrote (never another file), its folder writable."""
    out = Path(out)
    check_parents(out, option)
    if out.is_dir():
        raise OutputError(f"{option} {out}: is a folder, expected the archive's file name")
    if out.exists() and not is_own_archive(out):
        raise OutputError(
            f"{option} {out}: exists and is not an SSP archive written by pncw-cosim; "
            "expected a new file name or such an archive to replace"
        )
    probe_writable(out.parent, out, option)
    return out


def marker_kind(folder: Path) -> str | None:
    """The kind a folder's marker names, None without a (readable) marker."""
    try:
        document = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if isinstance(document, dict) and document.get("written_by") == "pncw-cosim":
        return document.get("kind")
    return None


def _unmarked_is_ours(folder: Path, kind: str) -> bool:
    """An older version's folder of kind: its signature file, as that version wrote it."""
    signature = folder / SIGNATURE[kind]
    if kind == "sweep":
        return signature.is_file() or (folder / "cases.csv").is_file()
    try:
        document = json.loads(signature.read_text())
    except (OSError, ValueError):
        return False
    if kind == "run":
        return isinstance(document, dict) and "complete" in document and "strokes" in document
    if kind == "paper":
        return isinstance(document, dict) and "rows" in document
    return isinstance(document, list)  # reference_sweep.json: its rows


def foreign_content(folder: Path, kind: str) -> str | None:
    """Why a command of kind must not write into the existing folder (None: it may)."""
    entries = sorted(p.name for p in Path(folder).iterdir() if _leftover_pid(p.name) is None)
    if not entries:
        return None
    found = marker_kind(folder)
    if found is None and kind != "run" and _only_runs(Path(folder), entries):
        return None  # e.g. results/ of 'run' with its default --out: nothing is replaced
    if found != kind and not (found is None and _unmarked_is_ours(Path(folder), kind)):
        made = f"a {found} folder of pncw-cosim" if found else "not a folder pncw-cosim wrote"
        return (
            f"{made} and not empty (it holds {entries[0]}); expected a new or empty folder "
            f"or a {kind} folder of pncw-cosim"
        )
    if kind == "run":
        foreign = [name for name in entries if name not in RUN_NAMES]
        if foreign:
            return (
                f"holds {foreign[0]}, which pncw-cosim did not write (a run's folder is "
                "replaced whole); move it away or choose another folder"
            )
    return None


def _only_runs(folder: Path, entries: list[str]) -> bool:
    """Whether every entry is a run folder of this tool (a paper, study or reference sweep
    writes beside them and replaces none)."""
    return all(marker_kind(folder / name) == "run" for name in entries)


#: this tool's temporary files in a folder: NAME.<pid>.tmp, the probe, an older version's
#: summary.json.<pid>
LEFTOVER = re.compile(
    r"\.(?:.+\.(\d+)\.tmp|pncw-cosim-probe\.(\d+)(?:\.\w+)?|summary\.json\.(\d+))"
)


def _leftover_pid(name: str) -> int | None:
    """The process id in the name of one of this tool's temporary files, else None."""
    found = LEFTOVER.fullmatch(name)
    return int(next(g for g in found.groups() if g)) if found else None


def is_own_archive(path: Path) -> bool:
    """An SSP archive whose SystemStructure.ssd names pncw-cosim as the tool that wrote it."""
    try:
        with zipfile.ZipFile(path) as archive:
            head = archive.read(SSD_NAME)[:4000].decode("utf-8", errors="replace")
    except (OSError, zipfile.BadZipFile, KeyError):
        return False
    return 'generationTool="pncw-cosim ' in head


def write_marker(folder: Path, kind: str) -> None:
    """The folder's marker (a folder of kind written by this tool)."""
    document = {"written_by": "pncw-cosim", "kind": kind, "version": __version__}
    write_file(Path(folder) / MARKER, json.dumps(document) + "\n")


# --- writing -------------------------------------------------------------------------


def not_written(path: Path, exc: OSError) -> OutputError:
    """The error of a file that could not be written, naming it (a full disk, ...)."""
    error = OutputError(f"could not write {path}: {exc.strerror or exc}")
    error.errno = exc.errno  # ENOSPC, EROFS, ...: for callers that tell them apart
    return error


def write_file(path: Path, text: str | bytes) -> None:
    """path replaced whole and atomically; its temporary file never survives a failure."""
    path = Path(path)
    staged = None
    try:
        staged = staged_name(path)
        if isinstance(text, bytes):
            staged.write_bytes(text)
        else:
            staged.write_text(text)
        done(f"write {staged.name}")
        os.replace(staged, path)
        done(f"replace {path.name}")
    except OSError as exc:
        raise not_written(path, exc) from None
    finally:
        if staged is not None:
            with contextlib.suppress(OSError):
                staged.unlink()


@contextlib.contextmanager
def staged_file(path: Path):
    """A temporary path beside path to write; moved onto path when the block ends without an
    error, removed in every case."""
    path = Path(path)
    staged = None
    try:
        try:
            staged = staged_name(path)
            yield staged
        except OSError as exc:
            raise not_written(path, exc) from None
        done(f"write {staged.name}")
        os.replace(staged, path)
        done(f"replace {path.name}")
    finally:
        if staged is not None:
            with contextlib.suppress(OSError):
                staged.unlink()


# --- replacing a folder whole ----------------------------------------------------------

RENAME_EXCHANGE = 2
AT_FDCWD = -100
try:
    _renameat2 = ctypes.CDLL(None, use_errno=True).renameat2  # glibc 2.28 and newer
    _renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    _renameat2.argtypes += [ctypes.c_uint]
except (OSError, AttributeError):
    _renameat2 = None


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names of a and b in one step; False where the system cannot."""
    if _renameat2 is None:
        return False
    if _renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False  # a file system or kernel without the exchange
    raise OSError(code, os.strerror(code), str(b))


def staging_folder(out: Path) -> Path:
    """A new, empty folder beside out to write a result into."""
    staging = out.with_name(f".{out.name}.{os.getpid()}-new")
    shutil.rmtree(staging, ignore_errors=True)  # a killed earlier process of this pid's
    staging.mkdir()
    done("mkdir staging")
    return staging


def replace_folder(staging: Path, out: Path) -> None:
    """Put the folder staging in the place of out (out need not exist); the old out is
    removed. Where the exchange is missing, two renames: killed between them, the old
    folder waits as .NAME.<pid>-old for :func:`recover`."""
    if not out.exists():
        os.rename(staging, out)
        done("rename staging")
        return
    if _exchange(staging, out):
        done("exchange")
        shutil.rmtree(staging, ignore_errors=True)  # the old result, under the staged name
        done("remove old")
        return
    old = out.with_name(f".{out.name}.{os.getpid()}-old")
    os.rename(out, old)
    done("rename old")
    try:
        os.rename(staging, out)
    except BaseException:
        os.rename(old, out)
        raise
    done("rename staging")
    shutil.rmtree(old, ignore_errors=True)
    done("remove old")


def recover(out: Path) -> None:
    """Clean up after killed writes into out: the old folder put back when out is missing
    (never a complete older result lost), then the leftovers of processes that are gone
    removed (the staged folders, the temporary files inside out)."""
    out = Path(out)
    prefix = f".{out.name}."
    mine = os.getpid()
    leftovers = []
    for path in out.parent.glob(f"{prefix}*"):
        pid, _, tail = path.name[len(prefix) :].partition("-")
        gone = pid.isdigit() and (int(pid) == mine or not process_alive(int(pid)))
        if gone and tail in ("new", "old"):
            leftovers.append((tail, path))
    if not out.exists():
        for tail, path in sorted(leftovers):  # "old" after "new": the older result back
            if tail == "old" and not out.exists():
                os.rename(path, out)
                done("restore old")
    for _, path in leftovers:
        if path.exists():
            shutil.rmtree(path, ignore_errors=True)
            done("remove leftover")
    if out.is_dir():
        for path in out.glob(".*"):
            pid = _leftover_pid(path.name)
            if pid is not None and path.is_file() and (pid == mine or not process_alive(pid)):
                path.unlink(missing_ok=True)

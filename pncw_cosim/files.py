"""Files and folders as every layer meets them: a regular file read within a bound, a folder
checked before anything is written there. Bottom layer: the FMUs (trajectory files), the
build and the master (scenario files, results folders) use the same two checks."""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path


class FileRefused(OSError):
    """A file that is not read: ``problem`` says why, without the path (the caller names the
    file its own way). ``opening``: it could not even be opened (missing, no permission)."""

    def __init__(self, problem: str, opening: bool = False):
        super().__init__(problem)
        self.problem, self.opening = problem, opening


def read_regular_file(path: Path, limit: int) -> bytes:
    """The bytes of a regular file of at most limit bytes. Opened without blocking, so a
    FIFO is refused at once (as a device or folder is), and checked before reading; at most
    limit + 1 bytes are read, so a file that grows meanwhile is refused too."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        reason = "no such file" if isinstance(exc, FileNotFoundError) else exc.strerror
        raise FileRefused(str(reason), opening=True) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise FileRefused("not a regular file (a FIFO, device or folder)")
        if info.st_size > limit:
            raise FileRefused(f"{info.st_size} bytes: expected at most {limit} bytes")
        with os.fdopen(fd, "rb", closefd=False) as handle:
            data = handle.read(limit + 1)
    except FileRefused:
        raise
    except OSError as exc:
        raise FileRefused(f"not readable ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > limit:  # grown since the check
        raise FileRefused(f"more than {limit} bytes: expected at most {limit} bytes")
    return data


class PlaceError(OSError):
    """A place a command cannot or must not write to (CLI exit 2, one line)."""


def check_parents(out: Path, option: str) -> None:
    """Every existing ancestor of out must be a folder (out itself is the caller's); missing
    parents are created, as ``mkdir -p`` does."""
    for ancestor in reversed(out.parents):
        if ancestor.exists() and not ancestor.is_dir():
            raise PlaceError(f"{option} {out}: {ancestor} is a file, expected a folder there")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlaceError(
            f"{option} {out}: its folder {out.parent} cannot be created ({exc.strerror})"
        ) from None


def probe_writable(folder: Path, out: Path, option: str) -> None:
    """Write and remove a small file in folder: the one honest test of writing there (root
    ignores permission bits, a read-only file system does not)."""
    probe = folder / f".pncw-cosim-probe.{os.getpid()}"
    try:
        with open(probe, "w"):  # a name of this process alone
            pass
    except OSError as exc:
        raise PlaceError(
            f"{option} {out}: the folder {folder} is not writable ({exc.strerror})"
        ) from None
    with contextlib.suppress(OSError):
        probe.unlink()


def check_writable_folder(out: Path, option: str = "--out") -> Path:
    """PlaceError unless out is (or can be made) a writable folder: its parents are made,
    the folder itself is the writer's to make."""
    out = Path(out)
    check_parents(out, option)
    if out.exists() and not out.is_dir():
        raise PlaceError(f"{option} {out}: exists and is a file, expected a folder")
    probe_writable(out if out.is_dir() else out.parent, out, option)
    return out

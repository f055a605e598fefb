"""Files and folders as every layer meets them: a regular file read within a bound, a file
replaced whole through a staged file of a new name (never written through a planted link),
a place checked before anything is written there (protected places, an unexpanded '~',
parents that are files, a probe write). Bottom layer: the FMUs (trajectory files), the
build and the master (scenario files, results folders) use the same checks."""

from __future__ import annotations

import argparse
import contextlib
import os
import stat
import tempfile
from pathlib import Path

#: C0 (but \r, \n: escaped as such), DEL and C1 control characters, shown as \xNN
_ESCAPED = {c: f"\\x{c:02x}" for c in (*range(0x20), *range(0x7F, 0xA0)) if c not in (0x0A, 0x0D)}


def cut(text: str, limit: int) -> str:
    """text cut to at most limit characters, its head and tail kept around ' ... ', on one
    line (a name may hold a newline), every other C0/C1 control character escaped (a name
    from a server or a file never drives the terminal): how a message quotes a name or a
    path. A long text is cut before it is escaped (never scanned whole)."""
    if len(text) > 4 * limit:
        text = text[: 2 * limit] + text[len(text) - 2 * limit :]
    text = text.replace("\r", "\\r").replace("\n", "\\n").translate(_ESCAPED)
    if len(text) <= limit:
        return text
    half = (limit - 5) // 2
    return f"{text[:half]} ... {text[len(text) - half :]}"


def process_alive(pid: int) -> bool:
    """Whether a process of that id exists (another user's too: signalling it is refused)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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


def staged_name(path: Path) -> Path:
    """A new empty file beside path, this process's alone (O_EXCL: never an existing file nor
    a link planted at a guessable name), named ``.NAME.XXXXXXXX.<pid>.tmp``."""
    path = Path(path)
    fd, staged = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f".{os.getpid()}.tmp", dir=path.parent
    )
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # a result's mode as open() would give it (not 0600)
    finally:
        os.close(fd)
    return Path(staged)


def _umask() -> int:
    """The process's umask, read without changing it where Linux tells it (/proc)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and put back at once
    os.umask(mask)
    return mask


def replace_file(path: Path, data: str | bytes) -> None:
    """path replaced whole and atomically by data: written to a staged file beside it, then
    renamed over it (a link at path is replaced, never followed); the staged file never
    survives a failure."""
    staged = staged_name(path)
    try:
        if isinstance(data, bytes):
            staged.write_bytes(data)
        else:
            staged.write_text(data)
        os.replace(staged, path)
    finally:
        with contextlib.suppress(OSError):
            staged.unlink()


class PlaceError(OSError):
    """A place a command cannot or must not write to (CLI exit 2, one line)."""


def refuse_protected(out: Path, option: str) -> None:
    """PlaceError for a place no command writes a folder of its own into: the working folder
    or a parent of it, the home folder or a parent of it (``/`` among them), and a name
    starting with a ``~`` the shell did not expand (``--out=~/x`` makes a folder named ~)."""
    if out.parts and out.parts[0].startswith("~"):
        raise PlaceError(
            f"{option} {out}: starts with a '~' the shell did not expand; expected a path "
            "such as $HOME/... or a relative one"
        )
    where, cwd, home = out.resolve(), Path.cwd().resolve(), _home()
    places = [
        (where == cwd, "the working folder"),
        (where in cwd.parents, "a parent of the working folder"),
        (where == home or where in home.parents, "the home folder or a parent of it"),
    ]
    for found, what in places:
        if found:
            raise PlaceError(f"{option} {out}: is {what}; expected a folder of its own")


def _home() -> Path:
    try:
        return Path.home().resolve()
    except (RuntimeError, KeyError):  # no home folder known: none to protect
        return Path("/")


def place_argument(text: str) -> Path:
    """The argparse type of a path a command writes to (--out, --fmu-dir): a '~' the shell
    did not expand (``--out=~/x``) is refused, as refuse_protected does from Python."""
    if text.startswith("~"):
        raise argparse.ArgumentTypeError(
            f"{text[:200]!r} starts with a '~' the shell did not expand; expected a path such "
            "as $HOME/... or a relative one"
        )
    return Path(text)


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
    try:  # a new name of this process's (O_EXCL: never an existing file or a planted link)
        fd, probe = tempfile.mkstemp(prefix=f".pncw-cosim-probe.{os.getpid()}.", dir=folder)
    except OSError as exc:
        raise PlaceError(
            f"{option} {out}: the folder {folder} is not writable ({exc.strerror})"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def own_folder(path: Path) -> Path:
    """path, a real folder (made, with its parents, when missing) inside a folder this tool
    writes: PlaceError for a link or a file there, which a write below would follow out."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    if path.is_symlink() or not path.is_dir():
        raise PlaceError(f"{path}: is a link or a file, expected a folder of pncw-cosim's")
    return path


def check_writable_folder(out: Path, option: str = "--out") -> Path:
    """PlaceError unless out is (or can be made) a writable folder: its parents are made,
    the folder itself is the writer's to make."""
    out = Path(out)
    check_parents(out, option)
    if out.exists() and not out.is_dir():
        raise PlaceError(f"{option} {out}: exists and is a file, expected a folder")
    probe_writable(out if out.is_dir() else out.parent, out, option)
    return out

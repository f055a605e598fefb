"""What pncw-cosim trusts on disk: folders private to the user, files by their SHA-256.

A cache or scratch folder is used only when it is the user's own: created 0700 by this
process (:func:`scratch_folder`, a fresh ``tempfile.mkdtemp`` per process) or below the
user's cache folder (:func:`cache_folder`), and checked before use (:func:`check_private`):
a real folder, not a symlink, owned by this user, writable by nobody else. A folder in a
shared place (``/tmp``) is never taken on trust because of its name.

A file in such a folder is trusted only by the full SHA-256 of its bytes, recorded when
this tool wrote it: in memory for a scratch folder (:class:`Written`), in a manifest file
beside the files for a folder that outlives the process (:class:`Manifest`). See
docs/security.md.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import stat
import tempfile
import threading
from pathlib import Path

from ..files import process_alive

MANIFEST = ".pncw-cosim-manifest.json"
#: files have a POSIX owner and mode bits (not on Windows, where ACLs say who may write: there
#: only links and reparse points are refused, and a user's profile folders are private to the
#: user by default)
POSIX_OWNERS = hasattr(os, "getuid")
CHUNK = 1 << 20  # bytes read at a time when hashing


class UntrustedFolder(PermissionError):
    """A folder that is not private to the user: names it and why (a one-line message)."""


def cache_root() -> Path:
    """The user's cache folder of pncw-cosim: $XDG_CACHE_HOME/pncw-cosim, else
    ~/.cache/pncw-cosim."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pncw-cosim"


def privacy_problem(path: Path, owners: tuple[int, ...] | None = None) -> str | None:
    """Why the folder or file at path is not private to the user (None when it is):
    a symlink, owned by another user (owners: the uids accepted, default this user's),
    writable by group or others."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return "it does not exist"
    if stat.S_ISLNK(info.st_mode):
        return "it is a symbolic link"
    if _reparse_point(path, info):
        return "it is a reparse point (a junction or another link Windows follows)"
    if not POSIX_OWNERS:
        return None
    if info.st_uid not in (owners or (os.getuid(),)):
        return f"it is owned by uid {info.st_uid}, not by this user (uid {os.getuid()})"
    others = 0o002 | (0 if _own_group(info.st_gid) else 0o020)
    if info.st_mode & others:
        return f"it is writable by others (mode {stat.S_IMODE(info.st_mode):04o})"
    return None


def _reparse_point(path: Path, info: os.stat_result) -> bool:
    """Whether path is a Windows reparse point: a directory junction has no S_IFLNK."""
    attributes = getattr(info, "st_file_attributes", 0)
    if attributes & stat.FILE_ATTRIBUTE_REPARSE_POINT:
        return True
    isjunction = getattr(os.path, "isjunction", None)  # Python >= 3.12
    return bool(isjunction and isjunction(path))


def _own_group(gid: int) -> bool:
    """Whether gid is this user's private group (named after the user, no other members:
    the umask 002 convention), whose write permission lets nobody else in."""
    import grp  # POSIX only: imported here, so that the build imports on Windows
    import pwd

    try:
        user, group = pwd.getpwuid(os.getuid()).pw_name, grp.getgrgid(gid)
    except KeyError:
        return False
    return gid == os.getgid() and group.gr_name == user and set(group.gr_mem) <= {user}


def ancestors_problem(path: Path) -> str | None:
    """Why a folder above path lets another user swap path for a folder of theirs (None
    when none does): each must be owned by this user or root and writable by nobody else,
    unless sticky (as /tmp is: there only an entry's owner may rename or remove it)."""
    if not POSIX_OWNERS:
        return None
    trusted = (os.getuid(), 0)
    for folder in Path(os.path.realpath(path)).parents:
        info = os.stat(folder)
        if info.st_uid not in trusted:
            return f"the folder {folder} above it is owned by uid {info.st_uid}"
        others = 0o002 | (0 if _own_group(info.st_gid) else 0o020)
        if info.st_mode & others and not info.st_mode & stat.S_ISVTX:
            mode = stat.S_IMODE(info.st_mode)
            return f"the folder {folder} above it is writable by others (mode {mode:04o})"
    return None


def check_private(path: Path) -> Path:
    """path, a folder private to the user, in folders nobody else can change; UntrustedFolder
    otherwise."""
    problem = privacy_problem(path) or ancestors_problem(path)
    if problem is None and not Path(path).is_dir():
        problem = "it is not a folder"
    if problem is not None:
        raise UntrustedFolder(
            f"{path}: not a private folder of this user ({problem}); pncw-cosim uses no "
            "cache folder another user can write to: remove it (a cache) or chmod 700 it"
        )
    return Path(path)


def private_folder(path: Path) -> Path:
    """The folder path, created 0700 where missing (and its missing parents), checked."""
    path = Path(path)
    missing = []
    while not os.path.lexists(path):
        missing.append(path)
        path = path.parent
    for folder in reversed(missing):
        folder.mkdir(mode=0o700, exist_ok=True)  # or a concurrent process made it: checked
    return check_private(missing[0] if missing else path)


def cache_folder(name: str) -> Path:
    """The private folder cache_root()/name (the root checked too)."""
    private_folder(cache_root())
    return private_folder(cache_root() / name)


def in_cache(path: Path) -> bool:
    """Whether path lies below the user's cache folder (a folder this tool owns)."""
    try:
        Path(path).absolute().relative_to(cache_root().absolute())
    except ValueError:
        return False
    return True


_SCRATCH: dict[tuple[str, int], Path] = {}  # (kind, pid): a forked child makes its own
_SCRATCH_LOCK = threading.Lock()


def temp_root() -> Path:
    """The temporary folder (TMPDIR) scratch folders are made in, checked: a folder others
    can write to without the sticky bit (or one below such a folder) would let them swap a
    scratch folder for one of theirs between its creation and its use; UntrustedFolder."""
    root = Path(tempfile.gettempdir())
    problem = ancestors_problem(root / "scratch")
    if problem is not None:
        raise UntrustedFolder(
            f"TMPDIR {root}: {problem.replace(' above it', '')}; another user could swap "
            "this tool's scratch folders there: set TMPDIR to a folder of your own (or a "
            "sticky one, as /tmp)"
        )
    return root


def scratch_folder(kind: str) -> Path:
    """This process's private scratch folder ``$TMPDIR/pncw-cosim-<kind>-<pid>-*`` (made by
    tempfile.mkdtemp, 0700), removed when the process exits; the folders of this user's
    processes that are gone are removed on the way."""
    with _SCRATCH_LOCK:
        folder = _SCRATCH.get((kind, os.getpid()))
        if folder is not None and privacy_problem(folder) is None:
            return folder
        prefix = f"pncw-cosim-{kind}-"
        root = temp_root()
        remove_stale(root, prefix)
        folder = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-", dir=root))
        atexit.register(_remove_at_exit, folder, os.getpid())
        _SCRATCH[(kind, os.getpid())] = folder
        return folder


def _remove_at_exit(folder: Path, pid: int) -> None:
    if os.getpid() == pid:  # not in a forked child, which inherits the handler
        shutil.rmtree(folder, ignore_errors=True)


def remove_stale(folder: Path, prefix: str) -> None:
    """Remove this user's folders ``<prefix><pid>-*`` in folder whose process is gone."""
    for path in folder.glob(f"{prefix}*"):
        pid = path.name[len(prefix) :].partition("-")[0]
        if not pid.isdigit() or int(pid) == os.getpid() or process_alive(int(pid)):
            continue
        if privacy_problem(path) is None and path.is_dir():  # never another user's
            shutil.rmtree(path, ignore_errors=True)


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        while chunk := file.read(CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def write_atomically(target: Path, data: bytes, mode: int = 0o600) -> None:
    """Write data to target through a private temporary file in the same folder."""
    fd, staged = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.chmod(staged, mode)
        os.replace(staged, target)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise


def _identity(path: Path) -> tuple | None:
    """A regular file's identity: what changes with any write (the change time cannot be
    set back by anyone but root)."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(info.st_mode):
        return None
    return info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns


_HASHES: dict[tuple, str] = {}  # identity -> SHA-256, of the files hashed in this process


def sha256_known(path: Path) -> str | None:
    """The SHA-256 of a regular file (None for anything else), hashed once per process
    while its identity stays the same."""
    identity = _identity(path)
    if identity is None:
        return None
    if identity not in _HASHES:
        if len(_HASHES) > 1024:
            _HASHES.clear()
        _HASHES[identity] = sha256_of(path)
    return _HASHES[identity]


class Written:
    """The files this process wrote into its private folders, with their SHA-256: a file is
    reused while it is the very file written (same inode, size and time), else rewritten."""

    def __init__(self):
        self._files: dict[Path, tuple[str, tuple]] = {}
        self._lock = threading.Lock()

    def holds(self, path: Path, sha256: str) -> bool:
        with self._lock:
            known = self._files.get(Path(path))
        return known is not None and known == (sha256, _identity(path))

    def unchanged(self, path: Path) -> bool:
        """Whether path is a file this process wrote and nothing changed since."""
        with self._lock:
            known = self._files.get(Path(path))
        return known is not None and known[1] == _identity(path)

    def record(self, path: Path, sha256: str) -> None:
        with self._lock:
            self._files[Path(path)] = (sha256, _identity(path))

    def write(self, path: Path, data: bytes) -> Path:
        """path holding data: written (atomically) unless this process wrote it already."""
        sha256 = hashlib.sha256(data).hexdigest()
        if not self.holds(path, sha256):
            write_atomically(Path(path), data)
            self.record(path, sha256)
        return Path(path)


WRITTEN = Written()


class Manifest:
    """``.pncw-cosim-manifest.json`` in a folder: file name -> what this tool wrote there
    (its "sha256" and whatever else the writer keeps). Read only when the file is private
    (this user's, or root's beside root's files; writable by nobody else), as its folder."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST
        self.problem = self._problem()
        self.entries: dict[str, dict] = self._read() if self.problem is None else {}

    def _problem(self) -> str | None:
        owners = (os.getuid(), 0) if POSIX_OWNERS else None
        for path in (self.folder, self.path):
            problem = os.path.lexists(path) and privacy_problem(path, owners)
            if problem:
                return f"{path}: {problem}"
        return None  # (no manifest yet: nothing recorded)

    def _read(self) -> dict[str, dict]:
        try:
            entries = json.loads(self.path.read_text())
        except FileNotFoundError:
            return {}
        except (OSError, ValueError):
            self.problem = f"{self.path}: not a readable manifest"
            return {}
        if not isinstance(entries, dict):
            self.problem = f"{self.path}: not a manifest (a JSON object of files)"
            return {}
        return {k: v for k, v in entries.items() if isinstance(v, dict) and "sha256" in v}

    def matches(self, name: str) -> bool:
        """Whether the file name holds the bytes this tool recorded writing."""
        entry = self.entries.get(name)
        return entry is not None and sha256_known(self.folder / name) == entry["sha256"]

    def record(self, name: str, **entry) -> None:
        """Record the file name as written by this tool now (its hash taken from its bytes);
        the manifest is rewritten atomically (callers serialise concurrent writers)."""
        fresh = Manifest(self.folder)  # another writer's entries since this one was read
        self.entries = {**fresh.entries, name: {**entry, "sha256": sha256_of(self.folder / name)}}
        text = json.dumps(self.entries, indent=2, sort_keys=True) + "\n"
        write_atomically(self.path, text.encode(), 0o644)

    def forget(self, name: str) -> None:
        if name in self.entries:
            self.entries.pop(name)
            text = json.dumps(self.entries, indent=2, sort_keys=True) + "\n"
            write_atomically(self.path, text.encode(), 0o644)

"""Zip archives (SSP archives, FMUs) read as untrusted input.

Every member read or extracted is checked first: a plain relative name (no ``..``, no
absolute path, no backslash or drive, no NUL), a regular file (no symlink, device or pipe in
its Unix mode), sizes within the bounds below (declared sizes checked before anything is
written, and the bytes counted while streaming, so that a header that lies stops at the
bound). The bounds leave wide margins over the archives this tool writes (measured:
an SSP archive of 11.7 MB, FMUs of 2.9 MB holding 9.0 MB in 70 members, the largest
5.7 MB, compression at most 9.6:1, 3.1:1 for members over 100 kB; a SystemStructure.ssd of
10 kB). See docs/security.md.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path, PurePosixPath

MAX_MEMBER_BYTES = 200_000_000  # one member, expanded
MAX_TOTAL_BYTES = 1_000_000_000  # the members extracted from one archive, expanded
MAX_MEMBERS = 10_000  # entries in one archive
MAX_RATIO = 200  # expanded / compressed size of a member ...
RATIO_FROM_BYTES = 1_000_000  # ... checked above this expanded size (small ones are harmless)
MAX_XML_BYTES = 10_000_000  # an XML file read into memory (SSD, SSV)
CHUNK = 1 << 20


class ArchiveError(ValueError):
    """A member or archive outside the bounds: a one-line message naming it (not its
    content)."""


def _short(name: str) -> str:
    return repr(name if len(name) <= 80 else name[:77] + "...")


def checked_name(name: str) -> str:
    """name, a plain relative path inside an archive; ArchiveError otherwise."""
    parts = name.rstrip("/").split("/")
    problem = None
    if not name or "\0" in name:
        problem = "an empty name or a NUL character"
    elif "\\" in name:
        problem = "a backslash"
    elif name.startswith("/") or ":" in parts[0]:
        problem = "an absolute path or a drive"
    elif ".." in parts:
        problem = "a '..' path component"
    if problem is not None:
        raise ArchiveError(f"member {_short(name)}: a name with {problem} is not accepted")
    return name


def check_member(info: zipfile.ZipInfo) -> None:
    """One member's name, kind and declared sizes; ArchiveError when outside the bounds."""
    checked_name(info.filename)
    kind = stat.S_IFMT(info.external_attr >> 16) if info.create_system == 3 else 0
    if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
        raise ArchiveError(
            f"member {_short(info.filename)}: a symbolic link, device or pipe is not accepted"
        )
    if info.file_size > MAX_MEMBER_BYTES:
        raise ArchiveError(
            f"member {_short(info.filename)}: {info.file_size / 1e6:.0f} MB expanded, "
            f"at most {MAX_MEMBER_BYTES / 1e6:.0f} MB"
        )
    ratio = info.file_size / max(info.compress_size, 1)
    if info.file_size > RATIO_FROM_BYTES and ratio > MAX_RATIO:
        raise ArchiveError(
            f"member {_short(info.filename)}: compressed {ratio:.0f}:1, at most {MAX_RATIO}:1"
        )


def check_listing(archive: zipfile.ZipFile, members: Iterable[str] | None = None) -> int:
    """The archive's entry count, and its members' (default all) names, kinds and declared
    sizes, each and in total; returns the total expanded size. ArchiveError otherwise."""
    infos = archive.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ArchiveError(f"{len(infos)} entries, at most {MAX_MEMBERS}")
    wanted = None if members is None else set(members)
    total = 0
    for info in infos:
        if wanted is None or info.filename in wanted:
            check_member(info)
            total += info.file_size
    if total > MAX_TOTAL_BYTES:
        raise ArchiveError(
            f"{total / 1e9:.1f} GB expanded, at most {MAX_TOTAL_BYTES / 1e9:g} GB in all"
        )
    return total


def _chunks(archive: zipfile.ZipFile, name: str, limit: int):
    """The member's bytes in chunks, at most limit of them (the header's word not taken)."""
    info = archive.getinfo(name)
    if info.file_size > limit:
        raise ArchiveError(
            f"member {_short(name)}: {info.file_size / 1e6:.1f} MB, at most {limit / 1e6:g} MB"
        )
    check_member(info)
    count = 0
    with archive.open(info) as source:
        while chunk := source.read(CHUNK):
            count += len(chunk)
            if count > limit or count > info.file_size:
                raise ArchiveError(f"member {_short(name)}: more bytes than its header declares")
            yield chunk


def read_member(archive: zipfile.ZipFile, name: str, limit: int = MAX_XML_BYTES) -> bytes:
    """A member's bytes, checked and at most limit of them."""
    return b"".join(_chunks(archive, name, limit))


def extract_member(
    archive: zipfile.ZipFile, name: str, target: Path, limit: int = MAX_MEMBER_BYTES
) -> str:
    """Stream a checked member to the file target (atomically); returns its SHA-256."""
    target.parent.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    fd, staged = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        with os.fdopen(fd, "wb") as out:
            for chunk in _chunks(archive, name, limit):
                digest.update(chunk)
                out.write(chunk)
        os.replace(staged, target)
    except BaseException:
        Path(staged).unlink(missing_ok=True)
        raise
    return digest.hexdigest()


def check_file(path: Path) -> None:
    """An archive file's listing within the bounds (ArchiveError; zipfile's errors for a
    file that is not a zip)."""
    with zipfile.ZipFile(path) as archive:
        check_listing(archive)


def extract(path: Path, folder: Path, keep: Callable[[str], bool] = lambda name: True) -> None:
    """Unpack the members of the archive at path that keep() accepts into folder (a new
    one: a file already there is an error, never followed), checked and bounded (each and
    in total) before anything is written."""
    folder = Path(folder)
    with zipfile.ZipFile(path) as archive:
        names = [n for n in archive.namelist() if keep(n)]
        check_listing(archive, names)
        for name in names:
            target = folder.joinpath(*PurePosixPath(name).parts)
            if name.endswith("/"):
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "xb") as out:
                for chunk in _chunks(archive, name, MAX_MEMBER_BYTES):
                    out.write(chunk)

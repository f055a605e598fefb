"""The libraries beyond glibc that a bundled CPython needs, read from its ELF files.

:func:`carried_libraries` follows the DT_NEEDED entries of libpython and of the extension
modules an FMU carries, resolves each name to a file the way glibc's loader does for the build
interpreter (DT_RPATH, LD_LIBRARY_PATH, DT_RUNPATH, ld.so.cache, the system folders) and
returns them so that each comes after every carried library it needs: the order the runtime
loads them in before libpython. :func:`glibc_floor` names the newest GLIBC_x.y symbol version
those files require. Everything is read from the files themselves (program headers and the
dynamic section), no tool is run but ``ldconfig -p`` for the loader's cache.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ..files import cut

#: glibc's own libraries (x86-64 SONAMEs): every host has them, they are never carried
GLIBC = frozenset(
    {
        "libc.so.6",
        "libm.so.6",
        "libmvec.so.1",
        "libpthread.so.0",
        "libdl.so.2",
        "librt.so.1",
        "libutil.so.1",
        "libresolv.so.2",
        "libanl.so.1",
        "ld-linux-x86-64.so.2",
    }
)
#: where glibc's loader looks last (Debian's multiarch folders first)
SYSTEM_FOLDERS = (
    "/lib/x86_64-linux-gnu",
    "/usr/lib/x86_64-linux-gnu",
    "/lib64",
    "/usr/lib64",
    "/lib",
    "/usr/lib",
)
PT_LOAD, PT_DYNAMIC = 1, 2
DT_NULL, DT_NEEDED, DT_STRTAB, DT_SONAME, DT_RPATH, DT_RUNPATH = 0, 1, 5, 14, 15, 29
DT_VERNEED, DT_VERNEEDNUM = 0x6FFFFFFE, 0x6FFFFFFF
EM_X86_64 = 62
GLIBC_VERSION = re.compile(r"GLIBC_(\d+(?:\.\d+)+)")


class NotLoadable(ValueError):
    """A file that is not an x86-64 shared object the loader could map (says why)."""


@dataclass(frozen=True)
class Elf:
    """What the loader reads of a shared object's dynamic section."""

    needed: tuple[str, ...]
    soname: str | None
    rpath: tuple[str, ...]
    runpath: tuple[str, ...]
    #: the symbol versions it requires of other objects, e.g. GLIBC_2.34
    versions: tuple[str, ...]


def parse_elf(data: bytes) -> Elf:
    """The dynamic section of a 64-bit little-endian x86-64 ELF file (NotLoadable if not)."""
    if len(data) < 64 or data[:4] != b"\x7fELF":
        raise NotLoadable("not an ELF file (too short or no ELF header)")
    if data[4] != 2 or data[5] != 1 or struct.unpack_from("<H", data, 18)[0] != EM_X86_64:
        raise NotLoadable("not a 64-bit x86-64 ELF file")
    try:
        return _dynamic(data)
    except (struct.error, IndexError, UnicodeDecodeError) as exc:
        raise NotLoadable(f"a truncated or damaged ELF file ({exc})") from None


def _dynamic(data: bytes) -> Elf:
    phoff, phentsize, phnum = (struct.unpack_from(f, data, o)[0] for f, o in _PH_FIELDS)
    loads, dynamic = [], None
    for index in range(phnum):
        p_type, _, offset, vaddr, _, filesz, _, _ = struct.unpack_from(
            "<IIQQQQQQ", data, phoff + index * phentsize
        )
        if p_type == PT_LOAD:
            loads.append((vaddr, offset, filesz))
        elif p_type == PT_DYNAMIC:
            dynamic = (offset, filesz)
    if dynamic is None:
        raise NotLoadable("no dynamic section (not a shared object)")
    entries = []
    for at in range(dynamic[0], dynamic[0] + dynamic[1], 16):
        tag, value = struct.unpack_from("<qQ", data, at)
        if tag == DT_NULL:
            break
        entries.append((tag, value))

    def offset_of(vaddr: int) -> int:
        for start, offset, size in loads:
            if start <= vaddr < start + size:
                return offset + vaddr - start
        raise NotLoadable(f"address {vaddr:#x} outside the file's segments")

    strtab = offset_of(next(v for t, v in entries if t == DT_STRTAB))

    def string(at: int) -> str:
        return data[strtab + at : data.index(b"\0", strtab + at)].decode()

    def values(tag: int) -> list[str]:
        return [string(v) for t, v in entries if t == tag]

    def paths(tag: int) -> tuple[str, ...]:
        return tuple(p for text in values(tag) for p in text.split(":") if p)

    sonames = values(DT_SONAME)
    return Elf(
        needed=tuple(values(DT_NEEDED)),
        soname=sonames[0] if sonames else None,
        rpath=paths(DT_RPATH),
        runpath=paths(DT_RUNPATH),
        versions=tuple(_needed_versions(data, entries, offset_of, string)),
    )


_PH_FIELDS = (("<Q", 0x20), ("<H", 0x36), ("<H", 0x38))


def _needed_versions(data, entries, offset_of, string) -> list[str]:
    """The names of the Vernaux entries (the versions the file requires), in file order."""
    tags = dict(entries)
    if DT_VERNEED not in tags:
        return []
    names, at = [], offset_of(tags[DT_VERNEED])
    for _ in range(tags.get(DT_VERNEEDNUM, 0)):
        _, count, _, aux, following = struct.unpack_from("<HHIII", data, at)
        entry = at + aux
        for _ in range(count):
            _, _, _, name, step = struct.unpack_from("<IHHII", data, entry)
            names.append(string(name))
            entry += step
        at += following
    return names


def read_elf(path: Path) -> Elf:
    """parse_elf of a file (OSError if it cannot be read)."""
    return parse_elf(Path(path).read_bytes())


@cache
def _loader_cache() -> dict[str, str]:
    """SONAME -> file of glibc's ld.so.cache (x86-64 entries), as ``ldconfig -p`` prints it."""
    ldconfig = shutil.which("ldconfig") or next(
        (p for p in ("/sbin/ldconfig", "/usr/sbin/ldconfig") if Path(p).exists()), None
    )
    if ldconfig is None:
        return {}
    proc = subprocess.run([ldconfig, "-p"], capture_output=True, text=True)
    found: dict[str, str] = {}
    for line in proc.stdout.splitlines():
        match = re.match(r"\s*(\S+) \(([^)]*)\) => (.+)$", line)
        if match and "x86-64" in match[2]:
            found.setdefault(match[1], match[3])
    return found


def _expand(folder: str, origin: Path) -> str:
    return folder.replace("${ORIGIN}", str(origin)).replace("$ORIGIN", str(origin))


def _candidates(name: str, path: Path, elf: Elf, rpaths: tuple[str, ...]) -> list[Path]:
    """Where the loader looks for ``name`` needed by ``path``, in its order: the DT_RPATH of
    the file and of those that loaded it (unless the file has a DT_RUNPATH),
    LD_LIBRARY_PATH, the file's DT_RUNPATH, ld.so.cache, the system folders."""
    folders = [] if elf.runpath else list(rpaths)
    folders += [p for p in os.environ.get("LD_LIBRARY_PATH", "").split(":") if p]
    folders += [_expand(p, path.parent) for p in elf.runpath]
    found = [Path(f) / name for f in folders]
    if name in _loader_cache():
        found.append(Path(_loader_cache()[name]))
    return found + [Path(f) / name for f in SYSTEM_FOLDERS]


def _resolve(name: str, path: Path, elf: Elf, rpaths: tuple[str, ...]) -> tuple[Path, Elf]:
    """The file the loader would map for ``name`` and its ELF data; RuntimeError (one line
    naming the library and the file that needs it) if there is none or it is unreadable."""
    for candidate in _candidates(name, path, elf, rpaths):
        if not candidate.exists():
            continue
        try:
            return candidate, read_elf(candidate)
        except OSError as exc:
            why = f"{cut(str(candidate), 120)} cannot be read ({exc.strerror or exc})"
        except NotLoadable as exc:
            if "64-bit x86-64" in str(exc):
                continue  # another architecture's copy: the loader skips it too
            why = f"{cut(str(candidate), 120)} is {exc}"
        raise RuntimeError(_refusal(name, path, why))
    raise RuntimeError(_refusal(name, path, "not found where the dynamic loader looks"))


def _refusal(name: str, path: Path, why: str) -> str:
    return (
        f"cannot carry {cut(name, 80)}, needed by {cut(str(path), 120)}: {why}; the bundled "
        "Python would not start without it (install it, or bundle another interpreter with "
        "--bundle-python)"
    )


def carried_libraries(roots: list[Path]) -> list[tuple[str, Path]]:
    """(SONAME, file) of every library beyond glibc that the files ``roots`` need, directly
    or through one another, each after every carried library it needs (depth first, in
    DT_NEEDED order: the same files give the same order)."""
    order: list[tuple[str, Path]] = []
    seen: set[str] = set(GLIBC)

    def visit(path: Path, elf: Elf, rpaths: tuple[str, ...]) -> None:
        inherited = rpaths + tuple(_expand(p, path.parent) for p in elf.rpath)
        for name in elf.needed:
            if name in seen:
                continue
            seen.add(name)  # before its own needs: a cycle ends here
            found, library = _resolve(name, path, elf, inherited)
            visit(found, library, inherited)
            soname = library.soname or name
            if all(soname != carried for carried, _ in order):  # two names, one library
                order.append((soname, found))

    for root in roots:
        try:
            visit(root, read_elf(root), ())
        except (OSError, NotLoadable) as exc:
            raise RuntimeError(f"cannot read {cut(str(root), 120)} to carry it: {exc}") from None
    return order


def glibc_version(elf: Elf) -> tuple[int, ...] | None:
    """The newest GLIBC_x.y version an object requires, or None."""
    found = [
        tuple(map(int, m[1].split("."))) for v in elf.versions if (m := GLIBC_VERSION.match(v))
    ]
    return max(found, default=None)


def glibc_floor(files: dict[str, bytes]) -> tuple[str, str] | None:
    """(version 'x.y', name of the file that requires it) of the newest GLIBC_ version any
    of the ELF files among ``files`` requires; the first such file by name on a tie."""
    newest: tuple[tuple[int, ...], str] | None = None
    for name, data in sorted(files.items()):
        if data[:4] != b"\x7fELF":
            continue
        version = glibc_version(parse_elf(data))
        if version is not None and (newest is None or version > newest[0]):
            newest = version, name
    if newest is None:
        return None
    return ".".join(map(str, newest[0])), newest[1]

"""The libraries a bundled CPython needs beyond glibc travel with it: FMUs built with
``--bundle-python /usr/bin/python3`` (Debian's 3.11, whose libpython links libz and libexpat)
carry them under resources/python/lib in load order, state the glibc they need, and run where
the machine's copies are hidden; a needed library that cannot be found stops the build."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmi_host import ROOT
from test_standalone import (  # noqa: F401  (csv_host: a fixture)
    _hidden_paths,
    assert_host_output_is_the_reference,
    csv_host,
    csv_host_command,
)

from pncw_cosim.fmu.build import built_hash, ensure_built, source_hash
from pncw_cosim.fmu.carried import GLIBC, carried_libraries

DEBIAN = Path("/usr/bin/python3")
NAME = "ServoValve"
CC = shutil.which("cc") or shutil.which("gcc")


def _debian_usable() -> bool:
    if not DEBIAN.exists() or CC is None or shutil.which("readelf") is None:
        return False
    facts = "import sys, sysconfig; print(sys.version_info[:2] == (3, 11) and "
    facts += "bool(sysconfig.get_config_var('Py_ENABLE_SHARED')))"
    proc = subprocess.run([str(DEBIAN), "-I", "-c", facts], capture_output=True, text=True)
    return proc.stdout.strip() == "True" and Path("/usr/include/python3.11/Python.h").exists()


pytestmark = pytest.mark.skipif(
    not _debian_usable(), reason="needs a C compiler, readelf and Debian's python3 3.11 (-dev)"
)


def _build(out: Path, *options: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "pncw_cosim", "build", "--out", str(out), *options, NAME]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env=env)


@pytest.fixture(scope="module")
def debian_fmu(tmp_path_factory) -> Path:
    """ServoValve built by the command line bundling Debian's python3."""
    out = tmp_path_factory.mktemp("debian") / "fmus"
    proc = _build(out, "--bundle-python", str(DEBIAN))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out / f"{NAME}.fmu"


@pytest.fixture(scope="module")
def built(fmus, debian_fmu, tmp_path_factory) -> dict[str, Path]:
    """ServoValve bundling the build's own CPython (the session's) and Debian's, extracted."""
    found = {}
    for label, fmu in (("own", fmus[NAME]), ("debian", debian_fmu)):
        found[label] = tmp_path_factory.mktemp(label) / "extracted"
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(found[label])
    return found


def _python_folder(extracted: Path) -> Path:
    return extracted / "resources" / "python"


def _build_info(extracted: Path) -> dict:
    return json.loads(next((extracted / "resources").glob("*/build_info.json")).read_text())


def _readelf(path: Path, tag: str) -> list[str]:
    """The values of one dynamic tag (NEEDED, SONAME) as readelf prints them."""
    text = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True).stdout
    return re.findall(rf"\({tag}\)\s+[^[]*\[([^\]]+)\]", text)


def _carried_elf_files(folder: Path) -> list[Path]:
    found = [folder / "libpython3.11.so.1.0", *sorted((folder / "lib-dynload").glob("*.so"))]
    return found + sorted((folder / "lib").glob("*"))


def test_fmus_bundling_debians_python_carry_libz_and_libexpat(built):
    folder = _python_folder(built["debian"])
    listed = (folder / "libraries.txt").read_text().splitlines()
    assert {"libz.so.1", "libexpat.so.1"} <= set(listed)
    assert sorted(listed) == sorted(p.name for p in (folder / "lib").iterdir())
    for name in listed:  # each under its SONAME, the name libpython's DT_NEEDED matches
        assert _readelf(folder / "lib" / name, "SONAME") == [name]
    assert _build_info(built["debian"])["bundled_python"] == "3.11.2"


def test_the_carried_libraries_are_all_needed_ones_each_after_those_it_needs(built):
    for fmu in built.values():
        folder = _python_folder(fmu)
        order = (folder / "libraries.txt").read_text().splitlines()
        position = {name: index for index, name in enumerate(order)}
        for path in _carried_elf_files(folder):
            for needed in _readelf(path, "NEEDED"):
                assert needed in GLIBC or needed in position, f"{path.name} needs {needed}"
                if path.parent.name == "lib" and needed in position:  # after what it needs
                    assert position[needed] < position[path.name], (path.name, needed)


def _newest_glibc_by_objdump(paths: list[Path]) -> str:
    versions = set()
    for path in paths:
        text = subprocess.run(["objdump", "-T", str(path)], capture_output=True, text=True)
        versions |= {
            tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", text.stdout)
        }
    return ".".join(map(str, max(versions)))


@pytest.mark.skipif(shutil.which("objdump") is None, reason="needs objdump")
def test_build_info_states_the_newest_glibc_the_carried_files_require(built):
    doc = (ROOT / "docs" / "fmus.md").read_text()
    for fmu in built.values():
        info = _build_info(fmu)
        floor = _newest_glibc_by_objdump(_carried_elf_files(_python_folder(fmu)))
        assert info["bundled_glibc"] == floor
        assert f"glibc {floor}" in doc
    own, debian = (_build_info(fmu)["source_hash"] for fmu in built.values())
    assert own != debian  # the content hash says which interpreter is bundled


def test_a_run_keeps_fmus_built_bundling_another_python(debian_fmu):
    before = debian_fmu.read_bytes()
    assert built_hash(debian_fmu) != source_hash(NAME)  # stale for the build's own CPython
    said = []
    ensure_built(debian_fmu.parent, [NAME], log=said.append)
    assert said == [] and debian_fmu.read_bytes() == before


def _fake_interpreter(folder: Path) -> Path:
    """Debian's python3 reporting as its LIBDIR a folder whose libpython copy needs
    libgone.so.42 instead of libexpat.so.1: an interpreter whose needed library is missing."""
    lib = folder / "lib"
    lib.mkdir(parents=True)
    original = Path("/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0").read_bytes()
    assert original.count(b"libexpat.so.1\0") == 1
    (lib / "libpython3.11.so.1.0").write_bytes(
        original.replace(b"libexpat.so.1\0", b"libgone.so.42\0")
    )
    prelude = (
        "import sys, sysconfig; real = sysconfig.get_config_var; "
        f"sysconfig.get_config_var = lambda n: {str(lib)!r} if n == 'LIBDIR' else real(n); "
        "code = sys.argv.pop(1); exec(compile(code, '-c', 'exec'))"
    )
    script = folder / "python3"
    script.write_text(f'#!/bin/sh\nshift 3\nexec {DEBIAN} -I -S -c "{prelude}" "$@"\n')
    script.chmod(0o755)
    return script


def test_a_build_whose_bundled_libpython_needs_a_missing_library_refuses_in_one_line(tmp_path):
    proc = _build(tmp_path / "fmus", "--bundle-python", str(_fake_interpreter(tmp_path)))
    assert proc.returncode == 1, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-2000:]
    assert "libgone.so.42" in lines[0] and "libpython3.11.so.1.0" in lines[0]
    assert not (tmp_path / "fmus" / f"{NAME}.fmu").exists()


def _shared_object(path: Path, *needed: Path) -> Path:
    """A one-function shared object with that SONAME, needing ``needed`` (found by RUNPATH)."""
    source = path.with_suffix(".c")
    source.write_text(f"int {path.name.split('.')[0]}_f(void) {{ return 1; }}\n")
    command = [CC, "-shared", "-fPIC", f"-Wl,-soname,{path.name}", "-o", str(path), str(source)]
    needs = ["-Wl,--no-as-needed", *map(str, needed), f"-Wl,-rpath,{path.parent}"]
    subprocess.run([*command, *needs], check=True)
    return path


def test_carried_libraries_come_after_those_they_need_and_a_gone_one_stops_the_build(tmp_path):
    leaf = _shared_object(tmp_path / "libpncwleaf.so.1")
    middle = _shared_object(tmp_path / "libpncwmiddle.so.2", leaf)
    root = _shared_object(tmp_path / "libpncwroot.so", middle, leaf)
    assert carried_libraries([root]) == [("libpncwleaf.so.1", leaf), ("libpncwmiddle.so.2", middle)]
    leaf.unlink()
    with pytest.raises(RuntimeError) as refused:
        carried_libraries([root])
    assert "libpncwleaf.so.1" in str(refused.value) and str(middle) in str(refused.value)
    assert "\n" not in str(refused.value)


@pytest.mark.parametrize("kind", ["missing", "not python", "python 3.12"])
def test_a_bundle_python_that_cannot_be_bundled_is_refused_in_one_line(tmp_path, kind):
    path = {
        "missing": tmp_path / "no-python",
        "not python": Path("/bin/true"),
        "python 3.12": Path("/root/.pyenv/versions/3.12.1/bin/python3.12"),
    }[kind]
    if kind != "missing" and not path.exists():
        pytest.skip(f"no {path}")
    if kind == "missing":  # build_fmus.py, the same option
        command = [sys.executable, str(ROOT / "build_fmus.py"), "--dest", str(tmp_path / "fmus")]
        proc = subprocess.run(
            [*command, "--bundle-python", str(path)], capture_output=True, text=True
        )
    else:
        proc = _build(tmp_path / "fmus", "--bundle-python", str(path))
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--bundle-python {path}" in lines[0], proc.stderr
    assert not (tmp_path / "fmus").exists()


def _hiding_script(workdir: Path) -> Path:
    """A script running its arguments in a mount namespace without any Python of the machine
    nor its libz.so.1 and libexpat.so.1 (/dev/null bound over each)."""
    folders, files = _hidden_paths()
    libraries = {
        os.path.realpath(f"/lib/x86_64-linux-gnu/{n}") for n in ("libz.so.1", "libexpat.so.1")
    }
    empty = workdir / "empty"
    empty.mkdir()
    lines = ["set -e"]
    lines += [f"mount --bind '{empty}' '{f}'" for f in folders]
    lines += [f"mount --bind /dev/null '{f}'" for f in sorted(set(files) | libraries)]
    lines += [f"test ! -s '{f}'" for f in sorted(libraries)]
    lines += ['exec "$@"']
    script = workdir / "hide.sh"
    script.write_text("\n".join(lines) + "\n")
    return script


def test_debians_fmu_runs_where_libz_and_libexpat_are_hidden(built, csv_host, tmp_path):  # noqa: F811
    if os.geteuid() != 0 or subprocess.run(["unshare", "-m", "true"]).returncode != 0:
        pytest.skip("needs root and unshare -m")
    folder = built["debian"]
    out_csv = tmp_path / "out.csv"
    host, out_names = csv_host_command(csv_host, folder, NAME, out_csv)
    plain = ["env", "-i", "PATH=/usr/bin:/bin", f"TMPDIR={tmp_path}", *host]
    command = ["unshare", "-m", "--propagation", "private", "sh", str(_hiding_script(tmp_path))]
    proc = subprocess.run([*command, *plain], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_host_output_is_the_reference(out_csv, NAME, out_names)


def test_a_build_run_by_another_cpython_than_3_11_bundles_none_and_says_why(monkeypatch):
    from pncw_cosim.fmu import native_build

    other = native_build.interpreter_facts(Path(sys.executable))
    newer = dataclasses.replace(other, version=(3, 12), version_text="3.12.1")
    monkeypatch.setattr(native_build, "bundled_python", lambda executable=None: newer)
    assert not native_build.can_bundle()
    assert native_build.bundle_refusal() == "is cpython 3.12: expected CPython 3.11"


def test_a_bare_bundle_python_name_is_looked_up_on_path():
    from pncw_cosim.fmu.build import _interpreter

    assert _interpreter("python3") == Path(shutil.which("python3"))
    assert _interpreter("./python3") == Path("./python3")  # a path stays a path

"""The FMU build: only the bottom layers inside, reproducible bytes, freshness by content."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest
from fmi_host import NAMES, build

from pncw_cosim.fmu import build as fmu_build
from pncw_cosim.fmu.build import built_hash, embedded_files, ensure_built, guid_of, source_hash
from pncw_cosim.fmu.trust import Manifest

NOT_EMBEDDED = ("master", "studies", "report", "cli.py", "metrics.py", "fmu/build.py")


def _library_files(fmu) -> set[str]:
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
    private = {n.split("/")[1] for n in names if n.startswith("resources/pncw_cosim_")}
    assert len(private) == 1, private
    prefix = f"resources/{private.pop()}/"
    return {n[len(prefix) :] for n in names if n.startswith(prefix)}


@pytest.mark.parametrize("name", NAMES)
def test_an_fmu_embeds_the_bottom_layers_only(fmus, name):
    files = _library_files(fmus[name])
    compiled = {path for path in files if path.startswith("compiled/")}  # tests/test_compiled.py
    assert files - compiled == {p.as_posix() for p in embedded_files()} | {"build_info.json"}
    for path in files:
        assert not path.startswith(NOT_EMBEDDED), path
    assert {"physics/plant.py", "components/base.py", "fmu/slave.py"} <= files


def test_the_same_sources_give_byte_identical_fmus(fmus, tmp_path):
    again = build(tmp_path, ["ServoValve"])["ServoValve"]
    assert again.read_bytes() == fmus["ServoValve"].read_bytes()
    with zipfile.ZipFile(again) as archive:
        infos = archive.infolist()
    assert [i.filename for i in infos] == sorted(i.filename for i in infos)
    assert {i.date_time for i in infos} == {fmu_build.ZIP_DATE}


@pytest.mark.parametrize("name", NAMES)
def test_the_guid_names_the_content(fmus, name):
    from fmpy import read_model_description

    md = read_model_description(str(fmus[name]))
    assert built_hash(fmus[name]) == source_hash(name)
    assert md.guid == guid_of(source_hash(name))
    assert md.generationDateAndTime is None


def test_the_hash_covers_exactly_the_embedded_files(tmp_path, monkeypatch):
    copy = tmp_path / "pncw_cosim"
    shutil.copytree(fmu_build.LIBRARY, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(fmu_build, "LIBRARY", copy)
    before = source_hash("ServoValve")
    (copy / "report" / "plots.py").write_text("# edited\n")
    (copy / "cli.py").touch()
    assert source_hash("ServoValve") == before  # not in an FMU: no rebuild
    valve = copy / "physics" / "valve.py"
    valve.write_text(valve.read_text() + "\n# edited\n")
    assert source_hash("ServoValve") != before
    assert source_hash("ServoValve", passthrough=True) != source_hash("ServoValve")


def _built_elsewhere(fmu, target) -> None:
    """A copy of the FMU as if built from other sources (its build_info's hash changed)."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            data = source.read(info)
            if info.filename.endswith("/build_info.json"):
                data = data.replace(source_hash(Path(fmu).stem).encode(), b"0" * 64)
            copy.writestr(info, data)


def test_ensure_built_rebuilds_its_own_stale_or_missing_fmus_only(fmus, tmp_path):
    """In its manifest: a fresh FMU kept, a stale one rebuilt; a missing one built; a name
    that is not one of ours left alone."""
    shutil.copy(fmus["ServoValve"], tmp_path / "ServoValve.fmu")
    _built_elsewhere(fmus["LinearMotor"], tmp_path / "LinearMotor.fmu")
    manifest = Manifest(tmp_path)
    for name in ("ServoValve", "LinearMotor"):
        manifest.record(f"{name}.fmu", passthrough=False, runtime=fmu_build.default_runtime())
    fresh = (tmp_path / "ServoValve.fmu").stat().st_mtime_ns
    messages = []
    names = ["ServoValve", "LinearMotor", "Trajectory", "SomeoneElses"]
    ensure_built(tmp_path, names, log=messages.append)
    assert messages == [
        f"building LinearMotor, Trajectory into {tmp_path} (missing or built from other sources)"
    ]
    assert (tmp_path / "ServoValve.fmu").stat().st_mtime_ns == fresh
    for name in ("LinearMotor", "Trajectory"):
        assert built_hash(tmp_path / f"{name}.fmu") == source_hash(name)
        assert Manifest(tmp_path).matches(f"{name}.fmu")
    assert not (tmp_path / "SomeoneElses.fmu").exists()

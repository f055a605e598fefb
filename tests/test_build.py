"""The FMU build: only the bottom layers inside, reproducible bytes, freshness by content."""

from __future__ import annotations

import shutil
import zipfile

import pytest
from fmi_host import NAMES, build

from pncw_cosim.fmu import build as fmu_build
from pncw_cosim.fmu.build import built_hash, embedded_files, ensure_built, guid_of, source_hash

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
    assert files == {p.as_posix() for p in embedded_files()} | {"build_info.json"}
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


def test_ensure_built_rebuilds_stale_or_corrupt_fmus_only(fmus, tmp_path):
    for name in ("ServoValve", "LinearMotor"):
        shutil.copy(fmus[name], tmp_path / f"{name}.fmu")
    (tmp_path / "LinearMotor.fmu").write_bytes(b"not a zip")  # corrupt: rebuilt
    fresh = (tmp_path / "ServoValve.fmu").stat().st_mtime_ns
    messages = []
    ensure_built(tmp_path, ["ServoValve", "LinearMotor", "SomeoneElses"], log=messages.append)
    assert messages == [
        f"building LinearMotor into {tmp_path} (missing or built from other sources)"
    ]
    assert (tmp_path / "ServoValve.fmu").stat().st_mtime_ns == fresh
    assert built_hash(tmp_path / "LinearMotor.fmu") == source_hash("LinearMotor")
    assert not (tmp_path / "SomeoneElses.fmu").exists()

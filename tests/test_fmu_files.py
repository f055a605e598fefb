"""FMU files are checked before use: every kind of damage is one ScenarioError naming the file
and what is wrong, and the command that rebuilds it (the CLI exits 2)."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import pytest
from fmi_host import ROOT

from pncw_cosim.master import ScenarioError, load_scenario


def _rewrite(source, target, drop=(), replace=None):
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.infolist():
            if item.filename.startswith(drop):
                continue
            data = src.read(item)
            if replace and item.filename == replace[0]:
                data = replace[1]
            dst.writestr(item, data)


def _damaged(kind: str, good, path):
    if kind == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif kind == "garbage":
        path.write_bytes(b"\x00garbage" * 100)
    elif kind == "no model description":
        _rewrite(good, path, drop=("modelDescription.xml",))
    elif kind == "bad XML":
        _rewrite(good, path, replace=("modelDescription.xml", b"<fmiModelDescription"))
    elif kind == "CRC error":
        data = bytearray(good.read_bytes())
        with zipfile.ZipFile(good) as archive:
            info = archive.getinfo("modelDescription.xml")
        start = info.header_offset + 30 + len(info.filename) + len(info.extra)
        data[start + 10] ^= 0xFF  # one byte of the compressed model description
        path.write_bytes(bytes(data))
    elif kind == "no binary":
        _rewrite(good, path, drop=("binaries/",))
    elif kind == "no resources":
        _rewrite(good, path, drop=("resources/",))


KINDS = {
    "truncated": "not a readable FMU archive",
    "garbage": "not a readable FMU archive",
    "no model description": "holds no modelDescription.xml",
    "bad XML": "cannot be read",
    "CRC error": "the archive is damaged",
    "no binary": "no binary for this platform",
    "no resources": "no resources folder",
}


@pytest.mark.parametrize("kind", KINDS)
def test_a_damaged_fmu_file_is_one_clear_error(fmu_dir, tmp_path, kind):
    damaged = tmp_path / "LinearMotor.fmu"
    _damaged(kind, fmu_dir / "LinearMotor.fmu", damaged)
    text = (ROOT / "scenarios" / "conventional.toml").read_text()
    scenario = tmp_path / "conventional.toml"
    scenario.write_text(text.replace('fmu = "LinearMotor"', f'fmu = "{damaged}"'))
    assert scenario.read_text() != text
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario, fmu_dir=fmu_dir)
    message = str(info.value)
    assert str(damaged) in message and KINDS[kind] in message and "pncw-cosim build" in message
    exe = shutil.which("pncw-cosim")
    if exe:
        proc = subprocess.run(
            [exe, "run", str(scenario), "--out", str(tmp_path / "out"), "--fmu-dir", str(fmu_dir)],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_file_checked_once_is_checked_again_when_its_bytes_change(fmu_dir, tmp_path):
    """The check is remembered per content: the same path damaged in place (same size, at
    once) is refused, not taken from the memory of the good file."""
    from pncw_cosim.master.scenario import FmuFileError, check_fmu_file

    path = tmp_path / "LinearMotor.fmu"
    shutil.copyfile(fmu_dir / "LinearMotor.fmu", path)
    assert check_fmu_file(path).modelName == "LinearMotor"
    size = path.stat().st_size
    _damaged("CRC error", fmu_dir / "LinearMotor.fmu", path)
    assert path.stat().st_size == size
    with pytest.raises(FmuFileError, match="the archive is damaged"):
        check_fmu_file(path)

"""`pncw-cosim build` and build_fmus.py: one parser, and the output folder checked before
anything is built (one line, exit 2)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import pytest
from fmi_host import ROOT

from pncw_cosim.cli import build_parser
from pncw_cosim.cli import main as cli_main
from pncw_cosim.components import NAMES
from pncw_cosim.fmu.build import add_build_arguments


def _build_fmus(*args) -> subprocess.CompletedProcess:
    command = [sys.executable, str(ROOT / "build_fmus.py"), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


@pytest.mark.parametrize(
    "argv",
    [[], ["--out", "x", "--runtime", "pythonfmu", "ServoValve"], ["--dest", "y", "--passthrough"]],
)
def test_the_cli_and_build_fmus_parse_alike(argv):
    own = argparse.ArgumentParser()
    add_build_arguments(own)
    theirs = vars(build_parser().parse_args(["build", *argv]))
    assert {k: theirs[k] for k in vars(own.parse_args(argv))} == vars(own.parse_args(argv))


def test_the_help_names_the_registry_s_fmus(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["build", "--help"])
    assert ", ".join(NAMES) in " ".join(capsys.readouterr().out.split())


def test_a_file_where_the_folder_should_be(tmp_path, capsys):
    target = tmp_path / "fmus"
    target.write_text("not a folder")
    assert cli_main(["build", "--out", str(target), "ServoValve"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("pncw-cosim: error: --out") and str(target) in line
    assert "is a file, expected a folder" in line
    assert target.read_text() == "not a folder"


def test_a_folder_below_a_file(tmp_path):
    (tmp_path / "file").write_text("")
    proc = _build_fmus("--out", str(tmp_path / "file" / "fmus"), "ServoValve")
    assert proc.returncode == 2
    line = _one_line(proc.stderr)
    assert line.startswith("build_fmus.py: error: --out") and "is a file, expected a folder" in line
    assert "built" not in proc.stdout


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_an_unwritable_folder(tmp_path, capsys):
    folder = tmp_path / "locked"
    folder.mkdir(mode=0o500)
    try:
        assert cli_main(["build", "--out", str(folder)]) == 2
    finally:
        folder.chmod(0o700)
    assert "is not writable" in _one_line(capsys.readouterr().err)
    assert not list(folder.iterdir())

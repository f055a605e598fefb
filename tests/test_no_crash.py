"""The native FMUs never crash their host: error paths probed from a C host, in subprocesses
(a crash is seen as a signal), with no Python on the host (the bundled interpreter serves)."""

from __future__ import annotations

import shutil
import subprocess
import urllib.parse
import zipfile
from pathlib import Path

import pytest
from fmi_host import NAMES
from fmpy import read_model_description
from test_standalone import CC, HOSTS, _no_python_command

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


@pytest.fixture(scope="session")
def probe_host(tmp_path_factory):
    import fmpy

    exe = tmp_path_factory.mktemp("hosts") / "probe_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    source = HOSTS / "probe_host.c"
    command = [CC, "-O2", "-Wall", "-I", str(headers), "-o", str(exe), str(source), "-ldl"]
    subprocess.run([*command, "-lpthread"], check=True)
    return exe


def _unpacked(fmu: Path, folder: Path) -> list[str]:
    """BINARY URI GUID of an FMU extracted to folder."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    md = read_model_description(str(fmu))
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return [str(binary), "file://" + urllib.parse.quote(str(folder / "resources")), md.guid]


def _refs(fmu: Path, output: str, input_: str) -> list[str]:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    return [str(variables[output].valueReference), str(variables[input_].valueReference)]


def _probe(host, probe: str, args: list[str], tmp_path) -> subprocess.CompletedProcess:
    command = _no_python_command([str(host), probe, *args], tmp_path)
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def _passed(proc) -> None:
    report = proc.stdout + proc.stderr[-2000:]
    assert proc.returncode == 0, f"exit {proc.returncode}\n{report}"
    assert "FAILED" not in proc.stdout, report


PLANT = ("CylinderTank", "P_b", "F_m")


@pytest.mark.parametrize("name", NAMES)
def test_unknown_references_twice_then_a_step(fmus, probe_host, tmp_path, name):
    args = _unpacked(fmus[name], tmp_path / "fmu")
    proc = _probe(probe_host, "unknown-refs", args, tmp_path)
    _passed(proc)
    assert "value reference 999999 does not exist" in proc.stderr


def test_exit_with_two_instances_alive(fmus, probe_host, tmp_path):
    args = _unpacked(fmus["CylinderTank"], tmp_path / "fmu") + _refs(
        fmus["CylinderTank"], "P_b", "F_m"
    )
    _passed(_probe(probe_host, "alive-at-exit", args, tmp_path))


def test_foreign_truncated_and_garbage_states_are_refused(fmus, probe_host, tmp_path):
    args = _unpacked(fmus["CylinderTank"], tmp_path / "plant") + _refs(
        fmus["CylinderTank"], "P_b", "F_m"
    )
    args += _unpacked(fmus["ServoValve"], tmp_path / "valve")
    proc = _probe(probe_host, "states", args, tmp_path)
    _passed(proc)
    assert "belongs to another FMU" in proc.stderr and "not a serialized" in proc.stderr


def test_two_threads_on_two_instances(fmus, probe_host, tmp_path):
    args = _unpacked(fmus["CylinderTank"], tmp_path / "fmu") + _refs(
        fmus["CylinderTank"], "P_b", "F_m"
    )
    _passed(_probe(probe_host, "threads", args, tmp_path))


def test_a_thousand_instantiate_free_cycles_keep_the_memory(fmus, probe_host, tmp_path):
    args = _unpacked(fmus["ServoValve"], tmp_path / "fmu") + _refs(
        fmus["ServoValve"], "mdot_v", "u"
    )
    proc = _probe(probe_host, "cycles", [*args, "1000"], tmp_path)
    _passed(proc)
    values = dict(line.split(": ") for line in proc.stdout.splitlines() if ": " in line)
    growth = (int(values["resident_kb_after"]) - int(values["resident_kb_before"])) * 1024
    assert growth / int(values["cycles"]) < 1024, f"{growth} bytes over 1000 cycles"


def test_the_extraction_folder_deleted_while_another_fmu_runs(fmus, probe_host, tmp_path):
    first = tmp_path / "first"
    args = _unpacked(fmus["CylinderTank"], first) + _refs(fmus["CylinderTank"], "P_b", "F_m")
    args += [str(first), *_unpacked(fmus["LinearMotor"], tmp_path / "second")]
    _passed(_probe(probe_host, "deleted-folder", args, tmp_path))
    assert not first.exists()


def test_no_temporary_files_are_left(fmus, probe_host, tmp_path, own_temporary_folder):
    # the probe's TMPDIR is this test's own folder (conftest): nobody else writes there
    args = _unpacked(fmus["ServoValve"], tmp_path / "fmu") + _refs(
        fmus["ServoValve"], "mdot_v", "u"
    )
    _passed(_probe(probe_host, "alive-at-exit", args, tmp_path))
    assert not list(own_temporary_folder.glob("pncw-cosim-python-*"))
    shutil.rmtree(tmp_path / "fmu")


@pytest.mark.parametrize("form", ["file:/", "file://localhost/", "file:///"])
def test_every_form_of_the_resource_uri_is_decoded(fmus, probe_host, tmp_path, form):
    folder = tmp_path / "a folder with spaces & 100%"
    binary, _, guid = _unpacked(fmus["ServoValve"], folder)
    uri = form + urllib.parse.quote(str(folder / "resources").lstrip("/"))
    args = [binary, uri, guid, *_refs(fmus["ServoValve"], "mdot_v", "u")]
    _passed(_probe(probe_host, "alive-at-exit", args, tmp_path))


@pytest.mark.parametrize("what", ["guid", "uri"])
def test_a_wrong_guid_or_resource_location_is_refused(fmus, probe_host, tmp_path, what):
    binary, uri, guid = _unpacked(fmus["ServoValve"], tmp_path / "fmu")
    if what == "guid":
        guid = "{00000000-0000-0000-0000-000000000000}"
    else:
        uri = "file://elsewhere/no/such/folder"
    proc = _probe(probe_host, "alive-at-exit", [binary, uri, guid, "0", "0"], tmp_path)
    assert proc.returncode == 1 and "two instances: FAILED" in proc.stdout  # refused, no crash
    assert ("is not this FMU's GUID" if what == "guid" else "not a local file URI") in proc.stderr

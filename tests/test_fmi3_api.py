"""The FMI 3.0 co-simulation API of the native runtime (runtime/fmi3_api.c) on the FMI 3.0
archives (``build --fmi 3``), from C hosts with no Python on the machine (test_standalone's
namespace), in subprocesses (a crash is seen as a signal): each FMU on its reference input bit
for bit with the FMI 2.0 archive's run, the calling sequence, refused calls and arguments,
value types and counts, FMU states, and fmpy's FMI 2 and FMI 3 classes alike."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmi_host import NAMES, ROOT
from fmpy import read_model_description
from test_standalone import (
    CC,
    HOSTS,
    _no_python_command,
    assert_host_output_is_the_reference,
    csv_host_command,
)

from pncw_cosim.fmu.platforms import binary_path, fmi_major

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


def _headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


@pytest.fixture(scope="session")
def fmi3_hosts(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("fmi3_hosts")
    hosts = {}
    for name in ("fmi3_host", "fmi3_probe_host", "csv_host"):  # csv_host: the FMI 2.0 run
        hosts[name] = folder / name
        strict = ["-Wextra", "-Werror"] if name.startswith("fmi3") else []
        command = [CC, "-O2", "-Wall", *strict, "-I", str(_headers())]
        command += ["-o", str(hosts[name]), str(HOSTS / f"{name}.c"), "-ldl"]
        subprocess.run(command, check=True)
    return hosts


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def _fmi3_args(folder: Path) -> list[str]:
    """BINARY RESOURCE_PATH TOKEN of an FMU extracted to folder (FMI 3.0 or 2.0)."""
    md = read_model_description(str(folder / "modelDescription.xml"))
    binary = binary_path("linux64", md.coSimulation.modelIdentifier, fmi_major(md.fmiVersion))
    return [str(folder / binary), f"{folder}/resources/", md.guid]


def _references(folder: Path) -> dict[str, int]:
    md = read_model_description(str(folder / "modelDescription.xml"))
    return {v.name: v.valueReference for v in md.modelVariables}


def _refs(folder: Path, *names: str) -> list[str]:
    references = _references(folder)
    return [str(references[name]) for name in names]


def _probe(hosts, probe: str, args: list[str], tmp_path) -> subprocess.CompletedProcess:
    command = _no_python_command([str(hosts["fmi3_probe_host"]), probe, *args], tmp_path)
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


def _passed(proc) -> str:
    """The probe's log (stderr) after it answered every call as expected, naming FMI 3.0
    calls only."""
    report = proc.stdout + proc.stderr[-3000:]
    assert proc.returncode == 0, f"exit {proc.returncode}\n{report}"
    assert "FAILED" not in proc.stdout, report
    assert "fmi2" not in proc.stderr, report  # the messages name the calls the host made
    return proc.stderr


def test_every_function_of_the_fmi3_headers_is_exported_by_the_fmi2_binary(fmus, fmus3, tmp_path):
    if shutil.which("nm") is None:
        pytest.skip("needs nm")
    binary = Path(_fmi3_args(_extract(fmus3["ServoValve"], tmp_path / "fmu"))[0])
    fmi2_binary = Path(_fmi3_args(_extract(fmus["ServoValve"], tmp_path / "fmu2"))[0])
    assert binary.read_bytes() == fmi2_binary.read_bytes()  # one runtime binary, both APIs
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True
    ).stdout
    exported = {line.split()[-1] for line in listing.splitlines() if line.strip()}
    header = (_headers() / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", header))
    assert len(declared) == 75  # every function of FMI 3.0 (fmpy binds each one)
    assert declared <= exported, sorted(declared - exported)
    assert {"fmi2DoStep", "fmi2Instantiate"} <= exported  # one binary, both APIs


@pytest.mark.parametrize("name", NAMES)
def test_an_fmi3_c_host_without_python_runs_each_fmu_as_the_fmi2_one_bit_for_bit(
    fmus, fmus3, fmi3_hosts, tmp_path, name
):
    folder2 = _extract(fmus[name], tmp_path / "fmi2")
    folder = _extract(fmus3[name], tmp_path / "extracted with space & 100%")
    assert _references(folder) == _references(folder2) | {"time": len(_references(folder2))}
    fmi2_csv, fmi3_csv = tmp_path / "fmi2.csv", tmp_path / "fmi3.csv"
    command, out_names = csv_host_command(fmi3_hosts["csv_host"], folder2, name, fmi2_csv)
    fmi3_command = [str(fmi3_hosts["fmi3_host"]), *_fmi3_args(folder), *command[4:]]
    fmi3_command[5] = str(fmi3_csv)
    for run in (command, fmi3_command):
        proc = subprocess.run(
            _no_python_command(run, tmp_path), capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert "logStatusOK" not in proc.stderr  # loggingOn = fmi3False: not even the start line
    assert fmi3_csv.read_bytes() == fmi2_csv.read_bytes()  # every value, to the last bit
    assert_host_output_is_the_reference(fmi3_csv, name, out_names)


@pytest.mark.parametrize("name", NAMES)
def test_unknown_references_twice_then_a_step_and_bad_instances(fmus3, fmi3_hosts, tmp_path, name):
    args = _fmi3_args(_extract(fmus3[name], tmp_path / "fmu"))
    log = _passed(_probe(fmi3_hosts, "unknown-refs", args, tmp_path))
    assert "fmi3GetFloat64" in log and "value reference 999999 does not exist" in log
    assert "[0 logStatusOK] fmi3InstantiateCoSimulation: the bundled CPython" in log  # loggingOn


def test_calls_in_the_wrong_state_are_refused_and_a_reset_starts_over(fmus3, fmi3_hosts, tmp_path):
    folder = _extract(fmus3["ServoValve"], tmp_path / "fmu")
    args = _fmi3_args(folder) + _refs(folder, "mdot_v", "u", "P_s")
    log = _passed(_probe(fmi3_hosts, "wrong-state", args, tmp_path))
    assert "fmi3EnterEventMode: this FMU has no Event Mode (hasEventMode = false)" in log
    assert "a rewind needs fmi3SetFMUState or fmi3Reset" in log
    assert "fmi3EnterInitializationMode refused: startTime = -1.0 s" in log


def test_a_step_beyond_the_bounded_work_is_discarded_at_the_time_reached(
    fmus3, fmi3_hosts, tmp_path
):
    folder = _extract(fmus3["CylinderTank"], tmp_path / "fmu")
    args = _fmi3_args(folder) + _refs(folder, "P_b")
    log = _passed(_probe(fmi3_hosts, "discard", args, tmp_path))
    assert "[2 logStatusDiscard]" in log and "at most 10000 (10 s) per communication step" in log


def test_value_types_and_counts(fmus3, fmi3_hosts, tmp_path):
    folder = _extract(fmus3["ServoValve"], tmp_path / "fmu")
    args = _fmi3_args(folder) + _refs(folder, "mdot_v", "u", "spool_dynamics", "saturated")
    log = _passed(_probe(fmi3_hosts, "values", [*args, "50", *_refs(folder, "time")], tmp_path))
    assert "nValues = 2, expected nValueReferences = 1" in log
    assert "nValueReferences = 4611686018427387904 is more than the FMU's" in log
    assert "fmi3GetBinary: value reference" in log and "fmi3SetClock: value reference" in log
    assert f"time (value reference {_refs(folder, 'time')[0]}) is the independent" in log


def test_model_exchange_scheduled_execution_and_bad_arguments_are_refused(
    fmus3, fmi3_hosts, tmp_path
):
    args = _fmi3_args(_extract(fmus3["ServoValve"], tmp_path / "fmu"))
    log = _passed(_probe(fmi3_hosts, "refused", args, tmp_path))
    for what in (
        "fmi3InstantiateModelExchange: this FMU supports co-simulation only",
        "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only",
        "eventModeUsed = fmi3True, but this FMU has no Event Mode",
        "no variable of this FMU has intermediateUpdate = true",
        "resourcePath is NULL",
        "resourcePath resources/ is not an absolute path",
        "instantiationToken '{00000000-0000-0000-0000-000000000000}' is not this FMU's GUID",
    ):
        assert what in log, what
    assert "communication point 5.0 s" not in log  # the instance without logMessage: quiet


def test_foreign_truncated_and_garbage_states_are_refused(fmus3, fmi3_hosts, tmp_path):
    plant = _extract(fmus3["CylinderTank"], tmp_path / "plant")
    args = _fmi3_args(plant) + _refs(plant, "P_b")
    args += _fmi3_args(_extract(fmus3["ServoValve"], tmp_path / "valve"))
    log = _passed(_probe(fmi3_hosts, "states", args, tmp_path))
    assert "fmi3SetFMUState: the state belongs to another FMU" in log
    assert "fmi3DeserializeFMUState: the 10 bytes are not a serialized" in log


def test_exit_with_two_instances_alive(fmus3, fmi3_hosts, tmp_path):
    args = _fmi3_args(_extract(fmus3["CylinderTank"], tmp_path / "fmu"))
    _passed(_probe(fmi3_hosts, "alive-at-exit", args, tmp_path))


FMPY_BOTH_APIS = """
import sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

runs = []
for api, folder in ((2, sys.argv[1]), (3, sys.argv[2])):
    md = read_model_description(folder + "/modelDescription.xml")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [vr[n] for n in ("mdot_v", "mdot_v_mean", "x_v", "m_supply", "m_vented")]
    common = dict(guid=md.guid, unzipDirectory=folder, modelIdentifier="ServoValve")
    fmu = (FMU2Slave if api == 2 else FMU3Slave)(instanceName=f"fmi{api}", **common)
    fmu.instantiate()
    if api == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode(**({} if api == 2 else {"startTime": 0.0}))
    fmu.exitInitializationMode()
    get, put = (fmu.getReal, fmu.setReal) if api == 2 else (fmu.getFloat64, fmu.setFloat64)
    values, t = [], 0.0
    for k in range(200):
        put([vr["u"]], [4.0 if k % 50 < 25 else -4.0])
        answer = fmu.doStep(t, 1e-3)
        assert api == 2 or answer == (False, False, False, t + 1e-3), answer
        t += 1e-3
        values.append(get(outputs))
    saturated = fmu.getBoolean([vr["saturated"]])
    state = fmu.getFMUState()
    data = fmu.serializeFMUState(state)
    fmu.freeFMUState(state)
    fmu.terminate()
    fmu.freeInstance()
    runs.append((values, saturated, len(data)))
assert runs[0] == runs[1], "the FMI 3.0 run differs from the FMI 2.0 run"
assert runs[1][1] == [False], runs[1][1]

folder = sys.argv[3]  # Strings, through FMI 3.0
md = read_model_description(folder + "/modelDescription.xml")
vr = {v.name: v.valueReference for v in md.modelVariables}["trajectory_file"]
fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="LinearMotor")
fmu.instantiate()
assert fmu.getString([vr]) == ["cnc_cycle.csv"], fmu.getString([vr])
fmu.setString([vr], ["other.csv"])
assert fmu.getString([vr]) == ["other.csv"], fmu.getString([vr])
fmu.freeInstance()
print("same")
"""


def test_fmpy_runs_an_fmu_through_both_apis_alike(fmus, fmus3, tmp_path):
    folders = [_extract(fmus["ServoValve"], tmp_path / "fmi2")]
    folders.append(_extract(fmus3["ServoValve"], tmp_path / "fmi3"))
    folders.append(_extract(fmus3["LinearMotor"], tmp_path / "strings"))
    command = [sys.executable, "-c", FMPY_BOTH_APIS, *map(str, folders)]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0 and "same" in proc.stdout, proc.stdout + proc.stderr[-3000:]

"""The FMI 3.0 FMUs: model descriptions and terminals against the FMI 3.0 schema and against
the FMI 2.0 FMUs, reference results and the rig bit for bit, reproducible builds, SSP, the
other importers."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmi_host import NAMES, ROOT, assert_equals_reference, build
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from lxml import etree

from pncw_cosim.components import component
from pncw_cosim.components.terminals import PORTS
from pncw_cosim.fmu import build as fmu_build
from pncw_cosim.master import (
    RunError,
    ScenarioError,
    export_ssp,
    load_scenario,
    run_scenario,
)
from pncw_cosim.studies.reference_results import CASES, read_csv

SCHEMA = Path(fmpy.__file__).parent / "schema" / "fmi3"
ACTIVE = ROOT / "scenarios" / "active.toml"


def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA / name)))


def _member(fmu: Path, name: str) -> bytes:
    with zipfile.ZipFile(fmu) as archive:
        return archive.read(name)


def _build_info(fmu: Path) -> dict:
    with zipfile.ZipFile(fmu) as archive:
        name = next(n for n in archive.namelist() if n.endswith("/build_info.json"))
        return json.loads(archive.read(name))


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_model_description_is_valid_against_fmpy_and_the_xsd(fmus3, name):
    fmu = fmus3[name]
    assert fmu.name == f"{name}-fmi3.fmu"
    assert validate_fmu(str(fmu)) == []
    schema = _schema("fmi3ModelDescription.xsd")
    assert schema.validate(etree.fromstring(_member(fmu, "modelDescription.xml"))), schema.error_log
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.guid == _build_info(fmu)["guid"]
    assert [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    cs = etree.fromstring(_member(fmu, "modelDescription.xml")).find("CoSimulation").attrib
    assert cs["canGetAndSetFMUState"] == cs["canSerializeFMUState"] == "true"
    assert cs["canHandleVariableCommunicationStepSize"] == "true"
    for feature in ("hasEventMode", "providesIntermediateUpdate"):
        assert cs[feature] == "false", feature
    assert cs["canReturnEarlyAfterIntermediateUpdate"] == "false"
    assert "fixedInternalStepSize" not in cs  # h_max and f_s are parameters


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_states_what_the_fmi2_fmu_states(fmus, fmus3, name):
    """Every variable fact of the FMI 2.0 description, in FMI 3.0's words; the same runtime
    binary (FMI 3.0's platform folder), the same documentation."""
    md2 = read_model_description(str(fmus[name]))
    md3 = read_model_description(str(fmus3[name]))
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    options = {v.name: v.choices for v in component(name).VARIABLES if v.choices}
    variables3 = {v.name: v for v in md3.modelVariables}
    assert len(variables3) == len(md2.modelVariables) + 1  # and time
    for v2 in md2.modelVariables:
        v3 = variables3[v2.name]
        assert v3.type == ("Enumeration" if v2.name in options else types[v2.type]), v2.name
        if v2.name in options:  # the option's names, values 0, 1, ...
            items = [(item.name, int(item.value)) for item in v3.declaredType.items]
            assert items == [(key, i) for i, key in enumerate(options[v2.name])]
        for key in ("valueReference", "description", "causality", "variability", "initial"):
            assert getattr(v3, key) == getattr(v2, key), (v2.name, key)
        for key in ("start", "unit", "displayUnit", "min", "max"):
            assert getattr(v3, key) == getattr(v2, key), (v2.name, key)
    depends = [(u.variable.name, [d.name for d in u.dependencies]) for u in md2.outputs]
    assert [(u.variable.name, [d.name for d in u.dependencies]) for u in md3.outputs] == depends
    assert len(md3.initialUnknowns) == len(md2.initialUnknowns)
    assert [(u.name, len(u.displayUnits)) for u in md3.unitDefinitions] == [
        (u.name, len(u.displayUnits)) for u in md2.unitDefinitions
    ]
    assert md3.defaultExperiment.stepSize == md2.defaultExperiment.stepSize
    assert md3.guid != md2.guid  # the FMI version enters the content hash
    binary = f"{md2.coSimulation.modelIdentifier}.so"
    same = _member(fmus3[name], f"binaries/x86_64-linux/{binary}")
    assert same == _member(fmus[name], f"binaries/linux64/{binary}")
    for document in ("README.md", "in.csv", "out.csv"):
        path = f"documentation/{document}"
        assert _member(fmus3[name], path) == _member(fmus[name], path)


def test_pressures_show_in_kpa_positions_in_mm(fmus):
    md = read_model_description(str(fmus["CylinderTank"]))
    variables = {v.name: v for v in md.modelVariables}
    assert variables["P_b"].displayUnit == "kPa" and variables["z"].displayUnit == "mm"


@pytest.mark.parametrize("name", NAMES)
def test_terminals_validate_and_name_the_fmu_s_variables(fmus3, name):
    root = etree.fromstring(_member(fmus3[name], "terminalsAndIcons/terminalsAndIcons.xml"))
    schema = _schema("fmi3TerminalsAndIcons.xsd")
    assert schema.validate(root), schema.error_log
    variables = {v.name: v for v in read_model_description(str(fmus3[name])).modelVariables}
    terminals = root.findall("Terminals/Terminal")
    assert [t.get("name") for t in terminals] == [p.name for p in PORTS[name]]
    for terminal in terminals:
        members = terminal.findall("TerminalMemberVariable")
        assert len({m.get("memberName") for m in members}) == len(members) > 0
        for member in members:
            variable = variables[member.get("variableName")]
            assert variable.causality in ("input", "output"), variable.name
            flow = member.get("variableKind") != "signal"
            assert not flow or member.get("variableKind") in ("inflow", "outflow")


def _ports_of(fmu: str) -> dict[str, tuple]:
    """variable -> (port, member) of the FMU's ports."""
    return {m.variable: (p, m) for p in PORTS[fmu] for m in p.members}


@pytest.mark.parametrize("scenario", ["active", "conventional", "cnc_cycle"])
def test_the_ports_are_the_shipped_scenarios_wiring(scenario):
    """A connection between two ports joins the same member of ports of one kind (or a bus
    tapping another port's signal), a flow out of one side into the other; a plug port is
    connected whole."""
    data = tomllib.loads((ROOT / "scenarios" / f"{scenario}.toml").read_text())
    fmu_of = {name: table["fmu"] for name, table in data["instances"].items()}
    joined: dict[tuple[str, str], set[str]] = {}
    checked = 0
    for text in data["connections"]:
        source, target = (side.strip().split(".") for side in text.split("->"))
        ends = [_ports_of(fmu_of[i]).get(v) for i, v in (source, target)]
        if None in ends:
            continue
        (port_a, member_a), (port_b, member_b) = ends
        assert member_a.member == member_b.member, text
        assert {member_a.kind, member_b.kind} in ({"signal"}, {"inflow", "outflow"}), text
        if port_a.kind != port_b.kind:  # a bus taps signals of other ports (the sensors)
            assert "bus" in (port_a.matching, port_b.matching), text
            continue
        for (instance, _), port in ((source, port_a), (target, port_b)):
            joined.setdefault((instance, port.name), set()).update({member_a.member})
        checked += 1
    assert checked >= 2
    for (instance, port_name), members in joined.items():
        port = next(p for p in PORTS[fmu_of[instance]] if p.name == port_name)
        if port.matching == "plug":
            assert members == {m.member for m in port.members}, (instance, port_name)


def test_every_port_member_is_a_declared_connector():
    for name, ports in PORTS.items():
        declared = {v.name: v.causality for v in component(name).VARIABLES}
        for port in ports:
            for member in port.members:
                assert declared.get(member.variable) in ("input", "output"), (name, member)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulates_the_fmi3_fmu_as_the_fmi2_one_bit_for_bit(fmus, fmus3, name):
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    signal = np.zeros(len(inputs["time"]), dtype=[(k, float) for k in inputs])
    for key, values in inputs.items():
        signal[key] = values
    outputs = list(expected)[1:]
    stop, options = CASES[name][1], dict(CASES[name][0])
    results = [
        simulate_fmu(
            str(fmu),
            stop_time=stop,
            output_interval=1e-3,
            input=signal,
            start_values=options,
            output=outputs,
        )
        for fmu in (fmus3[name], fmus[name])
    ]
    fmi3, fmi2 = results
    np.testing.assert_array_equal(fmi3["time"], fmi2["time"])
    for key in outputs:
        assert_equals_reference(name, key, fmi3[key].astype(float), expected[key])
        np.testing.assert_array_equal(fmi3[key], fmi2[key], err_msg=key)


def _fmi3_scenario(tmp_path: Path, text: str, name: str = "active3.toml") -> Path:
    path = tmp_path / name
    path.write_text("fmi = 3\n" + text)
    return path


#: the controller's law set by name: an Enumeration under FMI 3.0 (fmi3SetInt64)
LAW = {"ctrl.law": "fsmc"}


@pytest.fixture(scope="module")
def active_runs(fmu_dir, fmus3, tmp_path_factory):
    """The active rig from our master, on the FMI 2.0 and on the FMI 3.0 FMUs."""
    scenario = _fmi3_scenario(tmp_path_factory.mktemp("active3"), ACTIVE.read_text())
    said: list[str] = []  # the build's lines: the FMI 3.0 files are up to date, none is built
    folder = fmus3["CylinderTank"].parent
    fmi3 = run_scenario(scenario, fmu_dir=folder, progress=said.append, plots=False, overrides=LAW)
    assert not [line for line in said if "build" in line] and not list(folder.glob("*[!3].fmu"))
    fmi2 = run_scenario(ACTIVE, fmu_dir=fmu_dir, build=False, plots=False, overrides=LAW)
    return fmi2, fmi3, scenario


def test_the_fmi3_active_rig_equals_the_fmi2_rig_bit_for_bit(active_runs):
    fmi2, fmi3, _ = active_runs
    assert {i.fmi_version for i in fmi3.scenario.instances.values()} == {"3.0"}
    assert {i.fmi_version for i in fmi2.scenario.instances.values()} == {"2.0"}
    law = fmi3.scenario.instances["ctrl"].variables["law"]  # named by its Enumeration's items
    assert law.choices == fmi2.scenario.instances["ctrl"].variables["law"].choices
    assert law.choices == ("fsmc", "smc", "pi") and law.type == "Integer"
    assert list(fmi3.columns) == list(fmi2.columns) and len(fmi3.t) == len(fmi2.t) > 2000
    for key, values in fmi2.columns.items():
        np.testing.assert_array_equal(fmi3.columns[key], values, err_msg=key)
    assert fmi3.parameters == fmi2.parameters and fmi3.metrics == fmi2.metrics


def test_an_ssp_export_of_fmi3_fmus_runs_bit_for_bit(active_runs, fmus3, tmp_path):
    _, fmi3, scenario = active_runs
    folder = fmus3["CylinderTank"].parent
    ssp = export_ssp(scenario, tmp_path / "rig3.ssp", fmu_dir=folder, build=False, overrides=LAW)
    with zipfile.ZipFile(ssp) as archive:
        assert "resources/CylinderTank-fmi3.fmu" in archive.namelist()
    again = run_scenario(ssp, fmu_dir=folder, build=False, plots=False)
    assert {i.fmi_version for i in again.scenario.instances.values()} == {"3.0"}
    for key, values in fmi3.columns.items():
        np.testing.assert_array_equal(again.columns[key], values, err_msg=key)


def test_the_build_is_byte_reproducible_and_up_to_date(fmus3, tmp_path):
    again = build(tmp_path, ["ServoValve"], fmi=3)["ServoValve"]
    assert again.read_bytes() == fmus3["ServoValve"].read_bytes()
    said = []
    fmu_build.ensure_built(fmus3["ServoValve"].parent, NAMES, log=said.append, fmi=3)
    assert said == []  # every FMI 3.0 file is its sources' build: nothing to rebuild


def test_fmi3_needs_the_native_runtime(tmp_path, capsys):
    argv = ["--out", str(tmp_path), "--fmi", "3", "--runtime", "pythonfmu", "ServoValve"]
    assert fmu_build.main(argv) == 2
    error = capsys.readouterr().err.strip()
    assert "--fmi 3 needs the native runtime" in error and len(error.splitlines()) == 1
    assert not list(tmp_path.glob("*.fmu"))


def test_the_scenario_s_fmi_key_is_checked(fmu_dir, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("fmi = 4\n" + ACTIVE.read_text())
    with pytest.raises(ScenarioError, match=r"key 'fmi' = 4 is invalid: expected 2 or 3"):
        load_scenario(bad, fmu_dir=fmu_dir)
    missing = _fmi3_scenario(tmp_path, ACTIVE.read_text())  # fmu_dir has FMI 2.0 FMUs only
    expected = "CylinderTank-fmi3.fmu is missing: build it with 'pncw-cosim build --fmi 3'"
    with pytest.raises(ScenarioError, match=re.escape(expected)):
        load_scenario(missing, fmu_dir=fmu_dir)


ECOS = """
import json, sys
from ecospy import EcosSimulation

sim = EcosSimulation(step_size=1e-3, ssp_path=sys.argv[1])
sim.init()
values = [sim.get_real("plant::P_b")]
for _ in range(int(sys.argv[2])):
    sim.step(1)
    values.append(sim.get_real("plant::P_b"))
sim.terminate()
print(json.dumps(values))
"""


def test_ecos_imports_the_fmi3_fmus_and_runs_them_as_our_jacobi_master(fmus3, tmp_path):
    try:
        import ecospy  # noqa: F401  (loads libecosc, which needs libtbb)
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecospy unavailable here: {exc}")
    jacobi = ACTIVE.read_text().replace('"gauss-seidel"', '"jacobi"', 1)
    scenario = _fmi3_scenario(tmp_path, jacobi, "jacobi3.toml")
    folder = fmus3["CylinderTank"].parent
    ssp = export_ssp(scenario, tmp_path / "jacobi3.ssp", fmu_dir=folder, build=False)
    ours = run_scenario(scenario, fmu_dir=folder, build=False, plots=False)["plant.P_b"]
    command = [sys.executable, "-c", ECOS, str(ssp), str(ours.size - 1)]
    done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    np.testing.assert_array_equal(np.array(json.loads(done.stdout.splitlines()[-1])), ours)


def test_libcosim_does_not_import_fmi3_fmus(active_runs, fmus3, tmp_path):
    """libcosim (libcosimpy 0.0.6) imports FMI 1.0 and 2.0 only, as docs/fmus.md says."""
    execution = pytest.importorskip("libcosimpy.CosimExecution")
    ssp = export_ssp(active_runs[2], tmp_path / "rig3.ssp", fmu_dir=fmus3["CylinderTank"].parent)
    with pytest.raises(AssertionError):
        execution.CosimExecution.from_ssp_file(str(ssp))
    assert "Unsupported FMI version" in execution.get_last_error_message()


@pytest.mark.filterwarnings("ignore:plant.M = 1e\\+308 kg:UserWarning")
def test_an_fmi3_step_refused_names_the_call_and_the_fmu_s_message(fmus3, tmp_path):
    scenario = _fmi3_scenario(tmp_path, ACTIVE.read_text())
    folder = fmus3["CylinderTank"].parent
    with pytest.raises(RunError) as refused:
        run_scenario(
            scenario, fmu_dir=folder, build=False, plots=False, overrides={"plant.M": 1e308}
        )
    assert refused.value.instance == "plant" and refused.value.time == 0.0
    assert refused.value.what == "fmi3DoStep returned fmi3Discard"
    assert any(
        "[Discard] CylinderTank 'plant': doStep from t = 0.0 s" in m for m in refused.value.messages
    )

"""The rig as an SSP 1.0 archive: schema-valid, run by our master as the scenario it came from,
run by libcosim, and foreign archives refused element by element where we do not follow."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmi_host import ROOT

from pncw_cosim.master import ScenarioError, export_ssp, load_scenario, run_scenario

ACTIVE = ROOT / "scenarios" / "active.toml"
OVERRIDES = {"motion.v_max": 0.3, "plant.A_t": 1.2e-5, "ctrl.law": 1}


@pytest.fixture(scope="module")
def archive(tmp_path_factory, fmu_dir):
    """The active scenario with overrides, exported by the command line."""
    out = tmp_path_factory.mktemp("ssp") / "rig.ssp"
    sets = [f"--set={key}={value}" for key, value in OVERRIDES.items()]
    command = [sys.executable, "-m", "pncw_cosim.cli", "export-ssp", str(ACTIVE)]
    command += ["--out", str(out), "--fmu-dir", str(fmu_dir), *sets]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return out


def test_the_archive_is_schema_valid_and_holds_the_scenario(archive, fmu_dir):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(archive), validate=True)  # the SSD and every bound .ssv
    scenario = load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=OVERRIDES)
    components = {c.name: c for c in ssd.system.elements}
    assert list(components) == list(scenario.instances)
    pairs = {
        (c.startElement, c.startConnector, c.endElement, c.endConnector)
        for c in ssd.system.connections
    }
    assert pairs == {(c.source, c.output, c.target, c.input) for c in scenario.connections}
    for name, inst in scenario.instances.items():
        bound = {
            p.name: p.value
            for binding in components[name].parameterBindings
            for values in binding.parameterValues
            for p in values.parameters
        }
        assert {k: float(v) for k, v in bound.items()} == {
            k: float(v) for k, v in inst.parameters.items()
        }
    names = zipfile.ZipFile(archive).namelist()
    assert "resources/CylinderTank.fmu" in names and "resources/plant.ssv" in names
    text = zipfile.ZipFile(archive).read("SystemStructure.ssd").decode()
    hints = re.findall(r'<osp:StepSizeHint value="([^"]+)"', text)
    assert hints == ["0.001"] * len(scenario.instances)  # other hosts: every FMU at 1 ms
    assert '<osp:FixedStepAlgorithm baseStepSize="0.001"' in text


def test_our_master_runs_the_archive_bit_for_bit_as_the_scenario(archive, fmu_dir):
    ours = run_scenario(archive)
    scenario = run_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=OVERRIDES)
    assert list(ours.columns) == list(scenario.columns)
    for key, values in scenario.columns.items():
        np.testing.assert_array_equal(ours[key], values, err_msg=key)
    assert ours.metrics == scenario.metrics
    assert ours.parameters == scenario.parameters  # the overrides travelled in the .ssv


def test_the_command_line_runs_the_archive(archive, tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "pncw_cosim.cli", "run", str(archive), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert (out / "results.csv").is_file() and "down: rise" in done.stdout


def test_libcosim_runs_the_archive_as_our_jacobi_master(tmp_path, fmu_dir):
    pytest.importorskip("libcosimpy.CosimExecution")
    from pncw_cosim.master.osp import run_libcosim

    jacobi = tmp_path / "active_jacobi.toml"
    jacobi.write_text(ACTIVE.read_text().replace('"gauss-seidel"', '"jacobi"', 1))
    ssp = export_ssp(jacobi, tmp_path / "jacobi.ssp", fmu_dir=fmu_dir)
    ours = run_scenario(jacobi, fmu_dir=fmu_dir)["plant.P_b"]
    _, theirs = run_libcosim(ssp, float(ours.size - 1) * 1e-3, "plant", "P_b")
    assert len(theirs) == len(ours) - 1
    assert np.max(np.abs(np.asarray(theirs) - ours[1:])) < 500.0  # the 0.5 kPa
    np.testing.assert_array_equal(theirs, ours[1:])  # and in fact bit for bit


def _rewrite(archive, tmp_path, edit, name="edited.ssp", member="SystemStructure.ssd"):
    """A copy of the archive with the text of one member (the SSD) edited."""
    target = tmp_path / name
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(target, "w") as out:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == member:
                data = edit(data.decode()).encode()
            out.writestr(info, data)
    return target


def test_a_parameter_in_another_unit_is_refused(archive, tmp_path):
    def edit(text):
        assert 'unit="m/s"' in text
        return text.replace('unit="m/s"', 'unit="km/h"')

    edited = _rewrite(archive, tmp_path, edit, member="resources/drive.ssv")
    with pytest.raises(ScenarioError, match=r"@unit' = 'km/h' is invalid: expected 'm/s'"):
        load_scenario(edited)


def _without_annotations(text: str) -> str:
    text = re.sub(r"<ssd:Annotations>.*?</ssd:Annotations>", "", text, flags=re.S)
    return text


def test_an_archive_without_our_annotation_runs_with_the_defaults(archive, tmp_path, fmu_dir):
    """Another tool's archive: no coupling, order, steps or record of ours, parameters bound
    inline on the System. It runs Gauss-Seidel at 1 ms in the Components' order."""

    def edit(text):
        text = _without_annotations(text)
        inline = (
            "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            '<ssv:ParameterSet version="1.0" name="system"><ssv:Parameters>'
            '<ssv:Parameter name="drive.v_max"><ssv:Real value="0.3"/></ssv:Parameter>'
            "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
            "</ssd:ParameterBindings>"
        )
        text = text.replace("<ssd:Elements>", inline + "<ssd:Elements>", 1)
        text = text.replace(
            "<ssd:SystemStructureDescription ",
            '<ssd:SystemStructureDescription xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" ',
            1,
        )
        return text

    foreign = _rewrite(archive, tmp_path, edit)
    scenario = load_scenario(foreign)
    assert scenario.coupling == "gauss-seidel" and scenario.base_step == 1e-3
    assert {inst.step for inst in scenario.instances.values()} == {1e-3}
    assert scenario.instances["drive"].parameters["v_max"] == 0.3
    assert len(scenario.record) == sum(
        v.causality == "output" for i in scenario.instances.values() for v in i.variables.values()
    )


REFUSED = [
    ("<ssd:Elements>", '<ssd:Elements><ssd:System name="sub"/>', "ssd:System"),
    ('type="application/x-fmu-sharedlibrary"', 'type="application/x-ssp-package"', "@type"),
    (
        'endConnector="u" />',
        'endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>',
        "ssc:LinearTransformation",
    ),
    ('startElement="plant" ', "", "ssd:Connection"),
    ('startTime="0.0"', 'startTime="1.0"', "@startTime"),
    ("<ssd:Units>", "<ssd:Enumerations/><ssd:Units>", "ssd:Enumerations"),
    ('source="resources/CylinderTank.fmu"', 'source="file:/tmp/x.fmu"', "@source"),
    ('source="resources/plant.ssv"', 'source="resources/missing.ssv"', "@source"),
]


@pytest.mark.parametrize("old,new,element", REFUSED, ids=[r[2] for r in REFUSED])
def test_what_we_do_not_follow_is_refused_naming_the_element(archive, tmp_path, old, new, element):
    def edit(text):
        assert old in text
        return text.replace(old, new, 1)

    edited = _rewrite(archive, tmp_path, edit)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(edited)
    message = str(caught.value)
    assert element in message and str(edited) in message and "\n" not in message


def test_a_file_that_is_not_an_archive_is_refused(tmp_path):
    bad = tmp_path / "rig.ssp"
    bad.write_text("not a zip")
    with pytest.raises(ScenarioError, match="not a readable SSP archive"):
        load_scenario(bad)


def test_a_scenario_s_trajectory_travels_inside_the_archive(tmp_path, fmu_dir):
    """The drilling cycle with its own trajectory file beside it: the archive embeds the file
    into the drive's FMU, runs without it, bit for bit as the scenario, and in libcosim."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from pncw_cosim.master.osp import run_libcosim

    cycle = ROOT / "scenarios" / "cnc_cycle.toml"
    own = tmp_path / "my_cycle.csv"
    own.write_bytes((ROOT / "scenarios" / "cnc_cycle.csv").read_bytes())
    scenario = tmp_path / "my_cycle.toml"
    text = cycle.read_text().replace('"cnc_cycle.csv"', '"my_cycle.csv"')
    scenario.write_text(text.replace('"gauss-seidel"', '"jacobi"', 1))
    ours = run_scenario(scenario, fmu_dir=fmu_dir)
    ssp = export_ssp(scenario, tmp_path / "cycle.ssp", fmu_dir=fmu_dir)
    own.unlink()
    with zipfile.ZipFile(ssp) as archive:
        assert (
            "resources/my_cycle.csv"
            in zipfile.ZipFile(archive.open("resources/drive.fmu")).namelist()
        )
        assert 'value="my_cycle.csv"' in archive.read("resources/drive.ssv").decode()
    again = run_scenario(ssp)
    for key, values in ours.columns.items():
        np.testing.assert_array_equal(again[key], values, err_msg=key)
    _, theirs = run_libcosim(ssp, float(ours.t[-1]), "plant", "P_b")
    np.testing.assert_array_equal(theirs, ours["plant.P_b"][1:])


ECOS = """
import json, sys
from ecospy import EcosSimulation

sim = EcosSimulation(step_size=1e-3, ssp_path=sys.argv[1])  # ecos's own fixed-step master
sim.init()
values = [sim.get_real("plant::P_b")]
for _ in range(int(sys.argv[2])):
    sim.step(1)
    values.append(sim.get_real("plant::P_b"))
sim.terminate()
print(json.dumps(values))
"""


def test_ecos_runs_the_archive_as_our_jacobi_master(tmp_path, fmu_dir):
    """ecos (ecospy), a third master, steps the archive with float time t += h."""
    try:
        import ecospy  # noqa: F401  (loads libecosc, which needs libtbb)
    except (ImportError, OSError) as exc:
        pytest.skip(f"ecospy unavailable here: {exc}")
    jacobi = tmp_path / "active_jacobi.toml"
    jacobi.write_text(ACTIVE.read_text().replace('"gauss-seidel"', '"jacobi"', 1))
    ssp = export_ssp(jacobi, tmp_path / "jacobi.ssp", fmu_dir=fmu_dir)
    ours = run_scenario(jacobi, fmu_dir=fmu_dir)["plant.P_b"]
    command = [sys.executable, "-c", ECOS, str(ssp), str(ours.size - 1)]
    done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    theirs = np.array(json.loads(done.stdout.splitlines()[-1]))
    np.testing.assert_array_equal(theirs, ours)

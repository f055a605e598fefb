"""The registry of the FMUs (pncw_cosim.components.FMUS) against the component modules, the
reference files in fmus/, the scenarios, the texts and the study cases' options."""

from __future__ import annotations

import re
import tomllib

import pytest
from fmi_host import NAMES, ROOT

from pncw_cosim.components import COMPONENTS, FMUS, REGISTRY, component, declared_options
from pncw_cosim.components.base import DEFAULT_STEP
from pncw_cosim.master import load_scenario
from pncw_cosim.studies.reference_results import CASES, read_csv
from pncw_cosim.sweep.cases import _options_by_fmu

PACKAGE = ROOT / "pncw_cosim"
NUMBER_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")


def test_the_names_are_unique_and_read_from_the_registry():
    assert len(set(NAMES)) == len(FMUS) == len(REGISTRY) == len(COMPONENTS)
    assert NAMES == tuple(fmu.name for fmu in FMUS) == tuple(CASES)


def test_every_component_module_is_registered():
    modules = {
        path.stem
        for path in (PACKAGE / "components").glob("*.py")
        if re.search(r"^MODEL = ", path.read_text(), re.M)
    }
    assert modules == {fmu.module for fmu in FMUS}


@pytest.mark.parametrize("entry", FMUS, ids=lambda fmu: fmu.name)
def test_an_entry_and_its_module_agree(entry):
    module = component(entry.name)
    assert module.__name__.rpartition(".")[2] == entry.module
    assert module.MODEL.__name__ == f"{entry.name}Model"
    variables = {v.name: v for v in module.VARIABLES}
    options = declared_options(entry.name)
    for name, value in entry.reference_options.items():
        assert name in options, f"{entry.name}: {name} is none of its options"
        assert variables[name].admits(value), f"{entry.name}.{name} = {value}"


@pytest.mark.parametrize("entry", FMUS, ids=lambda fmu: fmu.name)
def test_an_entry_has_its_reference_files(entry):
    folder = ROOT / "fmus" / entry.name
    readme = (folder / "README.md").read_text()
    assert readme.startswith(f"# {entry.name}\n")
    inputs, outputs = read_csv(folder / "in.csv"), read_csv(folder / "out.csv")
    assert inputs["time"][-1] == pytest.approx(entry.reference_stop_s, abs=DEFAULT_STEP / 2)
    assert list(outputs["time"]) == list(inputs["time"])


def test_no_reference_folder_without_an_entry():
    folders = {p.name for p in (ROOT / "fmus").iterdir() if p.is_dir() and p.name[0] != "."}
    assert folders == set(NAMES)


def test_the_scenarios_use_registered_fmus():
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        instances = tomllib.loads(path.read_text()).get("instances", {})
        for name, table in instances.items():
            assert table["fmu"] in REGISTRY, f"{path.name}: instance {name}"


def _texts():
    for pattern in ("*.md", "docs/*.md", "*.py", "pncw_cosim/**/*.py", "tests/*.py"):
        yield from sorted(ROOT.glob(pattern))
    yield from sorted((ROOT / "benchmarks").glob("*.py"))


def test_the_texts_count_the_fmus_as_the_registry_does():
    count = NUMBER_WORDS[len(FMUS)]
    words = "|".join(NUMBER_WORDS[2:])
    phrase = re.compile(rf"\b({words})\b((?: [\w.'-]+){{0,3}}) FMUs\b", re.I)
    wrong = [
        f"{path.relative_to(ROOT)}: {m.group(0)}"
        for path in _texts()
        for m in phrase.finditer(" ".join(path.read_text().split()))
        if m.group(1).lower() != count
    ]
    assert not wrong, wrong


def test_a_study_case_takes_each_option_from_its_own_instance(fmu_dir):
    # a bare name merged over instances let the last one win; the defaults are the
    # components' own
    scenario = load_scenario(
        ROOT / "scenarios" / "active.toml", fmu_dir=fmu_dir, overrides={"ctrl.law": 1}
    )
    options = _options_by_fmu(scenario)
    assert options["FuzzySMC"]["law"] == 1
    for name in ("CylinderTank", "ServoValve", "LinearMotor"):
        expected = declared_options(name)
        instance = next(i for i in scenario.instances.values() if i.fmu == name)
        expected.update(instance.parameters)
        assert options[name] == expected
    assert "law" not in options["ServoValve"] and "spool_dynamics" not in options["FuzzySMC"]

"""The calibration reruns to the stored values; the documents generated from code are current."""

import importlib.util
from pathlib import Path

import pytest

from pncw_cosim.params import PARAMETERS_BY_NAME, default_parameters
from pncw_cosim.studies.calibration import CALIBRATED, fit

ROOT = Path(__file__).resolve().parents[1]


def load_script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_calibration_reruns_to_the_stored_values_from_a_perturbed_start():
    stored = default_parameters()
    start = stored.replace(A_t=stored.A_t * 1.2, V_b0=stored.V_b0 * 0.7)
    values = fit(start, log=lambda _: None)
    for name in CALIBRATED:
        assert values[name] == pytest.approx(stored[name], rel=1e-3), name


def test_model_doc_carries_the_stored_calibration():
    doc = (ROOT / "docs" / "model.md").read_text()
    p = default_parameters()
    for name in CALIBRATED:
        unit = PARAMETERS_BY_NAME[name].unit
        assert f"| `{name}` | {p[name]:.5g} | {unit} |" in doc, name


def test_parameters_doc_is_generated_from_the_parameter_set():
    doc = (ROOT / "docs" / "parameters.md").read_text()
    assert doc == load_script("generate_docs").parameters_doc(), (
        "docs/parameters.md is stale: run python scripts/generate_docs.py"
    )


def test_controller_doc_prints_the_rule_table_of_the_code():
    from pncw_cosim.physics.fuzzy import rule_table_markdown
    from pncw_cosim.report.docgen import section

    doc = (ROOT / "docs" / "controller.md").read_text()
    assert section(doc, "rules") == rule_table_markdown()


def test_controller_doc_carries_the_stored_baseline_gains():
    from pncw_cosim.report.docgen import section

    doc = (ROOT / "docs" / "controller.md").read_text()
    script = load_script("controller_report")
    assert section(doc, "gains") == script.gains_section(default_parameters())

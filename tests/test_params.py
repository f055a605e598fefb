"""The parameter set: provenance, paper values and refusal of invalid values."""

import json
import math
import re

import pytest

from pncw_cosim.params import (
    CALIBRATION_FILE,
    PARAMETERS,
    PROVENANCES,
    ParameterError,
    ParameterSet,
    default_parameters,
)

P = default_parameters()


def test_every_parameter_is_documented():
    for p in PARAMETERS:
        assert p.provenance in PROVENANCES, p.name
        assert p.unit and p.description and p.source, p.name
        assert p.admits(p.value), p.name


def test_provenance_strings_stand_alone():
    # a source names where a value comes from; an assumption says why it is assumed
    for p in PARAMETERS:
        assert not re.match(rf"({'|'.join(PROVENANCES)})\s*[:(]", p.source), (p.name, p.source)
        assert "issue" not in p.source and "equations.md" not in p.source, p.name
        if p.provenance == "assumed":
            assert p.source.startswith("because "), (p.name, p.source)


def test_names_are_unique():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names))


def test_no_parameter_hides_a_method_of_the_set():
    # the values are instance attributes: a parameter named "replace" would shadow replace()
    assert not {p.name for p in PARAMETERS} & set(dir(ParameterSet))
    assert P["M"] == P.M and P.replace(M=90.0).M == 90.0


@pytest.mark.parametrize(
    "name,value",
    [
        ("M", 95.0),
        ("D_bore", 0.08),
        ("d_rod", 0.03),
        ("L", 0.2),
        ("V_t", 0.08),
        ("P_s", 600e3),
        ("P_d", 320e3),
        ("f_s", 100.0),
        ("G_e", 4e-5),
        ("G_v", 1.5e-5),
        ("G_u", 0.7),
        ("f_v", 90.0),
    ],
)
def test_paper_values(name, value):
    assert P[name] == value
    assert next(p for p in PARAMETERS if p.name == name).provenance == "paper"


def test_calibrated_values_come_from_the_calibration_file():
    stored = json.loads(CALIBRATION_FILE.read_text())["values"]
    for p in PARAMETERS:
        if p.provenance == "calibrated":
            assert P[p.name] == stored[p.name]["value"]
            assert stored[p.name]["unit"] == p.unit


INVALID = [
    ("V_t", 0.0, "m3"),
    ("V_t", -0.08, "m3"),
    ("V_b0", 0.0, "m3"),
    ("A_t", -1e-5, "m2"),
    ("A_t", 0.0, "m2"),
    ("k_v", 0.0, "m2/V"),
    ("D_bore", 0.0, "m"),
    ("d_rod", 0.08, "m"),  # rod = bore
    ("d_rod", 0.1, "m"),  # rod > bore
    ("P_s", 300e3, "Pa"),  # supply below set-point
    ("P_d", 90e3, "Pa"),  # set-point below ambient
    ("P_t", 100e3, "Pa"),  # tank preset below ambient
    ("M", math.nan, "kg"),
    ("T", math.inf, "K"),
    ("M", -95.0, "kg"),
    ("z_top", 0.25, "m"),  # beyond the stroke
    ("F_fm1", 30.0, "N"),  # static below Coulomb
    ("v_c2", 0.01, "m/s"),
    ("r_lam", 1.0, "1"),
]


@pytest.mark.parametrize("name,value,unit", INVALID)
def test_invalid_value_is_refused_with_a_message_naming_it(name, value, unit):
    with pytest.raises(ParameterError) as info:
        P.replace(**{name: value})
    message = str(info.value)
    assert f"'{name}'" in message
    assert repr(value) in message and unit in message
    assert "expected" in message
    assert info.value.name == name


def test_unknown_and_non_numeric_parameters_are_refused():
    with pytest.raises(ParameterError, match="'Mass'"):
        P.replace(Mass=1.0)
    with pytest.raises(ParameterError, match=r"'M'.*real number"):
        P.replace(M="95")


def test_parameter_set_is_immutable():
    with pytest.raises(AttributeError):
        P.M = 1.0
    assert P.replace(M=100.0).M == 100.0 and P.M == 95.0

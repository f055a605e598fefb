"""The fuzzy inference against scikit-fuzzy, and the rule table's properties."""

import itertools

import numpy as np
import pytest

from pncw_cosim.physics.fuzzy import (
    CENTRES,
    LABELS,
    RULES,
    FuzzyInference,
    input_memberships,
    polygon_centroid,
)

INDEX = {label: i - 3 for i, label in enumerate(LABELS)}


def test_rule_table_is_non_increasing_along_both_inputs():
    table = np.array([[INDEX[out] for out in row] for row in RULES])
    assert np.all(np.diff(table, axis=0) <= 0)
    assert np.all(np.diff(table, axis=1) <= 0)


def test_rule_table_is_odd_symmetric_and_zero_at_the_centre():
    for i, j in itertools.product(range(7), repeat=2):
        assert INDEX[RULES[i][j]] == -INDEX[RULES[6 - i][6 - j]]
    assert RULES[3][3] == "ZE"


def test_rule_table_obeys_the_reaching_condition():
    # u_fuzzy opposes S wherever S and dS/dt agree in sign (eq. 18)
    for i, j in itertools.product(range(7), repeat=2):
        s, ds = i - 3, j - 3
        if s * ds >= 0 and (s or ds):
            assert INDEX[RULES[i][j]] * np.sign(s + ds) < 0


def test_memberships_partition_unity_and_saturate_outside():
    for x in np.linspace(-1.5, 1.5, 61):
        mu = input_memberships(x)
        assert sum(mu) == pytest.approx(1.0, abs=1e-12)
        assert np.count_nonzero(mu) <= 2
    assert input_memberships(-3.0)[0] == 1.0 and input_memberships(3.0)[-1] == 1.0


def test_polygon_centroid_of_a_symmetric_triangle():
    y = np.linspace(-1, 1, 201)
    mu = np.maximum(0, 1 - np.abs(y - 0.3) / 0.2)
    assert polygon_centroid(y, mu) == pytest.approx(0.3, abs=1e-12)


def test_zero_inputs_give_zero_output_and_the_output_is_odd():
    f = FuzzyInference()
    assert f(0.0, 0.0) == pytest.approx(0.0, abs=1e-15)
    for e, de in [(0.2, -0.7), (0.9, 0.1), (-0.4, -0.45)]:
        assert f(-e, -de) == pytest.approx(-f(e, de), abs=1e-12)


def skfuzzy_system(output_points: int):
    skfuzzy = pytest.importorskip("skfuzzy")
    from skfuzzy import control as ctrl

    universe_in = np.linspace(-1, 1, 601)
    universe_out = np.linspace(-1, 1, output_points)
    e = ctrl.Antecedent(universe_in, "e")
    de = ctrl.Antecedent(universe_in, "de")
    u = ctrl.Consequent(universe_out, "u", defuzzify_method="centroid")
    width = CENTRES[1] - CENTRES[0]
    for label, c in zip(LABELS, CENTRES, strict=True):
        abc = [c - width, c, c + width]
        e[label] = skfuzzy.trimf(universe_in, abc)
        de[label] = skfuzzy.trimf(universe_in, abc)
        u[label] = skfuzzy.trimf(universe_out, abc)
    rules = [
        ctrl.Rule(e[LABELS[i]] & de[LABELS[j]], u[RULES[i][j]])
        for i, j in itertools.product(range(7), repeat=2)
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def _skfuzzy_outputs(output_points: int, e, de):
    reference = skfuzzy_system(output_points)
    reference.input["e"] = e
    reference.input["de"] = de
    reference.compute()
    return reference.output["u"]


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_inference_agrees_with_scikit_fuzzy_on_a_21_by_21_grid():
    # inputs on a 0.1 grid put every bend of the aggregated set on scikit-fuzzy's 301-point
    # output universe: its sampled centroid is then exact too
    e, de = (grid.ravel() for grid in np.meshgrid(np.linspace(-1, 1, 21), np.linspace(-1, 1, 21)))
    ours = FuzzyInference()
    mine = np.array([ours(a, b) for a, b in zip(e, de, strict=True)])
    assert np.max(np.abs(_skfuzzy_outputs(301, e, de) - mine)) < 1e-12
    assert np.ptp(mine) > 1.0  # the grid spans the output range


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_exact_centroid_is_the_limit_of_scikit_fuzzys_sampled_one():
    # off-grid inputs bend the aggregated set between samples: scikit-fuzzy's centroid on a
    # universe of step h is then off by O(h^2); ours has no grid
    e, de = np.random.default_rng(7).uniform(-1.2, 1.2, size=(2, 60))
    ours = FuzzyInference()
    mine = np.array([ours(a, b) for a, b in zip(e, de, strict=True)])
    for points in (301, 30001):
        h = 2.0 / (points - 1)
        assert np.max(np.abs(_skfuzzy_outputs(points, e, de) - mine)) < h**2

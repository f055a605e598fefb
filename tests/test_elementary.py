"""physics.elementary: accurate against decimal, exact at special values, no platform libm.

The reference is ``decimal`` at 40 digits (its exp and ln are correctly rounded at the
context's precision), so an error below 1e-30 relative is the functions' own.
"""

from __future__ import annotations

import ast
import importlib.util
import math
import random
from decimal import Decimal, localcontext
from pathlib import Path

import pytest

from pncw_cosim.physics import elementary

ROOT = Path(__file__).resolve().parents[1]
PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
N = 2500  # arguments per range


def ulps(got: float, exact: Decimal) -> float:
    """|got - exact| in units of the spacing of doubles at exact (subnormal spacing below)."""
    _, e = math.frexp(abs(float(exact)))
    spacing = math.ldexp(1.0, max(e - 53, -1074))
    return float(abs(Decimal(got) - exact) / Decimal(spacing))


def worst(function, reference, arguments) -> float:
    with localcontext() as ctx:
        ctx.prec = 40
        return max(ulps(function(*a), reference(*(Decimal(v) for v in a))) for a in arguments)


def decimal_cos(t: Decimal) -> Decimal:
    t %= 2 * PI
    total = term = Decimal(1)
    n = 0
    while abs(term) > Decimal("1e-45"):
        n += 2
        term = -term * t * t / (n * (n - 1))
        total += term
    return total


def uniform(low: float, high: float, seed: int, n: int = N) -> list[tuple[float]]:
    rng = random.Random(seed)
    return [(rng.uniform(low, high),) for _ in range(n)]


def test_the_tables_are_the_generator_s():
    spec = importlib.util.spec_from_file_location("tables", ROOT / "scripts/elementary_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, value in module.tables().items():
        assert getattr(elementary, name) == value, name


@pytest.mark.parametrize(
    ("low", "high", "bound"),
    [(-1.0, 1.0, 0.51), (-50.0, 50.0, 0.51), (-708.0, 709.78, 0.51), (-745.1, -708.4, 1.0)],
)
def test_exp_is_within_its_bound(low, high, bound):
    """Half an ulp and a little for normal results; below 2**-1022 one rounding more."""
    assert worst(elementary.exp, Decimal.exp, uniform(low, high, 1)) <= bound


@pytest.mark.parametrize(
    ("low", "high"), [(-1e-6, 1e-6), (-0.07, 0.07), (-1.0, 1.0), (-38.0, 709.0)]
)
def test_expm1_is_within_0_6_ulp(low, high):
    assert worst(elementary.expm1, lambda x: x.exp() - 1, uniform(low, high, 2)) <= 0.6


def test_log_is_within_0_51_ulp():
    rng = random.Random(3)
    near_one = uniform(1 - 1e-6, 1 + 1e-6, 3) + uniform(0.97, 1.03, 4)
    wide = [(math.exp(rng.uniform(-744.0, 709.0)),) for _ in range(N)]
    subnormal = [(rng.uniform(5e-324, 2.2e-308),) for _ in range(200)]
    arguments = uniform(0.5, 1.0, 5) + near_one + wide + subnormal
    assert worst(elementary.log, Decimal.ln, arguments) <= 0.51


def orifice_exponents(seed: int) -> list[tuple[float, float]]:
    """(r, y): the orifice's ratios and exponents 2/k, (k+1)/k, k/(k-1), (k+1)/(k-1)."""
    rng = random.Random(seed)
    cases = []
    for _ in range(N):
        k = rng.uniform(1.1, 1.67)
        y = rng.choice([2.0 / k, (k + 1.0) / k, k / (k - 1.0), (k + 1.0) / (k - 1.0)])
        cases.append((rng.uniform(0.25, 1.0), y))
    return cases


def test_pow_is_within_0_52_ulp():
    rng = random.Random(6)
    general = [(math.exp(rng.uniform(-5, 5)), rng.uniform(-10, 10)) for _ in range(N)]
    arguments = orifice_exponents(7) + general
    assert worst(elementary.pow, lambda x, y: (y * x.ln()).exp(), arguments) <= 0.52


def test_pow_difference_is_within_3_ulp_of_the_difference_up_to_r_lam():
    """x**a - x**b as the orifice needs it: the difference, not the terms (r**a - r**b
    from two correctly rounded powers loses 10**3 ulp of it at r = 0.999)."""
    rng = random.Random(8)
    arguments = []
    for _ in range(N):
        k = rng.uniform(1.1, 1.67)
        arguments.append((rng.uniform(0.25, 0.999), 2.0 / k, (k + 1.0) / k))

    def exact(x, a, b):
        return (a * x.ln()).exp() - (b * x.ln()).exp()

    assert worst(elementary.pow_difference, exact, arguments) <= 3.0


def test_cos_turns_is_within_1_ulp():
    arguments = uniform(0.0, 1.0, 9, 2 * N) + uniform(-3.0, 3.0, 10)
    assert worst(elementary.cos_turns, lambda u: decimal_cos(2 * PI * u), arguments) <= 1.0


def test_special_values():
    e = elementary
    inf, nan = math.inf, math.nan
    assert (e.exp(0.0), e.exp(-inf), e.exp(inf), e.exp(-746.5)) == (1.0, 0.0, inf, 0.0)
    assert e.exp(709.782712893384) == math.exp(709.782712893384)  # the largest finite
    assert e.exp(-745.0) == 5e-324  # the smallest subnormal
    assert (e.expm1(0.0), math.copysign(1.0, e.expm1(-0.0))) == (0.0, -1.0)
    assert (e.expm1(-40.0), e.expm1(-inf), e.expm1(inf), e.expm1(1e-300)) == (
        -1.0,
        -1.0,
        inf,
        1e-300,
    )
    assert (e.log(1.0), e.log(inf), e.log(2.0)) == (0.0, inf, 0.6931471805599453)
    assert e.log(5e-324) == -744.4400719213812
    assert (e.pow(0.3, 0.0), e.pow(1.0, 7.5), e.pow(4.0, 0.5)) == (1.0, 1.0, 2.0)
    assert (e.pow(1e-300, 2.0), e.pow(1e300, -2.0)) == (0.0, 0.0)
    assert e.pow_difference(1.0, 1.4, 1.7) == 0.0
    assert (e.cos_turns(0.0), e.cos_turns(0.5), e.cos_turns(-1.0)) == (1.0, -1.0, 1.0)
    assert (e.cos_turns(0.25), e.cos_turns(0.75)) == (0.0, 0.0)
    for function in (e.exp, e.expm1, e.log, e.cos_turns):
        assert math.isnan(function(nan))
    assert math.isnan(e.pow(nan, 2.0)) and math.isnan(e.pow_difference(nan, 1.0, 2.0))


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: elementary.exp(710.0), OverflowError, "exp of 710.0 overflows"),
        (lambda: elementary.expm1(1e4), OverflowError, "exp of 10000.0 overflows"),
        (lambda: elementary.pow(10.0, 400.0), OverflowError, "overflows"),
        (lambda: elementary.log(0.0), ValueError, "log of 0.0: expected a positive number"),
        (lambda: elementary.log(-2.0), ValueError, "log of -2.0"),
        (lambda: elementary.pow(0.0, 2.0), ValueError, "pow of 0.0: expected a positive"),
        (lambda: elementary.pow(-1.0, 2.0), ValueError, "pow of -1.0"),
        (
            lambda: elementary.pow(math.inf, 2.0),
            ValueError,
            "pow of inf: expected a positive, finite",
        ),
        (lambda: elementary.cos_turns(2.0**49), ValueError, "expected |u| < 2**48"),
    ],
)
def test_refusals_say_what_and_why(call, error, message):
    with pytest.raises(error, match=message.replace("|", r"\|").replace("*", r"\*")):
        call()


def results(module) -> list[float]:
    """A few thousand results of every function, from one copy of the module."""
    rng = random.Random(11)
    values = []
    for _ in range(2000):
        x = rng.uniform(-50.0, 50.0)
        r = rng.uniform(0.3, 1.0)
        values += [module.exp(x), module.expm1(x / 50.0), module.log(x * x)]
        values += [module.log(r), module.pow(r, 1.4285714285714286), module.cos_turns(r)]
        values.append(module.pow_difference(r, 1.4285714285714286, 1.7142857142857142))
    return values


def test_no_library_transcendental_is_called(monkeypatch):
    """A fresh copy of the module, run with math's transcendentals made to raise, gives the
    same results: it calls none of them (float ** is checked by the next test)."""
    expected = results(elementary)

    def refuse(*_):
        raise AssertionError("a platform libm function was called")

    for name in TRANSCENDENTAL:  # below: every math function that calls the C library
        monkeypatch.setattr(math, name, refuse)
    spec = importlib.util.find_spec("pncw_cosim.physics.elementary")
    fresh = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fresh)
    assert results(fresh) == expected


# math's exact functions, CPython's own (not the C library's) and the constants
# fmt: off
EXACT = {
    "sqrt", "floor", "ceil", "trunc", "fabs", "copysign", "frexp", "ldexp", "modf", "fmod",
    "remainder", "nextafter", "ulp", "isfinite", "isinf", "isnan", "isclose", "fsum", "isqrt",
    "hypot", "dist", "prod", "sumprod", "gcd", "lcm", "comb", "perm", "factorial",
    "pi", "e", "tau", "inf", "nan",
}
# fmt: on
TRANSCENDENTAL = {name for name in dir(math) if not name.startswith("_")} - EXACT


@pytest.mark.parametrize("folder", ["physics", "components"])
def test_the_physics_and_the_components_use_no_platform_libm(folder):
    """No math function that calls the C library (elementary's instead) and no ** but between
    integer literals (exact integer arithmetic): exp, log, pow differ between C libraries."""
    for path in sorted((ROOT / "pncw_cosim" / folder).glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            where = f"{path.name}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                assert not (node.value.id == "math" and node.attr in TRANSCENDENTAL), where
            if isinstance(node, ast.ImportFrom) and node.module == "math":
                assert not {a.name for a in node.names} & TRANSCENDENTAL, where
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
                operands = (node.left, node.right)
                assert all(
                    isinstance(o, ast.Constant) and type(o.value) is int for o in operands
                ), where
        if "pow(" in path.read_text() and path.name != "elementary.py":  # not the builtin's
            assert "from .elementary import" in path.read_text() and "pow" in imported(path), path


def imported(path: Path) -> set[str]:
    """The names a module imports from .elementary."""
    return {
        a.name
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.ImportFrom) and node.module == "elementary"
        for a in node.names
    }

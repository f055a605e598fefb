"""Study files: a scenario, the axes of a design study over its parameters, and its chart.

A study is a TOML file (``scenarios/studies/*.toml``)::

    description = "..."
    scenario = "conventional"       # a scenario's name or a path relative to this file
    engine = "cosim"                # or "reference": the monolithic scipy model (a cross-check)
    keep_traces = false             # true: every case's results.csv kept in traces/
    samples = 200                   # random axes: the number of draws (all axes drawn jointly)
    seed = 1                        # random axes: the generator's seed

    [overrides]                     # applied to every case
    "plant.tank_model" = 1

    [[axes]]                        # a grid axis: values, or start/stop/count
    name = "V_t"                    # its column in the results (and on the chart)
    unit = "m3"
    sets = ["plant.V_t"]            # the scenario overrides it sets (instance.parameter)
    start = 0.005
    stop = 0.2
    count = 8
    spacing = "log"                 # or "linear" (default)
    as = "value"                    # or "diameter": sets the area pi d^2/4; "factor":
                                    # multiplies the scenario's value of each parameter

    [[axes]]                        # a random axis
    name = "P_s"
    sets = ["valve.P_s", "ctrl.P_s"]
    distribution = "uniform"        # low, high | "normal": mean, std | "lognormal": mean, std
                                    # of the logarithm | "seed": a whole number per case

Grid axes make the cartesian product of their values; random axes add ``samples`` joint
draws to each grid point. Cases are numbered in that order and draws are reproducible from
the seed. Every axis is checked against the scenario (the parameter exists in exactly that
instance, each value inside its declared range) before any case runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

from ..master.experiment import check_times, stop_time_of
from ..master.scenario import (
    MOTION_KEYS,
    ScenarioError,
    available_names,
    load_scenario,
    not_found,
    read_text_file,
    read_toml,
    resolve_scenario,
)
from ..master.schema import Field, check, did_you_mean, is_number, number, table, text
from ..shipped import shipped_scenarios

ENGINES = ("cosim", "reference")
SPACINGS = ("linear", "log")
MEANINGS = ("value", "diameter", "factor")
DISTRIBUTIONS = ("uniform", "normal", "lognormal", "seed")
CHARTS = ("contour", "histogram", "maps")
MAX_CASES = 1_000_000


@dataclass(frozen=True)
class Axis:
    name: str
    sets: tuple[str, ...]
    unit: str = "1"
    meaning: str = "value"  # value, diameter, factor
    values: tuple[float, ...] = ()  # grid axes
    distribution: str | None = None  # random axes
    bounds: tuple[float, float] = (0.0, 1.0)  # (low, high) or (mean, std)

    @property
    def random(self) -> bool:
        return self.distribution is not None


@dataclass(frozen=True)
class Case:
    """One run of the study: its number, its axis values and the overrides they make."""

    index: int
    values: dict[str, float]
    overrides: dict[str, float]


@dataclass
class Study:
    path: Path
    description: str
    scenario: Path
    engine: str
    keep_traces: bool
    axes: list[Axis]
    overrides: dict[str, float | str]
    samples: int
    seed: int
    chart: dict = field(default_factory=dict)
    cases: list[Case] = field(default_factory=list)
    fmus: dict[str, Path] = field(default_factory=dict)  # the scenario's FMU files by name

    @cached_property
    def scenario_text(self) -> str:
        """The scenario file's text (what the workers get, and part of every case's key)."""
        return read_text_file(self.scenario)

    def case_key(self, case: Case, fmu_hash: str) -> str:
        """The case's identity: its overrides, the scenario, the engine and the FMUs."""
        text = json.dumps(
            [self.scenario_text, self.engine, case.overrides, fmu_hash], sort_keys=True
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _axis_schema() -> Field:
    return table(
        "an axis table: name, sets and values, start/stop/count or a distribution",
        keys={
            "name": Field("string", "the axis's column name", lambda v: bool(v), required=True),
            "unit": text("a unit"),
            "sets": Field(
                "list",
                "a list of 'instance.parameter'",
                lambda v: len(v) > 0,
                item=text("'instance.parameter'"),
                required=True,
            ),
            "as": text(f"one of {MEANINGS}", MEANINGS),
            "values": Field(
                "list", "a list of numbers", lambda v: len(v) > 0, item=number("a number")
            ),
            "start": number("a number"),
            "stop": number("a number"),
            "count": number("a whole count in [1, 10000]", 1, 10_000),
            "spacing": text(f"one of {SPACINGS}", SPACINGS),
            "distribution": text(f"one of {DISTRIBUTIONS}", DISTRIBUTIONS),
            "low": number("a number"),
            "high": number("a number"),
            "mean": number("a number"),
            "std": number("a number >= 0", 0.0),
        },
    )


SCHEMA = table(
    "a study table",
    keys={
        "description": Field("string", "a text"),
        "scenario": Field("string", "a scenario name or path", lambda v: bool(v), required=True),
        "engine": text(f"one of {ENGINES}", ENGINES),
        "keep_traces": Field("boolean", "true or false"),
        "samples": number("a whole count in [1, 1000000]", 1, MAX_CASES),
        "seed": number("a whole number >= 0", 0),
        "overrides": table(
            "a table of 'instance.parameter' = value",
            item=Field("value", "a number, or a text (a String parameter, an option's name)"),
        ),
        "axes": Field(
            "list", "a list of [[axes]] tables", lambda v: len(v) > 0, _axis_schema(), required=True
        ),
        "chart": table(
            f"a chart table: kind = one of {CHARTS} and its axes",
            keys={
                "kind": text(f"one of {CHARTS}", CHARTS),
                "x": text("an axis name"),
                "y": text("an axis name"),
                "metric": text("a metric name"),
                "metrics": Field("list", "a list of metric names", item=text("a metric name")),
                "level": number("a level in the metric's unit"),
            },
        ),
    },
)


def load_study(path, *, fmu_dir=None) -> Study:
    """Read and check a study file and its scenario; the cases, each value checked against
    the scenario's FMUs. ScenarioError (naming the file and the key) before anything runs."""
    path = resolve_study(path)
    if not path.exists():
        raise not_found(path, "study", "studies")
    data = read_toml(path)  # a regular file of bounded size and nesting

    def fail(key, value, expected) -> ScenarioError:
        return ScenarioError(path, key, value, expected)

    check(data, SCHEMA, fail)
    given = data["scenario"]
    scenario = scenario_path(path, given)
    if not Path(scenario).is_file():
        names = available_names()
        hint = did_you_mean(Path(given).stem, names)
        expected = f"a scenario file beside the study, or one of {names}{hint}"
        raise fail("scenario", given, expected)
    axes = [_axis(fail, i, table) for i, table in enumerate(data["axes"])]
    names = [a.name for a in axes]
    for i, name in enumerate(names):
        if names.index(name) != i:
            raise fail(f"axes[{i}].name", name, "a name no other axis has")
    study = Study(
        path,
        data.get("description", ""),
        Path(scenario),
        data.get("engine", "cosim"),
        data.get("keep_traces", False),
        axes,
        dict(data.get("overrides", {})),
        int(data.get("samples", 1)),
        int(data.get("seed", 0)),
        data.get("chart", {}),
    )
    study.cases, study.fmus = _checked_cases(study, fail, fmu_dir)
    _check_chart(study, fail)
    return study


def resolve_study(path) -> Path:
    """A study file: a path, or a name ("active_robustness") looked up in ./scenarios/studies,
    then among the shipped studies."""
    given = Path(path)
    if given.exists() or len(given.parts) > 1:
        return given
    file_name = given.name if given.suffix == ".toml" else f"{given.name}.toml"
    shipped = shipped_scenarios()
    for folder in (Path("scenarios"), shipped):
        if folder is not None and (folder / "studies" / file_name).is_file():
            return folder / "studies" / file_name
    return given


def scenario_path(path: Path, given: str) -> Path:
    """The scenario a study names: a file beside the study, else a scenario name or path."""
    beside = Path(path).parent / given
    return beside if beside.is_file() else resolve_scenario(given)


def _axis(fail, index: int, data: dict) -> Axis:
    key = f"axes[{index}]"
    axis = Axis(data["name"], tuple(data["sets"]), data.get("unit", "1"), data.get("as", "value"))
    if "distribution" in data:
        kind = data["distribution"]
        pair = ("mean", "std") if kind in ("normal", "lognormal") else ("low", "high")
        if kind != "seed" and not all(k in data for k in pair):
            raise fail(key, data, f"{pair[0]} and {pair[1]} for a {kind} axis")
        bounds = (data.get(pair[0], 0.0), data.get(pair[1], 0.0))
        if kind == "uniform" and not bounds[0] < bounds[1]:
            raise fail(f"{key}.high", bounds[1], f"a value above low = {bounds[0]}")
        return replace(axis, distribution=kind, bounds=bounds)
    if "values" in data:
        return replace(axis, values=tuple(float(v) for v in data["values"]))
    if not all(k in data for k in ("start", "stop", "count")):
        raise fail(key, data, "values, start/stop/count, or a distribution")
    start, stop, count = data["start"], data["stop"], data["count"]
    if count != int(count):
        raise fail(f"{key}.count", count, "a whole count")
    spacing = data.get("spacing", "linear")
    if spacing == "log" and not (start > 0 and stop > 0):
        raise fail(f"{key}.start", start, "positive start and stop for a log spacing")
    return replace(axis, values=_spaced(start, stop, int(count), spacing))


def _spaced(start: float, stop: float, count: int, spacing: str) -> tuple[float, ...]:
    if count == 1:
        return (float(start),)
    if spacing == "log":
        a, b = math.log(start), math.log(stop)
        return tuple(math.exp(a + (b - a) * i / (count - 1)) for i in range(count))
    return tuple(start + (stop - start) * i / (count - 1) for i in range(count))


def _draw(axis: Axis, rng: random.Random) -> float:
    a, b = axis.bounds
    if axis.distribution == "uniform":
        return rng.uniform(a, b)
    if axis.distribution == "normal":
        return rng.gauss(a, b)
    if axis.distribution == "lognormal":
        return rng.lognormvariate(a, b)
    return float(rng.randrange(2**31 - 1))  # a seed


def _cases(study: Study, base: dict[str, float]) -> list[Case]:
    """Grid points x joint random draws, numbered; base: the scenario's value of every
    parameter a factor axis multiplies."""
    grid = [a for a in study.axes if not a.random]
    random_axes = [a for a in study.axes if a.random]
    points = list(itertools.product(*(a.values for a in grid))) if grid else [()]
    draws = study.samples if random_axes else 1
    if len(points) * draws > MAX_CASES:
        raise ScenarioError(study.path, "axes", len(points) * draws, f"at most {MAX_CASES} cases")
    rng = random.Random(study.seed)
    cases = []
    for point in points:
        for _ in range(draws):
            values = dict(zip((a.name for a in grid), point, strict=True))
            values |= {a.name: _draw(a, rng) for a in random_axes}
            overrides = dict(study.overrides)
            for axis in study.axes:
                for key in axis.sets:
                    overrides[key] = _setting(axis, values[axis.name], base.get(key))
            cases.append(Case(len(cases), values, overrides))
    return cases


def _setting(axis: Axis, value: float, base: float | None) -> float:
    """The parameter value an axis value sets."""
    if axis.meaning == "diameter":
        return math.pi * value**2 / 4.0
    if axis.meaning == "factor":
        return value * float(base)
    return int(value) if axis.distribution == "seed" else value


def _targets(scenario, key: str) -> list:
    """The (instance, variable) pairs an override sets: instance.parameter, or motion.name on
    every instance that has that parameter (as the scenario applies [motion])."""
    head, _, name = key.partition(".")
    if head == "motion" and name in MOTION_KEYS:
        found = [(i, i.variables[name]) for i in scenario.instances.values() if name in i.variables]
    else:
        inst = scenario.instances.get(head)
        found = [(inst, inst.variables[name])] if inst and name in inst.variables else []
    usable = all(v.causality == "parameter" and v.type != "String" for _, v in found)
    return found if usable else []


def _checked_cases(study: Study, fail, fmu_dir) -> tuple[list[Case], dict[str, Path]]:
    """The cases, after the scenario is loaded with the study's overrides and every axis
    parameter (unknown parameters, values out of the FMUs' declared ranges refused); and
    the scenario's FMU files."""
    scenario = load_scenario(study.scenario, fmu_dir=fmu_dir, overrides=study.overrides)
    check_times(scenario, stop_time_of(scenario))  # before any case runs
    targets, base = {}, {}
    for index, axis in enumerate(study.axes):
        for key in axis.sets:
            targets[key] = _targets(scenario, key)
            if not targets[key]:
                expected = f"a numeric parameter of {study.scenario.name}'s instances, or motion.*"
                hint = did_you_mean(key, _numeric_parameters(scenario))
                raise fail(f"axes[{index}].sets", key, expected + hint)
            inst, var = targets[key][0]
            base[key] = float(inst.parameters.get(var.name, var.start))
    cases = _cases(study, base)
    for case in cases:
        for key, pairs in targets.items():
            value = case.overrides[key]
            for _, var in pairs:
                if not (is_number(value) and var.minimum <= value <= var.maximum):
                    span = f"[{var.minimum:g}, {var.maximum:g}] {var.unit or '1'}"
                    axis = next(a.name for a in study.axes if key in a.sets)
                    raise fail(f"axes '{axis}'", value, f"{key} in {span} (case {case.index})")
    return cases, {inst.fmu: inst.path for inst in scenario.instances.values()}


def _numeric_parameters(scenario) -> list[str]:
    """Every 'instance.parameter' of the scenario an axis may set."""
    return [
        f"{name}.{var.name}"
        for name, inst in scenario.instances.items()
        for var in inst.variables.values()
        if var.causality == "parameter" and var.type != "String"
    ]


def _check_chart(study: Study, fail) -> None:
    names = {a.name for a in study.axes}
    for key in ("x", "y"):
        if key in study.chart and study.chart[key] not in names:
            raise fail(f"chart.{key}", study.chart[key], f"an axis name: {sorted(names)}")

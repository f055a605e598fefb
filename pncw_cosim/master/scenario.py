"""Scenario files: which FMU instances, their parameters, wiring, steps and what to record.

A scenario is a TOML file (``scenarios/*.toml``). Loading validates everything before any FMU
is touched (only the model descriptions are read): every error names the file, the key and
the offending value, and says what was expected.
"""

from __future__ import annotations

import functools
import math
import re
import sys
import tomllib
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from ..files import FileRefused, cut, read_regular_file
from ..fmu import archive as untrusted
from ..fmu import platforms
from ..metrics import SIGNAL_UNITS
from ..shipped import EXPERIMENTS_FILE, shipped_scenarios
from .schema import check, did_you_mean, is_number, scenario_schema, shown

INSTANCE_KEYS = {"fmu", "step", "parameters"}
COUPLINGS = ("gauss-seidel", "jacobi")
MOTION_KEYS = ("z_top", "z_bottom", "v_max", "a_max", "t_dwell")
METRIC_ROLES = tuple(SIGNAL_UNITS)  # the signals a run's metrics are taken from
DEFAULT_METRICS = {
    "pressure": "plant.P_b",
    "motor_force": "drive.F_m",
    "supply_mass": "valve.m_supply",
    "vented_mass": "valve.m_vented",
    "position": "plant.z",
    "reference": "drive.z_ref",
}
DEFAULT_BASE_STEP = 1e-3  # s
SCHEMA = scenario_schema(COUPLINGS, MOTION_KEYS, METRIC_ROLES)


class ScenarioError(ValueError):
    """A scenario file that cannot be run: names the file, the key and the value."""

    def __init__(self, path, key: str | None, value, expected: str):
        self.path, self.key, self.value, self.expected = path, key, value, expected
        where, expected = cut(str(path), MAX_NAME_SHOWN), cut(str(expected), MAX_EXPECTED)
        if key is None:  # the file as a whole
            message = f"{where}: {expected}"
        else:
            key = cut(str(key), MAX_NAME_SHOWN)
            message = f"{where}: key '{key}' = {shown(value)} is invalid: expected {expected}"
        super().__init__(cut(message, MAX_MESSAGE))


MAX_NAME_SHOWN = 240  # characters of a file name or key a message quotes (its head and tail)
MAX_EXPECTED = 1200  # characters of what was expected (a list of names, a suggestion)
MAX_MESSAGE = 2000  # characters of a whole message: a hostile name of megabytes cannot flood


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    unit: str | None
    start: str | None
    dependencies: tuple[str, ...] = ()  # outputs: the variables they depend on directly
    minimum: float = -math.inf  # the declared range (model description)
    maximum: float = math.inf
    choices: tuple[str, ...] = ()  # an Integer option's names of 0, 1, ...

    def choices_text(self) -> str:
        """'0 = ideal, 1 = finite' for an option, else ''."""
        return ", ".join(f"{i} = {name}" for i, name in enumerate(self.choices))


@dataclass
class Instance:
    name: str
    fmu: str  # the FMU's model name, e.g. "CylinderTank"
    path: Path
    step: float
    decimation: int  # step / base_step
    parameters: dict[str, float | int | str]
    variables: dict[str, Variable]
    guid: str
    model_identifier: str
    fmi_version: str = "2.0"  # the model description's fmiVersion


@dataclass(frozen=True)
class Connection:
    source: str
    output: str
    target: str
    input: str

    def __str__(self) -> str:
        return f"{self.source}.{self.output} -> {self.target}.{self.input}"


@dataclass
class Scenario:
    path: Path
    description: str
    base_step: float
    coupling: str
    order: list[str]
    instances: dict[str, Instance]
    connections: list[Connection]
    stop_time: float | None
    motion: dict[str, float]
    record: list[tuple[str, str]]
    metrics: dict[str, str] = field(default_factory=dict)
    segments: list[tuple[str, float, float]] = field(default_factory=list)  # metric windows
    overrides: dict = field(default_factory=dict)  # {"instance.parameter": value} applied

    def overrides_text(self) -> str:
        """The overrides in force with their units, e.g. 'plant.D_bore = 63 m'."""
        return ", ".join(
            f"{key} = {value:.12g}{self.override_unit(key)}"
            if is_number(value)
            else f"{key} = {shown(value)}"
            for key, value in self.overrides.items()
        )

    def overridden(self, key: str) -> Variable | None:
        """The variable an override sets (motion.*: the first instance's that has it)."""
        head, _, name = key.partition(".")
        for inst_name, inst in self.instances.items():
            if name in inst.variables and head in (inst_name, "motion"):
                return inst.variables[name]
        return None

    def override_unit(self, key: str) -> str:
        """' m', the unit of the Real parameter an override sets, to follow its value; ''
        for a dimensionless or non-Real one."""
        var = self.overridden(key)
        if var is None or var.type != "Real" or var.unit in (None, "1"):
            return ""
        return f" {var.unit}"

    def feeds_through(self, instance: str, variable: str) -> bool:
        """Whether the output depends directly on the instance's inputs (ModelStructure)."""
        return bool(self.instances[instance].variables[variable].dependencies)

    def unit(self, instance: str, variable: str) -> str:
        return self.instances[instance].variables[variable].unit or "1"


def _split(path, key, text) -> tuple[str, str]:
    parts = text.strip().split(".") if isinstance(text, str) else []
    if len(parts) != 2 or not all(parts):
        raise ScenarioError(path, key, text, "'instance.variable'")
    return parts[0], parts[1]


class FmuFileError(ValueError):
    """An FMU file that cannot be used: names the file and what is wrong with it."""


REBUILD = "rebuild it with 'pncw-cosim build' (or fetch it again)"


def check_fmu_file(fmu_path: Path):
    """The model description of an FMU file checked before any use: a readable zip whose
    member names and sizes are within the bounds (:mod:`pncw_cosim.fmu.archive`, checked
    before a byte is expanded), no CRC errors, a modelDescription.xml that parses, a GUID,
    co-simulation, a binary for this platform, resources present; FmuFileError naming the
    file and the problem otherwise.

    A file's content is checked once per process: the CRC check decompresses the whole
    archive (40 ms per FMU, which a study's cases or the paper's runs would pay at every
    run); a CRC of its raw bytes, to know it again, costs a fiftieth of that.
    """
    try:
        data = Path(fmu_path).read_bytes()
        identity = (len(data), zlib.crc32(data))  # against accident, not against malice
    except OSError:
        identity = None  # the check reports the unreadable file
    return _checked_fmu_file(Path(fmu_path), identity)


@functools.lru_cache(maxsize=64)
def _checked_fmu_file(fmu_path: Path, identity):
    def bad(problem: str) -> FmuFileError:
        return FmuFileError(f"{fmu_path}: {problem}; {REBUILD}")

    try:
        with zipfile.ZipFile(fmu_path) as archive:
            names = set(archive.namelist())
            untrusted.check_listing(archive)  # names and sizes, before a byte is expanded
            try:
                broken = archive.testzip()
            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
                broken = f"a member ({exc})"
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise bad(f"not a readable FMU archive ({exc})") from None
    except untrusted.ArchiveError as exc:
        raise bad(f"an archive outside the bounds ({exc})") from None
    if broken is not None:
        raise bad(f"the archive is damaged (CRC error in {broken})")
    if "modelDescription.xml" not in names:
        raise bad("the archive holds no modelDescription.xml")
    try:
        md = read_model_description(str(fmu_path))
    except Exception as exc:  # fmpy raises XML, validation and key errors alike
        raise bad(
            f"its modelDescription.xml cannot be read ({type(exc).__name__}: {exc})"
        ) from None
    if not md.guid:
        raise bad("its model description has no GUID")
    if md.coSimulation is None:
        raise bad("it is not a co-simulation FMU")
    folder, fmi = platforms.host_folder(), platforms.fmi_major(md.fmiVersion)
    identifier = md.coSimulation.modelIdentifier
    binary = platforms.binary_path(folder, identifier, fmi) if folder else f"binaries/{identifier}"
    if binary not in names:
        raise bad(f"it has no binary for this platform ({binary})")
    if not any(n.startswith("resources/") for n in names):
        raise bad("it has no resources folder")
    return md


#: an option's description as the FMUs write it: "tank model: 0 = ideal (...), 1 = finite (...)"
_CHOICE = re.compile(r"(?:: |, )(\d+) = ([A-Za-z_][A-Za-z0-9_]*) \(")


def option_names(variable) -> tuple[str, ...]:
    """The names of an Integer option's values 0, 1, ... from its model description, where
    the FMUs write them (physics.choices): "what: 0 = name (...), 1 = ..."; () for an
    Integer that is not an option (a seed), or when the names do not cover its range. An
    FMI 3.0 Enumeration's names are its type's items (values 0, 1, ...)."""
    if variable.type == "Enumeration":
        items = variable.declaredType.items if variable.declaredType is not None else []
        ordered = sorted(items, key=lambda item: int(item.value))
        whole = [int(item.value) for item in ordered] == list(range(len(ordered)))
        return tuple(item.name for item in ordered) if whole else ()
    if variable.type != "Integer" or variable.min is None or variable.max is None:
        return ()
    found = _CHOICE.findall(variable.description or "")
    values = [int(i) for i, _ in found]
    whole = int(variable.min) == 0 and int(variable.max) == len(found) - 1
    return tuple(name for _, name in found) if whole and values == list(range(len(found))) else ()


#: FMI 3.0 type names -> the FMI 2.0 ones the master uses for either version
_FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Enumeration": "Integer"}


def _load_variables(fmu_path: Path):
    md = check_fmu_file(fmu_path)
    deps = {u.variable.name: tuple(d.name for d in (u.dependencies or ())) for u in md.outputs}
    variables = {
        v.name: Variable(
            v.name,
            v.valueReference,
            _FMI2_TYPES.get(v.type, v.type),
            v.causality,
            v.variability,
            v.unit,
            v.start,
            deps.get(v.name, ()),
            -math.inf if v.min is None else float(v.min),
            math.inf if v.max is None else float(v.max),
            option_names(v),
        )
        for v in md.modelVariables
        if v.causality != "independent"  # FMI 3.0's time: the master's own
    }
    return md, variables


def _fmu_path(path: Path, fmu: str, fmu_dir: Path, fmi: int = 2) -> Path:
    """An instance's FMU file: a name in the FMU folder (the build of FMI version fmi), or a
    path (relative to the file)."""
    if not fmu.endswith(".fmu"):
        return fmu_dir / platforms.fmu_file_name(fmu, fmi)
    return Path(fmu) if Path(fmu).is_absolute() else path.parent / fmu


def _instance(path, name, table, base_step, fmu_dir: Path, motion, fmi: int = 2) -> Instance:
    if not isinstance(table, dict):
        raise ScenarioError(path, f"instances.{name}", table, 'a table with fmu = "..."')
    for key in table:
        if key not in INSTANCE_KEYS:
            raise ScenarioError(
                path,
                f"instances.{name}.{key}",
                table[key],
                f"one of the keys {sorted(INSTANCE_KEYS)}{did_you_mean(key, INSTANCE_KEYS)}",
            )
    fmu = table.get("fmu")
    if not isinstance(fmu, str) or not fmu:
        raise ScenarioError(path, f"instances.{name}.fmu", fmu, "an FMU name or .fmu path")
    fmu_path = _fmu_path(path, fmu, fmu_dir, fmi)
    if not fmu_path.exists():
        flag = "" if fmi == 2 else f" --fmi {fmi}"
        raise ScenarioError(
            path,
            f"instances.{name}.fmu",
            fmu,
            f"an existing FMU file; {fmu_path} is missing: build it with "
            f"'pncw-cosim build{flag}' (or python build_fmus.py{flag})",
        )
    step = table.get("step", base_step)
    ratio = step / base_step if is_number(step) and step > 0 else -1.0
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        expected = f"a positive integer multiple of base_step = {base_step:g} s"
        raise ScenarioError(path, f"instances.{name}.step", step, expected)
    try:
        md, variables = _load_variables(fmu_path)
    except FmuFileError as exc:
        raise ScenarioError(
            path, f"instances.{name}.fmu", fmu, f"a usable FMU file ({exc})"
        ) from None
    shared = {
        k: v for k, v in motion.items() if k in variables and variables[k].causality == "parameter"
    }
    parameters = {}
    for key, value in {**shared, **table.get("parameters", {})}.items():
        full = f"instances.{name}.parameters.{key}"
        var = variables.get(key)
        if var is None or var.causality != "parameter":
            names = sorted(n for n, v in variables.items() if v.causality == "parameter")
            hint = did_you_mean(key, names)
            expected = f"a parameter of {md.modelName} (one of {names}){hint}"
            raise ScenarioError(path, full, value, expected)
        if var.choices:
            parameters[key] = _option(path, full, value, var)
            continue
        if var.type == "String":
            if not isinstance(value, str):
                raise ScenarioError(path, full, value, "a text (a String parameter)")
            parameters[key] = _beside(path, value)
            continue
        if not is_number(value):
            raise ScenarioError(path, full, value, f"a finite number in {var.unit or '1'}")
        if var.type == "Integer" and value != int(value):
            raise ScenarioError(path, full, value, "an integer option value")
        if not var.minimum <= value <= var.maximum:
            span = f"[{var.minimum:g}, {var.maximum:g}] {var.unit or '1'}"
            raise ScenarioError(path, full, value, f"a value in {span} (the FMU's declared range)")
        parameters[key] = int(value) if var.type == "Integer" else float(value)
    return Instance(
        name,
        md.modelName,
        fmu_path,
        float(step),
        round(ratio),
        parameters,
        variables,
        md.guid,
        md.coSimulation.modelIdentifier,
        md.fmiVersion,
    )


def _option(path, key, value, var: Variable) -> int:
    """An option's value from its name ("finite") or its number (1)."""
    if isinstance(value, str) and value in var.choices:
        return var.choices.index(value)
    if is_number(value) and value == int(value) and 0 <= value < len(var.choices):
        return int(value)
    hint = did_you_mean(value, var.choices) if isinstance(value, str) else ""
    expected = f"one of {list(var.choices)} ({var.choices_text()}){hint}"
    raise ScenarioError(path, key, value, expected)


def _beside(path: Path, value: str) -> str:
    """A String parameter that names a file beside the scenario file, as its absolute path
    (a trajectory kept with its scenario); any other text unchanged (an FMU resolves it in
    its own resources)."""
    if not value or Path(value).is_absolute() or path.suffix != ".toml":
        return value
    candidate = path.parent / value
    try:
        beside = candidate.exists()  # a FIFO or folder too: the FMU refuses it, naming it
    except (OSError, ValueError):  # a name too long for a file, a NUL: not a file name
        return value
    return str(candidate.resolve()) if beside else value


def _connection(path, index, text, instances) -> Connection:
    key = f"connections[{index}]"
    if not isinstance(text, str) or text.count("->") != 1:
        raise ScenarioError(path, key, text, "'source.output -> target.input'")
    left, right = text.split("->")
    (src, out), (dst, inp) = _split(path, key, left), _split(path, key, right)
    for inst, var, want in ((src, out, "output"), (dst, inp, "input")):
        _known_variable(path, key, text, instances, inst, var)
        v = instances[inst].variables[var]
        if v.causality != want:
            raise ScenarioError(
                path, key, text, f"{inst}.{var} to be an {want}, it is a {v.causality}"
            )
    a, b = instances[src].variables[out], instances[dst].variables[inp]
    if (a.unit or "1") != (b.unit or "1") or a.type != b.type:
        raise ScenarioError(
            path,
            key,
            text,
            f"matching types and units, not {a.type} [{a.unit}] -> {b.type} [{b.unit}]",
        )
    return Connection(src, out, dst, inp)


def _known_variable(path, key, text, instances, inst: str, var: str) -> Variable:
    """The variable ``inst.var``, or ScenarioError naming the unknown instance or variable
    with the closest known name."""
    if inst not in instances:
        hint = did_you_mean(inst, instances)
        expected = f"a known instance, not '{inst}'{hint} (instances: {sorted(instances)})"
        raise ScenarioError(path, key, text, expected)
    variables = instances[inst].variables
    if var not in variables:
        hint = did_you_mean(var, variables)
        expected = f"a variable of {inst} ({instances[inst].fmu}), not '{var}'{hint}"
        raise ScenarioError(path, key, text, expected)
    return variables[var]


def available_names(folder_name: str = "") -> list[str]:
    """The names of the scenarios (or, with "studies", the studies) in ./scenarios and
    among the shipped ones."""
    names = set()
    for folder in (Path("scenarios"), shipped_scenarios()):
        if folder is not None and (folder / folder_name).is_dir():
            found = (folder / folder_name).glob("*.toml")
            names |= {p.stem for p in found if p.name != EXPERIMENTS_FILE}
    return sorted(names)


def not_found(path, what: str, folder_name: str = "") -> ScenarioError:
    """ScenarioError for a file that does not exist: the names there are, the closest."""
    names = available_names(folder_name)
    hint = did_you_mean(Path(path).stem, names)
    expected = f"no such {what} file{hint} ({what} names: {', '.join(names)})"
    return ScenarioError(path, None, None, expected)


def resolve_scenario(path) -> Path:
    """A scenario file: a path, or a name ("active", "conventional") looked up in
    ./scenarios, then among the shipped scenarios."""
    given = Path(path)
    if given.exists() or len(given.parts) > 1:
        return given
    file_name = given.name if given.suffix == ".toml" else f"{given.name}.toml"
    for folder in (Path("scenarios"), shipped_scenarios()):
        if folder is not None and (folder / file_name).is_file():
            return folder / file_name
    return given


def default_fmu_dir(path: Path) -> Path:
    """fmus/ beside the scenarios/ folder (the repository layout) when it is the user's own
    (a checkout's: owned by the user, in folders nobody else can change; never a folder
    someone made in a shared place such as /tmp/fmus), else a per-user cache folder named
    after the FMUs' sources (versions never collide)."""
    from ..fmu.build import library_hash
    from ..fmu.trust import ancestors_problem, cache_root, privacy_problem

    beside = path.resolve().parent.parent / "fmus"
    if beside.is_dir() and not (privacy_problem(beside) or ancestors_problem(beside)):
        return beside

    return cache_root() / f"fmus-{library_hash()[:12]}"


def load_scenario(path, *, fmu_dir=None, overrides=None) -> Scenario:
    """Read and validate a scenario file.

    overrides: {"instance.parameter": value} or {"motion.v_max": value}, applied on top of
    the file (the CLI's --set).
    """
    path = resolve_scenario(path)
    if not path.exists():
        raise not_found(path, "scenario")
    if path.name == EXPERIMENTS_FILE:
        expected = "a scenario file, not the paper's experiment list: run 'pncw-cosim paper'"
        raise ScenarioError(path, None, None, expected)
    if path.suffix == ".ssp":
        from .ssp.reader import scenario_data

        data = scenario_data(path)
    else:
        data = read_toml(path)
    return scenario_from_data(path, data, fmu_dir=fmu_dir, overrides=overrides)


MAX_TOML_BYTES = 2**20  # 1 MiB: the shipped scenarios and studies are a few kB
MAX_TOML_NESTING = 32  # arrays and tables within each other (the shipped files: 3)
_KEY = r"""(?:[A-Za-z0-9_-]+|"(?:\\.|[^"\\\n])*"|'[^'\n]*')"""  # a bare or quoted key
_TOML_TOKENS = re.compile(
    "|".join(
        (
            r"#[^\n]*",  # a comment
            r'"""(?:\\.|[^\\])*?"""',  # multi-line strings
            r"'''.*?'''",
            rf"(?P<key>(?<![A-Za-z0-9_-]){_KEY}(?:[ \t]*\.[ \t]*{_KEY}){{{MAX_TOML_NESTING},}})",
            r'"(?:\\.|[^"\\\n])*"',  # strings
            r"'[^'\n]*'",
            r"(?P<open>[\[{])|(?P<close>[\]}])",
        )
    ),
    re.DOTALL,
)  # strings and comments are skipped whole; a key of more parts than MAX_TOML_NESTING


def read_toml(path: Path) -> dict:
    """A scenario or study file's table: ScenarioError naming the file for one that is not
    a regular file of at most MAX_TOML_BYTES of UTF-8 TOML nested at most MAX_TOML_NESTING
    deep (checked before the parser recurses)."""
    text = read_text_file(path)
    if _nesting(text) > MAX_TOML_NESTING:
        raise ScenarioError(
            path, None, None, f"arrays, tables or keys nested deeper than {MAX_TOML_NESTING} levels"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, "(syntax)", str(exc), "valid TOML") from None
    except RecursionError:  # a nesting the bracket count does not see (dotted keys)
        data = None
    except ValueError:  # an integer past Python's digit limit (tomllib names no key)
        limit = sys.get_int_max_str_digits()
        expected = f"a TOML file whose integers have at most {limit} digits"
        raise ScenarioError(path, None, None, expected) from None
    if data is None or _depth(data) > MAX_TOML_NESTING:
        raise ScenarioError(path, None, None, f"keys nested deeper than {MAX_TOML_NESTING} levels")
    return data


def read_text_file(path: Path, limit: int = MAX_TOML_BYTES) -> str:
    """The UTF-8 text of a regular file of at most limit bytes (a leading BOM dropped): a
    FIFO, device or folder is refused at once, without blocking (ScenarioError)."""
    try:
        data = read_regular_file(path, limit)
    except FileRefused as exc:
        problem = f"not readable ({exc.problem})" if exc.opening else exc.problem
        raise ScenarioError(path, None, None, problem) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            path, None, None, f"byte {exc.start} is not UTF-8: expected a UTF-8 text file"
        ) from None


def _nesting(text: str) -> int:
    """The deepest nesting of [ and { outside strings and comments, or more than
    MAX_TOML_NESTING for a dotted key of more parts."""
    depth = deepest = 0
    for token in _TOML_TOKENS.finditer(text):
        kind = token.lastgroup
        if kind == "key":
            return MAX_TOML_NESTING + 1
        if kind == "open":
            depth += 1
            deepest = max(deepest, depth)
        elif kind == "close":
            depth -= 1
    return deepest


def _depth(data) -> int:
    """The nesting depth of tables and arrays in a parsed file (without recursion)."""
    deepest, stack = 0, [(data, 0)]
    while stack:
        value, depth = stack.pop()
        deepest = max(deepest, depth)
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)
    return deepest


def scenario_from_data(path: Path, data: dict, *, fmu_dir=None, overrides=None) -> Scenario:
    """The Scenario of a scenario table (a TOML file's, or an SSP archive's translation),
    every key checked; ``path`` is the file the errors name."""

    def fail(key, value, expected) -> ScenarioError:
        return ScenarioError(path, key, value, expected)

    check(data, SCHEMA, fail)  # every key's type and bounds, before any value is used
    if "instances" not in data:
        raise fail("instances", None, "a table of at least one FMU instance")
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir(path)
    overrides = _qualified(path, data, overrides or {}, fmu_dir)
    data = _apply_overrides(path, data, overrides)
    check(data, SCHEMA, fail)  # the overrides too
    base = data.get("base_step", DEFAULT_BASE_STEP)
    coupling = data.get("coupling", "gauss-seidel")
    motion = data.get("motion", {})
    tables, fmi = data["instances"], int(data.get("fmi", 2))
    instances = {
        name: _instance(path, name, table, base, fmu_dir, motion, fmi)
        for name, table in tables.items()
    }
    order = data.get("order", list(instances))
    if sorted(order) != sorted(instances):
        unknown = [name for name in order if name not in instances]
        hint = did_you_mean(unknown[0], instances) if unknown else ""
        expected = f"each instance once: {sorted(instances)}{hint}"
        raise ScenarioError(path, "order", order, expected)
    connections = [
        _connection(path, i, text, instances) for i, text in enumerate(data.get("connections", []))
    ]
    targets = [(c.target, c.input) for c in connections]
    for c in connections:
        if targets.count((c.target, c.input)) > 1:
            raise ScenarioError(path, "connections", str(c), "each input connected once")
    _refuse_algebraic_loops(path, connections, instances)
    stop = data.get("stop_time")
    record = _record(path, data.get("record", {}), instances)
    metrics = _metrics(path, data.get("metrics", {}), instances, record)
    segments = _segments(path, data.get("segments", []))
    return Scenario(
        path,
        data.get("description", ""),
        float(base),
        coupling,
        list(order),
        instances,
        connections,
        stop,
        motion,
        record,
        metrics,
        segments,
        overrides,
    )


def _metrics(path, table: dict, instances, record) -> dict[str, str]:
    """The variable of each metric role: the file's, each an existing recorded variable of
    the role's unit (a pressure in Pa, a force in N, ...); the defaults where their
    instance and variable exist."""
    metrics = {}
    for role, name in DEFAULT_METRICS.items():
        inst, var = name.split(".")
        if inst in instances and var in instances[inst].variables:
            metrics[role] = name
    for role, name in table.items():
        key = f"metrics.{role}"
        inst, var = _split(path, key, name)
        variable = _known_variable(path, key, name, instances, inst, var)
        unit = variable.unit or "1"
        if unit != SIGNAL_UNITS[role]:
            expected = f"a variable in {SIGNAL_UNITS[role]} for the {role} metric, not {unit}"
            raise ScenarioError(path, key, name, expected)
        if (inst, var) not in record:
            expected = f"a recorded variable (add {name!r} to record.variables)"
            raise ScenarioError(path, key, name, expected)
        metrics[role] = f"{inst}.{var}"
    return metrics


def _segments(path, tables) -> list[tuple[str, float, float]]:
    """The metric windows (name, from, to) of [[segments]]: each from < to, names unique."""
    segments = []
    for index, table in enumerate(tables):
        name, start, end = table["name"], table["from"], table["to"]
        if not start < end:
            raise ScenarioError(path, f"segments[{index}].to", end, f"a time after from = {start}")
        if any(name == s[0] for s in segments):
            raise ScenarioError(path, f"segments[{index}].name", name, "a name not used before")
        segments.append((name, float(start), float(end)))
    return segments


def _refuse_algebraic_loops(path, connections, instances) -> None:
    """ScenarioError naming the cycle when connections close a loop through direct
    feedthrough (an output that depends on an input it feeds, through other instances)."""
    edges: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for c in connections:
        edges.setdefault((c.source, c.output), []).append((c.target, c.input))
    for name, inst in instances.items():
        for var in inst.variables.values():
            for dependency in var.dependencies:
                edges.setdefault((name, dependency), []).append((name, var.name))
    done: set = set()

    def visit(node, trail):
        if node in trail:
            cycle = [*trail[trail.index(node) :], node]
            text = " -> ".join(f"{i}.{v}" for i, v in cycle)
            expected = f"no algebraic loop through direct feedthrough (the loop {text})"
            raise ScenarioError(path, "connections", f"{node[0]}.{node[1]}", expected)
        if node in done:
            return
        for nxt in edges.get(node, ()):
            visit(nxt, [*trail, node])
        done.add(node)

    for node in list(edges):
        visit(node, [])


def _record(path, table, instances) -> list[tuple[str, str]]:
    names = table.get("variables") if isinstance(table, dict) else None
    if names is None:
        return [
            (i, v)
            for i, inst in instances.items()
            for v, var in inst.variables.items()
            if var.causality == "output"
        ]
    pairs = []
    for index, text in enumerate(names):
        key = f"record.variables[{index}]"
        inst, var = _split(path, key, text)
        _known_variable(path, key, text, instances, inst, var)
        pairs.append((inst, var))
    return pairs


def _qualified(path, data, overrides: dict, fmu_dir: Path) -> dict:
    """Overrides with every bare parameter name (``A_t``) made ``instance.A_t``: accepted
    where exactly one instance has that parameter, else one error listing the choices."""
    qualified = {}
    for key, value in overrides.items():
        if "." in key:
            qualified[key] = value
            continue
        owners, parameters = [], set()
        for name, table in data["instances"].items():
            fmu_file = _fmu_path(path, table["fmu"], fmu_dir, int(data.get("fmi", 2)))
            if not fmu_file.exists():
                continue  # reported when the instance is loaded
            try:
                md = check_fmu_file(fmu_file)
            except FmuFileError:
                continue  # likewise
            names = {v.name for v in md.modelVariables if v.causality == "parameter"}
            parameters |= names
            if key in names:
                owners.append(f"{name}.{key}")
        if len(owners) != 1:
            expected = (
                f"one of {owners} (the parameter is in several instances)"
                if owners
                else "'instance.parameter' or 'motion.name', or a parameter name that "
                f"one instance has{did_you_mean(key, parameters)}"
            )
            raise ScenarioError(path, key, value, expected)
        qualified[owners[0]] = value
    return qualified


def _apply_overrides(path, data, overrides) -> dict:
    data = {
        **data,
        "instances": {k: dict(v) for k, v in data.get("instances", {}).items()},
        "motion": dict(data.get("motion", {})),
    }
    for key, value in overrides.items():
        head, _, name = key.partition(".")
        if head == "motion":
            data["motion"][name] = value
            for inst in data["instances"].values():  # over a value the file sets itself
                if name in inst.get("parameters", {}):
                    inst["parameters"] = {**inst["parameters"], name: value}
        elif head in data["instances"] and name:
            inst = data["instances"][head]
            inst["parameters"] = {**inst.get("parameters", {}), name: value}
        else:
            names = sorted(data["instances"])
            hint = did_you_mean(head, [*names, "motion"]) if name else ""
            expected = f"'instance.parameter' or 'motion.name' with instance in {names}{hint}"
            raise ScenarioError(path, key, value, expected)
    return data

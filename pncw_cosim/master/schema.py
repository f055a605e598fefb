"""The scenario file's schema, declared once and walked generically.

Each key of a scenario file is a :class:`Field`: the TOML type it must have, its bounds, its
items (lists) or its keys (tables). :func:`check` walks a parsed file against it before any
value is used, and refuses the first offending key with a ScenarioError naming the file, the
key, the value and what was expected. A small walker of our own rather than a schema library:
the messages are the point, and TOML's types are few.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

#: limits that keep a run's work and its results bounded (the paper's runs: 2420 steps)
MIN_BASE_STEP = 1e-6  # s: the FMUs' clock tick
MAX_STOP_TIME = 1e5  # s


@dataclass(frozen=True)
class Field:
    """One key: its type ("number", "string", "value" (either), "list", "table"), what it
    means, its bounds."""

    kind: str
    expected: str
    check: Callable[[object], bool] | None = None  # the value's own rule, past its type
    item: Field | None = None  # list items, or the values of a table of free keys
    keys: dict[str, Field] = field(default_factory=dict)  # a table's known keys
    required: bool = False


#: the longest value a message quotes; past it, cut with an ellipsis
SHOWN_LENGTH = 60


def shown(value, limit: int = SHOWN_LENGTH) -> str:
    """A value as a message quotes it: its repr, cut to ``limit`` characters with an ellipsis
    (an integer too long for Python to print is named by its number of digits)."""
    try:
        text = repr(value)
    except ValueError:  # an integer past Python's digit limit for int -> str (4300)
        if not isinstance(value, int):
            return f"a {type(value).__name__} holding an integer too long to print"
        digits = int(abs(value).bit_length() * math.log10(2)) + 1
        return f"an integer of about {digits} digits"
    except RecursionError:
        return f"a deeply nested {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def did_you_mean(word, names) -> str:
    """'; did you mean 'x'?' for the name closest to word among names, else ''."""
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [str(n) for n in names], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def is_number(value) -> bool:
    """A finite TOML number (not a boolean; a 400-digit integer is not finite here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # a 400-digit integer
        return False


_KINDS = {
    "number": is_number,
    "string": lambda v: isinstance(v, str),
    "list": lambda v: isinstance(v, list),
    "value": lambda v: is_number(v) or isinstance(v, str),  # a parameter: Real, Integer, String
    "boolean": lambda v: isinstance(v, bool),
    "table": lambda v: isinstance(v, dict),
}


def number(expected: str, low: float = -math.inf, high: float = math.inf, open_low=False):
    """A finite number in [low, high] ((low, high] with open_low)."""
    inside = (lambda x: low < x <= high) if open_low else (lambda x: low <= x <= high)
    return Field("number", expected, inside)


def text(expected: str, choices: tuple[str, ...] = ()):
    return Field("string", expected, (lambda v: v in choices) if choices else (lambda v: bool(v)))


def table(
    expected: str, keys: dict[str, Field] | None = None, item: Field | None = None, check=None
):
    return Field("table", expected, check, item, keys or {})


def check(data, schema: Field, fail: Callable[[str, object, str], Exception], key: str = ""):
    """Walk data against schema; raise fail(key, value, expected) at the first bad value."""
    if not _KINDS[schema.kind](data):
        raise fail(key or "(file)", data, schema.expected)
    if schema.check is not None and not schema.check(data):
        raise fail(key or "(file)", data, schema.expected)
    if schema.kind == "list" and schema.item is not None:
        for i, item in enumerate(data):
            check(item, schema.item, fail, f"{key}[{i}]")
    if schema.kind == "table":
        for name, value in data.items():
            path = f"{key}.{name}" if key else name
            if name in schema.keys:
                check(value, schema.keys[name], fail, path)
            elif schema.item is not None:
                check(value, schema.item, fail, path)
            else:
                hint = did_you_mean(name, schema.keys)
                raise fail(path, value, f"one of the keys {sorted(schema.keys)}{hint}")
        for name, sub in schema.keys.items():
            if sub.required and name not in data:
                path = f"{key}.{name}" if key else name
                raise fail(path, None, sub.expected)


def scenario_schema(couplings, motion_keys, metric_roles) -> Field:
    """The scenario file: every key, its type and bounds."""
    reference = text("'instance.variable'")
    seconds = number(f"a time in s in [0, {MAX_STOP_TIME:g}]", 0.0, MAX_STOP_TIME)
    instance = table(
        'a table with fmu = "..." (and optionally step, parameters)',
        keys={
            "fmu": Field("string", "an FMU name or .fmu path", lambda v: bool(v), required=True),
            "step": number("a step in s, a whole multiple of base_step", MIN_BASE_STEP, 1e3),
            "parameters": table(
                "a table of parameter = value",
                item=Field("value", "a finite number in the parameter's unit, or a text"),
            ),
        },
    )
    return table(
        "a scenario table",
        keys={
            "description": Field("string", "a text"),
            "base_step": number(f"a step in s in [{MIN_BASE_STEP:g}, 1]", MIN_BASE_STEP, 1.0),
            "coupling": text(f"one of {couplings}", tuple(couplings)),
            "fmi": Field(
                "number",
                "2 or 3: the FMI version of the FMUs the instances name by model name",
                lambda v: v in (2, 3),
            ),
            "order": Field("list", "a list of instance names", item=text("an instance name")),
            "connections": Field(
                "list",
                "a list of 'source.output -> target.input'",
                item=text("'source.output -> target.input'"),
            ),
            "stop_time": number(f"a time in s in (0, {MAX_STOP_TIME:g}]", 0.0, MAX_STOP_TIME, True),
            "motion": table(
                f"a table of {', '.join(motion_keys)} = number",
                keys={k: number("a finite number (SI units)") for k in motion_keys},
            ),
            "instances": table(
                "a table of at least one FMU instance",
                item=instance,
                check=lambda v: len(v) > 0,
            ),
            "record": table(
                "a table with variables = [...]",
                keys={"variables": Field("list", "a list of 'instance.variable'", item=reference)},
            ),
            "segments": Field(
                "list",
                "a list of tables {name, from, to}: the windows metrics are taken over",
                item=table(
                    "a table with name, from and to (s)",
                    keys={
                        "name": Field("string", "a segment name", lambda v: bool(v), required=True),
                        "from": replace(seconds, required=True),
                        "to": replace(seconds, required=True),
                    },
                ),
            ),
            "metrics": table(
                f"a table of {', '.join(metric_roles)} = 'instance.variable'",
                keys={role: reference for role in metric_roles},
            ),
        },
    )

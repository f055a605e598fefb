"""What every component declares: its FMI variables and a plain model (no FMI import).

A component module (one per FMU) holds ``DESCRIPTION``, its ``VARIABLES`` and its ``MODEL``
class side by side. A model has ``reset(inputs)``, ``outputs(time, inputs) -> dict``,
``step(time, h, inputs)`` with the inputs held over the step, and ``get_state()`` /
``set_state(state)`` returning and taking plain JSON-compatible data. Inputs and outputs are
dicts keyed by the FMU variable names (SI units). The FMI slave of :mod:`pncw_cosim.fmu`
wraps them; the reference results in ``fmus/*/`` are produced by them directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from ..params import PARAMETERS_BY_NAME, default_parameters
from ..physics.choices import Choices
from ..physics.drive import paper_motion

#: the communication step every FMU proposes [s]: the largest that keeps the co-simulation
#: within 1 kPa of the monolithic reference at every setting velocity (docs/cosim.md)
DEFAULT_STEP = 1e-3
#: the stop time every FMU proposes [s]: the end of the default motion, last dwell included
DEFAULT_STOP_TIME = paper_motion(default_parameters()).stop_time
#: the declared ranges of the inputs (enforced when set): what the rig can produce, and a
#: margin; a host that writes 0 into every connector before the first step is refused
PRESSURE_RANGE = (1e3, 1e7)  # Pa absolute: a chamber never reaches vacuum, a supply 100 bar
POSITION_RANGE = (-0.05, 0.25)  # m: the default stroke [0, 0.2] m and 50 mm each side
VELOCITY_RANGE = (-10.0, 10.0)  # m/s
MASS_FLOW_RANGE = (-1.0, 1.0)  # kg/s: 60 times the valve's largest flow
COMMAND_RANGE = (-100.0, 100.0)  # V: beyond +-u_max the valve saturates (its output says)
FORCE_LIMIT = PARAMETERS_BY_NAME["F_m_max"].maximum  # N: the largest motor force limit
VOLTAGE_LIMIT = PARAMETERS_BY_NAME["u_max"].maximum  # V: the largest valve command range


ACCELERATION_RANGE = (-1e3, 1e3)  # m/s2: a hundred g
#: the option holding the FMU's resources folder (None outside an FMU): files named by
#: String parameters are looked up there
RESOURCES = "resources"


class ComponentError(ValueError):
    """A component's refusal of its parameters, whose message says everything (which
    parameter, its value, what was expected): the FMU reports it as it is."""


Inputs = Mapping[str, float]  # input name -> value (SI), held over a step
Options = Mapping[str, Any]  # the FMU's non-physical parameters: option indices, h_max
Outputs = dict[str, Any]  # output name -> value (SI; Booleans for flags)
State = dict[str, Any]  # plain JSON-compatible data


class ComponentModel(Protocol):
    """What the FMI slave drives: a component's model over a step of held inputs."""

    def reset(self, inputs: Inputs) -> None: ...

    def outputs(self, time: float, inputs: Inputs) -> Outputs: ...

    def step(self, time: float, h: float, inputs: Inputs) -> None: ...

    def get_state(self) -> State: ...

    def set_state(self, state: State) -> None: ...


@dataclass(frozen=True)
class Variable:
    """One FMI variable of an FMU (SI units)."""

    name: str
    causality: str  # "parameter", "input" or "output"
    unit: str = "1"
    description: str = ""
    start: float | int | bool | str | None = None
    minimum: float | None = None
    maximum: float | None = None
    type: str = "Real"  # "Real", "Integer", "Boolean" or "String"
    depends_on: tuple[str, ...] = ()  # outputs: the inputs they depend on directly
    choices: tuple[str, ...] = ()  # Integer options: the meaning of 0, 1, ...

    def admits(self, value: object) -> bool:
        """True when value is a finite number inside the declared range (for a String
        variable: a text)."""
        if self.type == "String":
            return isinstance(value, str)
        lo = -math.inf if self.minimum is None else self.minimum
        hi = math.inf if self.maximum is None else self.maximum
        return isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi

    def range_text(self) -> str:
        if self.type == "String":
            return "a text"
        if self.choices:
            return ", ".join(f"{i} = {c}" for i, c in enumerate(self.choices))
        lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
        hi = "inf" if self.maximum is None else f"{self.maximum:g}"
        return f"[{lo}, {hi}] {self.unit}"


def parameter(name: str) -> Variable:
    """The FMI parameter for a parameter of the library's set: unit, range and provenance."""
    p = PARAMETERS_BY_NAME[name]
    lo = p.minimum if math.isfinite(p.minimum) else None
    hi = p.maximum if math.isfinite(p.maximum) else None
    text = f"{p.description} [{p.provenance}: {p.source}]"
    return Variable(name, "parameter", p.unit, text, p.value, lo, hi)


def option(name: str, choices: Choices, start: str) -> Variable:
    """An Integer parameter choosing among an enumeration's keys (0, 1, ... in its order)."""
    text = f"{choices.what}: {choices.describe()}"
    return Variable(
        name,
        "parameter",
        description=text,
        start=choices.index(start),
        type="Integer",
        minimum=0,
        maximum=len(choices.items) - 1,
        choices=choices.keys,
    )


def text_parameter(name: str, description: str, start: str) -> Variable:
    """A String parameter (a file name, say)."""
    return Variable(name, "parameter", description=description, start=start, type="String")


class StatelessModel:
    """A component whose outputs depend on time and inputs only: nothing to step or save."""

    def reset(self, inputs: Inputs) -> None:
        pass

    def step(self, time: float, h: float, inputs: Inputs) -> None:
        pass

    def get_state(self) -> State:
        return {}

    def set_state(self, state: State) -> None:
        pass

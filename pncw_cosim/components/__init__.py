"""The co-simulation components, one module per FMU: its variables and its plain model.

:data:`FMUS` is the one list of the FMUs: each one's model name, its component module and its
reference case (``fmus/<name>/in.csv``, ``out.csv``). The build, the reference results, the
generated documents, the tests and the benchmarks read it; ``tests/test_registry.py`` holds
it against the modules and the files. Importing this package needs no FMI library;
:mod:`pncw_cosim.fmu` wraps each component in an FMI 2.0 slave.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import Any


@dataclass(frozen=True)
class FMU:
    """One FMU of the project."""

    name: str  # the FMU's model name, e.g. "CylinderTank"
    module: str  # its component module below this package
    reference_stop_s: float  # the stop time of its reference result
    #: the reference case's options that differ from the FMU's declared defaults
    reference_options: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "reference_options", MappingProxyType(dict(self.reference_options))
        )


FMUS = (
    FMU("CylinderTank", "cylinder_tank", 0.6, {"tank_model": 0, "h_max": 1e-3}),
    FMU("ServoValve", "servo_valve", 0.5, {"spool_dynamics": 1}),
    FMU("FuzzySMC", "fuzzy_smc", 1.0, {"law": 0}),
    FMU("LinearMotor", "linear_motor", 1.5),
    FMU("Trajectory", "trajectory", 2.824),
)
#: FMU model name -> its entry
REGISTRY = {fmu.name: fmu for fmu in FMUS}
#: FMU model name -> component module (what the build and the FMUs' own loader look up)
COMPONENTS = {fmu.name: fmu.module for fmu in FMUS}
#: the FMU names, in the registry's order
NAMES = tuple(COMPONENTS)


def component(name: str) -> ModuleType:
    """The component module of the FMU called ``name`` (DESCRIPTION, VARIABLES, MODEL)."""
    return importlib.import_module(f"{__package__}.{COMPONENTS[name]}")


def declared_options(name: str) -> dict[str, Any]:
    """The FMU's parameters outside the library's parameter set (options, h_max, seeds,
    file names), each at the start value the component declares."""
    from ..params import PARAMETERS_BY_NAME

    return {
        v.name: v.start
        for v in component(name).VARIABLES
        if v.causality == "parameter" and v.name not in PARAMETERS_BY_NAME
    }

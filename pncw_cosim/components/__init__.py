"""The co-simulation components, one module per FMU: its variables and its plain model.

Importing this package needs no FMI library; :mod:`pncw_cosim.fmu` wraps each component in an
FMI 2.0 slave.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: FMU model name -> component module
COMPONENTS = {
    "CylinderTank": "cylinder_tank",
    "ServoValve": "servo_valve",
    "FuzzySMC": "fuzzy_smc",
    "LinearMotor": "linear_motor",
    "Trajectory": "trajectory",
}


def component(name: str) -> ModuleType:
    """The component module of the FMU called ``name`` (DESCRIPTION, VARIABLES, MODEL)."""
    return importlib.import_module(f"{__package__}.{COMPONENTS[name]}")

"""Pass-through twins of the FMUs, for benchmarking the cost of the FMI calls alone.

Same variables (names, types, causalities, dependencies) as the real FMUs, built the same
way, but no physics: outputs hold the real model's initial outputs (the rig at rest, within
every input's declared range), a step does nothing.
"""

from __future__ import annotations

from ..components import component
from ..components.base import StatelessModel
from .slave import PncwSlave


class PassThroughModel(StatelessModel):
    def __init__(self, p, options):
        self.values: dict = {}

    def outputs(self, time, inputs) -> dict:
        return self.values


def passthrough_class(name: str) -> type[PncwSlave]:
    """The pass-through twin of the FMU called ``name``."""
    module = component(name)
    variables = module.VARIABLES
    start = {v.name: v.start for v in variables if v.causality == "input"}

    class Model(PassThroughModel):
        def __init__(self, p, options):
            real = module.MODEL(p, options)
            real.reset(start)
            self.values = dict(real.outputs(0.0, start))

    text = f"Pass-through twin of {name}: benchmark floor, no physics."
    attrs = {"VARIABLES": variables, "MODEL": Model, "FMU_DESCRIPTION": text}
    return type(f"{name}Slave", (PncwSlave,), attrs)

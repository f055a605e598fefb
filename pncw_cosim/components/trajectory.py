"""Trajectory: plays a trajectory file on its outputs, for a drive whose reference = inputs.

It carries the drive's parameters that the trajectory is checked against (stroke, mass,
motor force limit, ...): set them as on the drive. Stepped before the drive's time is read,
it gives the drive the same reference as the drive's own reference = file.
"""

from __future__ import annotations

from ..physics.parameters import Parameters
from .base import RESOURCES, Inputs, Options, Outputs, StatelessModel, Variable
from .base import parameter as library_parameter
from .linear_motor import TRAJECTORY_FILE
from .trajectory_file import SHIPPED, checked_trajectory

DESCRIPTION = (
    "Trajectory: a CSV of time and position played as position, velocity and acceleration "
    "commands (clamped cubic spline), checked against the drive's stroke and force limit."
)

PARAMETERS = ("M", "g", "beta", "P_d", "P_e", "D_bore", "d_rod", "F_m_max", "L", "z_top")

VARIABLES = (
    *(library_parameter(n) for n in PARAMETERS),
    TRAJECTORY_FILE,
    Variable("z_cmd", "output", "m", "position command"),
    Variable("v_cmd", "output", "m/s", "velocity command"),
    Variable("a_cmd", "output", "m/s2", "acceleration command"),
)  # fmt: skip

RESOURCE_FILES = SHIPPED  # embedded into the FMU's resources by the build


class TrajectoryModel(StatelessModel):
    def __init__(self, p: Parameters, options: Options):
        name, resources = options["trajectory_file"], options.get(RESOURCES)
        self.reference = checked_trajectory(name, resources, p).reference

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        z, v, a = self.reference(time)
        return {"z_cmd": z, "v_cmd": v, "a_cmd": a}


MODEL = TrajectoryModel

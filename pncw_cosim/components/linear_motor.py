"""LinearMotor: reference and position servo of the linear-motor drive.

The reference is the built-in trapezoidal profile, a trajectory from another FMU (inputs
z_cmd, v_cmd, a_cmd) or a trajectory file (option ``reference``). F_m at a communication
point depends on the current inputs (direct feedthrough): the servo acts on the measured
state and the reference of the same instant.
"""

from __future__ import annotations

from collections.abc import Callable

from ..params import default_parameters
from ..physics.choices import REFERENCE_SOURCES
from ..physics.drive import ServoGains, paper_motion, servo_force
from ..physics.parameters import Parameters
from .base import (
    ACCELERATION_RANGE,
    FORCE_LIMIT,
    POSITION_RANGE,
    RESOURCES,
    VELOCITY_RANGE,
    Inputs,
    Options,
    Outputs,
    StatelessModel,
    Variable,
    option,
    parameter,
    text_parameter,
)
from .trajectory_file import SHIPPED, checked_trajectory

DESCRIPTION = (
    "Linear-motor drive: 20 Hz position servo with feed-forward and force limit, following "
    "the trapezoidal profile, a trajectory from another FMU or a trajectory file."
)

_P = default_parameters()
PARAMETERS = (
    "M",
    "g",
    "beta",
    "P_d",
    "P_e",
    "D_bore",
    "d_rod",
    "f_drive",
    "zeta_drive",
    "F_m_max",
    "L",
    "z_top",
    "z_bottom",
    "v_max",
    "a_max",
    "t_dwell",
)
TRAJECTORY_FILE = text_parameter(
    "trajectory_file",
    "CSV of time [s] and position [m] (reference = file; Trajectory): a name in the FMU's "
    "resources or an absolute path",
    SHIPPED[0],
)
COMMANDS = ("z_cmd", "v_cmd", "a_cmd")

VARIABLES = (
    *(parameter(n) for n in PARAMETERS),
    option("reference", REFERENCE_SOURCES, "profile"),
    TRAJECTORY_FILE,
    Variable("z", "input", "m", "mass position", _P.z_top, *POSITION_RANGE),
    Variable("z_dot", "input", "m/s", "mass velocity", 0.0, *VELOCITY_RANGE),
    Variable("z_cmd", "input", "m", "position command (inputs)", _P.z_top, *POSITION_RANGE),
    Variable("v_cmd", "input", "m/s", "velocity command (inputs)", 0.0, *VELOCITY_RANGE),
    Variable("a_cmd", "input", "m/s2", "acceleration command (inputs)", 0.0, *ACCELERATION_RANGE),
    Variable("F_m", "output", "N", "motor force on the mass, up positive (within +-F_m_max)",
             minimum=-FORCE_LIMIT, maximum=FORCE_LIMIT, depends_on=("z", "z_dot", *COMMANDS)),
    Variable("z_ref", "output", "m", "position reference", depends_on=("z_cmd",)),
    Variable("v_ref", "output", "m/s", "velocity reference", depends_on=("v_cmd",)),
    Variable("a_ref", "output", "m/s2", "acceleration reference", depends_on=("a_cmd",)),
)  # fmt: skip


Reference = Callable[[float], tuple[float, float, float]]  # time -> (z, v, a)


def reference_of(p: Parameters, options: Options) -> Reference | None:
    """The reference (time -> (z, v, a)) the options choose; None for the inputs."""
    source = REFERENCE_SOURCES.key(options["reference"])
    if source == "profile":
        return paper_motion(p).reference
    if source == "inputs":
        return None
    return checked_trajectory(options["trajectory_file"], options.get(RESOURCES), p).reference


RESOURCE_FILES = SHIPPED  # embedded into the FMU's resources by the build


class LinearMotorModel(StatelessModel):
    def __init__(self, p: Parameters, options: Options):
        self.reference = reference_of(p, options)
        self.gains = ServoGains.from_params(p)

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        if self.reference is None:
            z_ref, v_ref, a_ref = inputs["z_cmd"], inputs["v_cmd"], inputs["a_cmd"]
        else:
            z_ref, v_ref, a_ref = self.reference(time)
        F_m = servo_force(z_ref, v_ref, a_ref, inputs["z"], inputs["z_dot"], self.gains)
        return {"F_m": F_m, "z_ref": z_ref, "v_ref": v_ref, "a_ref": a_ref}


MODEL = LinearMotorModel

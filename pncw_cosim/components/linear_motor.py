"""LinearMotor: motion-profile generator and position servo of the linear-motor drive.

F_m at a communication point depends on the current inputs z and z_dot (direct
feedthrough): the servo acts on the measured state of the same instant.
"""

from __future__ import annotations

from ..params import default_parameters
from ..physics.drive import ServoGains, paper_motion, servo_force
from ..physics.parameters import Parameters
from .base import (
    FORCE_LIMIT,
    POSITION_RANGE,
    VELOCITY_RANGE,
    Inputs,
    Options,
    Outputs,
    StatelessModel,
    Variable,
    parameter,
)

DESCRIPTION = (
    "Linear-motor drive: trapezoidal motion profile and 20 Hz position servo "
    "with feed-forward and force limit."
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
    "z_top",
    "z_bottom",
    "v_max",
    "a_max",
    "t_dwell",
)

VARIABLES = (
    *(parameter(n) for n in PARAMETERS),
    Variable("z", "input", "m", "mass position", _P.z_top, *POSITION_RANGE),
    Variable("z_dot", "input", "m/s", "mass velocity", 0.0, *VELOCITY_RANGE),
    Variable("F_m", "output", "N", "motor force on the mass, up positive (within +-F_m_max)",
             minimum=-FORCE_LIMIT, maximum=FORCE_LIMIT, depends_on=("z", "z_dot")),
    Variable("z_ref", "output", "m", "position reference of the motion profile"),
    Variable("v_ref", "output", "m/s", "velocity reference"),
    Variable("a_ref", "output", "m/s2", "acceleration reference"),
)  # fmt: skip


class LinearMotorModel(StatelessModel):
    def __init__(self, p: Parameters, options: Options):
        self.motion = paper_motion(p)
        self.gains = ServoGains.from_params(p)

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        z_ref, v_ref, a_ref = self.motion.reference(time)
        F_m = servo_force(z_ref, v_ref, a_ref, inputs["z"], inputs["z_dot"], self.gains)
        return {"F_m": F_m, "z_ref": z_ref, "v_ref": v_ref, "a_ref": a_ref}


MODEL = LinearMotorModel

"""CylinderTank: chamber B, tank branch, piston-load dynamics with friction."""

from __future__ import annotations

from ..params import default_parameters
from ..physics.choices import TANK_MODELS
from ..physics.drive import balance_force
from ..physics.integrators import MAX_SUBSTEPS
from ..physics.parameters import Parameters
from ..physics.plant import H_MAX, CylinderTankPlant
from .base import (
    FORCE_LIMIT,
    MASS_FLOW_RANGE,
    Inputs,
    Options,
    Outputs,
    State,
    Variable,
    option,
    parameter,
)

DESCRIPTION = (
    "Pneumatic counterweight cylinder (chamber B, rod side) with its tank "
    "branch and the 95 kg load: Tsai & Shih eqs. (1)-(5), (9). Longest communication step: "
    f"{MAX_SUBSTEPS} substeps of h_max ({MAX_SUBSTEPS * H_MAX:g} s at the default)."
)

_P = default_parameters()
PARAMETERS = (
    "M",
    "g",
    "D_bore",
    "d_rod",
    "L",
    "V_b0",
    "beta",
    "k_stop",
    "c_stop",
    "F_fm1",
    "F_fm2",
    "F_f1",
    "F_f2",
    "v_c1",
    "v_c2",
    "v_s",
    "k",
    "R",
    "T",
    "P_e",
    "r_lam",
    "P_s",
    "P_d",
    "V_t",
    "P_t",
    "C_1",
    "A_t",
    "A_reg",
    "dP_reg",
    "z_top",
)

VARIABLES = (
    *(parameter(n) for n in PARAMETERS),
    option("tank_model", TANK_MODELS, "ideal"),
    Variable("h_max", "parameter", "s", "largest substep of the internal L-stable SDIRK2 "
             "integrator", H_MAX, 1e-6, 1e-2),
    Variable("F_m", "input", "N", "linear-motor force on the mass, up positive",
             balance_force(_P), -FORCE_LIMIT, FORCE_LIMIT),
    Variable("mdot_v", "input", "kg/s", "valve mass flow into chamber B", 0.0,
             *MASS_FLOW_RANGE),
    Variable("z", "output", "m", "mass/piston position, up positive, 0 at the bottom"),
    Variable("z_dot", "output", "m/s", "mass/piston velocity, up positive"),
    Variable("P_b", "output", "Pa", "chamber-B pressure, absolute", minimum=0.0),
    Variable("F_p", "output", "N", "pneumatic force (P_b - P_e)*A_b on the mass, up positive"),
    Variable("V_b", "output", "m3", "chamber-B volume", minimum=0.0),
    Variable("mdot_t", "output", "kg/s", "mass flow from chamber B into the tank"),
    Variable("P_tank", "output", "Pa", "tank pressure, absolute (P_t for the ideal tank)",
             minimum=0.0),
    Variable("F_f", "output", "N", "friction force, positive against upward motion",
             depends_on=("F_m",)),
    Variable("contact", "output", description="end-stop contact: the mass is beyond [0, L]",
             type="Boolean"),
)  # fmt: skip


class CylinderTankModel:
    def __init__(self, p: Parameters, options: Options):
        self.plant = CylinderTankPlant(p, TANK_MODELS.key(options["tank_model"]), options["h_max"])
        self.z0 = p.z_top
        self.x = self.plant.initial_state(self.z0)

    def reset(self, inputs: Inputs) -> None:
        self.x = self.plant.initial_state(self.z0)
        self.plant.stepper.set_state({"Minv": None, "h_used": 0.0, "age": 0, "slope": None})

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        out = self.plant.outputs(self.x, inputs["F_m"])
        out["P_tank"] = out.pop("P_t")
        return out

    def step(self, time: float, h: float, inputs: Inputs) -> None:
        self.x = self.plant.step(self.x, h, inputs["F_m"], inputs["mdot_v"])

    def get_state(self) -> State:
        return {"x": [float(v) for v in self.x], "stepper": self.plant.stepper.get_state()}

    def set_state(self, state: State) -> None:
        self.x = [float(v) for v in state["x"]]
        self.plant.stepper.set_state(state["stepper"])


MODEL = CylinderTankModel

"""ServoValve: the MPYE spool (eq. 6) and its orifice flow into chamber B (eqs. 7-8)."""

from __future__ import annotations

from ..params import default_parameters
from ..physics.choices import SPOOL_MODELS
from ..physics.orifice import FlowFunction
from ..physics.parameters import Parameters
from ..physics.valve import (
    port_flow_per_opening,
    saturate_command,
    spool_after,
    spool_integral,
    spool_zero_crossing,
    static_spool_position,
    valve_mass_flow,
)
from .base import (
    COMMAND_RANGE,
    PRESSURE_RANGE,
    Inputs,
    Options,
    Outputs,
    State,
    Variable,
    option,
    parameter,
)

DESCRIPTION = (
    "FESTO MPYE-5-1/8-HF proportional valve connecting chamber B to supply or "
    "exhaust: Tsai & Shih eqs. (6)-(8)."
)

_P = default_parameters()
PARAMETERS = ("P_s", "P_e", "k", "R", "T", "r_lam", "C_2", "k_v", "f_v", "u_max")

VARIABLES = (
    *(parameter(n) for n in PARAMETERS),
    option("spool_dynamics", SPOOL_MODELS, "dynamic"),
    Variable("u", "input", "V", "valve command about the centre (MPYE set-point minus 5 V); "
             "> 0 fills chamber B, < 0 vents it; beyond +-u_max it saturates", 0.0,
             *COMMAND_RANGE),
    Variable("P_b", "input", "Pa", "chamber-B pressure, absolute", _P.P_d, *PRESSURE_RANGE),
    Variable("mdot_v", "output", "kg/s", "mass flow into chamber B", depends_on=("u", "P_b")),
    Variable("mdot_v_mean", "output", "kg/s", "mean mass flow into chamber B over the last "
             "communication step (exact for the held inputs)"),
    Variable("x_v", "output", "1", "spool position, normalised to full opening",
             minimum=-1.0, maximum=1.0, depends_on=("u",)),
    Variable("saturated", "output", description="the command exceeds the valve range",
             type="Boolean", depends_on=("u",)),
    Variable("m_supply", "output", "kg", "cumulative mass drawn from the supply", minimum=0.0),
    Variable("m_vented", "output", "kg", "cumulative mass vented to exhaust", minimum=0.0),
)  # fmt: skip


class ServoValveModel:
    def __init__(self, p: Parameters, options: Options):
        self.p = p
        self.dynamic = SPOOL_MODELS.key(options["spool_dynamics"]) == "dynamic"
        self.flow = FlowFunction(p.k, p.R, p.r_lam)
        self.CA_max = p.C_2 * p.k_v * p.u_max
        self.x_v, self.m_supply, self.m_vented = 0.0, 0.0, 0.0
        self.mdot_mean = self.m_step = 0.0

    def reset(self, inputs: Inputs) -> None:
        self.x_v = self._spool(inputs["u"]) if not self.dynamic else 0.0
        self.m_supply = self.m_vented = self.mdot_mean = 0.0

    def _spool(self, u: float) -> float:
        return self.x_v if self.dynamic else static_spool_position(u, self.p.u_max)

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        p, x_v = self.p, self._spool(inputs["u"])
        mdot = valve_mass_flow(x_v, inputs["P_b"], p.P_s, p.P_e, self.CA_max, p.T, self.flow)
        return {
            "mdot_v": mdot,
            "mdot_v_mean": self.mdot_mean,
            "x_v": x_v,
            "m_supply": self.m_supply,
            "m_vented": self.m_vented,
            "saturated": saturate_command(inputs["u"], p.u_max) != inputs["u"],
        }

    def step(self, time: float, h: float, inputs: Inputs) -> None:
        p, u, P_b = self.p, inputs["u"], inputs["P_b"]
        self.m_step = 0.0
        if not self.dynamic:
            self._account(static_spool_position(u, p.u_max) * h, P_b)
            self.mdot_mean = self.m_step / h
            return
        crossing = spool_zero_crossing(self.x_v, u, h, p.f_v, p.u_max)
        pieces = (crossing, h - crossing) if crossing is not None else (h,)
        for dt in pieces:
            self._account(spool_integral(self.x_v, u, dt, p.f_v, p.u_max), P_b)
            self.x_v = spool_after(self.x_v, u, dt, p.f_v, p.u_max)
        self.mdot_mean = self.m_step / h

    def _account(self, opening_time: float, P_b: float) -> None:
        """Add the mass of one piece of the step in which x_v keeps its sign."""
        p = self.p
        per_opening = port_flow_per_opening(
            opening_time, P_b, p.P_s, p.P_e, self.CA_max, p.T, self.flow
        )
        mass = per_opening * opening_time
        self.m_step += mass
        if opening_time > 0.0:
            self.m_supply += max(mass, 0.0)
        elif opening_time < 0.0:
            self.m_vented += max(-mass, 0.0)

    def get_state(self) -> State:
        return {
            "x_v": self.x_v,
            "m_supply": self.m_supply,
            "m_vented": self.m_vented,
            "mdot_mean": self.mdot_mean,
        }

    def set_state(self, state: State) -> None:
        self.x_v, self.m_supply, self.m_vented = state["x_v"], state["m_supply"], state["m_vented"]
        self.mdot_mean = state["mdot_mean"]


MODEL = ServoValveModel

"""The four co-simulation components as plain models, one per FMU (no FMI import).

Each model has ``reset(inputs)``, ``outputs(time, inputs) -> dict``, ``step(time, h, inputs)``
with the inputs held over the step, and ``get_state()`` / ``set_state(state)`` returning and
taking plain JSON-compatible data. Inputs and outputs are dicts keyed by the FMU variable
names (SI units). The FMU adapters of :mod:`pncw_cosim.fmu` wrap them; the reference results
in ``fmus/*/`` are produced by them directly.
"""

from __future__ import annotations

from .controller import ControllerState, PressureController
from .drive import ServoGains, paper_motion, servo_force
from .orifice import FlowFunction
from .plant import CylinderTankPlant
from .valve import (
    port_flow_per_opening,
    saturate_command,
    spool_after,
    spool_integral,
    spool_zero_crossing,
    static_spool_position,
    valve_mass_flow,
)

LAWS = ("fsmc", "smc", "pi")
TANK_OPTIONS = ("ideal", "finite")
SAMPLE_TOLERANCE = 1e-9  # s: a sampling instant this close to a communication point is on it


class CylinderTankModel:
    def __init__(self, p, options):
        self.plant = CylinderTankPlant(p, TANK_OPTIONS[options["tank_model"]],
                                       options["h_max"])  # fmt: skip
        self.z0 = p.z_top
        self.x = self.plant.initial_state(self.z0)

    def reset(self, inputs) -> None:
        self.x = self.plant.initial_state(self.z0)
        self.plant.stepper.set_state({"Minv": None, "h_used": 0.0, "age": 0, "slope": None})

    def outputs(self, time, inputs) -> dict:
        out = self.plant.outputs(self.x, inputs["F_m"])
        out["P_tank"] = out.pop("P_t")
        return out

    def step(self, time, h, inputs) -> None:
        self.x = self.plant.step(self.x, h, inputs["F_m"], inputs["mdot_v"])

    def get_state(self) -> dict:
        return {"x": [float(v) for v in self.x], "stepper": self.plant.stepper.get_state()}

    def set_state(self, state) -> None:
        self.x = [float(v) for v in state["x"]]
        self.plant.stepper.set_state(state["stepper"])


class ServoValveModel:
    def __init__(self, p, options):
        self.p = p
        self.dynamic = options["spool_dynamics"] == 1
        self.flow = FlowFunction(p.k, p.R, p.r_lam)
        self.CA_max = p.C_2 * p.k_v * p.u_max
        self.x_v, self.m_supply, self.m_vented = 0.0, 0.0, 0.0
        self.mdot_mean = self.m_step = 0.0

    def reset(self, inputs) -> None:
        self.x_v = self._spool(inputs["u"]) if not self.dynamic else 0.0
        self.m_supply = self.m_vented = self.mdot_mean = 0.0

    def _spool(self, u: float) -> float:
        return self.x_v if self.dynamic else static_spool_position(u, self.p.u_max)

    def outputs(self, time, inputs) -> dict:
        p, x_v = self.p, self._spool(inputs["u"])
        mdot = valve_mass_flow(x_v, inputs["P_b"], p.P_s, p.P_e, self.CA_max, p.T, self.flow)
        return {"mdot_v": mdot, "mdot_v_mean": self.mdot_mean, "x_v": x_v,
                "m_supply": self.m_supply, "m_vented": self.m_vented,
                "saturated": saturate_command(inputs["u"], p.u_max) != inputs["u"]}  # fmt: skip

    def step(self, time, h, inputs) -> None:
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
        per_opening = port_flow_per_opening(opening_time, P_b, p.P_s, p.P_e, self.CA_max, p.T,
                                            self.flow)  # fmt: skip
        mass = per_opening * opening_time
        self.m_step += mass
        if opening_time > 0.0:
            self.m_supply += max(mass, 0.0)
        elif opening_time < 0.0:
            self.m_vented += max(-mass, 0.0)

    def get_state(self) -> dict:
        return {"x_v": self.x_v, "m_supply": self.m_supply, "m_vented": self.m_vented,
                "mdot_mean": self.mdot_mean}  # fmt: skip

    def set_state(self, state) -> None:
        self.x_v, self.m_supply, self.m_vented = state["x_v"], state["m_supply"], state["m_vented"]
        self.mdot_mean = state["mdot_mean"]


class FuzzySMCModel:
    def __init__(self, p, options):
        self.ctrl = PressureController(p, LAWS[options["law"]], delay_samples=1)
        self.T_s = 1.0 / p.f_s
        self.k = 0  # index of the next sampling instant
        self.u = 0.0

    def reset(self, inputs) -> None:
        self.ctrl.reset(inputs["P_b"], inputs["z"])
        self.k, self.u = 0, 0.0

    def outputs(self, time, inputs) -> dict:
        last = self.ctrl.state.last
        keys = ("S", "S_dot", "z_dot_est", "u_hat", "u_fuzzy")
        return {"u": self.u, **{key: last.get(key, 0.0) for key in keys}}

    def step(self, time, h, inputs) -> None:
        end = time + h
        while self.k * self.T_s < end - SAMPLE_TOLERANCE:
            self.u = self.ctrl.sample(inputs["P_b"], inputs["z"])
            self.k += 1
        if self.k * self.T_s <= end + SAMPLE_TOLERANCE:  # the next instant is now: its command
            self.u = self.ctrl.state.pending_u[0]

    def get_state(self) -> dict:
        st = self.ctrl.state
        return {"k": self.k, "u": self.u, "z_window": list(st.z_window),
                "S_previous": st.S_previous, "pending_u": list(st.pending_u),
                "integral": st.integral, "last": dict(st.last)}  # fmt: skip

    def set_state(self, state) -> None:
        self.k, self.u = state["k"], state["u"]
        self.ctrl.set_state(ControllerState(state["z_window"], state["S_previous"],
                                            state["pending_u"], state["integral"],
                                            state["last"]))  # fmt: skip


class StatelessModel:
    """A component whose outputs depend on time and inputs only: nothing to step or save."""

    def reset(self, inputs) -> None:
        pass

    def step(self, time, h, inputs) -> None:
        pass

    def get_state(self) -> dict:
        return {}

    def set_state(self, state) -> None:
        pass


class LinearMotorModel(StatelessModel):
    def __init__(self, p, options):
        self.motion = paper_motion(p)
        self.gains = ServoGains.from_params(p)

    def outputs(self, time, inputs) -> dict:
        z_ref, v_ref, a_ref = self.motion.reference(time)
        F_m = servo_force(z_ref, v_ref, a_ref, inputs["z"], inputs["z_dot"], self.gains)
        return {"F_m": F_m, "z_ref": z_ref, "v_ref": v_ref, "a_ref": a_ref}

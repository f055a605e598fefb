"""The whole rig as one set of equations: drive + piston-load + chamber B + tank (+ valve).

:class:`Rig` gathers eqs. (1)-(9) and the drive servo into a state-space model
``derivatives(t, x) -> dx/dt`` with x = [z, z_dot, P_b] (+ [x_v] for the active method with
spool dynamics) (+ [P_t] for a finite tank), and an ``outputs`` function for the algebraic
signals. The valve command ``u`` [V] is an input held by the caller (the sampled
controller). Constants are computed once, so the right-hand side stays cheap; the physics
itself stays in the component modules.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace

from .choices import METHODS, SPOOL_MODELS, TANK_MODELS
from .drive import MotionProfile, ServoGains, paper_motion, servo_force
from .parameters import Parameters
from .plant import CylinderTankPlant
from .valve import spool_rate, static_spool_position, valve_mass_flow


@dataclass(frozen=True)
class RigOutputs:
    """Algebraic signals of the rig at one instant (SI units)."""

    z_ref: float
    v_ref: float
    F_m: float
    F_p: float
    F_f: float
    mdot_t: float
    mdot_v: float
    x_v: float
    P_t: float


class Rig:
    """Drive, cylinder, tank and, for the active method, the servo valve (eqs. 1-9)."""

    def __init__(
        self,
        p: Parameters,
        method: str = "conventional",
        *,
        motion: MotionProfile | None = None,
        tank: str = "ideal",
        valve: str = "dynamic",
    ):
        METHODS.check(method)
        TANK_MODELS.check(tank)
        SPOOL_MODELS.check(valve)
        self.p, self.method, self.tank, self.valve = p, method, tank, valve
        self._c = SimpleNamespace(**p)  # plain attributes: the right-hand side reads many
        self.motion = motion if motion is not None else paper_motion(p)
        self.plant = CylinderTankPlant(p, tank)
        self.flow = self.plant.flow
        self.gains = ServoGains.from_params(p)
        self.CA_v = p.C_2 * p.k_v * p.u_max
        self.has_spool = method == "active" and valve == "dynamic"
        names = ["z", "z_dot", "P_b"]
        if self.has_spool:
            names.append("x_v")
        if tank == "finite":
            names.append("P_t")
        self.state_names = tuple(names)
        self._i_P_t = names.index("P_t") if tank == "finite" else None
        self.u = 0.0  # valve command [V] about the centre, held by the caller

    def initial_state(self) -> list[float]:
        """Equilibrium at the first position of the motion: at rest, P_b = P_d, P_t preset."""
        x0 = [self.motion.z_initial, 0.0, self.p.P_d]
        if self.has_spool:
            x0.append(0.0)
        if self.tank == "finite":
            x0.append(self.p.P_t)
        return x0

    def _inputs(
        self, t: float, x: Sequence[float]
    ) -> tuple[tuple[float, float], float, float, float, tuple[float, ...]]:
        """Motor force, valve opening and flow, and the plant's part of the state at t."""
        p = self._c
        z, z_dot, P_b = x[0], x[1], x[2]
        z_ref, v_ref, a_ref = self.motion.reference(t)
        F_m = servo_force(z_ref, v_ref, a_ref, z, z_dot, self.gains)
        mdot_v = x_v = 0.0
        if self.method == "active":
            x_v = x[3] if self.has_spool else static_spool_position(self.u, p.u_max)
            mdot_v = valve_mass_flow(x_v, P_b, p.P_s, p.P_e, self.CA_v, p.T, self.flow)
        plant_x = (z, z_dot, P_b, x[self._i_P_t]) if self._i_P_t is not None else (z, z_dot, P_b)
        return (z_ref, v_ref), F_m, x_v, mdot_v, plant_x

    def derivatives(self, t: float, x: Sequence[float]) -> list[float]:
        """dx/dt of the rig's state x at time t [s] under the held command self.u."""
        _, F_m, x_v, mdot_v, plant_x = self._inputs(t, x)
        dx = self.plant.derivatives(plant_x, F_m, mdot_v)
        if self.has_spool:
            dx.insert(3, spool_rate(x_v, self.u, self._c.f_v, self._c.u_max))
        return dx

    def outputs(self, t: float, x: Sequence[float]) -> RigOutputs:
        """The algebraic signals at time t [s] for state x."""
        (z_ref, v_ref), F_m, x_v, mdot_v, plant_x = self._inputs(t, x)
        out = self.plant.outputs(plant_x, F_m)
        return RigOutputs(
            z_ref, v_ref, F_m, out["F_p"], out["F_f"], out["mdot_t"], mdot_v, x_v, out["P_t"]
        )

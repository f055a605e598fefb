"""The plant of the CylinderTank FMU: piston-load, chamber B and tank, inputs held per step.

``CylinderTankPlant`` is eqs. (1)-(5)/(9) as a model with state x = [z, z_dot, P_b]
(+ [P_t] for a finite tank) and inputs u = (F_m, mdot_v) held constant over a step (zero-order
hold, as a co-simulation delivers them). The monolithic :class:`~pncw_cosim.physics.rig.Rig` uses
the same right-hand side; :meth:`CylinderTankPlant.step` integrates it with the fixed-step
L-stable SDIRK2 of :mod:`pncw_cosim.physics.integrators`.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import SimpleNamespace

from .chamber import pressure_rate
from .choices import TANK_MODELS
from .geometry import annulus_area, chamber_volume, end_stop_penetration
from .integrators import Rate, ReusingStepper
from .orifice import FlowFunction
from .parameters import Parameters
from .piston import LoadParameters, acceleration, pneumatic_force
from .tank import regulator_mass_flow, tank_mass_flow, tank_pressure_rate

#: substep of the internal integrator [s]: accurate to well below 1 kPa (docs/fmus.md)
H_MAX = 1e-3


class CylinderTankPlant:
    """Piston-load dynamics with friction, chamber B and the tank branch."""

    def __init__(self, p: Parameters, tank: str = "ideal", h_max: float = H_MAX):
        TANK_MODELS.check(tank)
        self.p = SimpleNamespace(**p)
        # what derivatives() reads at every evaluation (compiled: C doubles, no look-ups)
        self.load = LoadParameters(p)
        self.P_e, self.P_t, self.T, self.V_b0, self.k, self.R = (
            float(p[name]) for name in ("P_e", "P_t", "T", "V_b0", "k", "R")
        )
        self.tank = tank
        self.h_max = h_max
        self.flow = FlowFunction(p.k, p.R, p.r_lam)
        self.A_b = annulus_area(p.D_bore, p.d_rod)
        self.CA_t = p.C_1 * p.A_t
        self.n_states = 4 if tank == "finite" else 3
        self.scale = [p.L, 1.0, p.P_s, p.P_s][: self.n_states]
        self.stepper = ReusingStepper(self.scale, h_max, self.physical)

    def initial_state(self, z0: float) -> list[float]:
        """At rest at z0 [m] with P_b = P_d and the tank at its preset."""
        p = self.p
        return [z0, 0.0, p.P_d, p.P_t][: self.n_states]

    def derivatives(self, x: Sequence[float], F_m: float, mdot_v: float) -> list[float]:
        """dx/dt [z_dot, z_ddot, dP_b/dt (, dP_t/dt)] for motor force F_m [N] and valve
        mass flow mdot_v [kg/s] into chamber B."""
        z, z_dot, P_b = x[0], x[1], x[2]
        P_t = x[3] if self.n_states == 4 else self.P_t
        F_p = pneumatic_force(P_b, self.P_e, self.A_b)
        z_ddot, _ = acceleration(z, z_dot, F_m, F_p, self.load)
        mdot_t = tank_mass_flow(P_b, P_t, self.CA_t, self.T, self.flow)
        V_b = chamber_volume(z, self.V_b0, self.A_b)
        dx = [
            z_dot,
            z_ddot,
            pressure_rate(P_b, V_b, self.A_b, z_dot, mdot_v - mdot_t, self.k, self.R, self.T),
        ]
        if self.n_states == 4:
            p = self.p
            mdot_reg = regulator_mass_flow(
                P_t, p.P_t, p.P_s, p.P_e, p.A_reg, p.dP_reg, p.T, self.flow
            )
            dx.append(tank_pressure_rate(mdot_t + mdot_reg, p.V_t, p.k, p.R, p.T))
        return dx

    def outputs(self, x: Sequence[float], F_m: float) -> dict[str, float | bool]:
        """Output signals for state x (SI): z, z_dot, P_b, F_p, V_b, mdot_t, F_f, contact, P_t."""
        p = self.p
        z, z_dot, P_b = float(x[0]), float(x[1]), float(x[2])
        P_t = float(x[3]) if self.n_states == 4 else p.P_t
        F_p = pneumatic_force(P_b, p.P_e, self.A_b)
        _, F_f = acceleration(z, z_dot, F_m, F_p, self.load)
        return {
            "z": z,
            "z_dot": z_dot,
            "P_b": P_b,
            "F_p": F_p,
            "V_b": chamber_volume(z, p.V_b0, self.A_b),
            "mdot_t": tank_mass_flow(P_b, P_t, self.CA_t, p.T, self.flow),
            "F_f": F_f,
            "contact": end_stop_penetration(z, p.L) != 0.0,
            "P_t": P_t,
        }

    def step(self, x: Sequence[float], h: float, F_m: float, mdot_v: float) -> list[float]:
        """The state after h [s] with F_m and mdot_v held (raises IntegrationError)."""
        return self.stepper.advance(HeldInputs(self, F_m, mdot_v), x, h)

    def physical(self, x: Sequence[float]) -> bool:
        """Absolute pressures positive and the chamber volume positive."""
        pressures_ok = x[2] > 0.0 and (self.n_states == 3 or x[3] > 0.0)
        return pressures_ok and chamber_volume(x[0], self.p.V_b0, self.A_b) > 0.0


class HeldInputs(Rate):
    """The plant's right-hand side with its inputs held over a step."""

    def __init__(self, plant: CylinderTankPlant, F_m: float, mdot_v: float):
        self.plant, self.F_m, self.mdot_v = plant, F_m, mdot_v

    def rate(self, x: Sequence[float]) -> list[float]:
        return self.plant.derivatives(x, self.F_m, self.mdot_v)

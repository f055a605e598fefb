"""The chamber-pressure controller of the active method, eqs. (10)-(18), as run on the rig.

Discrete time as on the rig: the controller samples P_b and z every 1/f_s (100 Hz), holds its
command (zero-order hold), and applies the command computed from the samples at t_k from
t_k+1 on (one-sample computation delay). Sampling, quantisation and delay live here, once: a
host calls :meth:`PressureController.sample` at each sampling instant and applies the
returned command until the next one.

Laws (same inputs and outputs):

- ``fsmc``: the paper's fuzzy sliding-mode control, u = u_hat + Gu*u_f(Ge*S, Gv*dS/dt);
- ``smc``: classic SMC with a boundary layer on the same nominal law, u = u_hat - K*sat(S/Phi);
- ``pi``: PI on the pressure error with anti-windup (conditional integration).

S = P_b - P_d (eq. 10), both as the pressure sensor reads them (with its noise, sigma_p,
Gaussian and counter-based (:mod:`.noise`), then quantised); dS/dt by
backward difference of the sampled S (eq. 11); z_dot by a least-squares straight-line fit
over the last N sampled positions (Brown, Schneider & Mulligan 1992). The nominal law
(eq. 15), with b_hat = sqrt(b_min*b_max) and P_U2, P_D2 chosen by the sign of z_dot:

    u_hat = k*P_b*z_dot / (b_hat * P_U2 * f(P_D2/P_U2)),   b = C_2*k*k_v*R*sqrt(T)/A_b

The command is saturated to the valve range [-u_max, u_max] V about the valve's centre.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

from .choices import CONTROL_LAWS, VELOCITY_SOURCES
from .fuzzy import FuzzyInference
from .noise import gaussian
from .orifice import FlowFunction
from .parameters import Parameters
from .valve import saturate_command


def quantise(x: float, q: float) -> float:
    """x rounded to the nearest multiple of the resolution q (q = 0: no quantisation)."""
    return q * round(x / q) if q > 0.0 else x


def least_squares_slope_weights(n: int, dt: float) -> list[float]:
    """Weights w such that sum(w * window) is the slope of the LS line through n samples dt
    apart."""
    if n < 2:
        raise ValueError(f"velocity window N_vel = {n} is invalid: expected at least 2 samples")
    centred = [k - (n - 1) / 2.0 for k in range(n)]
    spread = dt * math.fsum(c * c for c in centred)
    return [c / spread for c in centred]


@dataclass
class ControllerState:
    """Everything the controller remembers between samples (saved and restored exactly)."""

    z_window: list[float]
    S_previous: float
    pending_u: list[float]
    integral: float = 0.0
    last: dict[str, float] = field(default_factory=dict)
    samples: int = 0  # samples taken: the counter of the sensor noise


class PressureController:
    """Sampled chamber-pressure controller (fuzzy SMC, boundary-layer SMC or PI)."""

    def __init__(
        self,
        p: Parameters,
        law: str = "fsmc",
        *,
        delay_samples: int = 1,
        velocity: str = "estimated",
        noise_seed: int = 0,
    ):
        CONTROL_LAWS.check(law)
        VELOCITY_SOURCES.check(velocity)
        if delay_samples not in (0, 1):
            raise ValueError(f"delay_samples = {delay_samples} is invalid: expected 0 or 1")
        self.p, self.law, self.delay, self.velocity = p, law, delay_samples, velocity
        self.noise_seed = noise_seed
        self.T_s = 1.0 / p.f_s
        self.flow = FlowFunction(p.k, p.R, p.r_lam)
        self.fuzzy = FuzzyInference()
        self.b_hat = math.sqrt(p.b_min * p.b_max)
        self.n_vel = int(p.N_vel)
        self.weights = least_squares_slope_weights(self.n_vel, self.T_s)
        # the set-point as the sensor would read it: no standing error at equilibrium
        self.P_d_counts = quantise(p.P_d, p.q_p)
        self.state = self._initial_state(p.P_d, 0.0)

    # --- state -------------------------------------------------------------------------------
    def _initial_state(self, P_b: float, z: float) -> ControllerState:
        S = quantise(P_b, self.p.q_p) - self.P_d_counts
        z_q = quantise(z, self.p.q_z)
        return ControllerState([z_q] * self.n_vel, S, [0.0] * self.delay)

    def reset(self, P_b: float, z: float) -> None:
        """Start at rest from samples P_b [Pa], z [m]: windows pre-filled, no transient."""
        self.state = self._initial_state(P_b, z)

    def get_state(self) -> ControllerState:
        return copy.deepcopy(self.state)

    def set_state(self, state: ControllerState) -> None:
        self.state = copy.deepcopy(state)

    # --- one sample --------------------------------------------------------------------------
    def nominal_command(self, P_b: float, z_dot: float) -> float:
        """u_hat [V] of eq. (15) for pressure P_b [Pa] and velocity z_dot [m/s]."""
        p = self.p
        if z_dot >= 0.0:
            P_U, P_D = p.P_s, P_b
        else:
            P_U, P_D = P_b, p.P_e
        denominator = self.b_hat * P_U * self.flow(min(P_D / P_U, 1.0))
        if denominator <= 0.0:
            return math.copysign(p.u_max, z_dot)
        return p.k * P_b * z_dot / denominator

    def sample(self, P_b: float, z: float, z_dot_true: float = 0.0) -> float:
        """Take the samples of one instant t_k; return the command [V] to hold from t_k on.

        P_b [Pa] and z [m] are the true values; the sensors add their noise (sigma_p, the
        draw numbered by the samples taken, of noise_seed) and quantise; z_dot_true [m/s] is
        used only with ``velocity="true"`` (the ideal-loop studies).
        """
        p, st = self.p, self.state
        if p.sigma_p > 0.0:  # the sensor's noise, then its converter
            P_b += p.sigma_p * gaussian(self.noise_seed, st.samples)
        st.samples += 1
        P_meas = quantise(P_b, p.q_p)
        st.z_window = [*st.z_window[1:], quantise(z, p.q_z)]
        S = P_meas - self.P_d_counts
        S_dot = (S - st.S_previous) / self.T_s
        st.S_previous = S
        if self.velocity == "estimated":
            last = st.z_window[-1]  # relative to the newest sample: exact 0 on a still window
            z_dot = math.fsum(
                w * (z_k - last) for w, z_k in zip(self.weights, st.z_window, strict=True)
            )
        else:
            z_dot = z_dot_true
        u_hat = u_fuzzy = 0.0
        if self.law == "pi":
            u = self._pi(S)
        else:
            u_hat = self.nominal_command(P_meas, z_dot)
            if self.law == "fsmc":
                u_fuzzy = p.G_u * self.fuzzy(p.G_e * S, p.G_v * S_dot)
            else:
                u_fuzzy = -p.K_smc * min(max(S / p.Phi_smc, -1.0), 1.0)
            u = saturate_command(u_hat + u_fuzzy, p.u_max)
        st.last = {
            "S": S,
            "S_dot": S_dot,
            "z_dot_est": z_dot,
            "u_hat": u_hat,
            "u_fuzzy": u_fuzzy,
            "u_computed": u,
        }
        if not self.delay:
            return u
        applied, st.pending_u = st.pending_u[0], [*st.pending_u[1:], u]
        return applied

    def _pi(self, S: float) -> float:
        """PI on the pressure error; integrates only while that does not deepen saturation."""
        p, st = self.p, self.state
        trial = st.integral + S * self.T_s
        u = -(p.K_pi_p * S + p.K_pi_i * trial)
        if abs(u) <= p.u_max or (u > 0) != (S < 0):
            st.integral = trial
        else:
            u = -(p.K_pi_p * S + p.K_pi_i * st.integral)
        return saturate_command(u, p.u_max)

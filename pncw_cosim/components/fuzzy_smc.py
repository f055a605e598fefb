"""FuzzySMC: the sampled chamber-pressure controller (Section 4), as run on the rig.

Timing: the controller samples its inputs at its own instants k/f_s (an integer count, not an
accumulated time) and its output at a communication point t is the command in force from t:
the command computed from the samples at t_k appears at t_k+1 (the rig's one-sample delay).
The output is a state, not a function of the current inputs, so neither Jacobi nor
Gauss-Seidel coupling adds a delay as long as the master steps this FMU after the valve (or
in parallel); it must be stepped with communication points on its sampling instants.
"""

from __future__ import annotations

from ..params import default_parameters
from ..physics.choices import CONTROL_LAWS
from ..physics.controller import ControllerState, PressureController
from ..physics.parameters import Parameters
from .base import (
    POSITION_RANGE,
    PRESSURE_RANGE,
    VOLTAGE_LIMIT,
    Inputs,
    Options,
    Outputs,
    State,
    Variable,
    option,
    parameter,
)
from .timing import TICKS_PER_SECOND

DESCRIPTION = (
    "Fuzzy sliding-mode chamber-pressure controller, sampled at f_s with a "
    "one-sample delay: Tsai & Shih eqs. (10)-(18)."
)
MAX_SAMPLES_PER_STEP = 100_000  # bounded work: 1000 s of a 100 Hz controller in one step

_P = default_parameters()
PARAMETERS = (
    "P_d",
    "P_s",
    "P_e",
    "k",
    "R",
    "r_lam",
    "f_s",
    "G_e",
    "G_v",
    "G_u",
    "u_max",
    "b_min",
    "b_max",
    "N_vel",
    "q_z",
    "q_p",
    "K_pi_p",
    "K_pi_i",
    "K_smc",
    "Phi_smc",
    "sigma_p",
)

VARIABLES = (
    *(parameter(n) for n in PARAMETERS),
    option("law", CONTROL_LAWS, "fsmc"),
    Variable("noise_seed", "parameter", "1", "seed of the pressure-sensor noise (sigma_p)", 0, 0,
             2**31 - 1, "Integer"),
    Variable("P_b", "input", "Pa", "chamber-B pressure as measured, absolute", _P.P_d,
             *PRESSURE_RANGE),
    Variable("z", "input", "m", "mass position as measured", _P.z_top, *POSITION_RANGE),
    Variable("u", "output", "V", "valve command about the centre, in force from this instant "
             "(within +-u_max)", minimum=-VOLTAGE_LIMIT, maximum=VOLTAGE_LIMIT),
    Variable("S", "output", "Pa", "sliding variable P_b - P_d at the last sample"),
    Variable("S_dot", "output", "Pa/s", "dS/dt at the last sample"),
    Variable("z_dot_est", "output", "m/s", "estimated velocity at the last sample"),
    Variable("u_hat", "output", "V", "nominal (equivalent) control, eq. (15)"),
    Variable("u_fuzzy", "output", "V", "fuzzy (or switching, or PI) part of the command"),
)  # fmt: skip


class FuzzySMCModel:
    def __init__(self, p: Parameters, options: Options):
        law = CONTROL_LAWS.key(options["law"])
        self.ctrl = PressureController(p, law, delay_samples=1, noise_seed=options["noise_seed"])
        self.period = round(TICKS_PER_SECOND / p.f_s)  # in ticks: whole (params checks it)
        self.k = 0  # index of the next sampling instant
        self.u = 0.0
        self.warnings: list[str] = []  # for the host's log, taken after each step
        self._warned = False

    def reset(self, inputs: Inputs) -> None:
        self.k, self.u = 0, 0.0  # the first sample seeds the windows

    def outputs(self, time: float, inputs: Inputs) -> Outputs:
        last = self.ctrl.state.last
        keys = ("S", "S_dot", "z_dot_est", "u_hat", "u_fuzzy")
        return {"u": self.u, **{key: last.get(key, 0.0) for key in keys}}

    def step(self, time: float, h: float, inputs: Inputs) -> None:
        """Sample at every instant k/f_s in [time, time + h): its own instants, on the FMU's
        integer clock, whatever the host's step."""
        start, end = round(time * TICKS_PER_SECOND), round((time + h) * TICKS_PER_SECOND)
        samples = -(-end // self.period) - self.k  # instants before end not yet sampled
        if samples > MAX_SAMPLES_PER_STEP:
            raise ValueError(
                f"a step of {h!r} s holds {samples} sampling instants: at most "
                f"{MAX_SAMPLES_PER_STEP} ({MAX_SAMPLES_PER_STEP * self.period / 1e6:g} s at f_s)"
            )
        while self.k * self.period < end:
            instant = self.k * self.period
            if instant > start:
                self._late(instant, start, end)
            if self.k == 0:  # seed the windows from the first sample: no start-up transient
                self.ctrl.reset(inputs["P_b"], inputs["z"])
            self.u = self.ctrl.sample(inputs["P_b"], inputs["z"])
            self.k += 1
        if self.k * self.period == end:  # the next instant is now: its command
            self.u = self.ctrl.state.pending_u[0]

    def _late(self, instant: int, start: int, end: int) -> None:
        if not self._warned:
            self._warned = True
            self.warnings.append(
                f"the sampling instant t = {instant / 1e6:g} s falls inside the step "
                f"[{start / 1e6:g}, {end / 1e6:g}] s: it samples the inputs of "
                f"{start / 1e6:g} s and its command is seen {(end - instant) / 1e3:g} ms late; "
                f"step on the {self.period / 1e3:g} ms sampling instants (warned once)"
            )

    def get_state(self) -> State:
        st = self.ctrl.state
        return {
            "k": self.k,
            "u": self.u,
            "z_window": list(st.z_window),
            "S_previous": st.S_previous,
            "pending_u": list(st.pending_u),
            "integral": st.integral,
            "last": dict(st.last),
            "samples": st.samples,
        }

    def set_state(self, state: State) -> None:
        self.k, self.u = state["k"], state["u"]
        self.ctrl.set_state(
            ControllerState(
                state["z_window"],
                state["S_previous"],
                state["pending_u"],
                state["integral"],
                state["last"],
                state["samples"],
            )
        )


MODEL = FuzzySMCModel

"""The parameter set: every parameter of the rig in one place.

Each entry carries its value in SI units, the unit, the paper's symbol, a description and
its provenance:

- ``paper``: stated in Tsai & Shih;
- ``derived``: computed from other values (the derivation is named);
- ``datasheet`` / ``standard``: taken from a cited data sheet or standard;
- ``calibrated``: set by :mod:`pncw_cosim.studies.calibration` against a named target; the values
  live in ``calibration.json`` beside this file, written by that script;
- ``assumed``: a documented engineering choice the paper leaves open.

:func:`default_parameters` returns a validated :class:`ParameterSet`; every change goes
through :meth:`ParameterSet.replace`, which validates again. Nothing is clipped: an invalid
value raises :class:`ParameterError` naming the parameter, its value, unit and allowed range.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from .physics.geometry import annulus_area
from .physics.orifice import FlowFunction
from .physics.valve import flow_gain_b

INF = math.inf
PROVENANCES = ("paper", "derived", "datasheet", "standard", "calibrated", "assumed")
CALIBRATION_FILE = Path(__file__).with_name("calibration.json")


@dataclass(frozen=True)
class Parameter:
    """One parameter: value (SI), unit, paper symbol, meaning, provenance and bounds."""

    name: str
    value: float
    unit: str
    symbol: str
    description: str
    provenance: str
    source: str
    minimum: float = -INF
    maximum: float = INF
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False

    def range_text(self) -> str:
        lo = "(" if self.exclusive_minimum or self.minimum == -INF else "["
        hi = ")" if self.exclusive_maximum or self.maximum == INF else "]"  # inf is refused
        return f"{lo}{self.minimum:g}, {self.maximum:g}{hi} {self.unit}"

    def admits(self, x: float) -> bool:
        """True when ``x`` is finite and inside this parameter's range."""
        above_min = x > self.minimum if self.exclusive_minimum else x >= self.minimum
        below_max = x < self.maximum if self.exclusive_maximum else x <= self.maximum
        return math.isfinite(x) and above_min and below_max


class ParameterError(ValueError):
    """An invalid parameter value; the message names parameter, value, unit and range."""

    def __init__(self, name: str, value: object, unit: str, expected: str):
        self.name, self.value, self.unit, self.expected = name, value, unit, expected
        super().__init__(f"parameter '{name}' = {value!r} {unit} is invalid: expected {expected}")


# --- derived values --------------------------------------------------------------------------

#: ISO 8778 standard reference atmosphere (ANR): 100 kPa, 20 degC.
ANR_PRESSURE = 100e3
ANR_TEMPERATURE = 293.15


def valve_area_from_nominal_flow(
    q_nN: float, P_e: float, k: float, R: float, T: float, r_lam: float
) -> float:
    """Effective area C_2*A_v,max [m2] of a valve from its standard nominal flow q_nN [m3/s ANR].

    The standard nominal flow is measured at 6 bar gauge inlet and 5 bar gauge outlet
    (a 1 bar drop, subsonic); it is converted to a mass flow at ANR density (ISO 8778) and
    solved for the effective area of eq. (8) at that operating point.
    """
    P_1, P_2 = 6e5 + P_e, 5e5 + P_e
    mass_flow = q_nN * ANR_PRESSURE / (R * ANR_TEMPERATURE)
    f = FlowFunction(k, R, r_lam)(P_2 / P_1)
    return mass_flow * math.sqrt(T) / (P_1 * f)


MPYE_NOMINAL_FLOW = 700e-3 / 60  # m3/s ANR: FESTO MPYE-5-1/8-HF data sheet, 700 l/min
MPYE_U_MAX = 5.0  # V: MPYE set-point 0-10 V with the centre at 5 V


# the values the derived parameters below are computed from, each written once here
_AIR = {"k": 1.4, "R": 287.0, "T": 293.15, "P_e": 101325.0, "r_lam": 0.999}
_CYLINDER = {"D_bore": 0.08, "d_rod": 0.03}
_C_2 = 1.0
_P_SET = 320e3  # Pa: the paper's set-point, to which the regulator presets the tank too


def _mpye_k_v() -> float:
    a = _AIR
    area = valve_area_from_nominal_flow(
        MPYE_NOMINAL_FLOW, a["P_e"], a["k"], a["R"], a["T"], a["r_lam"]
    )
    return area / MPYE_U_MAX


def _b_datasheet() -> float:
    """b of eq. (13) for the data-sheet valve and the paper's cylinder, at 20 degC."""
    A_b = annulus_area(_CYLINDER["D_bore"], _CYLINDER["d_rod"])
    return flow_gain_b(_C_2, _AIR["k"], _mpye_k_v(), _AIR["R"], _AIR["T"], A_b)


def _load_calibration() -> dict[str, float]:
    data = json.loads(CALIBRATION_FILE.read_text())
    return {name: float(entry["value"]) for name, entry in data["values"].items()}


_CAL = _load_calibration()
_CAL_TARGET = (
    "scripts/calibrate.py: conventional reference run at the highest setting velocity, peak "
    "rise 60 kPa on the downward and peak drop 40 kPa on the upward stroke (the paper's)"
)
_FESTO_FRICTION = (
    "because the paper gives no friction values: FESTO technical information puts cylinder "
    "friction at about 10 % of the theoretical force (944 N here); Coulomb level 2/3 of the "
    "static level"
)
_TUNED = (
    "scripts/tune_baselines.py: smallest peak at the highest setting velocity on the full rig "
    "with a 6 dB gain margin; docs/controller.md"
)
_NO_END_STOP = "because the paper models no end stop: "
_NO_DRIVE = "because the paper describes no drive controller: "
_NO_REGULATOR = "because the paper gives no regulator data: "
#: the setting velocities of the experiments [m/s]: this project's choice, the paper names
#: no values (it reports the highest velocity only)
SETTING_VELOCITIES = (0.1, 0.2, 0.3, 0.4, 0.5)
_SETTING = ", ".join(f"{v:g}" for v in SETTING_VELOCITIES)
_MOTION = (
    "because the paper shows the motion in its figures without stating it: the project's "
    "reading of Figs. 9 and 10"
)

PARAMETERS: tuple[Parameter, ...] = (
    # load and cylinder
    Parameter("M", 95.0, "kg", "M", "moving mass (spindle head)", "paper", "Section 5",
              0, INF, True),
    Parameter("g", 9.80665, "m/s2", "g", "gravitational acceleration", "standard",
              "standard gravity, CGPM 1901 / ISO 80000-3", 0, INF, True),
    Parameter("D_bore", _CYLINDER["D_bore"], "m", "D", "cylinder bore", "paper", "Section 5",
              0, INF, True),
    Parameter("d_rod", _CYLINDER["d_rod"], "m", "d", "piston-rod diameter", "paper",
              "Section 5", 0, INF, True),
    Parameter("L", 0.2, "m", "L", "stroke", "paper", "Section 5", 0, INF, True),
    Parameter("V_b0", _CAL["V_b0"], "m3", "V_b0",
              "dead volume of chamber B at z = 0 (end cap, ports, piping)", "calibrated",
              _CAL_TARGET, 0, INF, True),
    Parameter("beta", 50.0, "N.s/m", "beta", "viscous friction coefficient (eq. 1)", "assumed",
              "because the paper gives no viscous coefficient: seal viscous friction of an "
              "80 mm cylinder, carrying the a_1, a_2 terms of eq. (2) as well", 0, INF),
    Parameter("k_stop", 1e7, "N/m", "-", "end-stop contact stiffness", "assumed",
              _NO_END_STOP + "stiff enough that a 1 kN push penetrates 0.1 mm", 0, INF, True),
    Parameter("c_stop", 6e4, "N.s/m", "-", "end-stop contact damping", "assumed",
              _NO_END_STOP + "about critical, 2*sqrt(k_stop*M) = 6.2e4 N.s/m", 0, INF),
    # friction, eq. (2)
    Parameter("F_fm1", 90.0, "N", "F_fm1", "static friction limit, upward", "assumed",
              _FESTO_FRICTION, 0, INF, True),
    Parameter("F_fm2", -90.0, "N", "F_fm2", "static friction limit, downward", "assumed",
              _FESTO_FRICTION, -INF, 0, exclusive_maximum=True),
    Parameter("F_f1", 60.0, "N", "F_f1", "Coulomb friction, upward motion", "assumed",
              _FESTO_FRICTION, 0, INF, True),
    Parameter("F_f2", -60.0, "N", "F_f2", "Coulomb friction, downward motion", "assumed",
              _FESTO_FRICTION, -INF, 0, exclusive_maximum=True),
    Parameter("v_c1", 0.01, "m/s", "v_c1", "Stribeck velocity, upward", "assumed",
              "because the paper gives no Stribeck velocity: typical of pneumatic seals, 5-20 mm/s",
              0, INF, True),
    Parameter("v_c2", -0.01, "m/s", "v_c2", "Stribeck velocity, downward", "assumed",
              "because eq. (2) is read as symmetric: the mirror of v_c1", -INF, 0,
              exclusive_maximum=True),
    Parameter("v_s", 1e-4, "m/s", "-", "stiction band: below it friction holds the net force",
              "assumed", "because a continuous friction law needs a stick band: 2 % of v_c1",
              0, INF, True),
    # air and ambient
    Parameter("k", _AIR["k"], "1", "k", "ratio of specific heats (polytropic exponent)",
              "paper", "Section 3: polytropic exponent 1.4 of air", 1, 2),
    Parameter("R", _AIR["R"], "J/(kg.K)", "R", "specific gas constant of air", "paper",
              "Section 3: ideal gas, air", 0, INF, True),
    Parameter("T", _AIR["T"], "K", "T", "air temperature (supply, chamber and tank)", "standard",
              "ISO 8778 reference temperature 20 degC; the paper assumes constant T", 0, INF, True),
    Parameter("P_e", _AIR["P_e"], "Pa", "P_e", "ambient (exhaust) pressure, absolute",
              "standard", "ISO 2533 standard atmosphere", 0, INF, True),
    Parameter("r_lam", _AIR["r_lam"], "1", "b_lam",
              "pressure ratio above which orifice flow is laminar", "standard",
              "ISO 6358-1:2013, b_lam = 0.999", 0.6, 1.0, True, True),
    # pressures
    Parameter("P_s", 600e3, "Pa", "P_s", "supply pressure, absolute", "paper",
              "Section 5; read as absolute, as every pressure here (docs/model.md)", 0, INF, True),
    Parameter("P_d", _P_SET, "Pa", "P_d", "chamber-B pressure set-point, absolute", "paper",
              "Section 5", 0, INF, True),
    # tank branch, eqs. (4)-(5)
    Parameter("V_t", 0.08, "m3", "V_t", "tank volume", "paper", "Section 5", 0, INF, True),
    Parameter("P_t", _P_SET, "Pa", "P_t", "tank pressure preset by the regulator, absolute",
              "paper", "Section 3: tank pressure equal to the preset pressure", 0, INF, True),
    Parameter("C_1", 1.0, "1", "C_1", "discharge coefficient, tank orifice", "assumed",
              "because only C_1*A_t enters eq. (4): 1, so that A_t is the effective area", 0, 1.0,
              True),
    Parameter("A_t", _CAL["A_t"], "m2", "A_t", "effective area, chamber-to-tank orifice/pipe",
              "calibrated", _CAL_TARGET, 0, INF, True),
    Parameter("A_reg", 2e-5, "m2", "-", "effective area of the tank regulator, fully open",
              "assumed", _NO_REGULATOR + "a 1/4\" regulator, ~5 mm equivalent orifice", 0, INF,
              True),
    Parameter("dP_reg", 10e3, "Pa", "-", "regulator proportional band about P_t",
              "assumed", _NO_REGULATOR + "a relieving regulator, fully open 10 kPa off its preset",
              0, INF, True),
    # servo valve, eqs. (6)-(8)
    Parameter("C_2", _C_2, "1", "C_2", "discharge coefficient, servo valve", "assumed",
              "because only C_2*k_v enters eq. (8): 1, so that k_v carries the effective area",
              0, 1.0, True),
    Parameter("k_v", _mpye_k_v(), "m2/V", "k_v", "valve effective-area gain A_v = k_v*|u|",
              "derived", "FESTO MPYE-5-1/8-HF data sheet: standard nominal flow 700 l/min "
              "(6 -> 5 bar gauge, ANR per ISO 8778) at u = 5 V, through eq. (8)", 0, INF, True),
    Parameter("f_v", 90.0, "Hz", "-", "valve critical frequency (first-order corner, eq. 6)",
              "paper", "Section 3, from the MPYE operating instructions", 0, INF, True),
    Parameter("u_max", MPYE_U_MAX, "V", "-", "valve command limit about the centre",
              "datasheet", "FESTO MPYE: set-point 0-10 V, centre 5 V", 0, 10.0, True),
    # controller (Section 4 / 5)
    Parameter("f_s", 100.0, "Hz", "-", "controller sampling frequency (10^6/f_s a whole number "
              "of microseconds)", "paper", "Section 5", 0, 1e6, True),
    Parameter("G_e", 4e-5, "1/Pa", "Ge", "fuzzy input scaling of S (4 per bar)", "paper",
              "Section 5: 4 per bar, here in SI units", 0, INF, True),
    Parameter("G_v", 1.5e-5, "s/Pa", "Gv", "fuzzy input scaling of dS/dt (1.5 per bar/s)",
              "paper", "Section 5: 1.5 per bar/s, here in SI units", 0, INF, True),
    Parameter("G_u", 0.7, "V", "Gu", "fuzzy output scaling", "paper", "Section 5", 0, INF, True),
    Parameter("b_min", 0.5 * _b_datasheet(), "m2/(s2.K0.5.V)", "b_min",
              "lower bound of the flow gain b = C_2*k*k_v*R*sqrt(T)/A_b (eq. 15)", "assumed",
              "because the paper states the bounds of b without values: 0.5 x the data-sheet b "
              "(valve-to-valve spread; C_2 and T unknown)",
              0, INF, True),
    Parameter("b_max", 1.5 * _b_datasheet(), "m2/(s2.K0.5.V)", "b_max",
              "upper bound of the flow gain b (eq. 15)", "assumed",
              "because the paper states the bounds of b without values: 1.5 x the data-sheet b; "
              "b_hat = sqrt(b_min*b_max) = 0.87 b", 0, INF, True),
    Parameter("N_vel", 5.0, "1", "N", "samples in the least-squares velocity estimator",
              "assumed", "because the paper names no window: 5 samples (40 ms at 100 Hz), after "
              "Brown, Schneider & Mulligan 1992", 2, 50),
    Parameter("q_z", 1e-6, "m", "-", "position-measurement resolution (pulse scale)",
              "assumed", "because the paper names no scale: a 1 um linear scale", 0, INF),
    Parameter("q_p", 1e6 / 4096, "Pa", "-", "pressure-measurement resolution",
              "assumed", "because the paper names no sensor: 0-10 bar on a 12-bit converter, "
              "244 Pa", 0, INF),
    Parameter("sigma_p", 0.0, "Pa", "-", "pressure-sensor noise, standard deviation",
              "assumed", "because the paper names no sensor noise: none; the robustness study "
              "varies it", 0, 1e5),
    Parameter("K_pi_p", _CAL["K_pi_p"], "V/Pa", "-", "PI baseline: proportional gain", "calibrated",
              _TUNED, 0, INF),
    Parameter("K_pi_i", _CAL["K_pi_i"], "V/(Pa.s)", "-", "PI baseline: integral gain", "calibrated",
              _TUNED, 0, INF),
    Parameter("K_smc", _CAL["K_smc"], "V", "-", "boundary-layer SMC: switching gain",
              "calibrated", _TUNED, 0, INF),
    Parameter("Phi_smc", _CAL["Phi_smc"], "Pa", "Phi", "boundary-layer SMC: layer width",
              "calibrated", _TUNED, 0, INF, True),
    # linear-motor drive
    Parameter("f_drive", 20.0, "Hz", "-", "position-servo bandwidth (natural frequency)",
              "assumed", _NO_DRIVE + "20 Hz, typical of a linear-motor position loop", 0, INF,
              True),
    Parameter("zeta_drive", 1.0, "1", "-", "position-servo damping ratio", "assumed",
              _NO_DRIVE + "critically damped, no overshoot", 0, INF, True),
    Parameter("F_m_max", 2000.0, "N", "-", "linear-motor force limit", "assumed",
              _NO_DRIVE + "the peak force of a mid-size iron-core linear motor", 0, 2e4, True),
    # motion of the experiments
    Parameter("z_top", 0.19, "m", "-", "upper rest position", "assumed", _MOTION, 0, INF),
    Parameter("z_bottom", 0.01, "m", "-", "lower rest position", "assumed", _MOTION, 0, INF),
    Parameter("v_max", max(SETTING_VELOCITIES), "m/s", "-", "velocity limit of the profile",
              "assumed", "because the paper names no setting velocities: this project's "
              f"experiments use {_SETTING} m/s, the default is the highest", 0, INF, True),
    Parameter("a_max", 5.0, "m/s2", "-", "acceleration of the profile", "assumed", _MOTION,
              0, INF, True),
    Parameter("t_dwell", 0.5, "s", "-", "dwell before, between and after the strokes",
              "assumed", _MOTION, 0, INF),
)  # fmt: skip

PARAMETERS_BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}


def _cross_checks(v: Mapping[str, float]) -> Iterator[tuple[str, str]]:
    """Relations between parameters: (name, expected) for each one that fails."""
    if v["d_rod"] >= v["D_bore"]:
        yield "d_rod", f"d_rod < D_bore = {v['D_bore']:g} m"
    if v["P_d"] <= v["P_e"]:
        yield "P_d", f"P_d > P_e = {v['P_e']:g} Pa (set-point above ambient)"
    if v["P_t"] <= v["P_e"]:
        yield "P_t", f"P_t > P_e = {v['P_e']:g} Pa (tank preset above ambient)"
    if v["P_s"] <= v["P_d"]:
        yield "P_s", f"P_s > P_d = {v['P_d']:g} Pa (supply above set-point)"
    if v["P_s"] <= v["P_t"]:
        yield "P_s", f"P_s > P_t = {v['P_t']:g} Pa (supply above tank preset)"
    if v["F_fm1"] < v["F_f1"]:
        yield "F_fm1", f"F_fm1 >= F_f1 = {v['F_f1']:g} N (static above Coulomb)"
    if v["F_fm2"] > v["F_f2"]:
        yield "F_fm2", f"F_fm2 <= F_f2 = {v['F_f2']:g} N (static above Coulomb)"
    if v["z_top"] > v["L"]:
        yield "z_top", f"z_top <= L = {v['L']:g} m"
    if v["z_bottom"] >= v["z_top"]:
        yield "z_bottom", f"z_bottom < z_top = {v['z_top']:g} m"
    period = 1e6 / v["f_s"]  # the FMUs' clocks count microseconds
    if abs(period - round(period)) > 1e-9 * period:
        yield "f_s", "f_s with 10^6/f_s a whole number of microseconds (e.g. 100 Hz, 1 kHz)"


def validate(values: Mapping[str, float]) -> None:
    """Raise :class:`ParameterError` for the first unknown, missing or invalid value."""
    for name in values:
        if name not in PARAMETERS_BY_NAME:
            known = ", ".join(sorted(PARAMETERS_BY_NAME))
            raise ParameterError(name, values[name], "", f"one of the known parameters: {known}")
    for p in PARAMETERS:
        if p.name not in values:
            raise ParameterError(p.name, None, p.unit, f"a value in {p.range_text()}")
        x = values[p.name]
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ParameterError(p.name, x, p.unit, f"a real number in {p.range_text()}")
        if not p.admits(x):
            raise ParameterError(p.name, x, p.unit, f"a finite value in {p.range_text()}")
    for name, expected in _cross_checks(values):
        p = PARAMETERS_BY_NAME[name]
        raise ParameterError(name, values[name], p.unit, expected)


class ParameterSet(Mapping[str, float]):
    """An immutable, validated set of parameter values with attribute access (``p.M``).

    The values are also the instance's attributes, so ``p.M`` is a plain attribute lookup:
    the models read parameters inside their per-step arithmetic.
    """

    def __init__(self, values: Mapping[str, float]):
        values = {name: values[name] for name in values}
        validate(values)
        floats = {n: float(x) for n, x in values.items()}
        object.__setattr__(self, "_values", floats)
        self.__dict__.update(floats)

    def __getattr__(self, name: str) -> float:  # only for names that are not parameters
        raise AttributeError(f"no parameter {name!r}")

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("ParameterSet is immutable: use replace()")

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"ParameterSet({self._values!r})"

    def replace(self, **changes: float) -> ParameterSet:
        """A new validated set with ``changes`` applied."""
        return ParameterSet({**self._values, **changes})


def default_parameters() -> ParameterSet:
    """The documented default parameter set (paper values, data sheet, calibration)."""
    return ParameterSet({p.name: p.value for p in PARAMETERS})

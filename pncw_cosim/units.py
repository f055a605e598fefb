"""SI units used by the project, as FMI UnitDefinitions: exponents of the base units, and the
display units tools may show them in."""

from __future__ import annotations

#: unit name -> integer exponents of kg, m, s, A, K (FMI BaseUnit attributes); "1" is
#: dimensionless; None where FMI's integer exponents cannot express it (sqrt(K)).
UNITS: dict[str, dict[str, int] | None] = {
    "1": {},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "K": {"K": 1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Hz": {"s": -1},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg/s": {"kg": 1, "s": -1},
    "Pa/s": {"kg": 1, "m": -1, "s": -3},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "J/(kg.K)": {"m": 2, "s": -2, "K": -1},
    "m2/V": {"kg": -1, "s": 3, "A": 1},
    "1/Pa": {"kg": -1, "m": 1, "s": 2},
    "s/Pa": {"kg": -1, "m": 1, "s": 3},
    "V/Pa": {"m": 3, "s": -1, "A": -1},
    "V/(Pa.s)": {"m": 3, "s": -2, "A": -1},
    "m2/(s2.K0.5.V)": None,  # kg-1 s A K-1/2: the flow gain b of eq. (13)
}

#: unit name -> the display units FMI tools may show its values in: (name, factor, offset),
#: display value = factor * value + offset (FMI DisplayUnit); a variable shows the first
DISPLAY_UNITS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "Pa": (("kPa", 1e-3, 0.0), ("bar", 1e-5, 0.0)),
    "Pa/s": (("kPa/s", 1e-3, 0.0),),
    "m": (("mm", 1e3, 0.0),),
    "m/s": (("mm/s", 1e3, 0.0),),
    "m3": (("L", 1e3, 0.0),),
    "K": (("degC", 1.0, -273.15),),
    "kg/s": (("g/s", 1e3, 0.0),),
}

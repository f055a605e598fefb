"""Engineering units on OPC UA: the UNECE Recommendation 20 codes of EUInformation
(OPC 10000-8, 5.6.3), the units the twin accepts from a machine and publishes."""

from __future__ import annotations

#: the namespace of UNECE unit ids in EUInformation
UNECE_URI = "http://www.opcfoundation.org/UA/units/un/cefact"

#: the unit text of a published pressure difference (a residual): Pa, not absolute
DIFFERENCE_PA = "Pa difference"
#: SI unit text (as in units.json) -> (UNECE common code, display name, description)
PUBLISHED = {
    "Pa": ("PAL", "Pa", "pascal (absolute pressure)"),
    "Pa difference": ("PAL", "Pa", "pascal (a pressure difference)"),
    "V": ("VLT", "V", "volt"),
    "m": ("MTR", "m", "metre"),
    "N": ("NEW", "N", "newton"),
    "kg": ("KGM", "kg", "kilogram"),
    "s": ("SEC", "s", "second"),
    "1": ("C62", "1", "one"),
}

#: what a machine's node may carry: quantity -> {UNECE common code: factor to SI}
ACCEPTED = {
    "position": {"MTR": 1.0, "MMT": 1e-3},
    "velocity": {"MTS": 1.0, "C16": 1e-3, "2X": 1.0 / 60.0},  # m/s, mm/s, m/min
    "acceleration": {"MSK": 1.0},
    "pressure": {"PAL": 1.0, "KPA": 1e3, "BAR": 1e5, "MPA": 1e6},
}
#: the SI unit each quantity is expected in (for messages)
SI_UNIT = {"position": "m", "velocity": "m/s", "acceleration": "m/s2", "pressure": "Pa"}


def unit_id(code: str) -> int:
    """The UnitId of a UNECE common code: its characters as the bytes of an integer."""
    value = 0
    for char in code:
        value = (value << 8) | ord(char)
    return value


def code_of(unit_id_value: int) -> str:
    """The UNECE common code of a UnitId (the inverse of :func:`unit_id`)."""
    chars = []
    while unit_id_value > 0:
        chars.append(chr(unit_id_value & 0xFF))
        unit_id_value >>= 8
    return "".join(reversed(chars))

"""The enumerations of the project, each declared once as (key, description) pairs.

The library takes the keys ("ideal", "fsmc", ...); an FMU option takes the position of a key
(0, 1, ...), in this order; the CLI and the studies offer the keys.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Choices:
    """An enumeration: keys with their descriptions, in a fixed order."""

    what: str  # what is chosen, e.g. "tank model"
    items: tuple[tuple[str, str], ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.items)

    def key(self, index: int) -> str:
        """The key at an FMU option value."""
        return self.items[index][0]

    def index(self, key: str) -> int:
        """The FMU option value of a key."""
        return self.keys.index(self.check(key))

    def check(self, key: str) -> str:
        """``key`` itself, or ValueError naming what is chosen and the keys allowed."""
        if key not in self.keys:
            raise ValueError(f"{self.what} {key!r} is invalid: expected one of {self.keys}")
        return key

    def describe(self) -> str:
        """The text of an FMU option: "0 = key (description), 1 = ..."."""
        return ", ".join(f"{i} = {key} ({text})" for i, (key, text) in enumerate(self.items))


METHODS = Choices(
    "method",
    (
        ("conventional", "chamber B connected to a large tank, no valve"),
        ("active", "chamber B fed by the servo valve under pressure control"),
    ),
)
TANK_MODELS = Choices(
    "tank model",
    (
        ("ideal", "pressure held at P_t"),
        ("finite", "finite volume V_t with a relieving regulator"),
    ),
)
SPOOL_MODELS = Choices(
    "spool model",
    (
        ("static", "spool position proportional to the command, eq. (7)"),
        ("dynamic", "first-order spool with corner frequency f_v, eq. (6)"),
    ),
)
CONTROL_LAWS = Choices(
    "control law",
    (
        ("fsmc", "fuzzy sliding-mode control, the paper's"),
        ("smc", "sliding-mode control with a boundary layer"),
        ("pi", "PI with conditional-integration anti-windup"),
    ),
)
VELOCITY_SOURCES = Choices(
    "velocity source",
    (
        ("estimated", "least-squares fit over the sampled positions"),
        ("true", "the true velocity (ideal-loop studies)"),
    ),
)
REFERENCE_SOURCES = Choices(
    "reference source",
    (
        ("profile", "the built-in trapezoidal motion profile of the experiments"),
        ("inputs", "inputs z_cmd, v_cmd, a_cmd from another FMU (e.g. Trajectory)"),
        ("file", "a CSV of time and position named by trajectory_file, spline-interpolated"),
    ),
)

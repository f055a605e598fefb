"""The rig's ports: which variables of each FMU form one connector of the rig.

FMI 3.0 FMUs carry them as ``terminalsAndIcons/terminalsAndIcons.xml`` (FMI 3.0, 2.4.9), so
that tools that draw terminals show the rig's wiring: the pneumatic port of chamber B
(pressure and mass flow), the mechanical port of the piston (position, velocity, force), the
valve command, the controller's sensors and the drive's motion command. Two ports of one
kind connect member by member (the same ``member`` names); flows (mass flow, force) are
``inflow`` where positive into the FMU's side of the port and ``outflow`` where positive out
of it, the rest are signals. ``tests/test_fmi3.py`` holds every port against the variable
lists and the shipped scenarios' connections.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Member:
    """One variable of a port: its name in the port, the FMU variable, its FMI kind."""

    member: str
    variable: str
    kind: str = "signal"  # "signal", "inflow" or "outflow" (FMI 3.0's variableKind)


@dataclass(frozen=True)
class Port:
    """One connector of the rig on one FMU (an FMI 3.0 Terminal)."""

    name: str
    kind: str  # the terminalKind: _pncw_cosim_<kind>, the same on both ends of a connection
    description: str
    members: tuple[Member, ...]
    matching: str = "plug"  # plug: every member must be connected; bus: any of them


#: the terminalKinds of the rig (vendor kinds start with an underscore and the tool's name)
PNEUMATIC = "_pncw_cosim_PneumaticPort"
MECHANICAL = "_pncw_cosim_TranslationalFlange"
COMMAND = "_pncw_cosim_ValveCommand"
SENSORS = "_pncw_cosim_Sensors"
MOTION = "_pncw_cosim_MotionCommand"

PORTS: dict[str, tuple[Port, ...]] = {
    "CylinderTank": (
        Port(
            "chamber_B",
            PNEUMATIC,
            "pneumatic port of chamber B: its pressure, the mass flow into it",
            (Member("p", "P_b"), Member("m_flow", "mdot_v", "inflow")),
        ),
        Port(
            "piston",
            MECHANICAL,
            "mechanical port of the piston and load: position, velocity, the motor's force",
            (Member("s", "z"), Member("v", "z_dot"), Member("f", "F_m", "inflow")),
        ),
    ),
    "ServoValve": (
        Port(
            "chamber_B",
            PNEUMATIC,
            "pneumatic port to chamber B: its pressure, the mean mass flow the valve delivers",
            (Member("p", "P_b"), Member("m_flow", "mdot_v_mean", "outflow")),
        ),
        Port("command", COMMAND, "valve command about the centre", (Member("u", "u"),)),
    ),
    "FuzzySMC": (
        Port("command", COMMAND, "valve command about the centre", (Member("u", "u"),)),
        Port(
            "sensors",
            SENSORS,
            "measured chamber-B pressure and mass position",
            (Member("p", "P_b"), Member("s", "z")),
            "bus",
        ),
    ),
    "LinearMotor": (
        Port(
            "flange",
            MECHANICAL,
            "mechanical port to the mass: its position and velocity, the motor's force",
            (Member("s", "z"), Member("v", "z_dot"), Member("f", "F_m", "outflow")),
        ),
        Port(
            "motion_command",
            MOTION,
            "position, velocity and acceleration commands (reference = inputs)",
            (Member("s", "z_cmd"), Member("v", "v_cmd"), Member("a", "a_cmd")),
        ),
    ),
    "Trajectory": (
        Port(
            "motion_command",
            MOTION,
            "position, velocity and acceleration commands played from the trajectory file",
            (Member("s", "z_cmd"), Member("v", "v_cmd"), Member("a", "a_cmd")),
        ),
    ),
}

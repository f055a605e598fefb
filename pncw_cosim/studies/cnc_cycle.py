"""The drilling-like cycle of scenarios/cnc_cycle.toml, written as its trajectory file.

A peck-free drilling cycle (as a CNC's G82): rest at the top, rapid down to the R plane, an
exact stop, feed to depth, dwell at the bottom, rapid up, rest. Each move is the drive's
trapezoidal profile (:class:`~pncw_cosim.physics.drive.TrapezoidalMove`) sampled every
SAMPLE_PERIOD, as a CNC's interpolator would hand it over. Axis limits (SI): rapid 0.5 m/s
at 5 m/s2, feed 0.02 m/s (1.2 m/min) at 5 m/s2; stroke 0.05-0.19 m of the rig's 0.01-0.19 m.

``python scripts/make_cnc_cycle.py`` rewrites the CSV; the tests check that the shipped CSV
and the scenario's segments are this module's.
"""

from __future__ import annotations

from pathlib import Path

from ..physics.drive import MotionProfile, TrapezoidalMove

SAMPLE_PERIOD = 0.002  # s: a CNC interpolation period
Z_TOP, Z_R_PLANE, Z_DEPTH = 0.19, 0.07, 0.05  # m: rest, R plane, hole bottom
RAPID_SPEED, FEED_SPEED, ACCELERATION = 0.5, 0.02, 5.0  # m/s, m/s, m/s2
T_START, T_DWELL, T_SETTLE = 0.3, 0.3, 0.5  # s: rest before, dwell at depth, rest after
HEADER = (
    "# t [s], z [m]: the drilling cycle of scenarios/cnc_cycle.toml (scripts/make_cnc_cycle.py)"
)


def cycle() -> tuple[MotionProfile, tuple[tuple[str, float, float], ...]]:
    """The cycle's moves (with its stop time) and its segments (name, from [s], to [s])."""
    down = TrapezoidalMove(Z_TOP, Z_R_PLANE, RAPID_SPEED, ACCELERATION, T_START)
    feed = TrapezoidalMove(Z_R_PLANE, Z_DEPTH, FEED_SPEED, ACCELERATION, down.t_end)
    up = TrapezoidalMove(Z_DEPTH, Z_TOP, RAPID_SPEED, ACCELERATION, feed.t_end + T_DWELL)
    stop = _on_grid(up.t_end + T_SETTLE)
    segments = (
        ("rapid down", down.t_start, down.t_end),
        ("feed", feed.t_start, feed.t_end),
        ("dwell", feed.t_end, up.t_start),
        ("rapid up", up.t_start, up.t_end),
        ("settle", up.t_end, stop),
    )
    return MotionProfile((down, feed, up), stop), tuple(
        (name, round(a, 9), round(b, 9)) for name, a, b in segments
    )


def _on_grid(t: float) -> float:
    return round(round(t / SAMPLE_PERIOD) * SAMPLE_PERIOD, 9)


def csv_text() -> str:
    """The trajectory file: the cycle's positions every SAMPLE_PERIOD up to its stop time."""
    motion, _ = cycle()
    rows = [HEADER, "t,z"]
    for k in range(round(motion.stop_time / SAMPLE_PERIOD) + 1):
        t = round(k * SAMPLE_PERIOD, 9)
        rows.append(f"{t:.3f},{motion.reference(t)[0]:.9f}")
    return "\n".join(rows) + "\n"


def write_csv(path: Path) -> Path:
    Path(path).write_text(csv_text())
    return Path(path)

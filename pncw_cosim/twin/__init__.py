"""The digital-twin link: follow a running machine over OPC UA in real time with the rig,
publish its predictions, and watch the counterweight's measured pressure (docs/twin.md).

A layer above the master: it feeds the master's one run loop through its streaming source
and watches it with an observer. Needs the [twin] extra (asyncua).
"""

from .errors import TwinInputError

__all__ = ["TwinInputError", "run_twin"]


def run_twin(*args, **kwargs):
    """:func:`pncw_cosim.twin.run.run_twin` (imported on first use: asyncua is an extra)."""
    from .run import run_twin as run

    return run(*args, **kwargs)

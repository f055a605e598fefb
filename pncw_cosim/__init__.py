"""pncw-cosim: co-simulation model of the pneumatic counterweight of a machine tool.

The physics of Tsai & Shih's rig lives in this package as plain functions (SI units, the
paper's equation numbers in the docstrings); FMUs and the master are thin layers over it.
"""

from .params import ParameterError, ParameterSet, default_parameters
from .version import __version__

__all__ = [
    "ParameterError",
    "ParameterSet",
    "RunError",
    "ScenarioError",
    "__version__",
    "default_parameters",
    "run_scenario",
]
_FROM_THE_MASTER = ("RunError", "ScenarioError", "run_scenario")


def __getattr__(name: str):
    # the master imports fmpy: load it only when asked for, never inside an FMU
    if name in _FROM_THE_MASTER:
        from . import master

        return getattr(master, name)
    raise AttributeError(f"module 'pncw_cosim' has no attribute {name!r}")

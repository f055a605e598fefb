"""pncw-cosim: co-simulation model of the pneumatic counterweight of a machine tool.

The physics of Tsai & Shih's rig lives in this package as plain functions (SI units, the
paper's equation numbers in the docstrings); FMUs and the master are thin layers over it.
"""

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
_FROM_THE_PARAMETERS = ("ParameterError", "ParameterSet", "default_parameters")
_FROM_THE_MASTER = ("RunError", "ScenarioError", "run_scenario")


def __getattr__(name: str):
    # loaded when asked for: the master imports fmpy (never inside an FMU), and the console
    # script installs its signal handlers once this package is imported, before anything heavy
    if name in _FROM_THE_PARAMETERS:
        from . import params

        return getattr(params, name)
    if name in _FROM_THE_MASTER:
        from . import master

        return getattr(master, name)
    raise AttributeError(f"module 'pncw_cosim' has no attribute {name!r}")

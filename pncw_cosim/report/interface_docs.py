"""The generated parts of docs/fmus.md: interface tables from the model descriptions, the
CylinderTank integrator's constants from the code."""

from __future__ import annotations

import math

from fmpy import read_model_description

from ..physics import integrators
from ..physics.plant import H_MAX
from .tables import markdown_table

COLUMNS = ["variable", "causality", "type", "unit", "start", "min", "max", "description"]


def _cell(value) -> str:
    return "" if value is None else str(value).replace("|", "\\|")


def interface_table(fmu_path) -> str:
    """The FMU's variables as a Markdown table, read from its modelDescription.xml."""
    md = read_model_description(str(fmu_path))
    rows = []
    order = {"parameter": 0, "input": 1, "output": 2}
    for v in sorted(md.modelVariables, key=lambda v: order.get(v.causality, 3)):
        rows.append(
            [
                f"`{v.name}`",
                v.causality,
                v.type,
                _cell(v.unit),
                _cell(v.start),
                _cell(v.min),
                _cell(v.max),
                _cell(v.description),
            ]
        )
    return markdown_table(COLUMNS, rows)


def _power_of_ten(x: float) -> str:
    exponent = round(math.log10(x))
    return f"10^{exponent}" if math.isclose(x, 10.0**exponent) else f"{x:g}"


def integrator_text() -> str:
    """The CylinderTank integrator's settings, as its code has them."""
    i = integrators
    return (
        "`CylinderTank` integrates its state with a two-stage L-stable SDIRK2 (second order, "
        f"gamma = 1 - 1/sqrt(2) = {i.GAMMA:.6f}; simplified Newton on the stage values, "
        "stopped when its error estimate from the observed contraction rate is within "
        f"{_power_of_ten(i.NEWTON_TOL)} of the state scale, at most {i.NEWTON_MAX_ITER} "
        f"iterations, refused when it contracts more slowly than {i.SLOW_CONTRACTION:g}; the "
        f"finite-difference iteration matrix is kept for up to {i.MATRIX_REUSE} substeps and "
        "refreshed when Newton fails with it; each substep's first stage is predicted from "
        "the last stage of the substep before, which saves one evaluation of the right-hand "
        f"side) in equal substeps of at most `h_max` = {H_MAX * 1e3:g} ms (the default), "
        f"halving a substep whose Newton iteration fails with a fresh matrix, up to "
        f"{i.MAX_HALVINGS} times."
    )

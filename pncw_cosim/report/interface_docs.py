"""Interface tables of the FMUs, rendered from their model descriptions (docs/fmus.md)."""

from __future__ import annotations

from fmpy import read_model_description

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
        rows.append([f"`{v.name}`", v.causality, v.type, _cell(v.unit), _cell(v.start),
                     _cell(v.min), _cell(v.max), _cell(v.description)])  # fmt: skip
    return markdown_table(COLUMNS, rows)

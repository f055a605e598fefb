"""Markdown tables: one helper for every table the project writes, and the parameter table."""

from __future__ import annotations

from ..params import PARAMETERS


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table from a header and rows of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def parameter_table() -> str:
    """The parameter set as a Markdown table (docs/parameters.md is generated from it)."""
    header = ["name", "value", "unit", "symbol", "meaning", "provenance", "source"]
    rows = [
        [f"`{p.name}`", f"{p.value:.6g}", p.unit, p.symbol, p.description, p.provenance, p.source]
        for p in PARAMETERS
    ]
    return markdown_table(header, rows) + "\n"

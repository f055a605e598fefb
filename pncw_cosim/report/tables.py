"""Tables: Markdown for documents, CSV for signals (one writer, one units convention).

Units convention: every CSV of signals has a header row of names, ``time`` first, and SI
values that read back exactly; the unit of every column is in ``units.json`` beside it. JSON
metrics carry their unit in the key name (``pressure_rise_kPa``, ``force_variation_N``,
``air_supplied_NL``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..files import replace_file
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


def csv_text(columns: dict) -> str:
    """CSV text: a header row of the column names, then every value as the repr of its
    float64, the shortest text that reads back to the same number (bit for bit). The columns
    are equal-length sequences."""
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    lines = [",".join(names), *(",".join(map(repr, row)) for row in table.tolist())]
    return "\n".join(lines) + "\n"


def write_csv(path: Path, columns: dict) -> None:
    """A CSV of the columns (:func:`csv_text`)."""
    replace_file(Path(path), csv_text(columns))


def write_signals(folder: Path, t, signals: dict, units: dict[str, str]) -> None:
    """results.csv (time and the signals, SI) and units.json (every column's unit)."""
    write_csv(folder / "results.csv", {"time": t, **signals})
    all_units = {"time": "s", **{name: units[name] for name in signals}}
    replace_file(folder / "units.json", json.dumps(all_units, indent=2) + "\n")

"""The study's results: one row per case in cases.parquet and a CSV copy, written whole and
atomically (an interrupted study leaves a consistent table of what finished)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

PARQUET, CSV = "cases.parquet", "cases.csv"
FIRST = ("case", "key", "status", "error", "wall_s")  # the leading columns


class ResultTable:
    """Rows by case key; loaded from an earlier run's cases.parquet when there is one."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.rows: dict[str, dict] = {}
        if (self.folder / PARQUET).is_file():
            import pyarrow.parquet as pq

            for row in pq.read_table(self.folder / PARQUET).to_pylist():
                self.rows[row["key"]] = {k: v for k, v in row.items() if v is not None}

    def finished(self, retry_failed: bool = False) -> set[str]:
        """Keys of the cases not to run again: done ones, and failed ones unless retried."""
        keep = ("done",) if retry_failed else ("done", "failed")
        return {key for key, row in self.rows.items() if row.get("status") in keep}

    def add(self, row: dict) -> None:
        self.rows[row["key"]] = row

    def columns(self) -> list[str]:
        seen = dict.fromkeys(FIRST)
        for row in self.rows.values():
            seen.update(dict.fromkeys(row))
        return list(seen)

    def write(self) -> None:
        """cases.parquet and cases.csv, rows in case order, each replaced whole."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.folder.mkdir(parents=True, exist_ok=True)
        columns = self.columns()
        rows = sorted(self.rows.values(), key=lambda r: (r.get("case", 0), r["key"]))
        full = [{c: row.get(c) for c in columns} for row in rows]
        staged = self.folder / f".{PARQUET}.{os.getpid()}.tmp"
        pq.write_table(pa.Table.from_pylist(full), staged)
        os.replace(staged, self.folder / PARQUET)
        staged = self.folder / f".{CSV}.{os.getpid()}.tmp"
        with staged.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, columns)
            writer.writeheader()
            writer.writerows({c: _cell(row.get(c)) for c in columns} for row in full)
        os.replace(staged, self.folder / CSV)


def _cell(value) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)

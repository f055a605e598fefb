"""Null FMUs: a master's own overhead, measured without any FMU cost inside it.

Each is a copy of an FMU's model description over the C binary of ``null_fmu.c``, which
answers every call at once (getters give zeros). Stepping them, a master spends its time on
itself alone: its loop, its bookkeeping and the C calls it makes. Needs gcc.
"""

from __future__ import annotations

import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

SOURCE = Path(__file__).with_name("null_fmu.c")


def build_null_fmus(donors: Path, dest: Path, names) -> dict[str, Path]:
    """Null twins in ``dest`` of the FMUs ``donors/<name>.fmu``; returns their paths."""
    headers = Path(fmpy.__file__).parent / "c-code"  # the FMI 2.0 headers fmpy ships
    dest.mkdir(parents=True, exist_ok=True)
    built = {}
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / "null.so"
        subprocess.run(
            [
                "gcc",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-shared",
                "-fPIC",
                "-I",
                str(headers),
                "-o",
                str(library),
                str(SOURCE),
            ],
            check=True,
        )
        for name in names:
            built[name] = dest / f"{name}.fmu"
            with (
                zipfile.ZipFile(donors / f"{name}.fmu") as donor,
                zipfile.ZipFile(built[name], "w", zipfile.ZIP_DEFLATED) as null,
            ):
                for item in donor.infolist():
                    if not item.filename.startswith(("binaries/", "resources/")):
                        null.writestr(item, donor.read(item))
                null.write(library, f"binaries/{fmpy.platform}/{name}.so")
                null.writestr("resources/README.txt", "A null FMU: its binary does nothing.\n")
    return built

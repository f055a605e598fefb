"""The version of pncw-cosim, from its one source: ``version`` in pyproject.toml.

An installed distribution carries it in its metadata; an FMU's private copy of the library
has no metadata, so the build writes it into ``build_info.json`` beside the package, which is
read first; a source checkout run without installing falls back to pyproject.toml itself.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
BUILD_INFO = PACKAGE / "build_info.json"
DISTRIBUTION = "pncw-cosim"


def _from_pyproject(path: Path) -> str | None:
    try:
        text = path.read_text()
    except OSError:
        return None
    project = text.partition("[project]")[2].partition("\n[")[0]
    name = re.search(r'^name\s*=\s*"([^"]+)"', project, re.M)
    found = re.search(r'^version\s*=\s*"([^"]+)"', project, re.M)
    return found.group(1) if found and name and name.group(1) == DISTRIBUTION else None


def version() -> str:
    """The version: the FMU build's, the installed distribution's, or the checkout's."""
    if BUILD_INFO.exists():
        return json.loads(BUILD_INFO.read_text())["version"]
    checkout = _from_pyproject(PACKAGE.parent / "pyproject.toml")
    if checkout is not None:  # a checkout: its own file wins over an older installed copy
        return checkout
    from importlib import metadata  # not inside an FMU (build_info.json): it imports much

    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "unknown"


__version__ = version()

"""Files added to an FMU's resources: ``export-ssp`` embeds a scenario's trajectory file into
the drive's FMU copy, so that the archive stands alone.

Only a file that is a trajectory is embedded: read within the trajectory reader's bounds and
parsed as one, so that a parameter naming any other file the process can read (a key, a
password file) is refused instead of copied into an archive others may read.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

from ..components.base import ComponentError
from ..components.trajectory_file import parsed_trajectory, read_bounded
from .build import ZIP_DATE


class ResourceRefused(ValueError):
    """A file that is not embedded: the message names it and says what was expected, never
    quoting it."""


def trajectory_bytes(path: Path) -> bytes:
    """The bytes of a trajectory file, read once within the bounds and parsed as a
    trajectory (ResourceRefused naming the file and the line that is wrong)."""
    try:
        data = read_bounded(path, "trajectory_file")
        parsed_trajectory(data, path)
    except ComponentError as exc:
        raise ResourceRefused(str(exc)) from None
    return data


def with_trajectories(fmu: Path, files: dict[str, Path]) -> bytes:
    """The FMU's bytes with the trajectory files {name: path} added to (or replacing theirs
    in) resources/; ResourceRefused for a file that is no trajectory."""
    added = {f"resources/{name}": trajectory_bytes(path) for name, path in files.items()}
    buffer = io.BytesIO()
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(buffer, "w") as target:
        for info in source.infolist():
            if info.filename not in added:
                target.writestr(info, source.read(info))
        for entry, data in sorted(added.items()):
            info = zipfile.ZipInfo(entry, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            target.writestr(info, data)
    return buffer.getvalue()

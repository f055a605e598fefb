"""Where an FMU's binary for a platform lives, in FMI 2.0 and in FMI 3.0, and its file name.

FMI 2.0 names the folders below ``binaries/`` linux64, win64, darwin64; FMI 3.0 names them by
platform tuple (FMI 3.0, 2.5.1.1). :data:`PLATFORMS` is the one table of both: the build
writes its binaries by it and the master looks an FMU's binary up by it. FMI 3.0 builds of
the registry's FMUs are named ``<Name>-fmi3.fmu`` (:func:`fmu_file_name`), beside the FMI 2.0
``<Name>.fmu`` in one folder: the build, ``ensure_built`` and the scenarios' ``fmi = 3`` find
them by this one function.
"""

from __future__ import annotations

import platform

#: FMI 2.0 platform folder -> (FMI 3.0 platform tuple, shared-library suffix)
PLATFORMS = {
    "linux64": ("x86_64-linux", ".so"),
    "win64": ("x86_64-windows", ".dll"),
    "darwin64": ("x86_64-darwin", ".dylib"),
}
#: the FMI versions the build writes (``--fmi``) and their fmiVersion attribute
FMI_VERSIONS = {2: "2.0", 3: "3.0"}
_SYSTEMS = {"Linux": "linux64", "Windows": "win64", "Darwin": "darwin64"}


def binary_path(folder: str, model_identifier: str, fmi: int) -> str:
    """The archive member of the binary for the FMI 2.0 platform folder ``folder``, e.g.
    binaries/x86_64-linux/ServoValve.so for ("linux64", "ServoValve", 3)."""
    tuple_name, suffix = PLATFORMS[folder]
    return f"binaries/{folder if fmi == 2 else tuple_name}/{model_identifier}{suffix}"


def host_folder() -> str | None:
    """The FMI 2.0 platform folder of this machine (None: a system FMI does not name)."""
    return _SYSTEMS.get(platform.system())


def fmu_file_name(name: str, fmi: int = 2) -> str:
    """The file the FMU called name is built into: CylinderTank.fmu, CylinderTank-fmi3.fmu."""
    return f"{name}.fmu" if fmi == 2 else f"{name}-fmi{fmi}.fmu"


def fmi_major(fmi_version: str) -> int:
    """2 or 3 for a model description's fmiVersion ("2.0", "3.0", "3.0.1")."""
    return 3 if str(fmi_version).startswith("3") else 2

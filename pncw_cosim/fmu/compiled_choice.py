"""Which physics an FMU runs: the compiled modules it carries (:mod:`.compiled` builds them)
when they were built for the interpreter it runs on, the interpreted ones otherwise.

Carried by every FMU and run by its loader before anything imports the physics; the standard
library only.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import json
import sys
from pathlib import Path

#: below the FMU's private package: the compiled modules and their description
PHYSICS_FOLDER = "compiled/physics"
INFO = "compiled/compiled.json"


def interpreter_abi() -> str:
    """This interpreter's ABI tag as extension modules name it (cpython-311-x86_64-linux-gnu)."""
    return f"{sys.implementation.cache_tag}-{getattr(sys.implementation, '_multiarch', '')}"


def choose(private: str, folder: Path) -> str:
    """Put the compiled physics before the interpreted modules of the private package
    ``private`` (in ``folder``) when they suit this interpreter; the line that says which."""
    problem = _mismatch(folder)
    if problem is not None:
        return f"runs its interpreted physics: {problem}"
    info = json.loads((folder / INFO).read_text())
    physics = importlib.import_module(f"{private}.physics")
    physics.__path__.insert(0, str(folder / PHYSICS_FOLDER))
    return (
        f"runs its compiled physics ({len(info['modules'])} modules, Cython {info['cython']}, "
        f"{info['abi']})"
    )


def _mismatch(folder: Path) -> str | None:
    """Why the compiled modules cannot serve this interpreter, or None."""
    try:
        info = json.loads((folder / INFO).read_text())
        abi, suffix, modules = info["abi"], info["suffix"], list(info["modules"])
    except FileNotFoundError:
        return "the FMU carries no compiled modules"
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"{INFO} is unreadable ({type(exc).__name__})"
    here = interpreter_abi()
    if abi != here or suffix not in importlib.machinery.EXTENSION_SUFFIXES:
        return f"its compiled modules are for {abi}, this interpreter is {here}"
    missing = [m for m in modules if not (folder / PHYSICS_FOLDER / f"{m}{suffix}").is_file()]
    if missing:
        return f"its compiled module {missing[0]}{suffix} is missing"
    return None

"""The loader of the native runtime: the C binary runs this file from the FMU's resources.

It needs the standard library only and touches neither sys.path nor any module a host may
have: the slave module named in resources/slavemodule.txt is loaded by path under its own
name (unique to the build), and it loads the FMU's private pncw_cosim and pythonfmu.
"""

import _imp
import _thread
import importlib
import importlib.util
import json
import sys
from pathlib import Path


class LoadError(Exception):
    """The FMU cannot be instantiated: the message says why (the C side logs it)."""


def _module(name: str, path: Path):
    # The module is in sys.modules before it has run (its own imports may need it): a second
    # thread instantiating meanwhile must wait for it to finish, not take it half made. One
    # reentrant lock per interpreter, kept on the built-in _imp module so that every FMU's
    # copy of this file takes the same (setdefault is atomic). Not _imp's own import lock:
    # held across exec_module it would deadlock with a thread importing anything meanwhile.
    lock = _imp.__dict__.setdefault("_pncw_cosim_load_lock", _thread.RLock())
    with lock:
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, path)
            if spec is None or spec.loader is None:
                raise LoadError(f"cannot load the slave module {path}")
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
        return sys.modules[name]


def instantiate(
    resources: str,
    instance_name: str,
    guid: str,
    model_identifier: str,
    logging_on: int,
    visible: int,
):
    """The Adapter of a new instance of the FMU whose resources folder is ``resources``."""
    folder = Path(resources)
    name = (folder / "slavemodule.txt").read_text().strip()
    slave_module = _module(name, folder / f"{name}.py")
    cls = getattr(slave_module, model_identifier, None)
    private = slave_module._PRIVATE
    base = sys.modules[f"{private}_pythonfmu.fmi2slave"].Fmi2Slave
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise LoadError(f"{name}.py defines no Fmi2Slave class named {model_identifier!r}")
    info = json.loads((folder / private / "build_info.json").read_text())
    if guid != info["guid"]:
        raise LoadError(f"fmuGUID {guid!r} is not this FMU's GUID {info['guid']!r}")
    adapter = importlib.import_module(f"{private}.fmu.native").Adapter
    slave = cls(instance_name=instance_name, resources=str(folder), visible=bool(visible))
    made = adapter(slave, guid, logging_on)
    made.take_log()  # instantiation chatter: nothing to report
    line = getattr(slave_module, "_PHYSICS_LINE", "")
    if line:  # compiled or interpreted physics, and why (fmu/compiled_choice.py)
        slave.log(f"fmi2Instantiate: {line}")
    return made

"""A minimal FMI 2.0 host for the tests: load, initialise and step FMUs in this process."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from pncw_cosim.components import NAMES
from pncw_cosim.fmu.platforms import fmu_file_name
from pncw_cosim.master.runner import Logs

ROOT = Path(__file__).resolve().parents[1]
LOGS = Logs()  # the master's logger callback, collecting every instance's messages


def assert_equals_reference(name: str, key: str, got, want) -> None:
    """An FMU's output against its out.csv (fmus/<name>/): CylinderTank integrates, so its
    floor is relative to the signal's size; the others compute in closed form."""
    floor = 1e-6 * max(np.abs(want).max(), 1.0) if name == "CylinderTank" else 1e-12
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=floor, err_msg=f"{name}.{key}")


def build(
    dest: Path, names=NAMES, passthrough: bool = False, runtime=None, fmi: int = 2
) -> dict[str, Path]:
    """Build FMUs (default all the registry's, default runtime, FMI 2.0) into dest with
    build_fmus.py in a fresh process (one that loaded pythonfmu FMUs would import their
    embedded pythonfmu)."""
    flags = ["--passthrough"] if passthrough else []
    flags += ["--runtime", runtime] if runtime else []
    flags += ["--fmi", str(fmi)] if fmi != 2 else []
    command = [sys.executable, str(ROOT / "build_fmus.py"), "--dest", str(dest), *flags, *names]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return {name: dest / fmu_file_name(name, fmi) for name in names}


@dataclass
class Instance:
    fmu: FMU2Slave
    vr: dict[str, int]
    types: dict[str, str]
    folder: str
    name: str
    time: float = 0.0
    log: list = field(default_factory=list)

    def set(self, **values):
        for key, value in values.items():
            kind = self.types[key]
            if kind == "Real":
                self.fmu.setReal([self.vr[key]], [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger([self.vr[key]], [int(value)])
            else:
                self.fmu.setBoolean([self.vr[key]], [bool(value)])

    def get(self, key):
        kind = self.types[key]
        if kind == "Real":
            return self.fmu.getReal([self.vr[key]])[0]
        if kind == "Integer":
            return self.fmu.getInteger([self.vr[key]])[0]
        return self.fmu.getBoolean([self.vr[key]])[0]

    def initialise(self, **start):
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**start)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, h: float):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def messages(self) -> list[str]:
        return LOGS.by_instance.get(self.name, [])


def load(
    path: Path, name: str | None = None, folder: str | None = None, logging_on: bool = True
) -> Instance:
    md = read_model_description(str(path))
    folder = folder or extract(str(path))
    name = name or md.modelName
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=folder,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate(callbacks=LOGS.callbacks, loggingOn=logging_on)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    return Instance(fmu, vr, types, folder, name)

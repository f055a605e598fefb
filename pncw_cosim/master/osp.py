"""libcosim (Open Simulation Platform): an OspSystemStructure.xml from a rig's wiring, and
runs of it or of an SSP archive."""

from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import Element, ElementTree, SubElement, indent

NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def write_osp_system_structure(
    folder: Path,
    simulators: dict[str, tuple[str, float]],
    connections: list[tuple[str, str, str, str]],
    base_step: float,
) -> Path:
    """Write folder/OspSystemStructure.xml.

    simulators: instance -> (FMU file name relative to folder, step [s]); connections:
    (source instance, source variable, target instance, target variable). libcosim's fixed
    step algorithm couples the simulators in the Jacobi manner.
    """
    root = Element("OspSystemStructure", xmlns=NAMESPACE, version="0.1")
    SubElement(root, "StartTime").text = "0.0"
    SubElement(root, "BaseStepSize").text = repr(base_step)
    SubElement(root, "Algorithm").text = "fixedStep"
    sims = SubElement(root, "Simulators")
    for name, (source, step) in simulators.items():
        SubElement(sims, "Simulator", name=name, source=source, stepSize=repr(step))
    conns = SubElement(root, "Connections")
    for src, src_var, dst, dst_var in connections:
        connection = SubElement(conns, "VariableConnection")
        SubElement(connection, "Variable", simulator=src, name=src_var)
        SubElement(connection, "Variable", simulator=dst, name=dst_var)
    indent(root)
    path = Path(folder) / "OspSystemStructure.xml"
    ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    return path


def osp_from_scenario(scenario_path: Path, fmu_dir: Path, folder: Path) -> Path:
    """OspSystemStructure.xml in folder for a scenario file, with its FMUs copied beside it."""
    import shutil

    from .scenario import load_scenario

    scenario = load_scenario(scenario_path, fmu_dir=fmu_dir)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    simulators = {}
    for name, inst in scenario.instances.items():
        shutil.copy(inst.path, folder / inst.path.name)
        simulators[name] = (inst.path.name, inst.step)
    connections = [(c.source, c.output, c.target, c.input) for c in scenario.connections]
    return write_osp_system_structure(folder, simulators, connections, scenario.base_step)


def run_libcosim(source: Path, stop_time: float, instance: str, variable: str):
    """Run an OSP folder or an SSP archive (.ssp) with libcosim; (wall seconds, samples of
    instance.variable)."""
    import time

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    if Path(source).suffix == ".ssp":  # the archive's own algorithm annotation: 1 ms
        execution = CosimExecution.from_ssp_file(str(source))
    else:
        execution = CosimExecution.from_osp_config_file(str(source))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    index = execution.slave_index_from_instance_name(instance)
    ref = {v.name.decode(): v.reference for v in execution.slave_variables(index)}[variable]
    observer.start_time_series(index, ref, CosimVariableType.REAL)
    start = time.perf_counter()
    stop_ns = round(stop_time * 1e9)  # libcosim counts time in integer nanoseconds
    if not execution.simulate_until(stop_ns) or execution.status().current_time != stop_ns:
        raise RuntimeError(f"libcosim stopped before {stop_time} s: {execution.status()}")
    wall = time.perf_counter() - start
    _, _, samples = observer.time_series_real_samples(index, ref, 1, round(stop_time * 1e6))
    return wall, samples

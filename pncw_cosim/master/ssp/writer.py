"""Write a scenario as an SSP 1.0 archive (``pncw-cosim export-ssp``)."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, ElementTree, SubElement, indent, register_namespace

from fmpy import read_model_description

from ...fmu.build import ZIP_DATE
from ...fmu.resources import ResourceRefused, with_trajectories
from ...version import __version__
from ..outputs import staged_file
from ..scenario import Instance, Scenario, ScenarioError
from . import (
    ANNOTATION_VERSION,
    FMU_TYPE,
    NAMESPACES,
    OSP,
    OSP_TYPE,
    PNCW,
    SCENARIO_TYPE,
    SSC,
    SSD,
    SSD_NAME,
    SSV,
)

for _prefix, _uri in NAMESPACES.items():
    register_namespace(_prefix, _uri)

EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _q(namespace: str, tag: str) -> str:
    return f"{{{namespace}}}{tag}"


def write_ssp(scenario: Scenario, stop_time: float, out: Path) -> Path:
    """Write the loaded scenario as an SSP archive at ``out`` (replaced whole, atomically).

    Other hosts are told to step every FMU at the base step (libcosim's step-size hints):
    no host's multi-rate handling can then change the answer, and our FMUs give the same
    commands and states at any whole multiple of it. Our annotation keeps the scenario's own
    steps, so that our master runs the archive exactly as it runs the scenario.
    A String parameter naming a file (a trajectory) is embedded into the resources of that
    instance's FMU copy and set to the file's name there, so that the archive stands alone.
    """
    entries: dict[str, bytes] = {}
    sources: dict[str, str] = {}  # instance -> its FMU inside the archive
    bindings: dict[str, str] = {}  # instance -> its parameter set inside the archive
    units: dict[str, object] = {}
    for name, inst in scenario.instances.items():
        parameters, embedded = _embedded_files(inst)
        source = _fmu_entry(entries, scenario.path, name, inst, embedded)
        sources[name] = source
        md = read_model_description(str(inst.path), validate=False)
        units.update({u.name: u for u in md.unitDefinitions if u.baseUnit is not None})
        if parameters:
            bindings[name] = f"resources/{name}.ssv"
            entries[bindings[name]] = _xml_bytes(_parameter_set(name, inst, parameters))
    ssd = _system_structure(scenario, stop_time, sources, bindings, units)
    entries[SSD_NAME] = _xml_bytes(ssd)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with staged_file(out) as staged, zipfile.ZipFile(staged, "w") as archive:
        for entry, data in sorted(entries.items()):
            info = zipfile.ZipInfo(entry, date_time=ZIP_DATE)
            # FMUs are compressed already; the XML deflates well
            fmu = entry.endswith(".fmu")
            info.compress_type = zipfile.ZIP_STORED if fmu else zipfile.ZIP_DEFLATED
            archive.writestr(info, data)
    return out


def _embedded_files(inst: Instance) -> tuple[dict, dict[str, Path]]:
    """The instance's parameters with absolute file paths (String parameters) replaced by
    the file names, and {file name: path} of the files to embed."""
    parameters, embedded = dict(inst.parameters), {}
    for key, value in inst.parameters.items():
        string = inst.variables[key].type == "String"
        if string and value and Path(value).is_absolute():  # refused if no trajectory
            embedded[Path(value).name] = Path(value)
            parameters[key] = Path(value).name
    return parameters, embedded


def _fmu_entry(
    entries: dict, path: Path, name: str, inst: Instance, embedded: dict[str, Path]
) -> str:
    """The archive name of the instance's FMU: shared by the instances of one unchanged FMU
    file; its own copy when files are embedded into its resources."""
    if embedded:
        source = f"resources/{name}.fmu"
        try:
            entries[source] = with_trajectories(inst.path, embedded)
        except ResourceRefused as exc:
            embeds = "export-ssp embeds trajectory files only"
            raise ScenarioError(path, None, None, f"instances.{name}: {exc} ({embeds})") from None
        return source
    source = f"resources/{inst.path.name}"
    data = inst.path.read_bytes()
    if entries.get(source, data) != data:  # another FMU file of the same name
        source = f"resources/{name}.fmu"
    entries[source] = data
    return source


def _xml_bytes(root: Element) -> bytes:
    indent(root)
    buffer = io.BytesIO()
    ElementTree(root).write(buffer, encoding="UTF-8", xml_declaration=True)
    return buffer.getvalue()


def _typed(parent: Element, namespace: str, var, value=None) -> Element:
    """The type element (ssc:Real, ssv:Integer, ...) of a variable, with unit and value."""
    element = SubElement(parent, _q(namespace, var.type))
    if value is not None:
        element.set("value", _text(value))
    if var.type == "Real" and var.unit:
        element.set("unit", var.unit)
    return element


def _text(value) -> str:
    """A value as SSP writes it: repr for floats (exact: read back bit for bit)."""
    return repr(float(value)) if isinstance(value, float) else str(value)


def _parameter_set(name: str, inst: Instance, parameters: dict) -> Element:
    root = Element(_q(SSV, "ParameterSet"), version="1.0", name=name)
    values = SubElement(root, _q(SSV, "Parameters"))
    for key, value in parameters.items():
        parameter = SubElement(values, _q(SSV, "Parameter"), name=key)
        _typed(parameter, SSV, inst.variables[key], value)
    return root


def _system_structure(scenario, stop_time, sources, bindings, units) -> Element:
    name = scenario.path.stem
    root = Element(
        _q(SSD, "SystemStructureDescription"),
        version="1.0",
        name=name,
        generationTool=f"pncw-cosim {__version__}",
    )
    system = SubElement(root, _q(SSD, "System"), name=name)
    if scenario.description:
        system.set("description", scenario.description)
    elements = SubElement(system, _q(SSD, "Elements"))
    for inst_name, inst in scenario.instances.items():
        _component(elements, inst_name, inst, sources[inst_name], bindings.get(inst_name), scenario)
    if scenario.connections:
        connections = SubElement(system, _q(SSD, "Connections"))
        for c in scenario.connections:
            SubElement(
                connections,
                _q(SSD, "Connection"),
                startElement=c.source,
                startConnector=c.output,
                endElement=c.target,
                endConnector=c.input,
            )
    used = {v.unit for inst in scenario.instances.values() for v in _connectors(inst) if v.unit}
    _units(root, {u: units[u] for u in sorted(used) if u in units})
    experiment = SubElement(
        root, _q(SSD, "DefaultExperiment"), startTime="0.0", stopTime=repr(float(stop_time))
    )
    osp = _annotation(SubElement(experiment, _q(SSD, "Annotations")), OSP_TYPE)
    algorithm = SubElement(osp, _q(OSP, "Algorithm"))
    SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), baseStepSize=repr(scenario.base_step))
    _scenario_annotation(SubElement(root, _q(SSD, "Annotations")), scenario)
    return root


def _connectors(inst: Instance) -> list:
    return [v for v in inst.variables.values() if v.causality in ("input", "output")]


def _component(elements, name, inst, source, binding, scenario) -> None:
    component = SubElement(elements, _q(SSD, "Component"), name=name, type=FMU_TYPE, source=source)
    connectors = SubElement(component, _q(SSD, "Connectors"))
    for var in _connectors(inst):
        connector = SubElement(connectors, _q(SSD, "Connector"), name=var.name, kind=var.causality)
        _typed(connector, SSC, var)
    if binding is not None:
        bindings = SubElement(component, _q(SSD, "ParameterBindings"))
        SubElement(bindings, _q(SSD, "ParameterBinding"), source=binding)
    hint = _annotation(SubElement(component, _q(SSD, "Annotations")), OSP_TYPE)
    SubElement(hint, _q(OSP, "StepSizeHint"), value=repr(scenario.base_step))


def _units(root: Element, units: dict) -> None:
    if not units:
        return
    table = SubElement(root, _q(SSD, "Units"))
    for name, unit in units.items():
        element = SubElement(table, _q(SSC, "Unit"), name=name)
        base = {k: str(getattr(unit.baseUnit, k)) for k in EXPONENTS if getattr(unit.baseUnit, k)}
        if unit.baseUnit.factor != 1.0:
            base["factor"] = repr(unit.baseUnit.factor)
        if unit.baseUnit.offset != 0.0:
            base["offset"] = repr(unit.baseUnit.offset)
        SubElement(element, _q(SSC, "BaseUnit"), base)


def _annotation(annotations: Element, kind: str) -> Element:
    return SubElement(annotations, _q(SSC, "Annotation"), type=kind)


def _scenario_annotation(annotations: Element, scenario: Scenario) -> None:
    """What SSP has no element for: coupling, order, steps, record list, metric roles."""
    ours = SubElement(
        _annotation(annotations, SCENARIO_TYPE),
        _q(PNCW, "Scenario"),
        version=ANNOTATION_VERSION,
        coupling=scenario.coupling,
        baseStep=repr(scenario.base_step),
        source=scenario.path.name,
    )
    for name in scenario.order:  # the stepping order, and the scenario's own steps
        step = scenario.instances[name].step
        SubElement(ours, _q(PNCW, "Instance"), name=name, step=repr(step))
    for instance, variable in scenario.record:
        SubElement(ours, _q(PNCW, "Record"), variable=f"{instance}.{variable}")
    for role, variable in scenario.metrics.items():
        SubElement(ours, _q(PNCW, "Metric"), role=role, variable=variable)

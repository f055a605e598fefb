"""Read an SSP 1.0 archive into a scenario table (the one a scenario file gives).

Supported (docs/cosim.md): one System of FMU co-simulation Components; their Connectors;
Connections between Components without transformations; ParameterBindings to .ssv
ParameterSets (a file in the archive, or inline ParameterValues) on the Components or on
the System (names then "component.parameter"), Real, Integer and String values; the
DefaultExperiment (start time 0, stop time); libcosim's fixed-step base step and step-size
hints; our own scenario annotation. Geometry and unknown annotations are ignored. Anything
else is refused with a ScenarioError naming the element.
"""

from __future__ import annotations

import math
import re
import zipfile
from pathlib import Path, PurePosixPath
from xml.etree.ElementTree import Element, ParseError, fromstring

from fmpy import read_model_description

from ...files import cut
from ...fmu import archive as untrusted
from ...fmu.trust import WRITTEN, scratch_folder, sha256_of
from ..scenario import MAX_NAME_SHOWN, ScenarioError
from ..schema import shown
from . import FMU_TYPE, NAMESPACES, OSP_TYPE, PARAMETER_SET_TYPE, SCENARIO_TYPE, SSD_NAME

_NS = {uri: prefix for prefix, uri in NAMESPACES.items()}
IGNORED = {"ssd:ElementGeometry", "ssd:SystemGeometry", "ssd:GraphicalElements"}
IGNORED_IN_CONNECTION = {"ssd:ConnectionGeometry", "ssd:Annotations"}
MAX_INTEGER_DIGITS = 18  # an FMI Integer is 32 bits: the FMU's range check refuses the rest
_INTEGER = re.compile(rf"\s*[+-]?[0-9]{{1,{MAX_INTEGER_DIGITS}}}\s*", re.ASCII)


def _name(element: Element) -> str:
    """``ssd:System`` for a tag ``{uri}System``."""
    uri, _, local = element.tag[1:].partition("}")
    return f"{_NS.get(uri, uri)}:{local}"


class _Archive:
    """An open SSP archive and the errors that name its file."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.zip = zipfile.ZipFile(path)
            untrusted.check_listing(self.zip, ())  # the entry count only, here
        except (OSError, zipfile.BadZipFile, untrusted.ArchiveError) as exc:
            raise ScenarioError(path, None, None, f"not a readable SSP archive ({exc})") from None
        self.names = set(self.zip.namelist())
        self.extracted = 0  # bytes of FMUs unpacked from it, bounded in all
        self.units: dict[tuple[str, str], tuple[str, str]] = {}  # (component, name) -> unit

    def note_units(self, component: str, values: dict, where: str) -> dict:
        """The values of a parameter set, their declared units kept for the check."""
        for name, (_, unit) in values.items():
            if unit is not None:
                self.units[(component, name)] = (unit, where)
        return {name: value for name, (value, _) in values.items()}

    def refuse(self, where: str, value, expected: str) -> ScenarioError:
        """The error naming the element (and its value, when it has one), both cut (an
        element's name or tag may be megabytes long)."""
        where = cut(where, MAX_NAME_SHOWN)
        if value is None:
            return ScenarioError(self.path, None, None, f"{where} is not supported: {expected}")
        return ScenarioError(self.path, where, value, expected)

    def xml(self, member: str, where: str) -> Element:
        if member not in self.names:
            raise self.refuse(where, member, "a file inside the archive")
        try:
            data = untrusted.read_member(self.zip, member, untrusted.MAX_XML_BYTES)
        except untrusted.ArchiveError as exc:
            raise ScenarioError(self.path, None, None, f"{exc} (read from {where})") from None
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise self.refuse(where, member, f"a readable member ({exc})") from None
        try:
            return fromstring(data)
        except ParseError as exc:
            raise self.refuse(where, member, f"well-formed XML ({exc})") from None


def scenario_data(path: Path) -> dict:
    """The scenario table of an SSP archive: instances (their FMUs unpacked into a folder
    named after the archive's hash), parameters, connections, experiment, and what our
    annotation adds (coupling, order, steps, record, metrics)."""
    archive = _Archive(Path(path))
    root = archive.xml(SSD_NAME, SSD_NAME)
    if _name(root) != "ssd:SystemStructureDescription":
        raise archive.refuse(SSD_NAME, _name(root), "an ssd:SystemStructureDescription")
    if root.get("version") != "1.0":
        raise archive.refuse(SSD_NAME, root.get("version"), "SSP version 1.0")
    data: dict = {"instances": {}, "connections": []}
    systems, annotation = [], None
    for child in root:
        kind = _name(child)
        if kind == "ssd:System":
            systems.append(child)
        elif kind == "ssd:DefaultExperiment":
            _experiment(archive, child, data)
        elif kind == "ssd:Annotations":
            annotation = _ours(child) or annotation
        elif kind != "ssd:Units":  # the FMUs' own unit definitions are the ones used
            expected = "an SSD holds System, Units, DefaultExperiment and Annotations here"
            raise archive.refuse(kind, None, expected)
    if len(systems) != 1:
        raise archive.refuse("ssd:System", len(systems), "exactly one System")
    folder = _unpack_folder(archive)
    _system(archive, systems[0], data, folder)
    _check_units(archive, data)
    if annotation is not None:
        _apply_annotation(archive, annotation, data)
    return data


def _experiment(archive: _Archive, element: Element, data: dict) -> None:
    where = "ssd:DefaultExperiment/@startTime"
    if element.get("startTime") is not None and _number(archive, where, element) != 0.0:
        raise archive.refuse(where, element.get("startTime"), "0 (runs start at 0 s)")
    if element.get("stopTime") is not None:
        data["stop_time"] = _number(archive, "ssd:DefaultExperiment/@stopTime", element)
    for annotation in _annotations(element, OSP_TYPE):
        for fixed in annotation.iter(f"{{{NAMESPACES['osp']}}}FixedStepAlgorithm"):
            data["base_step"] = _number(archive, "osp:FixedStepAlgorithm/@baseStepSize", fixed)


def _number(archive: _Archive, where: str, element: Element) -> float:
    attribute = where.rpartition("@")[2]
    text = element.get(attribute)
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        raise archive.refuse(where, text, "a finite number")
    return value


def _annotations(element: Element, kind: str) -> list[Element]:
    return [
        a
        for group in element
        if _name(group) == "ssd:Annotations"
        for a in group
        if _name(a) == "ssc:Annotation" and a.get("type") == kind
    ]


def _ours(annotations: Element) -> Element | None:
    for annotation in annotations:
        if annotation.get("type") == SCENARIO_TYPE:
            return next((e for e in annotation if _name(e) == "pncw:Scenario"), None)
    return None


def _system(archive: _Archive, system: Element, data: dict, folder: Path) -> None:
    if system.get("description"):
        data["description"] = system.get("description")
    bindings = []
    for child in system:
        kind = _name(child)
        if kind == "ssd:Elements":
            for element in child:
                _component(archive, element, data, folder)
        elif kind == "ssd:Connections":
            data["connections"] = [_connection(archive, c) for c in child]
        elif kind == "ssd:ParameterBindings":
            bindings = list(child)
        elif kind == "ssd:Connectors" and len(child) == 0:
            continue
        elif kind not in IGNORED and kind != "ssd:Annotations":
            expected = "a System holds Elements, Connections and ParameterBindings here"
            raise archive.refuse(f"ssd:System/{kind}", None, expected)
    for binding in bindings:  # names "component.parameter", after the components' own
        for name, (value, unit) in _parameter_values(archive, binding, "ssd:System").items():
            instance, _, parameter = name.partition(".")
            if instance not in data["instances"] or not parameter:
                expected = f"'component.parameter' with component in {sorted(data['instances'])}"
                raise archive.refuse("ssd:System/ssd:ParameterBindings", name, expected)
            values = {parameter: (value, unit)}
            data["instances"][instance]["parameters"] |= archive.note_units(
                instance, values, "ssd:System/ssd:ParameterBindings"
            )


def _component(archive: _Archive, element: Element, data: dict, folder: Path) -> None:
    kind, name = _name(element), element.get("name")
    where = f"ssd:Elements/{kind}[@name={shown(name)}]"
    if kind != "ssd:Component":
        raise archive.refuse(where, name, "an FMU Component (nested systems: not supported)")
    if element.get("type", FMU_TYPE) != FMU_TYPE:
        raise archive.refuse(f"{where}/@type", element.get("type"), f"{FMU_TYPE!r}")
    if element.get("implementation", "any") not in ("any", "CoSimulation"):
        expected = "implementation 'any' or 'CoSimulation'"
        raise archive.refuse(f"{where}/@implementation", element.get("implementation"), expected)
    source = _member(archive, f"{where}/@source", element.get("source"))
    table: dict = {"fmu": str(_unpack(archive, source, folder)), "parameters": {}}
    for child in element:
        child_kind = _name(child)
        if child_kind == "ssd:ParameterBindings":
            for binding in child:
                values = _parameter_values(archive, binding, where)
                table["parameters"] |= archive.note_units(name, values, where)
        elif child_kind == "ssd:Annotations":
            for hint in _annotations(element, OSP_TYPE):
                for step in hint.iter(f"{{{NAMESPACES['osp']}}}StepSizeHint"):
                    table["step"] = _number(archive, f"{where}/osp:StepSizeHint/@value", step)
        elif child_kind not in IGNORED and child_kind != "ssd:Connectors":
            expected = "a Component holds Connectors, ParameterBindings and Annotations here"
            raise archive.refuse(f"{where}/{child_kind}", None, expected)
    data["instances"][name] = table


def _member(archive: _Archive, where: str, source: str | None) -> str:
    """A relative URI of a file inside the archive (relative to SystemStructure.ssd)."""
    expected = "a relative path to a file inside the archive (no '..', no absolute path)"
    if not source or ":" in source:
        raise archive.refuse(where, source, expected)
    try:
        member = untrusted.checked_name(str(PurePosixPath(source)))
    except untrusted.ArchiveError:
        raise archive.refuse(where, source, expected) from None
    if member not in archive.names:
        raise archive.refuse(where, source, "a file inside the archive")
    return member


def _parameter_values(archive: _Archive, binding: Element, where: str) -> dict:
    where = f"{where}/ssd:ParameterBinding"
    if binding.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
        raise archive.refuse(f"{where}/@type", binding.get("type"), f"{PARAMETER_SET_TYPE!r}")
    if binding.get("sourceBase", "SSD") != "SSD":
        raise archive.refuse(f"{where}/@sourceBase", binding.get("sourceBase"), "'SSD'")
    sets = []
    if binding.get("source") is not None:
        member = _member(archive, f"{where}/@source", binding.get("source"))
        sets.append(archive.xml(member, f"{where}/@source"))
    for child in binding:
        kind = _name(child)
        if kind == "ssd:ParameterValues":
            sets.extend(c for c in child if _name(c) == "ssv:ParameterSet")
        elif kind != "ssd:Annotations":
            raise archive.refuse(
                f"{where}/{kind}", None, "a binding gives ParameterValues or a source (no mappings)"
            )
    prefix, values = binding.get("prefix", ""), {}
    for parameter_set in sets:
        if _name(parameter_set) != "ssv:ParameterSet":
            raise archive.refuse(where, _name(parameter_set), "an ssv:ParameterSet")
        for parameters in parameter_set:
            if _name(parameters) != "ssv:Parameters":
                continue  # ssv:Units, annotations
            for parameter in parameters:
                name = parameter.get("name", "")
                if not name.startswith(prefix):
                    continue
                values[name[len(prefix) :]] = _value(archive, where, parameter)
    return values


def _value(archive: _Archive, where: str, parameter: Element):
    name = parameter.get("name")
    typed = next(iter(parameter), None)
    kind = _name(typed) if typed is not None else None
    at = f"{where}/ssv:Parameter[@name={shown(name)}]"
    if kind == "ssv:Real":
        return _number(archive, f"{at}/ssv:Real/@value", typed), typed.get("unit")
    if kind == "ssv:Integer":
        text = typed.get("value", "")
        if not _INTEGER.fullmatch(text):
            expected = f"an integer of at most {MAX_INTEGER_DIGITS} decimal digits"
            raise archive.refuse(f"{at}/ssv:Integer/@value", text, expected)
        return int(text), None
    if kind == "ssv:String":
        return _file_name(archive, f"{at}/ssv:String/@value", typed.get("value", "")), None
    raise archive.refuse(at, kind, "a Real, Integer or String value")


def _file_name(archive: _Archive, where: str, text: str) -> str:
    """A String value (a file name the FMU looks up in its own resources): never a path out
    of the archive, absolute or through '..'."""
    if not text:
        return text
    if PurePosixPath(text).is_absolute() or ":" in text:
        expected = "a file name inside the FMU's resources (no absolute path in an archive)"
        raise archive.refuse(where, text, expected)
    try:
        untrusted.checked_name(text)
    except untrusted.ArchiveError:
        expected = "a file name inside the FMU's resources (no '..' or backslash)"
        raise archive.refuse(where, text, expected) from None
    return text


def _check_units(archive: _Archive, data: dict) -> None:
    """A Real parameter's unit, where a parameter set declares it, is its FMU's: values are
    not converted (a pressure in bar would be read as Pa)."""
    by_instance: dict[str, dict] = {}
    for (instance, name), (unit, where) in archive.units.items():
        if instance not in by_instance:
            by_instance[instance] = _units_of(archive, instance, data["instances"][instance])
        expected = by_instance[instance].get(name)
        if expected is not None and unit != expected:
            at = f"{where}/ssv:Parameter[@name={shown(name)}]/@unit"
            raise archive.refuse(at, unit, f"{expected!r}, the FMU's unit (no conversion here)")


def _units_of(archive: _Archive, instance: str, table: dict) -> dict[str, str]:
    """The units of a Component's FMU's variables, read from its model description (an
    unreadable one is refused naming the Component, never quoting the file)."""
    try:
        md = read_model_description(table["fmu"], validate=False)
    except Exception as exc:  # fmpy and lxml raise many kinds for a malformed description
        where = f"ssd:Elements/ssd:Component[@name={shown(instance)}]/@source"
        expected = f"an FMU with a readable modelDescription.xml ({type(exc).__name__})"
        raise archive.refuse(where, Path(table["fmu"]).name, expected) from None
    return {v.name: v.unit or "1" for v in md.modelVariables}


def _connection(archive: _Archive, element: Element) -> str:
    where = "ssd:Connections/ssd:Connection"
    ends = [
        element.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")
    ]
    if _name(element) != "ssd:Connection" or None in ends:
        expected = "a Connection between two Components (system connectors: not supported)"
        raise archive.refuse(where, element.attrib, expected)
    for child in element:
        if _name(child) not in IGNORED_IN_CONNECTION:
            raise archive.refuse(
                f"{where}/{_name(child)}",
                None,
                "connections pass values unchanged here (no transformations)",
            )
    return f"{ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}"


def _apply_annotation(archive: _Archive, ours: Element, data: dict) -> None:
    """Coupling, base step, order and steps, record and metrics from our annotation."""
    if ours.get("version") != "1":
        raise archive.refuse("pncw:Scenario/@version", ours.get("version"), "1")
    data["coupling"] = ours.get("coupling", "gauss-seidel")
    data["base_step"] = _number(archive, "pncw:Scenario/@baseStep", ours)
    order, record, metrics = [], [], {}
    for child in ours:
        kind = _name(child)
        if kind == "pncw:Instance":
            name = child.get("name")
            if name not in data["instances"]:
                raise archive.refuse("pncw:Instance/@name", name, "a Component of the System")
            order.append(name)
            data["instances"][name]["step"] = _number(archive, "pncw:Instance/@step", child)
        elif kind == "pncw:Record":
            record.append(child.get("variable"))
        elif kind == "pncw:Metric":
            metrics[child.get("role")] = child.get("variable")
    data["order"], data["record"], data["metrics"] = order, {"variables": record}, metrics


def _unpack_folder(archive: _Archive) -> Path:
    """The folder the archive's FMUs are unpacked into: named after the archive's SHA-256 in
    this process's private scratch folder, so that loading the same archive again in the
    process reuses it; nothing another process wrote is used."""
    return scratch_folder("ssp") / sha256_of(archive.path)


def _unpack(archive: _Archive, member: str, folder: Path) -> Path:
    """The FMU member as a file in folder: extracted within the bounds (once per process
    and content), its own listing checked before anything reads it."""
    target = folder.joinpath(*PurePosixPath(member).parts)
    info = archive.zip.getinfo(member)
    where = "ssd:Component/@source"
    try:
        untrusted.check_member(info)
        if archive.extracted + info.file_size > untrusted.MAX_TOTAL_BYTES:
            bound = f"{untrusted.MAX_TOTAL_BYTES / 1e9:g} GB"
            raise untrusted.ArchiveError(f"the FMUs it names expand to more than {bound}")
        archive.extracted += info.file_size
        if not WRITTEN.unchanged(target):  # the folder's name fixes what the member holds
            WRITTEN.record(target, untrusted.extract_member(archive.zip, member, target))
        untrusted.check_file(target)
    except untrusted.ArchiveError as exc:
        raise archive.refuse(where, member, f"an FMU within the bounds ({exc})") from None
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise archive.refuse(where, member, f"a readable FMU ({exc})") from None
    return target

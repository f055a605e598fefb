"""The FMI 3.0 model description and terminals of an FMU, from its FMI 2.0 model description.

The FMI 2.0 description (:meth:`~pncw_cosim.fmu.slave.PncwSlave.to_xml`) is made from the
component's declarations; this module translates it element by element, so that every fact
(names, value references, descriptions, causality, variability, initial, start values,
units and display units, ranges, the outputs' dependencies, the default experiment) is
derived once and both versions state the same:

- ``fmiVersion="3.0"``, ``instantiationToken`` = the FMI 2.0 GUID (the content hash's);
- the independent variable FMI 3.0 requires, ``time``, with the value reference after the
  FMI 2.0 ones (the FMI 2.0 variables keep theirs: the runtime serves both versions);
- Real, Integer, Boolean, String -> Float64, Int32, Boolean, String (a String's start value
  becomes its ``<Start value=...>`` element); an option (an Integer the declarations give
  names: tank model, spool dynamics, law, reference) becomes an ``Enumeration`` of an
  ``EnumerationType`` in TypeDefinitions (``TankModel``: items ``ideal`` = 0, ``finite`` = 1;
  hosts read and write it with fmi3Get/SetInt64, which the runtime serves on the same
  integers);
- ModelStructure: ``<Output>`` and ``<InitialUnknown>`` by value reference, the same
  dependencies;
- CoSimulation: the FMI 2.0 capabilities under their FMI 3.0 names, and what FMI 3.0 adds,
  stated as the runtime behaves: no event mode, no intermediate update, no early return.
  No ``fixedInternalStepSize``: CylinderTank divides each communication step into equal
  substeps of at most its parameter ``h_max``, FuzzySMC samples at its parameter ``f_s``; no
  FMU has a step it always takes.

:func:`terminals_and_icons` writes ``terminalsAndIcons.xml`` from the rig's ports
(:mod:`pncw_cosim.components.terminals`).
"""

from __future__ import annotations

import copy
from xml.etree.ElementTree import Element, SubElement

from ..components.terminals import PORTS

FMI_VERSION = "3.0"
_ROOT_ATTRIBUTES = (
    "description",
    "author",
    "version",
    "license",
    "generationTool",
    "variableNamingConvention",
)
_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
#: FMI 2.0 CoSimulation attribute -> its FMI 3.0 name (those not listed have no counterpart)
_CAPABILITIES = {
    "modelIdentifier": "modelIdentifier",
    "needsExecutionTool": "needsExecutionTool",
    "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUstate": "canGetAndSetFMUState",
    "canSerializeFMUstate": "canSerializeFMUState",
    "providesDirectionalDerivative": "providesDirectionalDerivatives",
    "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
    "maxOutputDerivativeOrder": "maxOutputDerivativeOrder",
}
#: what FMI 3.0 co-simulation adds: none of it is offered
_NOT_OFFERED = (
    "hasEventMode",
    "providesIntermediateUpdate",
    "mightReturnEarlyFromDoStep",
    "canReturnEarlyAfterIntermediateUpdate",
)


def model_description3(root2: Element, variables=()) -> Element:
    """The FMI 3.0 ``fmiModelDescription`` of the FMI 2.0 one ``root2``; ``variables``: the
    component's declarations (:class:`~pncw_cosim.components.base.Variable`), whose options'
    names become Enumeration types."""
    root = Element(
        "fmiModelDescription",
        fmiVersion=FMI_VERSION,
        modelName=root2.get("modelName"),
        instantiationToken=root2.get("guid"),
    )
    for name in _ROOT_ATTRIBUTES:
        if root2.get(name) is not None:
            root.set(name, root2.get(name))
    SubElement(root, "CoSimulation", _co_simulation(root2.find("CoSimulation")))
    if (units := root2.find("UnitDefinitions")) is not None:
        root.append(copy.deepcopy(units))  # the same elements in FMI 3.0
    options = {v.name: v.choices for v in variables if v.choices}
    if options:
        _enumeration_types(SubElement(root, "TypeDefinitions"), options)
    if (categories := root2.find("LogCategories")) is not None:
        _log_categories(root, categories)
    if (experiment := root2.find("DefaultExperiment")) is not None:
        SubElement(root, "DefaultExperiment", dict(experiment.attrib))
    references = _variables(root, root2.find("ModelVariables"), options)
    _model_structure(root, root2.find("ModelStructure"), references)
    return root


def _co_simulation(cs2: Element) -> dict[str, str]:
    attributes = {new: cs2.get(old) for old, new in _CAPABILITIES.items() if cs2.get(old)}
    return attributes | dict.fromkeys(_NOT_OFFERED, "false")


def _log_categories(root: Element, categories: Element) -> None:
    target = SubElement(root, "LogCategories")
    for category in categories:
        attributes = dict(category.attrib)
        if "description" in attributes:  # "... with fmi2Warning status."
            attributes["description"] = attributes["description"].replace("fmi2", "fmi3")
        SubElement(target, "Category", attributes)


def type_name(option: str) -> str:
    """The Enumeration type of an option: tank_model -> TankModel."""
    return "".join(part.capitalize() for part in option.split("_"))


def _enumeration_types(types: Element, options: dict[str, tuple[str, ...]]) -> None:
    for option, names in options.items():
        declared = SubElement(types, "EnumerationType", name=type_name(option))
        for value, name in enumerate(names):
            SubElement(declared, "Item", name=name, value=str(value))


def _variables(root: Element, variables2: Element, options: dict) -> dict[str, str]:
    """The ModelVariables; returns FMI 2.0 index (1-based, as text) -> value reference."""
    target = SubElement(root, "ModelVariables")
    SubElement(
        target,
        "Float64",
        name="time",
        valueReference=str(len(variables2)),  # the first one no FMI 2.0 variable has
        description="the FMU's time (FMI 3.0's independent variable)",
        causality="independent",
        variability="continuous",
    )
    references = {}
    for index, scalar in enumerate(variables2, start=1):
        typed = scalar[0]
        option = scalar.get("name") in options
        tag = "Enumeration" if option else _TYPES[typed.tag]
        variable = SubElement(target, tag, dict(scalar.attrib))
        if option:
            variable.set("declaredType", type_name(scalar.get("name")))
        references[str(index)] = scalar.get("valueReference")
        attributes = dict(typed.attrib)
        start = attributes.pop("start", None)
        variable.attrib.update(attributes)
        if start is not None and typed.tag == "String":
            SubElement(variable, "Start", value=start)
        elif start is not None:
            variable.set("start", start)
    return references


def _model_structure(root: Element, structure2: Element, references: dict[str, str]) -> None:
    structure = SubElement(root, "ModelStructure")
    for group, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in structure2.iterfind(f"{group}/Unknown"):
            attributes = {"valueReference": references[unknown.get("index")]}
            dependencies = unknown.get("dependencies")
            if dependencies is not None:
                attributes["dependencies"] = " ".join(references[i] for i in dependencies.split())
            SubElement(structure, tag, attributes)


def terminals_and_icons(name: str) -> Element:
    """``fmiTerminalsAndIcons`` of the FMU called name: one Terminal per port of the rig."""
    root = Element("fmiTerminalsAndIcons", fmiVersion=FMI_VERSION)
    terminals = SubElement(root, "Terminals")
    for port in PORTS[name]:
        terminal = SubElement(
            terminals,
            "Terminal",
            name=port.name,
            matchingRule=port.matching,
            terminalKind=port.kind,
            description=port.description,
        )
        for member in port.members:
            SubElement(
                terminal,
                "TerminalMemberVariable",
                variableName=member.variable,
                memberName=member.member,
                variableKind=member.kind,
            )
    return root

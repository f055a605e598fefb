"""SSP 1.0 archives (System Structure and Parameterization) of a rig: written from a scenario,
read back into one.

What an archive carries and what our master reads back (docs/cosim.md):

- ``SystemStructure.ssd``: one System of FMU Components (``resources/*.fmu``) with their
  input and output Connectors (FMI type and unit), the Connections, the Units, the
  DefaultExperiment (start 0, stop time);
- one ``resources/<instance>.ssv`` ParameterSet per instance, bound to its Component, with
  the values the scenario sets (overrides included);
- what SSP has no element for, in an ``ssc:Annotation`` of type :data:`SCENARIO_TYPE`: the
  coupling scheme, the stepping order, the step of each instance, the recorded variables
  and the metric roles;
- libcosim's own annotation (type :data:`OSP_TYPE`): its fixed-step algorithm at the base
  step and a step-size hint per Component, so that libcosim steps every FMU at the base
  step without being told.
"""

from __future__ import annotations

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PNCW = "urn:pncw-cosim:ssp:scenario"
NAMESPACES = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "pncw": PNCW}

SCENARIO_TYPE = "org.pncw-cosim.scenario"  # our annotation: coupling, order, steps, record
OSP_TYPE = "com.opensimulationplatform"  # libcosim's: algorithm and step-size hints
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
SSD_NAME = "SystemStructure.ssd"
ANNOTATION_VERSION = "1"

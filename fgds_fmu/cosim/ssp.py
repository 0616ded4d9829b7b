"""SSP 1.0 system files: write the PSM closed loop once, run it in any SSP engine.

The files stay within what fmpy's ``simulate_ssp``, libcosim and ECOS all accept
(docs/design.md §4): element-to-element connections only (no system-level
connectors), every declared component input connected, parameters as inline
``ssd:ParameterValues`` in each component's ``ParameterBindings``.

SSP 1.0 has no field for the communication step. The system carries OMSimulator's
annotation for it, as OMSimulator itself exports it (its testsuite's exported SSDs): the
last child of ``ssd:System``,

    <ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>
      <oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize="..."/>
    </oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations>

with ``xmlns:oms`` OMSimulator's schema URI. SSP 1.0 lets annotations hold any XML
(``processContents="lax"``); fmpy validates the file against the SSD schema, libcosim and
ECOS read only their own annotation types. :func:`read_ssp` reads the step back.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, tostring

from fmpy import read_model_description

from ..fmu.build import write_deterministic_zip

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
#: OMSimulator's annotation type and its fixed-step master (``stepSize`` in s).
OMS_ANNOTATION_TYPE = "org.openmodelica"
OMS_FIXED_STEP_MASTER = "oms-ma"


@dataclass
class SspComponent:
    name: str
    fmu: Path
    parameters: dict = field(default_factory=dict)


def _ssv_value(parent: Element, value) -> None:
    if isinstance(value, bool):
        SubElement(parent, "ssv:Boolean", {"value": "true" if value else "false"})
    elif isinstance(value, int):
        SubElement(parent, "ssv:Integer", {"value": str(value)})
    else:
        SubElement(parent, "ssv:Real", {"value": repr(float(value))})


def system_description(name: str, components: list[SspComponent], connections, stop_time: float,
                       step: float) -> bytes:
    """The SystemStructure.ssd of ``components`` wired by ``connections``
    ((start element, start connector, end element, end connector) tuples)."""
    used = {(c[0], c[1]) for c in connections} | {(c[2], c[3]) for c in connections}
    root = Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": NS["ssd"], "xmlns:ssc": NS["ssc"], "xmlns:ssv": NS["ssv"], "xmlns:oms": NS["oms"],
        "version": "1.0", "name": name, "generationTool": "fgds-fmu"})
    system = SubElement(root, "ssd:System", {"name": name})
    elements = SubElement(system, "ssd:Elements")
    for comp in components:
        md = read_model_description(str(comp.fmu), validate=False)
        el = SubElement(elements, "ssd:Component", {
            "name": comp.name, "source": f"resources/{comp.fmu.name}", "type": "application/x-fmu-sharedlibrary"})
        wired = [v for v in md.modelVariables if v.causality in ("input", "output") and (comp.name, v.name) in used]
        if wired:  # the schema wants no empty Connectors
            conns = SubElement(el, "ssd:Connectors")
            for v in wired:
                c = SubElement(conns, "ssd:Connector", {"name": v.name, "kind": v.causality})
                SubElement(c, f"ssc:{v.type}")
        if comp.parameters:
            binding = SubElement(SubElement(el, "ssd:ParameterBindings"), "ssd:ParameterBinding")
            pset = SubElement(SubElement(binding, "ssd:ParameterValues"), "ssv:ParameterSet",
                              {"version": "1.0", "name": f"{comp.name}_parameters"})
            params = SubElement(pset, "ssv:Parameters")
            for pname, value in comp.parameters.items():
                _ssv_value(SubElement(params, "ssv:Parameter", {"name": pname}), value)
    wires = SubElement(system, "ssd:Connections") if connections else None
    for se, sc, ee, ec in connections:
        assert wires is not None  # made above when there are connections
        SubElement(wires, "ssd:Connection", {"startElement": se, "startConnector": sc,
                                             "endElement": ee, "endConnector": ec})
    # The machine-readable step (module docstring): TSystem's Annotations come last.
    note = SubElement(SubElement(system, "ssd:Annotations"), "ssc:Annotation", {"type": OMS_ANNOTATION_TYPE})
    info = SubElement(SubElement(note, "oms:Annotations"), "oms:SimulationInformation")
    SubElement(info, "oms:FixedStepMaster", {"description": OMS_FIXED_STEP_MASTER, "stepSize": repr(float(step))})
    SubElement(root, "ssd:DefaultExperiment", {"startTime": "0.0", "stopTime": repr(float(stop_time))})
    # A vendor-neutral hint of the intended communication step (SSP 1.0 has no field for it).
    system.set("description", f"communication step {step!r} s")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode").encode() + b"\n"


def write_ssp(path, name: str, components: list[SspComponent], connections, stop_time: float = 10.0,
              step: float = 1e-3) -> Path:
    """Write an .ssp (zip: SystemStructure.ssd + resources/*.fmu), deterministically."""
    path = Path(path)
    ssd = system_description(name, components, connections, stop_time, step)
    entries = {"SystemStructure.ssd": ssd}
    for comp in components:
        entries[f"resources/{comp.fmu.name}"] = Path(comp.fmu).read_bytes()
    write_deterministic_zip(entries, path)
    return path


@dataclass
class SspSystem:
    """What an .ssp says: FMU files (extracted), parameters and connections."""

    name: str
    components: list[SspComponent]
    connections: list[tuple[str, str, str, str]]
    stop_time: float | None
    workdir: Path
    step: float | None = None  # s, OMSimulator's FixedStepMaster stepSize, if the SSD has one

    def close(self) -> None:
        shutil.rmtree(self.workdir, ignore_errors=True)


def read_ssp(path) -> SspSystem:
    """Parse an .ssp with fmpy's SSD reader; the FMUs are extracted to a temporary folder
    (removed by :meth:`SspSystem.close`)."""
    from fmpy.ssp.ssd import Component, read_ssd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no SSP file at {path}")
    ssd = read_ssd(str(path), validate=False)
    workdir = Path(tempfile.mkdtemp(prefix="fgds_ssp_"))
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    comps = []
    for el in ssd.system.elements:
        if not isinstance(el, Component):
            continue
        params = {}
        for binding in el.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    params[p.name] = _parse_value(p.type, p.value)
        comps.append(SspComponent(el.name, workdir / el.source, params))
    conns = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    stop, step = _experiment(workdir / "SystemStructure.ssd")
    return SspSystem(ssd.system.name, comps, conns, stop, workdir, step)


def _experiment(ssd_path: Path) -> tuple[float | None, float | None]:
    """The DefaultExperiment's stopTime (fmpy's reader leaves it out) and the stepSize of
    OMSimulator's FixedStepMaster annotation on the top system (s; None when absent)."""
    from xml.etree.ElementTree import parse

    root = parse(ssd_path).getroot()
    experiment = root.find("ssd:DefaultExperiment", NS)
    stop = experiment.get("stopTime") if experiment is not None else None
    step = None
    for note in root.findall("ssd:System/ssd:Annotations/ssc:Annotation", NS):
        master = note.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
        if note.get("type") == OMS_ANNOTATION_TYPE and master is not None and (size := master.get("stepSize")) is not None:
            step = float(size)
    return (float(stop) if stop is not None else None), step


def _parse_value(kind: str, text: str):
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text

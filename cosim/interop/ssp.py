"""SSP 1.0 files of the closed loop: the writer (build/WmrClosedLoop.ssp) and a reader for the master.

An .ssp is a zip holding ``SystemStructure.ssd`` and the FMUs under ``resources/``.  The
writer takes the system from cosim/engine/system.py (instances, connections by equal names,
case-1 parameters) and writes, for every component, its inputs and outputs and the bound
parameters as connectors, the connections, the parameters as an inline ParameterBinding
(a ``ssv:ParameterSet``), and the step as the Open Simulation Platform's annotation that
libcosim reads::

    <ssd:DefaultExperiment startTime="0" stopTime="40">
      <ssd:Annotations>
        <ssc:Annotation type="com.opensimulationplatform">
          <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm>

libcosim matches XML prefixes literally (boost property_tree), so the prefixes ssd, ssc,
ssv and osp are the ones every SSP tool writes.  libcosim applies the first parameter set
of each component and only logs a warning for a parameter it cannot apply; the reader here
refuses what it does not support (LinearTransformation, ParameterMapping, system-level
bindings) instead of ignoring it.
"""
from __future__ import annotations

import math
import zipfile
from pathlib import Path
from typing import Dict, Optional, Sequence
from xml.etree import ElementTree as ET

from cosim.engine.connections import Connection, FmuInstance

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_NAME = "SystemStructure.ssd"
PARAMETER_SET = "case1"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
ZIP_DATE = (2020, 1, 1, 0, 0, 0)   # fixed: the same inputs give a byte-identical .ssp

for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


class SspError(ValueError):
    """An SSP this reader cannot run: names the file and the element."""


def qname(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def num_text(value) -> str:
    """Shortest text that reads back to the same double (or int)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"parameter value {value!r} is not finite")
    return repr(v)


# --- writer -------------------------------------------------------------------------

def _md(path: Path):
    from fmpy import read_model_description
    return read_model_description(str(path), validate=False)


def build_ssd(instances: Sequence[FmuInstance], connections: Sequence[Connection], *, name: str,
              step: float, start: float = 0.0, stop: Optional[float] = None,
              parameter_set: str = PARAMETER_SET) -> ET.Element:
    """The SystemStructureDescription element of a system (FMUs under resources/)."""
    root = ET.Element(qname("ssd:SystemStructureDescription"), {"version": "1.0", "name": name})
    system = ET.SubElement(root, qname("ssd:System"), {"name": name})
    elements = ET.SubElement(system, qname("ssd:Elements"))
    used_units: Dict[str, object] = {}
    connected = {(c.src, c.src_var) for c in connections} | {(c.dst, c.dst_var) for c in connections}
    for inst in instances:
        md = _md(inst.path)
        units = {u.name: u for u in md.unitDefinitions}
        comp = ET.SubElement(elements, qname("ssd:Component"), {
            "name": inst.name, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{Path(inst.path).name}"})
        conns = ET.SubElement(comp, qname("ssd:Connectors"))
        variables = {v.name: v for v in md.modelVariables}
        for v in md.modelVariables:
            io = v.causality in ("input", "output")
            if not (io or v.name in inst.parameters or (inst.name, v.name) in connected):
                continue
            kind = v.causality if io else "parameter"
            c = ET.SubElement(conns, qname("ssd:Connector"), {"name": v.name, "kind": kind})
            if v.description:
                c.set("description", v.description)
            if v.type == "Real":
                t = ET.SubElement(c, qname("ssc:Real"))
                if v.unit:
                    t.set("unit", v.unit)
                    if v.unit in units:
                        used_units[v.unit] = units[v.unit]
            elif v.type in ("Integer", "Enumeration"):
                ET.SubElement(c, qname("ssc:Integer"))
            elif v.type == "Boolean":
                ET.SubElement(c, qname("ssc:Boolean"))
            else:
                ET.SubElement(c, qname("ssc:String"))
        if inst.parameters:
            bindings = ET.SubElement(comp, qname("ssd:ParameterBindings"))
            binding = ET.SubElement(bindings, qname("ssd:ParameterBinding"))
            values = ET.SubElement(binding, qname("ssd:ParameterValues"))
            pset = ET.SubElement(values, qname("ssv:ParameterSet"), {"version": "1.0", "name": parameter_set})
            params = ET.SubElement(pset, qname("ssv:Parameters"))
            for pname, value in inst.parameters.items():
                v = variables.get(pname)
                if v is None:
                    raise ValueError(f"{inst.path}: no variable {pname!r} to bind")
                p = ET.SubElement(params, qname("ssv:Parameter"), {"name": pname})
                if v.type == "Real":
                    attrs = {"value": num_text(float(value))}
                    if v.unit:
                        attrs["unit"] = v.unit
                    ET.SubElement(p, qname("ssv:Real"), attrs)
                elif v.type in ("Integer", "Enumeration"):
                    if float(value) != int(value):
                        raise ValueError(f"{inst.name}.{pname} is an Integer, got {value!r}")
                    ET.SubElement(p, qname("ssv:Integer"), {"value": str(int(value))})
                elif v.type == "Boolean":
                    ET.SubElement(p, qname("ssv:Boolean"), {"value": num_text(bool(value))})
                else:
                    ET.SubElement(p, qname("ssv:String"), {"value": str(value)})
        if inst.period is not None:
            # libcosim's reader (ssp_parser.cpp) takes a component's step from this annotation
            # and steps it every period / baseStepSize base steps
            cann = ET.SubElement(ET.SubElement(comp, qname("ssd:Annotations")), qname("ssc:Annotation"),
                                 {"type": OSP_ANNOTATION})
            ET.SubElement(cann, qname("osp:StepSizeHint"), {"value": num_text(float(inst.period))})
    if connections:
        cs = ET.SubElement(system, qname("ssd:Connections"))
        for c in connections:
            ET.SubElement(cs, qname("ssd:Connection"), {
                "startElement": c.src, "startConnector": c.src_var,
                "endElement": c.dst, "endConnector": c.dst_var})
    if used_units:
        units_el = ET.SubElement(root, qname("ssd:Units"))
        for uname in sorted(used_units):
            u = used_units[uname]
            ue = ET.SubElement(units_el, qname("ssc:Unit"), {"name": uname})
            bu = u.baseUnit
            attrs = {}
            for k in _BASE_UNITS:
                e = getattr(bu, k, 0) if bu is not None else 0
                if e:
                    attrs[k] = str(int(e))
            if bu is not None and getattr(bu, "factor", 1.0) != 1.0:
                attrs["factor"] = num_text(bu.factor)
            if bu is not None and getattr(bu, "offset", 0.0) != 0.0:
                attrs["offset"] = num_text(bu.offset)
            ET.SubElement(ue, qname("ssc:BaseUnit"), attrs)
    exp = ET.SubElement(root, qname("ssd:DefaultExperiment"), {"startTime": num_text(float(start))})
    if stop is not None:
        exp.set("stopTime", num_text(float(stop)))
    ann = ET.SubElement(ET.SubElement(exp, qname("ssd:Annotations")), qname("ssc:Annotation"),
                        {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(ann, qname("osp:Algorithm")), qname("osp:FixedStepAlgorithm"),
                  {"baseStepSize": num_text(float(step))})
    return root


def write_ssp_file(path: Path, root: ET.Element, fmus: Sequence[Path],
                   packed: Optional[Dict[str, Dict[str, bytes]]] = None) -> Path:
    """Zip the SSD and the FMUs (under resources/) into ``path``.

    ``packed``: {FMU file name: {member: bytes}}, files added to that FMU's copy inside the
    SSP (a route the ReferenceGenerator reads from its resources folder).
    """
    ET.indent(root, space="  ")
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(zipfile.ZipInfo(SSD_NAME, ZIP_DATE), xml, zipfile.ZIP_DEFLATED)
        for fmu in fmus:
            info = zipfile.ZipInfo(f"resources/{Path(fmu).name}", ZIP_DATE)
            extra = (packed or {}).get(Path(fmu).name)
            data = _with_members(Path(fmu), extra) if extra else Path(fmu).read_bytes()
            zf.writestr(info, data, zipfile.ZIP_DEFLATED)
    tmp.replace(path)
    return path


def _with_members(fmu: Path, members: Dict[str, bytes]) -> bytes:
    """The bytes of FMU file ``fmu`` with ``members`` added (or replaced), dates fixed."""
    import io
    buf = io.BytesIO()
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename not in members:
                zout.writestr(item, zin.read(item))
        for name, data in sorted(members.items()):
            zout.writestr(zipfile.ZipInfo(name, ZIP_DATE), data, zipfile.ZIP_DEFLATED)
    return buf.getvalue()


def write_ssp(fmu_dir: Path, path: Optional[Path] = None, controller: str = "asmc", *,
              step: Optional[float] = None, stop_time: Optional[float] = None,
              plant_params: Optional[Dict] = None, controller_params: Optional[Dict] = None,
              controller_period: Optional[float] = None, reference: Optional[Dict] = None,
              plant_model: str = "wmr") -> Path:
    """Write the closed loop of cosim/engine/system.py (case 1 by default) as an SSP; return its path.

    Default path: ``<fmu_dir>/../WmrClosedLoop.ssp`` (build/WmrClosedLoop.ssp for build/fmus).
    ``reference``: a scenario's [reference] table; a user path puts the ReferenceGenerator in
    the SSP, its route packed into that FMU's resources as route.csv (bound as ``path_file``),
    so that the file runs anywhere, libcosim included.  ``plant_model`` "mujoco": MujocoPlant.fmu
    as the plant (docs/mujoco.md; the host's Python needs mujoco).
    """
    from cosim.engine import system
    from cosim.engine.reference import ROUTE_FILE, needs_generator, route_file
    fmu_dir = Path(fmu_dir)
    path = Path(path) if path is not None else fmu_dir.parent / f"{system.SYSTEM_NAME}.ssp"
    packed = {}
    route = route_file(reference) if needs_generator(reference) else None
    instances, connections = system.closed_loop(controller, fmu_dir, plant_params, controller_params,
                                                controller_period=controller_period, reference=reference,
                                                path_file=ROUTE_FILE if route is not None else None,
                                                plant_model=plant_model)
    if route is not None:
        packed[system.fmu_file(system.REFERENCE)] = {f"resources/{ROUTE_FILE}": route.read_bytes()}
    root = build_ssd(instances, connections, name=system.SYSTEM_NAME,
                     step=system.STEP if step is None else step,
                     stop=system.case1_stop_time() if stop_time is None else stop_time)
    return write_ssp_file(path, root, [i.path for i in instances], packed)


def write_scenario_ssp(fmu_dir: Path, scenario, controller: str = "asmc", path: Optional[Path] = None,
                       step: float = 1e-3) -> Path:
    """The SSP of one scenario (``cosim.scenarios.Scenario``): its plant and controller
    parameters, controller period, path and stop time; default ``<fmu_dir>/../<name>.ssp``."""
    fmu_dir = Path(fmu_dir)
    return write_ssp(fmu_dir, path or fmu_dir.parent / f"{scenario.name}.ssp", controller, step=step,
                     stop_time=scenario.stop_time, plant_params=dict(scenario.plant),
                     controller_params=scenario.controller_params(controller),
                     controller_period=scenario.controller_period, reference=scenario.reference,
                     plant_model=scenario.plant_model)

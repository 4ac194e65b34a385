"""SSP 1.0 package of the closed loop: ``SupercavClosedLoop.ssp`` (both FMUs, connections, bindings).

The package holds ``SystemStructure.ssd`` and ``resources/<Model>.fmu``. The system has no
system-level connectors (libcosim rejects them). Values are inline ParameterBindings (libcosim
applies them to parameters and inputs, ``ssp_loader.cpp``; fmpy.ssp ignores them), and every
bound variable is also declared as a Connector of its component with its FMI causality as the
kind (``k_Rc``: parameter, ``z_ref``: input): an SSP tool resolves a binding against the
component's connectors, so a binding of an undeclared variable may be dropped. The default
experiment carries the Open Simulation Platform annotation with the 8 ms base step that libcosim
reads.

Connections (plant outputs to controller inputs and back), as documented in
``shared/spec/interfaces.md``::

    plant.z, plant.w, plant.theta, plant.q  -> controller.z, .w, .theta, .q
    controller.delta_f, controller.delta_c  -> plant.delta_f, plant.delta_c
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

SYSTEM_NAME = "SupercavClosedLoop"
COMPONENTS = (("plant", "SupercavPlant"), ("controller", "QMMController"))
CONNECTIONS = (
    ("plant", "z", "controller", "z"),
    ("plant", "w", "controller", "w"),
    ("plant", "theta", "controller", "theta"),
    ("plant", "q", "controller", "q"),
    ("controller", "delta_f", "plant", "delta_f"),
    ("controller", "delta_c", "plant", "delta_c"),
)
PARAMETERS = {"plant": {"k_Rc": 1.0}, "controller": {"z_ref": 1.0}}
"""Inline bindings (instance -> name -> value): nominal cavity (a parameter), 1 m depth command
(an input: its initial value; the SSP declares both as connectors of their kind)."""
BASE_STEP = 0.008
STOP_TIME = 10.0


class SspError(RuntimeError):
    """The SSP package could not be written; the message says why."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _variables(fmu: Path) -> dict:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(fmu)).modelVariables}


def _typed(parent: ET.Element, var, value=None) -> None:
    tag = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}[var.type]
    attrs = {} if value is None else {"value": str(value).lower() if var.type == "Boolean" else repr(value)}
    ET.SubElement(parent, _q("ssv" if value is not None else "ssc", tag), attrs)


def _component(elements: ET.Element, name: str, model: str, variables: dict, parameters: dict) -> None:
    comp = ET.SubElement(elements, _q("ssd", "Component"), {
        "name": name, "source": f"resources/{model}.fmu", "type": "application/x-fmu-sharedlibrary"})
    connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
    used = {c[1] for c in CONNECTIONS if c[0] == name} | {c[3] for c in CONNECTIONS if c[2] == name}
    used |= {key for key in parameters.get(name, {}) if key in variables}   # bound: declared too
    for var_name in sorted(used, key=lambda n: variables[n].valueReference):
        var = variables[var_name]
        conn = ET.SubElement(connectors, _q("ssd", "Connector"), {"name": var_name, "kind": var.causality})
        _typed(conn, var)
    values = parameters.get(name)
    if values:
        bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
        binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
        holder = ET.SubElement(binding, _q("ssd", "ParameterValues"))
        pset = ET.SubElement(holder, _q("ssv", "ParameterSet"), {"version": "1.0", "name": f"{name}_parameters"})
        params = ET.SubElement(pset, _q("ssv", "Parameters"))
        for key, value in values.items():
            if key not in variables:
                raise SspError(f"{model} has no variable '{key}' to bind")
            param = ET.SubElement(params, _q("ssv", "Parameter"), {"name": key})
            _typed(param, variables[key], value)


def system_structure(fmus: dict, parameters: dict | None = None) -> bytes:
    """SystemStructure.ssd for the FMUs ``{model: path}`` (bindings default: PARAMETERS)."""
    parameters = PARAMETERS if parameters is None else parameters
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {"version": "1.0", "name": SYSTEM_NAME})
    system = ET.SubElement(root, _q("ssd", "System"), {"name": SYSTEM_NAME})
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    variables = {name: _variables(fmus[model]) for name, model in COMPONENTS}
    for name, model in COMPONENTS:
        _component(elements, name, model, variables[name], parameters)
    connections = ET.SubElement(system, _q("ssd", "Connections"))
    for src, src_var, dst, dst_var in CONNECTIONS:
        if variables[src][src_var].causality != "output" or variables[dst][dst_var].causality != "input":
            raise SspError(f"{src}.{src_var} -> {dst}.{dst_var} is not output -> input")
        ET.SubElement(connections, _q("ssd", "Connection"), {
            "startElement": src, "startConnector": src_var, "endElement": dst, "endConnector": dst_var})
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                               {"startTime": "0.0", "stopTime": repr(STOP_TIME)})
    notes = ET.SubElement(experiment, _q("ssd", "Annotations"))
    note = ET.SubElement(notes, _q("ssc", "Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(note, _q("osp", "Algorithm"))
    ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(BASE_STEP)})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def write_closed_loop_ssp(fmu_dir: Path, target: Path | None = None, parameters: dict | None = None) -> Path:
    """Write ``<fmu_dir>/SupercavClosedLoop.ssp`` (or ``target``) from the FMUs in ``fmu_dir``.

    ``parameters`` (instance -> name -> value) replaces the default bindings :data:`PARAMETERS`.
    """
    fmu_dir = Path(fmu_dir)
    fmus = {model: fmu_dir / f"{model}.fmu" for _, model in COMPONENTS}
    missing = [str(p) for p in fmus.values() if not p.is_file()]
    if missing:
        raise SspError(f"FMUs not found: {', '.join(missing)}")
    target = Path(target) if target else fmu_dir / f"{SYSTEM_NAME}.ssp"
    ssd = system_structure(fmus, parameters)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as ssp:
        ssp.writestr("SystemStructure.ssd", ssd)
        for model, path in fmus.items():
            ssp.write(path, f"resources/{model}.fmu")
    return target

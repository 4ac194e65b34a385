"""The SSP declares every variable it binds as a connector of its FMI kind (issue 13).

``controller.z_ref`` is an input, ``plant.k_Rc`` a parameter: SSP tools resolve a
ParameterBinding against the component's connectors, so both must be declared (libcosim applies
bindings to parameters and inputs either way; tests/fmu/test_interop_cosim.py runs it).
"""
from __future__ import annotations

import zipfile
from xml.etree import ElementTree as ET

import pytest
from fmpy import read_model_description

pytestmark = pytest.mark.fmu

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def test_every_bound_variable_is_a_connector_of_its_causality(fmu_dir, tmp_path):
    from buildtools.ssp import write_closed_loop_ssp

    ssp = write_closed_loop_ssp(fmu_dir, tmp_path / "loop.ssp")
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    bound = {}
    for comp in root.iter(f"{SSD}Component"):
        name, model = comp.get("name"), comp.get("source").split("/")[-1]
        causality = {v.name: v.causality
                     for v in read_model_description(str(fmu_dir / model)).modelVariables}
        kinds = {c.get("name"): c.get("kind") for c in comp.iter(f"{SSD}Connector")}
        for param in comp.iter(f"{SSV}Parameter"):
            bound[f"{name}.{param.get('name')}"] = kinds.get(param.get("name"))
            assert kinds.get(param.get("name")) == causality[param.get("name")], (name, param.get("name"))
    assert bound == {"plant.k_Rc": "parameter", "controller.z_ref": "input"}

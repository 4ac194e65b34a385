"""Fixtures of the campaign unit tests: modelDescription-only FMUs and a base scenario.

The FMUs are zip files holding only a modelDescription.xml (enough for every check; nothing here
loads FMU code). Their interfaces mirror the tiny pythonfmu FMUs of tests/system/tiny_fmus.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

_VAR = '<ScalarVariable name="{n}" valueReference="{vr}" causality="{c}"{v}>{t}</ScalarVariable>'


def _md(model: str, variables: list[tuple[str, str, str, str | None]]) -> str:
    rows, outputs = [], []
    for i, (name, causality, type_, variability) in enumerate(variables):
        start = {"Real": "0", "Integer": "0", "String": ""}[type_]
        body = f'<{type_} start="{start}"/>' if causality in ("parameter", "input") \
            else f"<{type_}/>"
        v = f' variability="{variability}"' if variability else ""
        rows.append(_VAR.format(n=name, vr=i, c=causality, v=v, t=body))
        if causality == "output":
            outputs.append(f'<Unknown index="{i + 1}"/>')
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="{model}" guid="{{{model}}}"><CoSimulation modelIdentifier="{model}"/>'
            f'<DefaultExperiment stepSize="0.01"/><ModelVariables>{"".join(rows)}'
            f'</ModelVariables><ModelStructure><Outputs>{"".join(outputs)}</Outputs>'
            f'</ModelStructure></fmiModelDescription>')


PLANT = [("delta_f", "input", "Real", None), ("z", "output", "Real", "continuous"),
         ("contact", "output", "Integer", "discrete"), ("k", "parameter", "Real", "tunable"),
         ("z0", "parameter", "Real", "fixed"), ("fail_at", "parameter", "Real", "fixed"),
         ("label", "parameter", "String", "fixed")]
CONTROLLER = [("z", "input", "Real", None), ("z_ref", "input", "Real", None),
              ("delta_f", "output", "Real", "continuous"),
              ("status", "output", "Integer", "discrete"),
              ("solve_time", "output", "Real", "continuous"),
              ("kp", "parameter", "Real", "tunable"), ("mode", "parameter", "String", "fixed")]

BASE = """
name: base
system:
  instances:
    controller:
      fmu: fmus/Ctrl.fmu
      parameters: {kp: 10.0, mode: p}
    plant:
      fmu: fmus/Plant.fmu
      parameters: {k: 1.0, z0: 0.0}
  connections:
    - {from: plant.z, to: controller.z}
    - {from: controller.delta_f, to: plant.delta_f}
run:
  stop_time: 1.0
  step_size: 0.01
  output: results/elsewhere
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}}
    - {time: 0.5, set: {controller.z_ref: 2.0, controller.kp: 5.0}}
"""


@pytest.fixture()
def base(tmp_path: Path) -> Path:
    """``tmp/base.yaml`` with ``tmp/fmus/{Plant,Ctrl}.fmu``."""
    (tmp_path / "fmus").mkdir()
    for name, variables in (("Plant", PLANT), ("Ctrl", CONTROLLER)):
        with zipfile.ZipFile(tmp_path / "fmus" / f"{name}.fmu", "w") as zf:
            zf.writestr("modelDescription.xml", _md(name, variables))
    path = tmp_path / "base.yaml"
    path.write_text(BASE)
    return path


@pytest.fixture()
def write_campaign(tmp_path: Path, base: Path):
    """Write a campaign file (YAML text) next to the base scenario; returns its path."""
    def write(text: str, name: str = "camp.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path
    return write

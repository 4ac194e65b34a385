"""FMUs broken on purpose, to show that each conformance check catches what it claims.

Model-description mutants are copies of a built FMU with one edit to modelDescription.xml (or
one file dropped); runtime mutants are ``ConfTiny.py`` built by pythonfmu with ``FAULT`` set.
Nothing is downloaded; everything is written under the caller's temporary folder.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

from lxml import etree

HERE = Path(__file__).resolve().parent


def rewrite(src: Path, dst: Path, edit=None, drop: str | None = None) -> Path:
    """Copy the FMU ``src`` to ``dst``, applying ``edit(root)`` to its modelDescription and
    leaving out the member ``drop`` (a path in the zip, or a function of the root)."""
    with zipfile.ZipFile(src) as zin:
        root = etree.fromstring(zin.read("modelDescription.xml"))
        if edit:
            edit(root)
        skip = drop(root) if callable(drop) else drop
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                if item.filename == skip:
                    continue
                data = zin.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
                zout.writestr(item, data)
    return dst


def _first(root, causality: str):
    return next(sv for sv in root.find("ModelVariables") if sv.get("causality") == causality)


def wrong_guid(root) -> None:
    root.set("guid", "{0badc0de-0000-0000-0000-000000000000}")


def input_made_fixed(root) -> None:
    """An input with variability fixed: not an FMI 2.0 combination (2.2.7)."""
    _first(root, "input").set("variability", "fixed")


def dependencies_mismatched(root) -> None:
    """Two dependencies and one dependenciesKind on the first output (Feedthrough's defect)."""
    unknown = root.find("ModelStructure/Outputs/Unknown")
    unknown.set("dependencies", "1 2")
    unknown.set("dependenciesKind", "dependent")


def value_references_swapped(root) -> None:
    """The first two variables exchange their value references: no longer increasing."""
    a, b = list(root.find("ModelVariables"))[:2]
    va, vb = a.get("valueReference"), b.get("valueReference")
    a.set("valueReference", vb)
    b.set("valueReference", va)


def binary_of(root) -> str:
    return f"binaries/linux64/{root.find('CoSimulation').get('modelIdentifier')}.so"


FAULTS = ("none", "state_machine", "nan_output", "state_lossy", "state_bytes")


def build_tiny(fault: str, out: Path) -> Path:
    """Build ``ConfTiny.fmu`` with ``FAULT = fault`` into the folder ``out``."""
    if fault not in FAULTS:
        raise ValueError(f"unknown fault {fault!r}: one of {FAULTS}")
    out.mkdir(parents=True, exist_ok=True)
    script = out / "ConfTiny.py"
    source = (HERE / "ConfTiny.py").read_text()
    script.write_text(source.replace('FAULT = "none"', f'FAULT = "{fault}"', 1))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out),
                    "--handle-state", "--serialize-state"], check=True, capture_output=True, cwd=out)
    return out / "ConfTiny.fmu"

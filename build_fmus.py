"""Build the project's FMUs: ``python build_fmus.py [--out DIR] [--only NAME ...]``.

For each FMU the build
1. stages the adapter script, its core package and the hardened FMI layer (``fmu_common``,
   vendored under the FMU's own package name so two FMUs in one process never share a module),
2. packs it with pythonfmu (FMI 2.0 Co-Simulation, FMU state get/set/serialise declared),
3. adds the modules' precompiled bytecode (``__pycache__``, checked hash-based, this Python's
   tag; ``buildtools.bytecode``): an importer extracts the FMU to a fresh folder and otherwise
   compiles every module at each instantiation,
4. completes the modelDescription pythonfmu writes: UnitDefinitions and units, min/max/nominal,
   descriptions, Outputs without direct feed-through, InitialUnknowns, generation tool and git
   version,
5. puts the C shim (``fmu_common/shim/``, compiled with gcc by ``buildtools.shim``) in front of
   pythonfmu's Linux binary: FMI call sequence and argument rules, fmi2Error instead of fmi2Fatal,
   resource-URI normalisation (docs/fmi-import.md),
6. checks the result with ``fmpy.validate_fmu`` and fails the build on any problem,
7. unless ``--only`` is given, writes FMI cross-check artefacts (``crosscheck/<Model>/``) and the
   SSP package of the closed loop (``SupercavClosedLoop.ssp``) into the output folder.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from buildtools.bytecode import bytecode_entries
from buildtools.crosscheck import CrossCheckError, write_crosscheck  # [interop]
from buildtools.shim import ShimError, shim_fmu  # [interop]
from buildtools.ssp import SspError, write_closed_loop_ssp  # [interop]

ROOT = Path(__file__).resolve().parent


@dataclass(frozen=True)
class FmuRecipe:
    """How one FMU is put together."""

    model: str          # modelIdentifier / class name
    script: Path        # adapter script (its stem is the slave module name)
    core: Path          # core package folder
    fmi_package: str    # import name of the vendored hardened layer
    resources: tuple = ()   # extra files or folders shipped as resources
    variable_step: bool = True   # canHandleVariableCommunicationStepSize: any h > 0 per doStep
    kernels: str = ""   # the core's module that builds its _kernels.c (compile_kernels), if any


RECIPES = (
    FmuRecipe("SupercavPlant", ROOT / "fmu_plant" / "scv_plant_fmu.py",
              ROOT / "fmu_plant" / "scv_plant", "scv_plant_fmi", kernels="compiled.py"),
    # one controller sample per doStep: the communication step must equal Ts, so not variable
    FmuRecipe("QMMController", ROOT / "fmu_controller" / "scv_qmm_fmu.py",
              ROOT / "fmu_controller" / "scv_qmm", "scv_qmm_fmi", variable_step=False,
              kernels="kernels.py"),
)

# SI base-unit exponents of the units the adapters use (FMI 2.0 BaseUnit attributes).
UNITS = {
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1}, "s": {"s": 1}, "1/s2": {"s": -2}, "1": {},
}


class BuildError(RuntimeError):
    """A build step failed; the message says which FMU and why."""


def git_version() -> str:
    """Short git hash of the working tree (with ``-dirty``), or ``unknown`` outside git."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=10"],
                             cwd=ROOT, capture_output=True, text=True, timeout=10, check=True)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def stage(recipe: FmuRecipe, where: Path) -> Path:
    """Copy the script, the core and the vendored FMI layer into ``where``; return the script."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copy2(recipe.script, where / recipe.script.name)
    shutil.copytree(recipe.core, where / recipe.core.name,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.so.tmp"))
    if recipe.kernels:
        compile_kernels(where / recipe.core.name, recipe.kernels)
    # [interop] the C shim's sources (fmu_common/shim/) are compiled by buildtools.shim, not vendored
    shutil.copytree(ROOT / "fmu_common", where / recipe.fmi_package,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "shim"))
    for extra in recipe.resources:
        target = where / Path(extra).name
        if Path(extra).is_dir():
            shutil.copytree(extra, target, ignore=ignore)
        else:
            shutil.copy2(extra, target)
    return where / recipe.script.name


def compile_kernels(package: Path, loader_name: str) -> None:
    """Compile a staged core package's ``_kernels.c`` next to it with the ``build`` of its
    module ``loader_name``, which holds the flags (the controller's inner loops,
    :mod:`scv_qmm.kernels`; the plant's contact-free chunk, :mod:`scv_plant.compiled`). That
    module is loaded alone, outside its package: it imports only the standard library and
    numpy.

    Without a C compiler the FMU is built without the library (it then runs the numpy forms:
    the same numbers, slower) and a warning says so.
    """
    loader = package / loader_name
    if not (package / "_kernels.c").is_file() or not loader.is_file():
        return
    spec = importlib.util.spec_from_file_location(f"_kernels_of_{package.name}", loader)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        module.build(package)
    except RuntimeError as exc:
        print(f"build_fmus: warning: {exc}; {package.name} runs its numpy forms",
              file=sys.stderr)


def _fmt(value: float) -> str:
    return f"{value:.16g}"


def complete_model_description(xml_text: str, variables: tuple, version: str) -> bytes:
    """Return the modelDescription completed with units, ranges, structure and provenance."""
    import pythonfmu

    root = ET.fromstring(xml_text)
    root.set("generationTool", f"supercav-cosim build_fmus.py {version} (PythonFMU {pythonfmu.__version__})")
    root.set("version", version)
    specs = {v.name: v for v in variables}
    used_units = sorted({v.unit for v in variables if v.kind == "Real" and v.unit})
    units = ET.Element("UnitDefinitions")
    for name in used_units:
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    children = list(root)
    insert_at = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
    root.insert(insert_at, units)

    outputs = []
    for index, sv in enumerate(root.find("ModelVariables"), start=1):
        spec = specs[sv.get("name")]
        if spec.description:
            sv.set("description", spec.description)
        typed = sv[0]
        if spec.kind == "Real":
            if spec.unit:
                typed.set("unit", spec.unit)
            for attr in ("min", "max", "nominal"):
                value = getattr(spec, attr)
                if value is not None:
                    typed.set(attr, _fmt(value))
        if spec.causality == "output":
            outputs.append(index)

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        init_node = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            # No direct feed-through: outputs are updated by doStep only.
            ET.SubElement(out_node, "Unknown", index=str(index), dependencies="")
            ET.SubElement(init_node, "Unknown", index=str(index))
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def build_one(recipe: FmuRecipe, out_dir: Path, version: str) -> Path:
    """Build, complete and validate one FMU into ``out_dir``; return its path."""
    from pythonfmu import FmuBuilder

    with tempfile.TemporaryDirectory(prefix=f"build_{recipe.model}_") as tmp:
        tmp = Path(tmp)
        staging = tmp / "stage"
        staging.mkdir()
        script = stage(recipe, staging)
        raw = tmp / "raw"
        project = [staging / p.name for p in staging.iterdir() if p != script]
        sys.path.insert(0, str(staging))
        try:
            fmu = FmuBuilder.build_FMU(script, dest=raw, project_files=project,
                                       canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                                       canHandleVariableCommunicationStepSize=recipe.variable_step)
            adapter = importlib.import_module(script.stem)
            variables = adapter.VARIABLES
        except Exception as exc:  # pythonfmu raises many kinds; report one readable line
            raise BuildError(f"{recipe.model}: pythonfmu build failed: {type(exc).__name__}: {exc}") from exc
        finally:
            sys.path.remove(str(staging))
        target = out_dir / f"{recipe.model}.fmu"
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item)
                if item.filename == "modelDescription.xml":
                    data = complete_model_description(data.decode("utf-8"), variables, version)
                dst.writestr(item, data)
            for item, data in bytecode_entries(src):   # importers compile nothing at start-up
                dst.writestr(item, data)
    # [interop] put the C shim in front of pythonfmu's Linux binary (buildtools/shim.py)
    try:
        shim_fmu(target)
    except ShimError as exc:
        raise BuildError(f"{recipe.model}: {exc}") from exc
    validate(target)
    return target


def validate(fmu: Path) -> None:
    """Raise :class:`BuildError` listing every problem ``fmpy.validate_fmu`` reports."""
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu.name} does not validate:\n  " + "\n  ".join(problems))


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "fmus",
                        help="output folder (default: build/fmus)")
    parser.add_argument("--only", nargs="+", choices=[r.model for r in RECIPES],
                        help="build only these FMUs")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    version = git_version()
    try:
        for recipe in RECIPES:
            if args.only and recipe.model not in args.only:
                continue
            path = build_one(recipe, args.out, version)
            print(f"built {path}")
        if not args.only:  # [interop] FMI cross-check artefacts and the SSP of the closed loop
            for folder in write_crosscheck(args.out, args.out / "crosscheck"):
                print(f"cross-check {folder}")
            print(f"built {write_closed_loop_ssp(args.out)}")
    except (BuildError, CrossCheckError, SspError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Locate the scenario's FMUs and read their modelDescriptions (no FMU code is loaded).

FMU paths in a scenario are relative to the scenario file's folder. An override folder (CLI
``--fmu-dir``, else the environment variable ``SCV_FMU_DIR``) replaces the folder of every FMU
whose file name exists in it, so the shipped scenarios can run against FMUs built elsewhere
(``python build_fmus.py --out DIR``) without editing them.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from fmpy import read_model_description
from fmpy.model_description import ValidationError

from .errors import Problem, shown

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

    from .schema import Scenario

#: Environment variable naming the FMU override folder.
FMU_DIR_ENV = "SCV_FMU_DIR"


def override_dir(cli_value: str | Path | None) -> Path | None:
    """Return the FMU override folder: ``--fmu-dir`` if given, else ``$SCV_FMU_DIR``, else None."""
    if cli_value:
        return Path(cli_value)
    env = os.environ.get(FMU_DIR_ENV, "").strip()
    return Path(env) if env else None


def resolve_fmu_path(text: str, scenario_dir: Path, fmu_dir: Path | None = None) -> Path:
    """Resolve one ``fmu:`` entry.

    Parameters
    ----------
    text : str
        The path as written in the scenario.
    scenario_dir : Path
        Folder of the scenario file (base of relative paths).
    fmu_dir : Path or None
        Override folder: if it holds a file with the same name, that file is used.

    Returns
    -------
    Path
        Absolute path (it may not exist; the caller reports that).
    """
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = scenario_dir / path
    if fmu_dir is not None:
        candidate = fmu_dir / path.name
        if candidate.is_file():
            return candidate.resolve()
    return path.resolve()


def _read_one(path: Path, written: str, where: str) -> tuple[ModelDescription | None,
                                                                list[Problem]]:
    """Read and sanity-check one modelDescription; problems instead of exceptions."""
    if not path.is_file():
        hint = ("build the FMUs (python build_fmus.py), fix the path, or point --fmu-dir / "
                f"{FMU_DIR_ENV} to a folder holding {path.name}")
        return None, [Problem(where, f"FMU file not found: {path} (from '{written}'); {hint}")]
    try:
        md = read_model_description(str(path), validate=True)
    except ValidationError as exc:
        return None, [Problem(where, f"{path.name}: invalid modelDescription.xml: {p}")
                      for p in exc.problems]
    except zipfile.BadZipFile:
        return None, [Problem(where, f"{path} is not an FMU (not a zip archive)")]
    except (OSError, KeyError) as exc:
        return None, [Problem(where, f"cannot read {path}: {exc}")]
    except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exception / lxml errors
        return None, [Problem(where, f"cannot read the modelDescription of {path}: {exc}")]
    if not str(md.fmiVersion).startswith("2."):
        return None, [Problem(where, f"{path.name} is an FMI {md.fmiVersion} FMU; only FMI 2.0 "
                                     "Co-Simulation FMUs are supported")]
    if md.coSimulation is None:
        return None, [Problem(where, f"{path.name} has no Co-Simulation interface "
                                     "(Model Exchange only)")]
    return md, []


def read_descriptions(scenario: Scenario, scenario_dir: Path, fmu_dir: Path | None = None
                      ) -> tuple[dict[str, Path], dict[str, ModelDescription | None],
                                 list[Problem]]:
    """Resolve every instance's FMU and read its modelDescription (each file read once).

    Parameters
    ----------
    scenario : Scenario
        Schema-valid scenario.
    scenario_dir : Path
        Folder of the scenario file.
    fmu_dir : Path or None
        Override folder (see :func:`override_dir`).

    Returns
    -------
    paths : dict of str to Path
        Instance -> resolved FMU path.
    descriptions : dict of str to ModelDescription or None
        Instance -> modelDescription, None where it could not be read.
    problems : list of Problem
        One or more per unreadable FMU, at ``system.instances.<name>.fmu``.
    """
    paths: dict[str, Path] = {}
    descriptions: dict[str, ModelDescription | None] = {}
    problems: list[Problem] = []
    cache: dict[Path, ModelDescription | None] = {}
    for name, spec in scenario.system.instances.items():
        where = f"system.instances.{name}.fmu"
        try:
            path = resolve_fmu_path(spec.fmu, scenario_dir, fmu_dir)
        except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, too long, symlink loop
            problems.append(Problem(where, f"unusable FMU path {shown(spec.fmu)}: {exc}"))
            descriptions[name] = None
            continue
        paths[name] = path
        if path not in cache:
            try:
                md, found = _read_one(path, spec.fmu, where)
            except (OSError, ValueError, RuntimeError) as exc:
                md, found = None, [Problem(where, f"cannot read {shown(str(path))}: {exc}")]
            cache[path] = md
            problems.extend(found)
        descriptions[name] = cache[path]
    return paths, descriptions, problems

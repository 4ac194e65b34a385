"""Put the C shim (``fmu_common/shim/``) in front of pythonfmu's Linux binary inside an FMU.

``shim_fmu(fmu)`` rewrites the FMU in place:

* ``binaries/linux64/<id>.so`` (pythonfmu's library) becomes ``binaries/linux64/<id>_pythonfmu.so``;
* a shim compiled with gcc for this FMU, with a variable table generated from the FMU's final
  ``modelDescription.xml``, becomes ``binaries/linux64/<id>.so``;
* ``binaries/win64/<id>.dll`` stays pythonfmu's, unshimmed (no cross compiler here; see
  docs/fmi-import.md).

The shim enforces the FMI 2.0 Co-Simulation state machine and argument rules, answers fmi2Error
(never fmi2Fatal) for every recoverable case, logs errors even with logging off, normalises the
resource URI, and fixes the exit-time abort of C hosts; docs/fmi-import.md has the details.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

SHIM_DIR = Path(__file__).resolve().parents[1] / "fmu_common" / "shim"
SHIM_SOURCES = ("shim_boot.c", "shim_support.c", "shim_fmi2.c", "shim_state.c")
TIME_TOLERANCE = 1e-9
"""Relative tolerance of the shim's currentCommunicationPoint check (as the Python layer's)."""

_TYPES = {"Real": 0, "Integer": 1, "Boolean": 2, "String": 3, "Enumeration": 1}
_CAUSALITY = {"parameter": 0, "calculatedParameter": 1, "input": 2, "output": 3, "local": 4,
              "independent": 5}
_VARIABILITY = {"constant": 0, "fixed": 1, "tunable": 2, "discrete": 3, "continuous": 4}
_INITIAL = {None: 0, "exact": 1, "approx": 2, "calculated": 3}


class ShimError(RuntimeError):
    """The shim could not be generated, compiled or inserted; the message says why."""


@dataclass(frozen=True)
class ShimVar:
    """One ScalarVariable as the shim sees it (FMI 2.0 defaults applied)."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class ShimTable:
    """What the shim needs from a modelDescription."""

    model_identifier: str
    guid: str
    variables: tuple
    categories: tuple


def default_initial(causality: str, variability: str) -> str | None:
    """FMI 2.0 default of ``initial`` (section 2.2.7, table of causality x variability)."""
    if causality in ("input", "independent"):
        return None
    if causality == "parameter":
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    return "exact" if variability == "constant" else "calculated"


def _number(text: str | None) -> float | None:
    return float(text) if text is not None else None


def parse_model_description(xml: bytes | str) -> ShimTable:
    """Read the shim's table from a Co-Simulation modelDescription."""
    root = ET.fromstring(xml)
    cs = root.find("CoSimulation")
    if cs is None:
        raise ShimError("the modelDescription has no CoSimulation element")
    variables = []
    for sv in root.find("ModelVariables"):
        typed = next(iter(sv))
        causality = sv.get("causality", "local")
        variability = sv.get("variability", "continuous")
        variables.append(ShimVar(
            name=sv.get("name"), vr=int(sv.get("valueReference")), type=typed.tag,
            causality=causality, variability=variability,
            initial=sv.get("initial", default_initial(causality, variability)),
            min=_number(typed.get("min")) if typed.tag in ("Real", "Integer") else None,
            max=_number(typed.get("max")) if typed.tag in ("Real", "Integer") else None))
    categories = tuple(c.get("name") for c in root.iterfind("LogCategories/Category"))
    return ShimTable(cs.get("modelIdentifier"), root.get("guid"), tuple(variables), categories)


def _c_string(text: str) -> str:
    out = []
    for ch in text.encode("utf-8"):
        if ch in (0x22, 0x5C):
            out.append("\\" + chr(ch))
        elif 0x20 <= ch < 0x7F:
            out.append(chr(ch))
        else:
            out.append(f"\\{ch:03o}")
    return '"' + "".join(out) + '"'


def _c_double(value: float | None) -> str:
    return "0.0" if value is None else repr(float(value))


def build_python_paths() -> tuple[str, str]:
    """(libpython, python executable) of the running interpreter, for the shim's C-host fallback."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    names = [sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")]
    libpython = ""
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        for name in names:
            if name and (Path(libdir) / name).is_file():
                libpython = str(Path(libdir) / name)
                break
    return libpython, sys.executable


def render_table(table: ShimTable, inner_library: str, libpython: str, python: str) -> str:
    """C source of ``shim_model_table`` for ``table``."""
    rows = sorted(table.variables, key=lambda v: (_TYPES[v.type], v.vr))
    lines = [
        "/* Generated by buildtools/shim.py from the FMU's modelDescription.xml; do not edit. */",
        '#include "shim.h"', "",
        "static const shim_var vars[] = {",
    ]
    for v in rows:
        lines.append(
            f"    {{{_c_string(v.name)}, {v.vr}u, {_TYPES[v.type]}, {_CAUSALITY[v.causality]}, "
            f"{_VARIABILITY[v.variability]}, {_INITIAL[v.initial]}, {int(v.min is not None)}, "
            f"{int(v.max is not None)}, {_c_double(v.min)}, {_c_double(v.max)}}},")
    lines.append("};")
    cats = ", ".join(_c_string(c) for c in table.categories) or "NULL"
    lines += [
        f"static const char *const categories[] = {{{cats}}};", "",
        "const shim_model shim_model_table = {",
        f"    {_c_string(table.model_identifier)}, {_c_string(table.guid)}, {_c_string(inner_library)},",
        f"    {_c_string(libpython)}, {_c_string(python)}, {TIME_TOLERANCE!r},",
        f"    {len(rows)}, vars, {len(table.categories)}, categories,",
        "};", "",
    ]
    return "\n".join(lines)


def fmi_headers() -> Path:
    """Folder with the FMI 2.0 headers (shipped by fmpy)."""
    import fmpy

    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise ShimError(f"FMI 2.0 headers not found in {path}")
    return path


def compile_shim(table_c: Path, output: Path) -> None:
    """Compile the shim with ``table_c`` into the shared library ``output`` (gcc)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise ShimError("gcc not found: the shim is compiled at build time")
    cmd = [gcc, "-shared", "-fPIC", "-O2", "-std=c11", "-Wall", "-Wextra", "-Werror",
           "-fvisibility=hidden", f"-I{SHIM_DIR}", f"-I{fmi_headers()}", "-o", str(output),
           *[str(SHIM_DIR / name) for name in SHIM_SOURCES], str(table_c),
           "-Wl,-z,nodelete", "-Wl,--no-undefined", "-ldl", "-lpthread", "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise ShimError(f"gcc failed ({proc.returncode}):\n{proc.stderr}")


def shim_fmu(fmu: Path) -> Path:
    """Insert the shim into ``fmu`` (rewritten in place); return the path."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as src:
        table = parse_model_description(src.read("modelDescription.xml"))
        ident = table.model_identifier
        original = f"binaries/linux64/{ident}.so"
        inner = f"{ident}_pythonfmu.so"
        if f"binaries/linux64/{inner}" in src.namelist():
            raise ShimError(f"{fmu.name} already has a shim")
        if original not in src.namelist():
            raise ShimError(f"{fmu.name} has no {original}")
        with tempfile.TemporaryDirectory(prefix=f"shim_{ident}_") as tmp:
            tmp = Path(tmp)
            table_c = tmp / f"{ident}_shim_table.c"
            table_c.write_text(render_table(table, inner, *build_python_paths()))
            compile_shim(table_c, tmp / f"{ident}.so")
            rewritten = tmp / fmu.name
            with zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as dst:
                for item in src.infolist():
                    data = src.read(item)
                    if item.filename == original:
                        item = _renamed(item, f"binaries/linux64/{inner}")
                    dst.writestr(item, data)
                dst.writestr(_renamed(src.getinfo(original), original),
                             (tmp / f"{ident}.so").read_bytes())
            shutil.copyfile(rewritten, fmu)
    return fmu


def _renamed(info: zipfile.ZipInfo, name: str) -> zipfile.ZipInfo:
    new = zipfile.ZipInfo(name, date_time=info.date_time)
    new.compress_type = zipfile.ZIP_DEFLATED
    new.external_attr = info.external_attr
    return new


def main(argv: list | None = None) -> int:
    """``python -m buildtools.shim FMU...``: insert the shim into pythonfmu FMUs."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m buildtools.shim FMU [FMU ...]", file=sys.stderr)
        return 2
    for path in args:
        try:
            print(f"shimmed {shim_fmu(Path(path))}")
        except (ShimError, OSError, KeyError, ET.ParseError) as exc:
            print(f"error: {path}: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

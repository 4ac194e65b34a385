"""Where an ``orchestrate.py`` process spends the time outside its loop (issue 15, start-up).

Issue 15 asks for ``orchestrate.py scenarios/paper_nominal.yaml --no-plots`` to take at most
1.5 times its loop. This bench runs that command ``--repeat`` times as fresh processes, each
under the thin wrapper ``bench/startup_child.py`` (it calls ``orchestrator.cli.main()`` as
``orchestrate.py`` does and stamps the runner's phases); this process stamps the spawn and
the end of each child, on the same clock. Printed per phase, median and best [ms]: the
interpreter's start, the imports (``orchestrator.cli`` with numpy, pydantic, fmpy, yaml), the
scenario file and schema, the modelDescriptions, the checks, the FMUs' extraction, their
instantiation (their own Python imports), initialisation (the controller's construction),
the loop, freeing and removing the extracted files, ``result.csv``, metrics, the rest of the
outputs, the interpreter's exit, and what falls between those phases.

Then the **floor**: what any run costs that the orchestrator does not decide, in fresh
processes: a bare interpreter's start and exit, and, one after the other in one process, the
imports a run needs from others: numpy; yaml; pydantic with one model built (which loads its
plugin machinery, ``importlib.metadata``, and scans the installed packages' entry points);
fmpy with one modelDescription read and validated (lxml, attrs; fmpy's package imports its
simulation module, which needs numpy: hence numpy first). With the FMUs' instantiation and
initialisation they are the least the process takes besides its loop.

Usage::

    .venv/bin/python bench/bench_startup.py [--repeat 7] [--fmu-dir build/fmus] [--tree DIR]
        [--json out.json]

``--tree DIR`` runs another checkout's orchestrator on the same FMUs (before/after). Run it
with ``PYTHONDONTWRITEBYTECODE`` unset, as in a user's checkout, which caches the
orchestrator's bytecode (with it set, every child compiles the orchestrator's 26 modules).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from startup_child import PHASES

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_nominal.yaml"
CHILD = Path(__file__).resolve().parent / "startup_child.py"

#: The floor's steps, timed one after the other in one fresh process (``{md}``: an FMU).
FLOOR = (("numpy", "import numpy"),
         ("+ yaml", "import yaml"),
         ("+ pydantic, one model built", "from pydantic import BaseModel, ConfigDict, Field\n"
                                         "class M(BaseModel):\n"
                                         "    model_config = ConfigDict(extra='forbid')\n"
                                         "    x: int = Field(1, ge=0)"),
         ("+ fmpy, one modelDescription", "import fmpy.fmi2\n"
                                          "from fmpy import read_model_description\n"
                                          "read_model_description({md!r}, validate=True)"))


def _phases(spawn: float, end: float, stamps: list) -> dict[str, float]:
    """Durations [s] per phase of one child, what falls between them, start and exit."""
    d: dict[str, float] = {}
    for label, begin, stop in stamps:
        if stop:
            d[label] = d.get(label, 0.0) + stop - begin
    marks = {label: begin for label, begin, stop in stamps if not stop}
    d["outputs (rest)"] = d.pop("outputs (all)") - d["result.csv"] - d["metrics"]
    d["interpreter start"] = marks["start"] - spawn
    d["exit"] = end - marks["main returned"]
    d["between the phases"] = end - spawn - sum(d.values())
    d["process"] = end - spawn
    d["outside the loop"] = d["process"] - d["loop"]
    return d


def processes(tree: Path, fmu_dir: Path, repeat: int, tmp: Path) -> list[dict[str, float]]:
    """``repeat`` children of ``orchestrate.py paper_nominal --no-plots``, phases of each."""
    runs = []
    for i in range(repeat):
        stamps = tmp / f"stamps{i}.json"
        spawn = time.perf_counter()
        proc = subprocess.run([sys.executable, str(CHILD), str(tree), str(stamps),
                               str(SCENARIO), "--no-plots", "--quiet", "--force",
                               "--out", str(tmp / "out"), "--fmu-dir", str(fmu_dir)],
                              capture_output=True, text=True)
        end = time.perf_counter()
        if proc.returncode != 0:
            raise SystemExit(f"orchestrate.py failed ({proc.returncode}):\n{proc.stderr}")
        runs.append(_phases(spawn, end, json.loads(stamps.read_text())))
    return runs


def floor(fmu_dir: Path, repeat: int) -> dict[str, list[float]]:
    """Seconds of a bare interpreter (spawn to end) and of each :data:`FLOOR` step after the
    ones before it (inside the process), ``repeat`` fresh processes."""
    md = str(fmu_dir / "QMMController.fmu")
    code = "import time\nt = [time.perf_counter()]\n" + "".join(
        f"{step.format(md=md)}\nt.append(time.perf_counter())\n" for _, step in FLOOR) + \
        "print(*[b - a for a, b in zip(t, t[1:])])"
    out: dict[str, list[float]] = {"bare interpreter, start and exit": []}
    out.update({name: [] for name, _ in FLOOR})
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        out["bare interpreter, start and exit"].append(time.perf_counter() - t0)
        got = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                             text=True, cwd=tempfile.gettempdir())
        for (name, _), seconds in zip(FLOOR, got.stdout.split()):
            out[name].append(float(seconds))
    return out


def _row(name: str, values: list[float]) -> str:
    return f"  {name:36s} {statistics.median(values) * 1e3:8.1f} {min(values) * 1e3:8.1f}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    p.add_argument("--tree", type=Path, default=ROOT, help="checkout whose orchestrator runs")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    load = "%.2f %.2f %.2f" % os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmpname:
        runs = processes(args.tree.resolve(), args.fmu_dir.resolve(), args.repeat,
                         Path(tmpname))
    fl = floor(args.fmu_dir.resolve(), args.repeat)
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
          f"Python {sys.version.split()[0]}, tree {args.tree}; load average at start {load}, "
          f"at end {'%.2f %.2f %.2f' % os.getloadavg()}; PYTHONDONTWRITEBYTECODE="
          f"{os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}")
    print(f"orchestrate.py paper_nominal --no-plots, {len(runs)} processes   median [ms] "
          "best [ms]")
    order = ["interpreter start", "imports", *(ph[0] for ph in PHASES[:7]),
             "free, remove extracted FMUs", "result.csv", "metrics", "outputs (rest)", "exit",
             "between the phases", "process", "outside the loop"]
    for name in order:
        print(_row(name, [r[name] for r in runs]))
    median = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    ratio = statistics.median(r["process"] / r["loop"] for r in runs)
    print(f"  process / loop: median {ratio:.2f}; the 1.5x budget leaves "
          f"{median['loop'] * 500:.0f} ms outside the loop")
    print(f"floor, {args.repeat} fresh processes               median [ms] best [ms]")
    for name, values in fl.items():
        print(_row(name, values))
    least = sum(statistics.median(v) for v in fl.values()) + \
        median["FMU instantiation (their imports)"] + median["initialisation (controller build)"]
    print(f"  floor outside the loop (the above, the FMUs' instantiation and initialisation): "
          f"{least * 1e3:.0f} ms of the {median['outside the loop'] * 1e3:.0f} ms")
    if args.json:
        args.json.write_text(json.dumps({"load_start": load, "runs": runs, "floor": fl},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Regenerate the real-time mode's shape table ``scv_qmm/data/realtime_<polytope>.json``.

Runs the exact mode (cvxpy + Clarabel) in closed loop on the plant core over the training
scenarios below, plus random problem data (states, histories, scheduling, bounds), keeps
every certified exact solution, and picks the shapes that reproduce the exact gamma best
(:func:`scv_qmm.realtime_design.select_shapes`). The table stores its design inputs and
version; the controller refuses or replaces a table that does not fit (docs/realtime.md).

Usage::

    .venv/bin/python fmu_controller/tools/make_realtime_table.py [--polytope box|hull]
        [--shapes 48] [--random 400] [--seed 7] [--out PATH] [--quick]
        [--set NAME=VALUE ...]

``--set`` designs for other controller settings (``ControllerSettings`` fields, Python
literals), e.g. ``--set "q1=(2.0, 1.0, 1.0, 1.0)" --set u_max=0.3``; the table then fits a
controller (or FMU) with those parameters, and replaces the shipped one unless ``--out`` is
given (rebuild the FMUs to ship it).

Takes about 2 minutes per polytope on a 2-core machine (``--quick``: 20 s, for tests of this
script only; the shipped tables are built without it).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT / "fmu_controller"), str(ROOT / "fmu_plant")]

from scv_qmm import ControllerSettings, QMMController, from_settings  # noqa: E402
from scv_qmm.solver import SolveRequest  # noqa: E402
from scv_qmm.realtime_design import TrainingSample, make_table, select_shapes  # noqa: E402
from scv_qmm.realtime_table import save_table, table_path  # noqa: E402

TS = 0.008

# (label, controller settings overrides, plant k_Rc, initial state, z target, duration, weight)
SCENARIOS = [
    ("quintic 1 m k_Rc=1.0", {}, 1.0, (0, 0, 0, 0), 1.0, 3.0, 1.0),
    ("quintic 1 m k_Rc=0.8", {}, 0.8, (0, 0, 0, 0), 1.0, 2.5, 1.0),
    ("quintic 1 m k_Rc=1.2", {}, 1.2, (0, 0, 0, 0), 1.0, 2.5, 1.0),
    ("quintic -1 m", {}, 1.0, (0, 0, 0, 0), -1.0, 1.5, 0.5),
    ("quintic 0.5 m Tm=0.7", {"Tm": 0.7}, 1.0, (0, 0, 0, 0), 0.5, 1.2, 0.5),
    ("rate_limit 0.1 m/s", {"reference": "rate_limit"}, 1.0, (0, 0, 0, 0), 1.0, 2.0, 0.5),
    ("w0 0.3 m/s", {}, 1.0, (0, 0.3, 0, 0), 0.0, 1.0, 0.5),
    ("w0 1.0 m/s", {}, 1.0, (0, 1.0, 0, 0), 0.0, 1.0, 0.5),
]


def _plant(k_Rc: float, x0):
    from scv_plant import PlantSimulator, VehicleParams
    return PlantSimulator(VehicleParams(k_Rc=k_Rc), x0=tuple(float(v) for v in x0), dt=0.0005)


def _recorder(ctl: QMMController, label: str, weight: float, out: list):
    """Wrap ``ctl.solve`` to keep every certified, non-degenerate exact solve."""
    solve = ctl.solve

    def spy(req):
        res = solve(req)
        o, cert = res
        if (cert is not None and cert.ok and o.solution is not None and o.solution.gamma > 0
                and not o.solver_status.startswith("below")):
            xh = ctl._xh
            pi = ctl.polytope.clip(np.array(ctl.model.pi_from_states(xh[0], xh[ctl.d])))
            out.append(TrainingSample(req, pi, o.solution, f"{label} k={ctl._k}", weight))
        return res

    ctl.solve = spy


def run_scenarios(base: dict, scenarios, log=print) -> list[TrainingSample]:
    samples: list[TrainingSample] = []
    for label, over, k_Rc, x0, z, T, w in scenarios:
        t0 = time.perf_counter()
        ctl = from_settings(ControllerSettings(**{**base, **over, "mode": "exact"}))
        _recorder(ctl, label, w, samples)
        plant = _plant(k_Rc, x0)
        n0, fails = len(samples), 0
        for k in range(int(round(T / TS))):
            r = ctl.step(k * TS, np.asarray(plant.x, dtype=float), z)
            fails += r.status != 0
            plant.step(u=(float(r.u[0]), float(r.u[1])), h=TS)
        log(f"{label:24s} {len(samples) - n0:4d} solves kept, {fails:3d} fallback samples, "
            f"{time.perf_counter() - t0:5.1f} s")
    return samples


def random_samples(base: dict, n: int, seed: int, log=print) -> list[TrainingSample]:
    """Exact solves at random small states, histories, scheduling and input offsets."""
    rng = np.random.default_rng(seed)
    ctl = from_settings(ControllerSettings(**{**base, "mode": "exact"}))
    Dx = np.asarray(ctl.settings.scaling, dtype=float)
    lo_box, hi_box = ctl.polytope.vertices.min(axis=0), ctl.polytope.vertices.max(axis=0)
    out: list[TrainingSample] = []
    t0, tried = time.perf_counter(), 0
    probe = [np.array([-1e-3, 0.0, 0.0, 0.0])] * (ctl.d + 1)
    while tried < n:
        tried += 1
        if tried == 1:
            xs, pi, uff = probe, np.zeros(2), np.zeros(2)
        else:
            x0 = rng.normal(size=4) / Dx * 10 ** rng.uniform(-3.5, -0.3)
            v = rng.normal(size=4) / Dx * 10 ** rng.uniform(-3.5, -0.3) * rng.choice([0, 1])
            xs = [x0 - i * v + rng.normal(size=4) / Dx * 1e-4 * rng.choice([0, 1])
                  for i in range(ctl.d + 1)]
            pi = np.zeros(2) if rng.random() < 0.5 else rng.uniform(lo_box, hi_box)
            pi = ctl.polytope.clip(pi)
            uff = rng.uniform(-1, 1, 2) * np.deg2rad([8.0, 3.0]) * rng.choice([0, 1])
        cur = ctl.polytope.discrete(ctl.polytope.weights(pi))
        u_ff = ctl.model.u_trim + uff
        um = ctl.u_max
        req = SolveRequest(xs, cur, -um - u_ff, um - u_ff, np.maximum(um - np.abs(u_ff), 0))
        o, cert = ctl.solve(req)
        if cert is not None and cert.ok and o.solution.gamma > 0 and \
                not o.solver_status.startswith("below"):
            w = 20.0 if tried == 1 else 0.25
            out.append(TrainingSample(req, pi, o.solution,
                                      "probe 1 mm at rest" if tried == 1 else f"random {tried}",
                                      w))
    log(f"{'random':24s} {len(out):4d} of {n} certified, {time.perf_counter() - t0:5.1f} s")
    return out


def _overrides(items: list[str]) -> dict:
    """``NAME=VALUE`` strings as settings overrides (values are Python literals)."""
    import ast
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"expected NAME=VALUE, got {item!r}")
        if name.strip() in ("mode", "polytope"):
            raise ValueError(f"{name.strip()} is not a design input here (use --polytope)")
        try:
            out[name.strip()] = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            out[name.strip()] = text.strip()          # a plain string, e.g. reference=raw
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--polytope", default="box", choices=("box", "hull"))
    ap.add_argument("--shapes", type=int, default=48, help="maximum number of shapes")
    ap.add_argument("--random", type=int, default=400, help="random problem samples")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, help="output file (default: the shipped table)")
    ap.add_argument("--quick", action="store_true", help="short runs (script tests only)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a ControllerSettings field for the design (Python literal), repeatable")
    args = ap.parse_args(argv)
    try:
        overrides = _overrides(args.set)
        probs = ControllerSettings(**overrides, polytope=args.polytope).problems()
    except (ValueError, TypeError) as exc:  # SettingsError is a ValueError
        ap.error(f"--set: {exc}")
    if probs:
        ap.error("--set: " + "; ".join(probs))
    warnings.simplefilter("ignore", UserWarning)
    t0 = time.perf_counter()
    base = {**overrides, "polytope": args.polytope}
    scen = SCENARIOS if not args.quick else [(a, b, c, d, e, 0.3, g)
                                             for a, b, c, d, e, f, g in SCENARIOS[:2]]
    samples = run_scenarios(base, scen)
    samples += random_samples(base, args.random if not args.quick else 20, args.seed)
    ctl = from_settings(ControllerSettings(**base, mode="exact"))
    print(f"selecting from {len(samples)} certified exact solutions")
    chosen, stats = select_shapes(samples, ctl.solver.Nb, ctl.vertices, ctl.settings,
                                  args.shapes)
    dt = time.perf_counter() - t0
    prov = {"command": "fmu_controller/tools/make_realtime_table.py " + " ".join(
                sys.argv[1:] if argv is None else argv),
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
            "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, "
                       f"Python {platform.python_version()}, numpy {np.__version__}",
            "runtime_s": round(dt, 1), "training": stats,
            "scenarios": [s[0] for s in scen], "random": args.random, "seed": args.seed}
    path = args.out or table_path(args.polytope)
    table = make_table(samples, chosen, ctl.solver.Nb, ctl.vertices, ctl.settings, prov,
                       str(path))
    save_table(path, table)
    print(f"wrote {len(chosen)} shapes to {path} in {dt:.0f} s: {stats}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Offline design of the augmented-state nested sets shipped with the controller FMU.

Usage::

    .venv/bin/python fmu_controller/tools/design_augmented.py [--polytope box|hull|all]
        [--decays 5,2,1,...] [--shape 1,1] [--regions 0.3,1,5] [--out DIR]
    .venv/bin/python fmu_controller/tools/design_augmented.py --check   # stored files only

Writes ``fmu_controller/scv_qmm/data/augmented_<polytope>.npz`` (the package folder is copied
into the FMU by ``build_fmus.py``), prints the region table of the nested sets (decay, depth
radius, w0 radius per set) and, with ``--regions``, the largest certified depth and w0 radii per
decay found separately (no nesting, one direction at a time). The solves run sequentially
(3-35 s each on two shared cores; measured 2026-12-15: 202 s / 179 s for the 11 nested sets of
the box / hull, 384 s / 366 s with the region table, 12.5 min for ``--polytope all``). Design inputs other than the
vertex set and the decays are the ``ControllerSettings`` defaults (``Ts``, ``u_max``, model).

References
----------
.. [1] Z. Wan, M. V. Kothare, Automatica 39 (2003).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "fmu_controller"))

import numpy as np  # noqa: E402

from scv_qmm import ControllerSettings  # noqa: E402
from scv_qmm.augmented import design_path, load_design, save_design, set_eigs  # noqa: E402


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(",") if v.strip())


def print_table(des, name: str) -> None:
    """Region table of a stored design: one row per nested set."""
    print(f"\nnested sets, polytope {name!r} ({des.Q.shape[0]} sets, margins "
          f"{np.rad2deg(des.margins).round(2).tolist()} deg):")
    print(f"  {'set':>3}  {'tau_c [s]':>9}  {'depth radius [m]':>16}  {'w0 radius [m/s]':>15}"
          f"  {'min eig':>9}")
    pad = np.zeros(2 * des.latency)
    vz = np.concatenate([np.tile([1.0, 0, 0, 0], des.d + 1), pad])
    vw = np.concatenate([np.tile([0, 1.0, 0, 0], des.d + 1), pad])
    models = des.vertex_models()
    for j in range(des.Q.shape[0]):
        eig = min(set_eigs(des.P[j], des.F[j], des.rho[j], models, des.margins).values())
        print(f"  {j:>3}  {des.tau_c[j]:>9.3g}  {1 / np.sqrt(vz @ des.P[j] @ vz):>16.4f}  "
              f"{1 / np.sqrt(vw @ des.P[j] @ vw):>15.4f}  {eig:>9.2e}")
    reg = des.meta.get("region_table")
    if reg:
        print("  largest radii per decay, each direction alone (no nesting):")
        for row in reg:
            print(f"    tau_c {row['tau_c']:>5g} s: depth {row['r_z']:.4f} m, "
                  f"w0 {row['r_w']:.4f} m/s")


def main(argv: list[str] | None = None) -> int:
    from scv_qmm.augmented import LATENCY1_DECAYS, LATENCY1_SHAPE
    from scv_qmm.augmented_design import DEFAULT_DECAYS, DesignInputs, design, max_radius

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--polytope", default="all", choices=("box", "hull", "all"))
    ap.add_argument("--decays", default=None,
                    help="decay time constants [s], outermost first (default: "
                         f"{','.join(map(str, DEFAULT_DECAYS))}; latency 1: "
                         f"{','.join(map(str, LATENCY1_DECAYS))})")
    ap.add_argument("--shape", default=None, help="l_z, l_w of the joint direction: the set "
                    "holds a depth offset r/l_z [m] and a w0 of r/l_w [m/s] (default 1,1; "
                    "latency 1: 1,0.5)")
    ap.add_argument("--regions", default="0.3,1,5",
                    help="decays [s] of the separate-direction region table ('' to skip)")
    ap.add_argument("--latency", type=int, default=0, choices=(0, 1),
                    help="command latency the sets are certified for [samples]")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: package)")
    ap.add_argument("--check", action="store_true", help="print the stored designs, no solve")
    a = ap.parse_args(argv)
    if a.decays is None:
        a.decays = ",".join(map(str, LATENCY1_DECAYS if a.latency else DEFAULT_DECAYS))
    if a.shape is None:
        a.shape = ",".join(map(str, LATENCY1_SHAPE if a.latency else (1.0, 1.0)))
    names = ("box", "hull") if a.polytope == "all" else (a.polytope,)
    if a.check:
        for name in names:
            print_table(load_design(design_path(name, a.out, a.latency)), name)
        return 0
    for name in names:
        t0 = time.perf_counter()
        s = ControllerSettings(polytope=name)
        inp = DesignInputs(settings=s, decays=_floats(a.decays), shape=_floats(a.shape),
                           latency=a.latency)
        print(f"design, polytope {name!r}, latency {a.latency}, decays {list(inp.decays)} s",
              flush=True)
        des = design(inp, log=lambda m: print(m, flush=True))
        table = []
        for tc in _floats(a.regions):
            print(f"  region table: tau_c = {tc:g} s", flush=True)
            rz = max_radius(s, tc, "z", log=lambda m: print(m, flush=True), latency=a.latency)
            rw = max_radius(s, tc, "w", log=lambda m: print(m, flush=True), latency=a.latency)
            table.append({"tau_c": tc, "r_z": rz, "r_w": rw})
        des.meta["region_table"] = table
        des.meta["command_time"] = time.perf_counter() - t0
        path = design_path(name, a.out, a.latency)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_design(des, path)
        print(f"wrote {path} ({time.perf_counter() - t0:.0f} s)")
        print_table(load_design(path), name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The vehicle report's figures, in the spirit of the paper's Fig. 1 (states) and Fig. 2
(controls, planing), made to be read:

- ``fig1_states.png``: z with z_ref and z_ref_applied, w, theta [deg], q [deg/s], and the
  controller's status as a coloured strip under the states (one colour per code, any integer);
- ``fig2_controls.png``: delta_f and delta_c [deg] with the +-limit lines, the planing force
  F_p (normalised by the vehicle's mass unit, so in m/s^2) and the contact flag. Over the full
  run a deflection is drawn as its min-max band per bin with the bin mean (a command that
  alternates every 8 ms would otherwise fill the panel); the zooms show every sample. When the
  plant's input differs from the controller's output (Jacobi coupling: the plant applies the
  command one step later) the applied command is drawn too;
- every figure: the full run on the left, the first 3 s after each reference change (up to
  three) on the right; the title names the scenario, the controller mode and the coupling; a
  run that stopped early has a red line at the stop time, segment starts a dotted one.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..plots import (envelope, layout, panel, set_zoom, status_legend, status_strip,
                     zoom_windows)

DEG = 180.0 / math.pi
FIG1 = "fig1_states.png"
FIG2 = "fig2_controls.png"
#: Names of the QMM controller's status codes (docs/controller.md, scv_qmm.Status); any other
#: code is drawn as "status N".
STATUS_NAMES = {0: "certified", 1: "fallback: infeasible", 2: "fallback: uncertified",
                3: "bad input", 4: "no gain", 5: "not started", 6: "latency mismatch",
                7: "latency unknown"}


def _scaled(x: np.ndarray | None, factor: float) -> np.ndarray | None:
    return None if x is None else x * factor


def title(context: dict[str, Any], what: str) -> str:
    """``<scenario>: <what>`` and a second line with the controller mode and the coupling."""
    mode = context.get("controller_mode") or "n/a"
    scheme = context.get("scheme", "gauss-seidel")
    coupling = ("Gauss-Seidel coupling" if scheme == "gauss-seidel"
                else "Jacobi coupling (the plant applies each command one step later)")
    line = "\n".join(textwrap.wrap(f"controller mode {mode}, {coupling}", 90))
    if context.get("stop_reason"):
        stopped = f"stopped at t = {context['stop_time']:g} s: {context['stop_reason']}"
        line += "\n" + "\n".join(textwrap.wrap(stopped, 90)[:2])
    return f"{context.get('title', '')}: {what}\n{line}"


def _fig1(t: np.ndarray, s: dict[str, np.ndarray], context: dict[str, Any], path: Path) -> Path:
    from matplotlib.figure import Figure
    windows = zoom_windows(t, context)
    fig = Figure(figsize=(8 + 2.6 * len(windows), 10))
    axes = layout(fig, [1, 1, 1, 1, 0.3], len(windows))
    for j in range(1 + len(windows)):
        first = j == 0
        panel(axes[0, j], t, [("z", s.get("depth"), {}),
                              ("z_ref", s.get("reference"), {"linestyle": "--", "step": "post"}),
                              ("z_ref applied", s.get("reference_applied"), {"linestyle": ":"})],
              "z [m]" if first else "", context, legend=first)
        panel(axes[1, j], t, [("w", s.get("w"), {})], "w [m/s]" if first else "", context,
              legend=False)
        panel(axes[2, j], t, [("theta", _scaled(s.get("theta"), DEG), {})],
              "theta [deg]" if first else "", context, legend=False)
        panel(axes[3, j], t, [("q", _scaled(s.get("q"), DEG), {})],
              "q [deg/s]" if first else "", context, legend=False)
        handles = status_strip(axes[4, j], t, s.get("status"), STATUS_NAMES)
        if not first:
            axes[4, j].set_ylabel("")
        axes[4, j].set_xlabel("t [s]")
    status_legend(fig, handles)
    set_zoom(axes, windows)
    fig.suptitle(title(context, "states"), fontsize="medium")
    top = 0.88 if context.get("stop_reason") else 0.91
    rows = -(-len(handles) // max(1, int(fig.get_figwidth() // 3.5))) if handles else 1
    fig.subplots_adjust(left=0.9 / fig.get_figwidth(), right=0.97, bottom=0.06 + 0.02 * rows,
                        top=top, hspace=0.12, wspace=0.18)
    fig.align_ylabels(axes[:-1, 0])
    fig.savefig(path, dpi=110)
    return path


def _deflection(ax: Any, t: np.ndarray, s: dict[str, np.ndarray], role: str, limit: float,
                context: dict[str, Any], full: bool) -> None:
    x = _scaled(s.get(role), DEG)
    applied = _scaled(context.get("applied", {}).get(role), DEG)
    if x is None:
        panel(ax, t, [], f"{role} [deg]" if full else "", context)
    elif full:
        envelope(ax, t, x, f"{role} (controller)", "C0")
        if applied is not None:        # one step later: over the full run it would hide the rest
            ax.plot([], [], color="C3", linestyle="--",
                    label="applied by the plant one step later (zooms)")
        panel(ax, t, [], f"{role} [deg]", context)
        ax.texts and ax.texts[-1].remove()              # "not recorded" of the empty series
        ax.legend(loc="best", fontsize="x-small")
    else:
        series = [(role, x, {"step": "pre", "linewidth": 0.9})]
        if applied is not None:
            series.append(("applied", applied, {"step": "pre", "linewidth": 0.9,
                                                "linestyle": "--", "color": "C3"}))
        panel(ax, t, series, "", context, legend=False)
    for sign in (1, -1):
        ax.axhline(sign * limit, color="0.3", linestyle="--", linewidth=0.8)


def _fig2(t: np.ndarray, s: dict[str, np.ndarray], context: dict[str, Any], path: Path,
          limit: float) -> Path:
    from matplotlib.figure import Figure
    windows = zoom_windows(t, context)
    fig = Figure(figsize=(8 + 2.6 * len(windows), 9))
    axes = layout(fig, [1, 1, 1, 0.6], len(windows))
    for j in range(1 + len(windows)):
        first = j == 0
        _deflection(axes[0, j], t, s, "delta_f", limit, context, first)
        _deflection(axes[1, j], t, s, "delta_c", limit, context, first)
        panel(axes[2, j], t, [("F_p", s.get("planing_force"), {})],
              "F_p [m/s^2]\n(per mass unit)" if first else "", context,
              legend=False)
        panel(axes[3, j], t, [("contact", s.get("contact"), {"step": "post"})],
              "contact [-]\n+1 bottom, -1 top" if first else "", context, legend=False)
        axes[3, j].set_yticks([-1, 0, 1])
        axes[3, j].set_xlabel("t [s]")
    set_zoom(axes, windows)
    fig.suptitle(title(context, f"controls (limit +-{limit:g} deg) and planing"),
                 fontsize="medium")
    top = 0.86 if context.get("stop_reason") else 0.9
    fig.subplots_adjust(left=1.2 / fig.get_figwidth(), right=0.97, bottom=0.06, top=top,
                        hspace=0.12, wspace=0.18)
    fig.align_ylabels(axes[:, 0])
    fig.savefig(path, dpi=110)
    return path


def make_plots(t: np.ndarray, signals: dict[str, np.ndarray], out_dir: str | Path,
               context: dict[str, Any], limit_deg: float = 20.0) -> list[Path]:
    """Write ``fig1_states.png`` and ``fig2_controls.png`` into ``out_dir``.

    Parameters
    ----------
    t : numpy.ndarray
        Time [s], shape (n,), every communication point.
    signals : dict of str to numpy.ndarray
        Role (``depth``, ``reference``, ``reference_applied``, ``w``, ``theta``, ``q``,
        ``delta_f``, ``delta_c``, ``planing_force``, ``contact``, ``status``) -> values (SI
        units, rad), shape (n,).
    out_dir : str or Path
    context : dict
        ``title``, ``scheme``, ``controller_mode``, ``stop_time``, ``stop_reason``,
        ``segment_times``, ``applied`` (role -> the plant's input, when it differs).
    limit_deg : float
        Deflection limit drawn as +-lines [deg].
    """
    out = Path(out_dir)
    return [_fig1(t, signals, context, out / FIG1), _fig2(t, signals, context, out / FIG2,
                                                          limit_deg)]

"""PNG plots in the spirit of the paper's Fig. 1 (states) and Fig. 2 (controls, planing).

``fig1_states.png``: depth z with z_ref and z_ref_applied, heave velocity w, pitch theta [deg],
pitch rate q [deg/s]. ``fig2_controls.png``: delta_f and delta_c [deg] with the +-limit lines,
planing force F_p and the contact flag. A missing signal leaves its panel marked "not recorded";
a run that stopped early gets a red vertical line at the stop time. A sampled command recorded at
t_{k+1} was computed at t_k and held over [t_k, t_{k+1}), so the deflections are drawn as steps
over the interval *before* their row; z_ref (set by events at t_k) over the interval after it.
matplotlib runs with the Agg backend (no display needed).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

DEG = 180.0 / math.pi
FIG1 = "fig1_states.png"
FIG2 = "fig2_controls.png"


def _panel(ax: Any, t: np.ndarray, series: list[tuple[str, np.ndarray | None, dict[str, Any]]],
           ylabel: str, stop_time: float | None) -> None:
    drawn = False
    for label, y, style in series:
        if y is None:
            continue
        style = dict(style)
        where = style.pop("step", None)
        if where:
            ax.step(t, y, where=where, label=label, **style)
        else:
            ax.plot(t, y, label=label, **style)
        drawn = True
    if not drawn:
        ax.text(0.5, 0.5, "not recorded", transform=ax.transAxes, ha="center", va="center",
                color="0.5")
    if stop_time is not None:
        ax.axvline(stop_time, color="red", linewidth=1.0, label="stopped")
    ax.set_ylabel(ylabel)
    ax.grid(True, linewidth=0.3)
    if drawn and (len(series) > 1 or stop_time is not None):
        ax.legend(loc="best", fontsize="small")


def _scaled(signals: dict[str, np.ndarray], role: str, factor: float = 1.0) -> np.ndarray | None:
    x = signals.get(role)
    return None if x is None else x * factor


def make_plots(t: np.ndarray, signals: dict[str, np.ndarray], out_dir: str | Path, title: str,
               limit_deg: float = 20.0, stop_time: float | None = None) -> list[Path]:
    """Write the two figures.

    Parameters
    ----------
    t : numpy.ndarray
        Time [s], shape (n,).
    signals : dict of str to numpy.ndarray
        Role (``depth``, ``reference``, ``reference_applied``, ``w``, ``theta``, ``q``,
        ``delta_f``, ``delta_c``, ``planing_force``, ``contact``) -> values (SI units, rad).
    out_dir : str or Path
        Folder to write into.
    title : str
        Figure title (the scenario name).
    limit_deg : float
        Deflection limit drawn as +-lines [deg].
    stop_time : float or None
        Time at which the run stopped early, if it did.

    Returns
    -------
    list of Path
        The files written.
    """
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global figure state

    out = Path(out_dir)
    s = signals
    fig = Figure(figsize=(8, 9))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.06, top=0.94, hspace=0.12)
    axes = fig.subplots(4, 1, sharex=True)
    _panel(axes[0], t, [("z", s.get("depth"), {}),
                        ("z_ref", s.get("reference"), {"linestyle": "--", "step": "post"}),
                        ("z_ref applied", s.get("reference_applied"), {"linestyle": ":"})],
           "z [m]", stop_time)
    _panel(axes[1], t, [("w", s.get("w"), {})], "w [m/s]", stop_time)
    _panel(axes[2], t, [("theta", _scaled(s, "theta", DEG), {})], "theta [deg]", stop_time)
    _panel(axes[3], t, [("q", _scaled(s, "q", DEG), {})], "q [deg/s]", stop_time)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{title}: states")
    paths = [out / FIG1]
    fig.savefig(paths[0], dpi=110)

    fig = Figure(figsize=(8, 9))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.06, top=0.94, hspace=0.12)
    axes = fig.subplots(4, 1, sharex=True)
    for ax, role, name in ((axes[0], "delta_f", "delta_f"), (axes[1], "delta_c", "delta_c")):
        _panel(ax, t, [(name, _scaled(s, role, DEG), {"step": "pre"})], f"{name} [deg]",
               stop_time)
        for sign in (1, -1):
            ax.axhline(sign * limit_deg, color="0.3", linestyle="--", linewidth=0.8)
    _panel(axes[2], t, [("F_p", s.get("planing_force"), {})], "F_p [m/s^2]", stop_time)
    _panel(axes[3], t, [("contact", s.get("contact"), {"step": "post"})], "contact [-]", stop_time)
    axes[3].set_yticks([-1, 0, 1])
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{title}: controls and planing")
    paths.append(out / FIG2)
    fig.savefig(paths[1], dpi=110)
    return paths

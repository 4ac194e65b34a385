"""Figure building blocks shared by the report plug-ins (matplotlib, Agg, no pyplot).

- :func:`panel`: one axes with several series, "not recorded" when none is there, a red line
  at the time a run stopped early, dotted lines at the segment starts;
- :func:`status_strip`: a controller's Integer status as a coloured strip, one colour and one
  legend entry per code that occurs (any integer; 0 green, others from a fixed palette, so a
  code keeps its colour across runs);
- :func:`envelope`: a signal that changes every sample (a chattering command) drawn as its
  min-max band per bin plus the bin mean, so a long run stays legible;
- :func:`generic_figure`: the generic report's figure: output and reference, status strip;
  full run on the left, the first seconds after each reference change on the right.

A sampled command recorded at t_{k+1} was computed at t_k and held over [t_k, t_{k+1}), so
commands are drawn as steps over the interval *before* their row (``where="pre"``); values set
by events at t_k over the interval after it (``where="post"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: Seconds after each reference change shown by the zoom panels.
ZOOM_S = 3.0
#: At most this many zoom columns (the first segments).
MAX_ZOOMS = 3
_PALETTE = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
            "#17becf", "#1f77b4", "#000000")


def status_colour(code: int, taken: set[str] | frozenset[str] = frozenset()) -> str:
    """Colour of a status code: 0 green, 1..10 a fixed palette entry each (the same in every
    figure), any other integer a palette entry too; the first not in ``taken`` (the colours
    already used in the same strip), so that codes in one strip never share a colour."""
    if code == 0 and "#2ca02c" not in taken:
        return "#2ca02c"
    start = (code - 1) % len(_PALETTE)
    for i in range(len(_PALETTE)):
        colour = _PALETTE[(start + i) % len(_PALETTE)]
        if colour not in taken:
            return colour
    import colorsys
    r, g, b = colorsys.hsv_to_rgb((code * 0.618034) % 1.0, 0.7, 0.8)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def panel(ax: Any, t: np.ndarray, series: list[tuple[str, np.ndarray | None, dict[str, Any]]],
          ylabel: str, context: dict[str, Any], legend: bool = True) -> bool:
    """Draw ``series`` (label, values or None, matplotlib style with optional ``step``)."""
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
    decorate(ax, context)
    ax.set_ylabel(ylabel)
    if drawn and legend and (len([s for s in series if s[1] is not None]) > 1
                             or context.get("stop_time") is not None):
        ax.legend(loc="best", fontsize="x-small")
    return drawn


def decorate(ax: Any, context: dict[str, Any]) -> None:
    """Grid, segment starts (dotted) and the early stop (red)."""
    ax.grid(True, linewidth=0.3)
    for ts in context.get("segment_times", [])[1:]:
        ax.axvline(ts, color="0.6", linestyle=":", linewidth=0.8)
    if context.get("stop_time") is not None:
        ax.axvline(context["stop_time"], color="red", linewidth=1.0, label="stopped")


def status_strip(ax: Any, t: np.ndarray, status: np.ndarray | None,
                 names: dict[int, str] | None = None) -> list[Any]:
    """The status of each step as a coloured strip (row k's status covers [t_{k-1}, t_k)).

    Returns the legend handles (one per code that occurs, with its share of the steps), for
    a figure-level legend."""
    ax.set_yticks([])
    ax.set_ylabel("status", rotation=0, ha="right", va="center", labelpad=4)
    if status is None or len(t) < 2:
        ax.text(0.5, 0.5, "no status signal", transform=ax.transAxes, ha="center",
                va="center", color="0.5", fontsize="small")
        return []
    codes = np.asarray(status[1:], dtype=np.int64)
    names = names or {}
    handles = []
    taken: set[str] = set()
    from matplotlib.patches import Patch
    for code in sorted(np.unique(codes), key=lambda c: (c != 0, c < 0, abs(c))):
        colour = status_colour(int(code), taken)
        taken.add(colour)
        mask = codes == code
        edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
        spans = [(t[a], t[b] - t[a]) for a, b in zip(edges[::2], edges[1::2])]
        ax.broken_barh(spans, (0, 1), facecolors=colour, linewidth=0)
        share = 100.0 * mask.sum() / len(codes)
        label = (f"status {int(code)}" + (f": {names[int(code)]}" if int(code) in names else "")
                 + f" ({share:.3g} % of the steps)")
        handles.append(Patch(color=colour, label=label))
    ax.set_ylim(0, 1)
    return handles


def status_legend(fig: Any, handles: list[Any]) -> None:
    """The status strip's legend under the figure."""
    if handles:                       # about 3.5 inches per entry, so none is cut off
        ncol = max(1, min(len(handles), int(fig.get_figwidth() // 3.5)))
        fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize="small",
                   frameon=False)


def envelope(ax: Any, t: np.ndarray, x: np.ndarray | None, label: str, colour: str,
             bins: int = 400) -> None:
    """Min-max band per bin and the bin mean (as steps over the interval before each row)."""
    if x is None:
        return
    n = len(t)
    if n <= 2 * bins:
        ax.step(t, x, where="pre", label=label, color=colour, linewidth=0.8)
        return
    edges = np.linspace(0, n, bins + 1).astype(int)
    lo = np.minimum.reduceat(x, edges[:-1])
    hi = np.maximum.reduceat(x, edges[:-1])
    mean = np.add.reduceat(x, edges[:-1]) / np.diff(edges)
    tb = t[np.minimum(edges[1:] - 1, n - 1)]
    ax.fill_between(tb, lo, hi, step="pre", color=colour, alpha=0.3, linewidth=0,
                    label=f"{label} min-max per {(t[-1] - t[0]) / bins * 1e3:.3g} ms")
    ax.step(tb, mean, where="pre", color=colour, linewidth=0.8, label=f"{label} mean")


def zoom_windows(t: np.ndarray, context: dict[str, Any]) -> list[tuple[float, float]]:
    """The [start, start + ZOOM_S] windows of the first segments (clipped to the run); none
    for a run not longer than one window."""
    if len(t) == 0 or t[-1] - t[0] <= ZOOM_S:          # the full run is the zoom already
        return []
    starts = context.get("segment_times") or []
    return [(s, min(s + ZOOM_S, float(t[-1]))) for s in starts[:MAX_ZOOMS] if s < t[-1]]


def layout(fig: Any, rows: list[float], zooms: int) -> Any:
    """A grid of ``len(rows)`` rows (height ratios) x (1 full-run column + ``zooms``)."""
    widths = [3.0] + [1.3] * zooms
    return fig.subplots(len(rows), 1 + zooms, squeeze=False, sharex="col",
                        gridspec_kw={"height_ratios": rows, "width_ratios": widths})


def set_zoom(axes: Any, windows: list[tuple[float, float]]) -> None:
    """Each zoom column to its window, titled."""
    for j, (a, b) in enumerate(windows, start=1):
        axes[0, j].set_title(f"t = {a:g} ... {b:g} s", fontsize="small")
        for ax in axes[:, j]:
            ax.set_xlim(a, b)
    if windows:
        axes[0, 0].set_title("full run", fontsize="small")


def generic_figure(t: np.ndarray, signals: dict[str, np.ndarray], path: Path,
                   context: dict[str, Any]) -> Path:
    """Output and reference (and the status strip) of a run, with zooms; written to ``path``."""
    from matplotlib.figure import Figure
    windows = zoom_windows(t, context)
    fig = Figure(figsize=(8 + 2.6 * len(windows), 5))
    axes = layout(fig, [3.0, 0.35], len(windows))
    for j in range(1 + len(windows)):
        panel(axes[0, j], t, [("output", signals.get("output"), {}),
                              ("reference", signals.get("reference"),
                               {"linestyle": "--", "step": "post"})],
              "output" if j == 0 else "", context, legend=j == 0)
        handles = status_strip(axes[1, j], t, signals.get("status"))
        if j:
            axes[1, j].set_ylabel("")
        axes[1, j].set_xlabel("t [s]")
    status_legend(fig, handles)
    set_zoom(axes, windows)
    fig.suptitle(f"{context.get('title', '')}: output, reference and status\n"
                 f"{context.get('scheme', '')} coupling")
    fig.subplots_adjust(left=0.08, right=0.97, bottom=0.17, top=0.86, hspace=0.1, wspace=0.2)
    fig.savefig(path, dpi=110)
    return path

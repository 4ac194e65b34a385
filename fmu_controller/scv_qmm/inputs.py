"""The inputs of one controller sample: parsed and bounded, or the reason they are bad."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["parse", "Z_REF_MAX", "X_MAX"]

Z_REF_MAX = 1.0e4
"""Largest commanded depth magnitude [m] (beyond it a sample is BAD_INPUT: the reference plan's
arithmetic would overflow; the FMU declares it as the input's min/max)."""
X_MAX = 1.0e6
"""Largest magnitude of a measured state entry in SI units (BAD_INPUT beyond it)."""


def parse(t: object, x_meas: object, z_ref: object, pi: object, with_pi: bool):
    """Validated ``(t, x, z_ref, pi)`` of one sample, or the reason it is a bad input.

    ``pi`` is parsed only ``with_pi`` (``scheduling="input"``), else None. The usual sample
    (4 numbers in range, finite time and reference) takes a short path of plain comparisons
    (``abs(v) <= bound`` is False for NaN and +-inf); anything else goes through
    :func:`checked`, which finds the reason (the same result either way, tested).
    """
    if not with_pi:
        try:
            x = np.array(x_meas, dtype=float)
            tf, zf = float(t), float(z_ref)
        except (TypeError, ValueError):
            return "malformed measurement, time or reference"
        if x.shape == (4,):
            a, b, c, d = x.tolist()
            if abs(a) <= X_MAX and abs(b) <= X_MAX and abs(c) <= X_MAX and abs(d) <= X_MAX \
                    and abs(zf) <= Z_REF_MAX and math.isfinite(tf):
                return tf, x, zf, None
    return checked(t, x_meas, z_ref, pi, with_pi)


def checked(t: object, x_meas: object, z_ref: object, pi: object, with_pi: bool):
    """:func:`parse` with every check in turn (the reason of a bad input)."""
    try:
        x = np.array(x_meas, dtype=float).reshape(-1)
        tf, zf = float(t), float(z_ref)
    except (TypeError, ValueError):
        return "malformed measurement, time or reference"
    if x.shape != (4,):
        return f"measurement must have 4 entries, got {x.size}"
    xl = x.tolist()
    if not (all(map(math.isfinite, xl)) and math.isfinite(tf) and math.isfinite(zf)):
        return "non-finite measurement, time or reference"
    if abs(zf) > Z_REF_MAX or max(map(abs, xl)) > X_MAX:
        return (f"reference beyond +-{Z_REF_MAX:g} m or measurement beyond +-{X_MAX:g} "
                "(SI units): outside the vehicle model's range")
    p = None
    if with_pi:
        try:
            p = np.array(pi, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return "malformed scheduling input pi"
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            return "scheduling input pi must be 2 finite numbers"
    return tf, x, zf, p

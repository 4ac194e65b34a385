"""Command latency: telling 0 from 1 sample of delay between measurement and command.

A Gauss-Seidel master applies the command computed from the measurement at ``t_k`` over
``[t_k, t_k + Ts)`` (latency 0, the paper's assumption); a Jacobi master and a target that
latches its output at the next tick apply it over ``[t_k+1, t_k+2)`` (latency 1). The controller
cannot see the master, but it knows the commands it sent, so the one-step predictions of its
design model (shared/spec/command-latency.md)::

    latency 0:  x(k) = Phi x(k-1) + Gd x(k-1-d) + G (u(k-1) - u_trim)
    latency 1:  x(k) = Phi x(k-1) + Gd x(k-1-d) + G (u(k-2) - u_trim)

differ by ``s = G (u(k-1) - u(k-2))``. With ``p1`` the latency-1 prediction and ``W`` the state
scaling, :meth:`LatencyDetector.observe` estimates ``alpha = <W s, W (x(k) - p1)> / |W s|^2``
(1 for latency 0, 0 for latency 1, in between for a latency inside the sample) and counts the
sample as informative only when ``|W s|`` exceeds both an absolute floor and ``RATIO`` times
the residual off the line ``p1 + alpha s``, and only when the sample and the one before are
inside the cavity (``pi = 0``: there the design model is the plant's LTI model and the residual
is round-off). In planing contact the one-step model error can lie along ``s`` itself, where the
residual test cannot see it (measured on the raw paper step: ``alpha`` -0.3 .. -0.1 at latency
0 with bang-bang commands), so contact samples never vote.
:class:`LatencyVotes` turns informative samples into a decision with hysteresis.

References
----------
.. [1] shared/spec/command-latency.md (model with latency, measured certified radii).
.. [2] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .kernels import LIB, dot, mv
from .records import quick_init

__all__ = ["LatencyDetector", "LatencyVotes", "Vote", "FLOOR", "RATIO", "SWITCH_AFTER"]

FLOOR = 1e-6
"""Smallest scaled separation ``|W s|`` of an informative sample [-] (``W`` = diag of the
controller's ``scaling``: 1 deg of fin change separates by about 3.4)."""
RATIO = 20.0
"""An informative sample separates the hypotheses by at least this many residuals [-]."""
SWITCH_AFTER = 3
"""Consecutive informative samples against the current decision that change it [-]."""
RECENT = 8
"""Informative samples kept to judge consistency: when at least ``SWITCH_AFTER`` of them read
0 and as many read 1, the measurements fit neither latency consistently [-]."""
BAND = 0.1
"""``alpha`` within this distance of 0 or 1 reads as that latency; between: neither [-]
(``alpha`` is about ``1 - latency / Ts``: 0.1 is 0.8 ms at 8 ms; measured, the plant core at 1 ms
of latency reads 0.875, at 7 ms 0.130)."""


@quick_init
@dataclass(frozen=True)
class Vote:
    """One informative sample: ``alpha``, the nearer latency, and whether it lies between."""

    alpha: float
    latency: int
    between: bool
    separation: float
    residual: float


class LatencyDetector:
    """One-step prediction test of the command latency (see module docstring).

    Parameters
    ----------
    d : int
        Delay of the design model [samples].
    scaling : array_like, shape (4,)
        State scaling ``W`` [1/m, s/m, 1/rad, s/rad].
    u_trim : ndarray, shape (2,)
        Trim of the design model [rad].
    """

    def __init__(self, d: int, scaling, u_trim: np.ndarray) -> None:
        self.d = d
        self.W = np.asarray(scaling, dtype=float)
        self.u_trim = np.asarray(u_trim, dtype=float)
        # the compiled test (scv_qmm.kernels): its inputs (x0, xd, x, u0, u1, u_trim, W), out
        self._lib = LIB
        self._in, self._out = np.zeros(22), np.zeros(3)
        self._in[16:18], self._in[18:22] = self.u_trim, self.W
        self._inp, self._outp = self._in.ctypes.data, self._out.ctypes.data
        self._in16 = self._in[:16]                   # x0, xd, x, u0, u1: written per sample
        self._mkey, self._mptr = None, None     # the model whose addresses _mptr holds
        self.reset()

    def reset(self) -> None:
        """Forget the history (measurements, commands, model)."""
        self._x: deque = deque(maxlen=self.d + 1)   # x(k-1), x(k-2), ..., newest first
        self._u: deque = deque(maxlen=2)            # u(k-1), u(k-2): commands sent
        self._model: tuple | None = None            # (Phi, Gd, G) of the previous sample
        self._clean = False                         # the previous sample was in the cavity

    def sent(self, u: np.ndarray) -> None:
        """Record a command as sent (the initial output first, then one per sample)."""
        self._u.appendleft(np.array(u, dtype=float))

    def observe(self, x: np.ndarray, model: tuple, clean: bool = True) -> Vote | None:
        """Test the measurement ``x(k)`` and remember it with this sample's ``model``.

        ``clean``: the sample is inside the cavity (``pi = 0``). Returns the vote of an
        informative sample (this one and the previous clean), else None.
        """
        vote = None
        if self._model is not None and len(self._u) == 2 and self._x and clean \
                and self._clean:
            xd = self._x[min(self.d, len(self._x) - 1)]   # constant pre-history
            ss, alpha, rr = self._test(x, xd)
            sep = ss ** 0.5
            if sep > FLOOR:                                # else not informative: no prediction
                res = math.sqrt(rr)                        # = np.linalg.norm(r)
                if sep > RATIO * res:
                    vote = Vote(alpha, 0 if alpha >= 0.5 else 1, BAND < alpha < 1.0 - BAND,
                                sep, res)
        self._x.appendleft(np.array(x, dtype=float))
        self._model, self._clean = model, bool(clean)
        return vote

    def _test(self, x: np.ndarray, xd: np.ndarray) -> tuple[float, float, float]:
        """``(s.s, alpha, r.r)`` of the prediction test (module docstring) for ``x(k)``: ``s =
        W G (u(k-1) - u(k-2))``, ``e = W (x - p1)`` with ``p1`` the latency-1 prediction,
        ``alpha = s.e / s.s``, ``r = e - alpha s``; ``alpha`` and ``r`` are used only when
        ``|s|`` is above the floor. In the kernels' deterministic order (``scv_vote``)."""
        Phi, Gd, G = self._model
        u0, u1 = self._u[0], self._u[1]
        if self._lib is not None:
            if self._model is not self._mkey:
                if not all(a.dtype == np.float64 and a.flags.c_contiguous for a in self._model):
                    self._model = Phi, Gd, G = tuple(np.ascontiguousarray(a, dtype=float)
                                                     for a in self._model)
                self._mkey, self._mptr = self._model, [a.ctypes.data for a in self._model]
            np.concatenate((self._x[0], xd, x, u0, u1), out=self._in16)   # v[0:16]
            self._lib.scv_vote(*self._mptr, self._inp, self._outp)
            ss, alpha, rr = self._out.tolist()
            return ss, alpha, rr
        s = self.W * mv(G, u0 - u1)
        ss = dot(s, s)
        p1 = mv(Phi, self._x[0]) + mv(Gd, xd) + mv(G, u1 - self.u_trim)
        e = self.W * (x - p1)
        alpha = dot(s, e) / ss if ss != 0.0 else math.nan   # s = 0: alpha is not used
        r = e - alpha * s
        return ss, alpha, dot(r, r)

    def get_state(self) -> dict:
        ser = lambda a: [float(v) for v in np.asarray(a).ravel()]  # noqa: E731
        return {"x": [ser(a) for a in self._x], "u": [ser(a) for a in self._u],
                "clean": self._clean,
                "model": None if self._model is None else [ser(a) for a in self._model]}

    def set_state(self, st: dict) -> None:
        x = [np.array(a, dtype=float) for a in st["x"]]
        u = [np.array(a, dtype=float) for a in st["u"]]
        if len(x) > self.d + 1 or any(a.shape != (4,) for a in x) or len(u) > 2 \
                or any(a.shape != (2,) for a in u):
            raise ValueError("latency detector state: bad history shapes")
        m = st["model"]
        model = None
        if m is not None:
            shapes = ((4, 4), (4, 4), (4, 2))
            model = tuple(np.array(a, dtype=float).reshape(sh) for a, sh in zip(m, shapes))
        self.reset()
        self._x.extend(x)
        self._u.extend(u)
        self._model, self._clean = model, bool(st["clean"])


class LatencyVotes:
    """Decision from the votes: the first informative sample decides; a decision changes after
    ``SWITCH_AFTER`` consecutive votes against it. ``estimate`` is the nearer latency;
    ``intermediate`` says the reading lies between 0 and 1 sample (no design certified).

    Parameters
    ----------
    fixed : int or None
        The configured latency (``command_latency`` 0 or 1), or None for ``"auto"``.
    """

    def __init__(self, fixed: int | None) -> None:
        self.fixed = fixed
        self.reset()

    def reset(self) -> None:
        self.estimate: int | None = None   # what the measurements say (None: not yet)
        self.intermediate = False          # the last decision was "between 0 and 1"
        self.inconsistent = False          # recent votes read both 0 and 1
        self.against = 0
        self.last_alpha: float | None = None
        self._recent: deque = deque(maxlen=RECENT)

    @property
    def doubtful(self) -> bool:
        """The reading is not one latency: between 0 and 1, or inconsistent."""
        return self.intermediate or self.inconsistent

    def add(self, vote: Vote | None) -> str | None:
        """Take one sample's vote; returns a message when the reading changes."""
        if vote is None:
            return None
        self.last_alpha = vote.alpha
        self._recent.append(vote.latency)
        was = self.inconsistent
        self.inconsistent = min(self._recent.count(0), self._recent.count(1)) >= SWITCH_AFTER
        if self.inconsistent and not was:
            return ("the measurements fit neither command latency consistently (of the last "
                    f"{len(self._recent)} informative samples {self._recent.count(0)} read 0 "
                    f"and {self._recent.count(1)} read 1): is the command reaching the plant?")
        if self.estimate is None:
            return self._set(vote)
        agrees = vote.latency == self.estimate and vote.between == self.intermediate
        self.against = 0 if agrees else self.against + 1
        if self.against >= SWITCH_AFTER:
            return self._set(vote)
        return None

    def _set(self, vote: Vote) -> str:
        self.against = 0
        self.estimate, self.intermediate = vote.latency, vote.between
        if vote.between:
            return (f"the measured command latency lies between 0 and 1 sample (alpha = "
                    f"{vote.alpha:.2f}; 1 = latency 0, 0 = latency 1): no design is certified "
                    f"for it; running the latency-{vote.latency} design")
        return f"measured command latency: {vote.latency} sample(s) (alpha = {vote.alpha:.3f})"

    def get_state(self) -> dict:
        return {"estimate": self.estimate, "intermediate": self.intermediate,
                "inconsistent": self.inconsistent, "recent": list(self._recent),
                "against": self.against, "last_alpha": self.last_alpha}

    def set_state(self, st: dict) -> None:
        est = st["estimate"]
        recent = list(st["recent"])
        if est not in (None, 0, 1) or len(recent) > RECENT or any(v not in (0, 1) for v in recent):
            raise ValueError("latency votes state: estimate/recent must be null, 0 or 1")
        self._recent = deque(recent, maxlen=RECENT)
        self.inconsistent = bool(st["inconsistent"])
        self.estimate, self.intermediate = est, bool(st["intermediate"])
        self.against = int(st["against"])
        self.last_alpha = None if st["last_alpha"] is None else float(st["last_alpha"])

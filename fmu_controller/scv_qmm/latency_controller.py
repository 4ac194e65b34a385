"""The controller certified at command latency 0 and 1: two designs and a latency detector.

:func:`scv_qmm.factory.make_controller` (the one entry point of the FMU and of every user)
composes, in :class:`LatencyAwareController`,

* the **latency-0 law**: the pipeline of the configured ``mode``
  (:class:`~scv_qmm.controller.QMMController`, the command computed at ``t_k`` acts over
  ``[t_k, t_k + Ts)``);
* the **latency-1 law**: the nested augmented-state sets designed with the last sent command in
  the state (an :class:`~scv_qmm.backup.AugmentedBackup` on 18 states,
  ``data/augmented_hull_lat1.npz``, the 5-vertex hull covering k_Rc 0.8..1.2), for a command
  acting over ``[t_k+1, t_k+2)``: ``u(k) = u_ff(t_k+1) + F(level) xi`` with
  ``xi = [x(k) - x_r(k); ...; x(k-d) - x_r(k-d); u(k-1) - u_ff(t_k)]``;
* the **detector** (:mod:`scv_qmm.latency`), fed with every measurement and every sent command.

Per sample the latency-0 law always runs (it keeps its history, reference plan and gains
current); the command sent is the law of the latency in force: ``command_latency`` when fixed,
else the detected one. Until the first informative sample (``auto``) the latency-0 command is
sent, from the second such sample on moved at most ``PROBE_MAX`` from the last sent command
(status ``LATENCY_UNKNOWN``); a fixed latency that the measurements contradict keeps its law and
reports ``LATENCY_MISMATCH`` with a warning (:attr:`LatencyAwareController.notices`).

Which latencies a mode certifies (:data:`CERTIFIES`): ``realtime`` and ``exact`` (the paper's
LK form, infeasible at one sample, command-latency.md) latency 0 only; ``augmented``,
``realtime_augmented`` (default) and ``exact_augmented`` latency 0 and 1 (at latency 1 the
latency-1 sets alone: no online LK step is certified there). ``command_latency="1"`` with a
latency-0-only mode is refused at construction.

References
----------
.. [1] shared/spec/command-latency.md.
.. [2] Z. Wan, M. V. Kothare, Automatica 39 (2003) (nested invariant ellipsoids).
"""
from __future__ import annotations

import time

import numpy as np

from .backup import AugmentedBackup
from .controller import QMMController
from .latency import LatencyDetector, LatencyVotes
from .settings import SettingsError
from .state import decode_state, encode_state
from .status import STATUS_NAMES, Status, StepResult

__all__ = ["CERTIFIES", "LatencyAwareController", "PROBE_MAX", "LATENCY1_POLYTOPE"]

CERTIFIES = {"realtime": (0,), "exact": (0,), "augmented": (0, 1),
             "realtime_augmented": (0, 1), "exact_augmented": (0, 1)}
"""Command latencies [samples] each ``mode`` certifies."""
LATENCY1_POLYTOPE = "hull"
"""Vertex set of the shipped latency-1 sets (the reachable (pi1, pi3) for k_Rc 0.8..1.2)."""
PROBE_MAX = float(np.deg2rad(3.0))
"""Largest change of command per sample while the latency stays unknown after the first
sample (planing contact can make samples uninformative) [rad]."""
PROBE_MIN = float(np.deg2rad(0.1))
"""Smallest fin change per sample while the latency is unknown (a dither when the latency-0
command would not change enough to tell the latencies apart) [rad]."""
UNKNOWN_WARN = 25
"""Samples without an informative measurement after which a warning is issued [-]."""
_KEYS = ("law0", "det", "votes", "v", "u_sent", "k", "counts", "warned")


class LatencyAwareController:
    """Controller with a certified design per command latency (see module docstring).

    Same interface as :class:`~scv_qmm.controller.QMMController`: ``step``, ``reset``,
    ``initial_command``, ``get_state``/``set_state``, ``counts``, ``settings``, ``model``.

    Parameters
    ----------
    law0 : QMMController
        The configured mode (the latency-0 law).
    law1 : AugmentedBackup or None
        The latency-1 sets (None for modes that certify latency 0 only).

    Attributes
    ----------
    notices : list of (bool, str)
        Messages since the last :meth:`pop_notices`: ``(is_warning, text)``; the detected
        latency is information, a mismatch or a latency that stays unknown a warning.
    latency : int or None
        The latency whose law is applied (None: unknown yet).
    build_time : float
        Wall time of the construction [s] (set by the factory).
    """

    def __init__(self, law0: QMMController, law1: AugmentedBackup | None) -> None:
        self.law0, self.law1 = law0, law1
        s = self.settings = law0.settings
        self.model, self.u_max = law0.model, law0.u_max
        self.certifies = CERTIFIES[s.mode]
        if s.latency_fixed is not None and s.latency_fixed not in self.certifies:
            raise SettingsError(
                f"command_latency={s.command_latency!r}: mode {s.mode!r} certifies command "
                f"latency {' and '.join(map(str, self.certifies))} only (the paper's LK form "
                "is infeasible at one sample); use mode 'realtime_augmented' (default) or "
                "'augmented', or command_latency 'auto'")
        self.detector = self._new_detector()
        self.votes = LatencyVotes(s.latency_fixed)
        self.notices: list[tuple[bool, str]] = []
        self.build_time = 0.0
        self.reset()

    # -- public API ---------------------------------------------------------------------
    def reset(self) -> None:
        """Back to construction (history, plan, detector, counters)."""
        self.law0.reset()
        self.detector.reset()
        self.votes.reset()
        self._u_sent = self.initial_command()
        self.detector.sent(self._u_sent)
        self._v: np.ndarray | None = None    # u(k-1) - u_ff planned for its interval
        self._k = 0
        self._warned = False
        self.counts = {st.name: 0 for st in Status}

    @property
    def latency(self) -> int | None:
        fixed = self.settings.latency_fixed
        return fixed if fixed is not None else self.votes.estimate

    def initial_command(self) -> np.ndarray:
        """Command before the first sample (the trim, saturated) [rad], shape (2,)."""
        return self.law0.initial_command()

    def pop_notices(self) -> list[tuple[bool, str]]:
        """``(is_warning, text)`` messages issued since the last call (oldest first)."""
        out, self.notices = self.notices, []
        return out

    def step(self, t: float, x_meas: object, z_ref: float, pi: object = None) -> StepResult:
        """One sample (see :meth:`QMMController.step`); never raises."""
        t_start = time.perf_counter()
        f = self.law0.sample(t, x_meas, z_ref, pi)   # the latency-0 law's fields (a list)
        r0 = list(f)
        try:
            self._compose(float(t), f)
        except Exception as exc:  # last-resort guard, as QMMController.step
            f = r0
            f[0] = np.clip(self._u_sent, -self.u_max, self.u_max)
            f[1], f[8] = int(Status.FALLBACK_UNCERTIFIED), f"internal error: {exc!r}"
        self._u_sent = np.array(f[0], dtype=float)
        self.law0.sent(self._u_sent)               # a held command repeats what was sent
        self.detector.sent(self._u_sent)
        self.counts[STATUS_NAMES[f[1]]] += 1
        self._k += 1
        return StepResult(f[0], f[1], f[2], time.perf_counter() - t_start, *f[3:])

    # -- internals ----------------------------------------------------------------------
    # ``f``: the sample's result fields as :meth:`QMMController.sample` returns them
    # (0 u, 1 status, 2 gamma, 3 z_ref_applied, 4 governed, 5 solves, 6 iterations, 7 pi,
    # 8 detail, 9 aug_level), changed in place into what is sent.
    def _compose(self, t: float, f: list) -> None:
        if f[1] == Status.BAD_INPUT:
            f[0] = self._u_sent.copy()
            return
        law0 = self.law0
        clean = law0.pi_raw[0] == 0.0 and law0.pi_raw[1] == 0.0   # inside the cavity
        msg = self.votes.add(self.detector.observe(law0.measurement, law0.model_k, clean))
        ref = law0.reference
        ff_next = law0.planner.feed_forward_at(t + self.settings.Ts)
        if self._v is None:                       # k = 0: the initial output acts over [t0, t1)
            self._v = self._u_sent - ref.u_ff
        lat = self.latency
        if lat is None:
            self._probe(f)
        elif lat == 1 and self.law1 is not None:
            sel = self.law1.select(np.concatenate([law0.deviation(ref), self._v]), ref.tail)
            u, status, detail = self.law1.alone(ff_next, sel)
            level = float(sel.level)               # -1 outside every set
            u = np.clip(u, -self.u_max, self.u_max)
            if not np.all(np.isfinite(u)):
                u, status = np.clip(ff_next, -self.u_max, self.u_max), Status.NO_GAIN
            f[0], f[1], f[2], f[8], f[9] = u, int(status), 0.0, detail, level
        self._flag(f, msg)
        self._v = np.asarray(f[0], dtype=float) - ff_next

    def _probe(self, f: list) -> None:
        """Latency unknown: the latency-0 command (from the second unknown sample on moved at
        most PROBE_MAX from the last), with a dither when it would not tell the latencies apart.

        The first command is sent as the latency-0 law computes it: under either latency it is
        the best measured first move (docs/latency.md: clipping it to 3 deg cost 13 more
        fallback samples from w0 = 1 m/s under Gauss-Seidel and 4 under Jacobi).
        """
        prev = self._u_sent
        u = np.asarray(f[0], dtype=float)
        if self._k > 0:
            u = np.clip(u, prev - PROBE_MAX, prev + PROBE_MAX)
        if float(np.max(np.abs(u - prev))) < PROBE_MIN:
            u = prev + np.array([PROBE_MIN if self._k % 2 == 0 else -PROBE_MIN, 0.0])
        u = np.clip(u, -self.u_max, self.u_max)
        if self._k >= UNKNOWN_WARN and not self._warned:
            self._warned = True
            self.notices.append((True, f"command latency still unknown after {self._k} "
                                 "samples: the measurements do not respond to the commands "
                                 "as either latency predicts (is the command connected?)"))
        f[0], f[1] = u, int(Status.LATENCY_UNKNOWN)
        f[8] = f"latency unknown (probe); latency-0 law: {f[8]}"

    def _flag(self, f: list, msg: str | None) -> None:
        """Mark samples whose applied law does not match the measured latency."""
        v, fixed = self.votes, self.settings.latency_fixed
        applied = fixed if fixed is not None else v.estimate
        if self.law1 is None and applied == 1:
            applied = 0                           # a latency-0-only mode in a latency-1 loop
        measured = v.estimate
        mismatch = v.doubtful or (measured is not None and applied is not None
                                  and measured != applied)
        if msg is not None:
            if mismatch and not v.inconsistent:
                msg += (f"; the applied design is certified for latency {applied} "
                        f"(command_latency={self.settings.command_latency!r}, mode "
                        f"{self.settings.mode!r}): status {int(Status.LATENCY_MISMATCH)} "
                        "LATENCY_MISMATCH until they agree")
            self.notices.append((mismatch, msg))
        if mismatch and f[1] != Status.BAD_INPUT:
            f[1], f[8] = int(Status.LATENCY_MISMATCH), f"latency mismatch; {f[8]}"

    def get_state(self) -> bytes:
        """Run-time state (both laws, detector, votes) as bytes; bit-exact replay."""
        ser = lambda a: None if a is None else [float(x) for x in a]  # noqa: E731
        return encode_state(self.settings, {
            "law0": self.law0.get_state().decode("ascii"), "det": self.detector.get_state(),
            "votes": self.votes.get_state(), "v": ser(self._v), "u_sent": ser(self._u_sent),
            "k": self._k, "counts": self.counts, "warned": self._warned})

    def set_state(self, blob: bytes) -> None:
        """Restore :meth:`get_state` (same settings); :class:`SettingsError` otherwise."""
        p = decode_state(self.settings, blob, _KEYS)
        try:
            law0_blob = p["law0"].encode("ascii")
            v = None if p["v"] is None else np.array(p["v"], dtype=float).reshape(2)
            u_sent = np.array(p["u_sent"], dtype=float).reshape(2)
            counts = {st.name: int(p["counts"][st.name]) for st in Status}
            k, warned = int(p["k"]), bool(p["warned"])
            det = self._new_detector()
            det.set_state(p["det"])
            votes = LatencyVotes(self.settings.latency_fixed)
            votes.set_state(p["votes"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise SettingsError(f"controller state: malformed content ({exc!r})") from exc
        self.law0.set_state(law0_blob)
        self.detector, self.votes, self._v, self._u_sent = det, votes, v, u_sent
        self.counts, self._k, self._warned = counts, k, warned

    def _new_detector(self) -> LatencyDetector:
        return LatencyDetector(self.settings.delay, self.settings.scaling, self.model.u_trim)

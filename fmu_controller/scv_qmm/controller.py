"""The QMM controller: one step pipeline of composable parts.

Per sample, :meth:`QMMController.step` runs, in this order and written once:

1. **inputs**: parse and bound the measurement, time and reference (bad input: the last
   command held, ``BAD_INPUT``);
2. **history**: push the measurement (the delayed states are the measurements of the
   previous ``d`` samples; before the first sample the history is the first measurement);
3. **scheduling**: ``pi`` from the measured history (or the ``pi`` input), clipped to the
   polytope, and the sample's vertex-weighted model ``(Phi, Gd, G)``;
4. **reference shaping** (the *shaper*: a planner, optionally a reference governor that
   bisects toward the largest certified step);
5. **decision**: the *online* part (:class:`~scv_qmm.online.OnlineSolve`, a
   :class:`~scv_qmm.solver.Solver` with its certificate) and/or the *backup* part
   (:class:`~scv_qmm.backup.AugmentedBackup`, the stored nested sets);
6. **fallback** when nothing certified the sample (``"last_gain"``: the last certified gain
   saturated, ``"trim"``: the feed-forward);
7. **result**: saturation, a final finite check, :class:`~scv_qmm.status.StepResult`.

A mode is a choice of parts, made once by :func:`scv_qmm.factory.from_settings`; nothing here
looks at the mode name.

Sampling semantics: ``step(t_k, x_meas, z_ref)`` reads the measurement taken at ``t_k`` and
returns the command to hold over ``[t_k, t_k + Ts)`` (command latency 0; the latency-1 design
is composed around this pipeline in :mod:`scv_qmm.latency_controller`).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] Y. Lu, Y. Arkun, "Quasi-Min-Max MPC algorithms for LPV systems", Automatica 36 (2000).
.. [3] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from .backup import AugmentedBackup
from .certificate import Certificate, Solution
from .inputs import X_MAX, Z_REF_MAX, parse
from .model import NO_CONTACT, DesignModel
from .online import OnlineSolve
from .polytope import Polytope
from .reference import RefPoint, govern
from .settings import ControllerSettings, SettingsError
from .solver import SolveOutcome, SolveRequest
from .state import decode_state, encode_state
from .status import STATUS_NAMES, Status, StepResult

__all__ = ["QMMController", "Z_REF_MAX", "X_MAX"]

_STATE_KEYS = ("k", "xh", "rh", "planner", "gov_z", "F", "gamma", "u_last", "counts", "sol")
_SOL_FIELDS = (("gamma", ()), ("u", (2,)), ("Q", (4, 4)), ("W", None), ("Y", (2, 4)),
               ("X", (2, 2)))


class QMMController:
    """Quasi-min-max robust MPC of the supercavitating vehicle, as a pipeline of parts.

    Build it with :func:`scv_qmm.factory.from_settings` (``from scv_qmm import from_settings``),
    which turns ``settings.mode`` into parts; the constructor takes the parts themselves.

    Parameters
    ----------
    settings : ControllerSettings
        Validated settings (the parts were made from them).
    model : DesignModel
        The controller's own design model.
    polytope : Polytope
        Vertex set with the discrete vertex models.
    online : OnlineSolve or None
        The online solve (exact or real-time solver with its certificate); None: no LMI is
        solved online.
    backup : AugmentedBackup or None
        The stored nested augmented-state sets; None: none.
    new_planner : callable
        Makes a fresh reference planner (the shaper); called at construction and reset.
    governor_iters : int or None
        Bisection steps of the reference governor; None: the planner's reference as it is.
    fallback : {"last_gain", "trim"}
        Law of the online part when a sample is not certified.

    Attributes
    ----------
    solver : Solver or None
        ``online.solver``.
    build_time : float
        Wall time of the construction [s] (set by the factory).
    """

    def __init__(self, settings: ControllerSettings, model: DesignModel, polytope: Polytope,
                 online: OnlineSolve | None, backup: AugmentedBackup | None,
                 new_planner: Callable[[], object], governor_iters: int | None,
                 fallback: str) -> None:
        if online is None and backup is None:
            raise SettingsError("QMMController needs an online solve or a backup part")
        self.settings, self.model, self.polytope = settings, model, polytope
        self.d, self.u_max = settings.delay, settings.u_max_vec
        self._lo = -self.u_max
        self._with_pi = settings.scheduling == "input"
        self.vertices = [(v.Phi, v.Gd, v.G) for v in polytope.models]
        self.online, self.backup, self.fallback = online, backup, fallback
        self.solver = None if online is None else online.solver
        self.new_planner, self.governor_iters = new_planner, governor_iters
        self._sol0: Solution | None = None
        self.build_time = 0.0
        self.reset()

    def initial_gain(self) -> None:
        """Certify a fallback gain at rest (1 mm depth error) so ``last_gain`` has one at k=0."""
        if self.online is None:
            return
        out, cert = self.online.probe(self.polytope.discrete(self.polytope.weights(np.zeros(2))))
        self._sol0 = out.solution if cert is not None and cert.ok else None
        self.reset()

    # -- public API -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget history, planner state, governor state and gains (back to construction)."""
        self._k = 0
        self._xh: list[np.ndarray] = []   # measurements, newest first, length d+1
        self._rh: list[np.ndarray] = []   # state references, newest first, length d+1
        self.planner = self.new_planner()
        self._gov_z: float | None = None
        self._sol = self._sol0              # last certified solution (normalisation hint)
        self._F = None if self._sol0 is None else self._sol0.F
        self._gamma = 0.0
        self._u_last: np.ndarray | None = None
        self.pi_raw: np.ndarray | None = None
        self.model_k: tuple | None = None
        self.reference: RefPoint | None = None
        self.counts = {s.name: 0 for s in Status}
        self._devs: tuple | None = None     # (ref, x(k), x_r(k), deviations) of _deviations
        self._in_cavity: tuple | None = None   # _scheduled(NO_CONTACT), once

    def initial_command(self) -> np.ndarray:
        """Command before the first sample: the trim, saturated to ``u_max`` [rad], shape (2,)."""
        return self._clip(self.model.u_trim)

    def step(self, t: float, x_meas: object, z_ref: float, pi: object = None) -> StepResult:
        """One controller sample.

        Parameters
        ----------
        t : float
            Sample time ``t_k`` [s].
        x_meas : array_like, shape (4,)
            Measured ``[z, w, theta, q]`` at ``t_k`` [m, m/s, rad, rad/s].
        z_ref : float
            Commanded depth [m].
        pi : array_like, shape (2,), optional
            ``(pi1, pi3)`` when ``scheduling="input"`` (ignored otherwise).

        Returns
        -------
        StepResult
            Never raises; bad inputs give ``Status.BAD_INPUT`` and a finite bounded command.
            After the call, :attr:`pi_raw` (unclipped scheduling), :attr:`model_k` (the
            sample's ``(Phi, Gd, G)``) and :attr:`reference` (its :class:`RefPoint`) describe
            the sample (None before the first valid one).
        """
        t_start = time.perf_counter()
        f = self.sample(t, x_meas, z_ref, pi)
        return StepResult(f[0], f[1], f[2], time.perf_counter() - t_start, *f[3:])

    def sample(self, t: float, x_meas: object, z_ref: float, pi: object = None) -> list:
        """:meth:`step` without the result object: the fields of :class:`StepResult` but
        ``solve_time``, as a list (``u, status, gamma, z_ref_applied, governed, solves,
        iterations, pi, detail, aug_level``) that a composing controller may change before it
        builds the one result of the sample. Never raises."""
        snapshot = (list(self._xh), list(self._rh))
        try:
            f = self._step(t, x_meas, z_ref, pi)
        except Exception as exc:  # last-resort guard: step() must never raise (see docs)
            self._xh, self._rh = snapshot
            f = self._hold(Status.FALLBACK_UNCERTIFIED, f"internal error: {exc!r}")
        self.counts[STATUS_NAMES[f[1]]] += 1
        self._k += 1
        return f

    def solve(self, req: SolveRequest) -> tuple[SolveOutcome, Certificate | None]:
        """The online part's outcome and certificate for ``req`` (the last certified solution
        as the hint); every online solve of the pipeline goes through here."""
        return self.online.solve(req, self._sol)

    def request(self, ref: RefPoint, current: tuple) -> SolveRequest:
        """This sample's :class:`SolveRequest` for the reference point ``ref``."""
        xs = self._deviations(ref)
        return SolveRequest(xs, current, self._lo - ref.u_ff, self.u_max - ref.u_ff, ref.tail)

    def deviation(self, ref: RefPoint | None = None) -> np.ndarray:
        """Augmented deviation ``xi = [x(k) - x_r(k); ...; x(k-d) - x_r(k-d)]`` (the same
        deviations as the online request); ``ref`` defaults to this sample's reference.
        Read-only (computed once per sample and reference)."""
        return self._deviations(self.reference if ref is None else ref).reshape(-1)

    @property
    def measurement(self) -> np.ndarray | None:
        """The newest measurement in the history (None before the first sample)."""
        return self._xh[0] if self._xh else None

    def sent(self, u: np.ndarray) -> None:
        """The command actually sent for this sample (a held command repeats it)."""
        self._u_last = np.array(u, dtype=float)

    def get_state(self) -> bytes:
        """Run-time state (histories, planner, governor, gain, counters) as bytes."""
        ser = lambda a: None if a is None else np.asarray(a, dtype=float).tolist()  # noqa: E731
        return encode_state(self.settings, {
            "k": self._k, "xh": [ser(x) for x in self._xh], "rh": [ser(x) for x in self._rh],
            "planner": self.planner.get_state(), "gov_z": self._gov_z, "F": ser(self._F),
            "gamma": float(self._gamma), "u_last": ser(self._u_last), "counts": self.counts,
            "sol": None if self._sol is None else {
                k: (float(self._sol.gamma) if k == "gamma" else ser(getattr(self._sol, k)))
                for k, _ in _SOL_FIELDS}})

    def set_state(self, blob: bytes) -> None:
        """Restore a state from :meth:`get_state` (same settings); bit-exact replay.

        Raises
        ------
        SettingsError
            (a ``ValueError``) for anything that is not such a state.
        """
        p = decode_state(self.settings, blob, _STATE_KEYS)
        try:
            xh = [_vec(x, 4, "xh") for x in p["xh"]]
            rh = [_vec(x, 4, "rh") for x in p["rh"]]
            if len(xh) not in (0, self.d + 1) or len(rh) not in (0, self.d + 1):
                raise SettingsError(f"controller state: histories must hold {self.d + 1} "
                                    "entries")
            F = None if p["F"] is None else np.array(p["F"], dtype=float)
            if F is not None and F.shape != (2, 4):
                raise SettingsError("controller state: 'F' must be 2x4")
            u_last = None if p["u_last"] is None else _vec(p["u_last"], 2, "u_last")
            counts = {s.name: int(p["counts"][s.name]) for s in Status}
            planner = self.new_planner()
            planner.set_state(p["planner"])
            gov_z = None if p["gov_z"] is None else float(p["gov_z"])
            k, gamma = int(p["k"]), float(p["gamma"])
            sol = None if p["sol"] is None else self._solution(p["sol"])
        except SettingsError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise SettingsError(f"controller state: malformed content ({exc!r})") from exc
        self._k, self._xh, self._rh, self._F, self._gamma = k, xh, rh, F, gamma
        self._u_last, self.counts, self._gov_z = u_last, counts, gov_z
        self.planner, self._sol = planner, sol

    # -- the pipeline ---------------------------------------------------------------------
    def _step(self, t: object, x_meas: object, z_ref: object, pi: object) -> list:
        parsed = parse(t, x_meas, z_ref, pi, self._with_pi)
        if isinstance(parsed, str):
            return self._hold(Status.BAD_INPUT, parsed)
        t, x, z_ref, p_in = parsed
        pi_c = self._schedule(x, p_in)
        if self.governor_iters is not None:
            ref, found, solves, iters = self._govern(z_ref, x)
            self._push(self._rh, ref.x_ref)
        else:
            ref = self.planner.sample(t, z_ref, x[0])
            self._push(self._rh, ref.x_ref)
            _, found, iters = self._attempt(ref)
            solves = 1
        self.reference = ref
        level = -1.0
        if self.online is not None:
            u, status, gamma, detail = self._online_law(ref, *found)
        else:
            u, status, detail = self.backup.alone(ref.u_ff, found)
            gamma, level = 0.0, float(found.level)
            if found.certified and self.governor_iters is not None:
                self._gov_z = ref.z
            u = self._clip(u)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            u, status = self._clip(self.model.u_trim), Status.BAD_INPUT
        self._u_last = u
        if self.online is not None and self.backup is not None:
            both = self.backup.refine(u, status, detail, ref, self.deviation(ref), self.u_max)
            if both is not None:
                u, status, applied, detail, level = both
                gamma = gamma if applied else 0.0
                self._u_last = u
        return [u.copy(), int(status), float(gamma), float(ref.z), bool(ref.z != z_ref), solves,
                iters, (float(pi_c[0]), float(pi_c[1])), detail, level]

    def _schedule(self, x: np.ndarray, p_in: np.ndarray | None) -> np.ndarray:
        """Record the measurement; the sample's clipped ``pi`` (and :attr:`model_k`)."""
        self._push(self._xh, x)
        if p_in is not None:
            pi_raw = p_in
        else:
            t = self.model.pi_from_states(self._xh[0], self._xh[self.d])
            if t is NO_CONTACT:                  # inside the cavity: the sample of the last time
                if self._in_cavity is None:
                    self._in_cavity = self._scheduled(np.array(t))
                self.pi_raw, pi_c, self.model_k = self._in_cavity
                return pi_c
            pi_raw = np.array(t)
        self.pi_raw, pi_c, self.model_k = self._scheduled(pi_raw)
        return pi_c

    def _scheduled(self, pi_raw: np.ndarray) -> tuple:
        """``(pi_raw, pi_c, model)`` for the unclipped ``pi_raw`` (the arrays read-only)."""
        pi_c = self.polytope.clip(pi_raw)
        for a in (pi_raw, pi_c):
            a.flags.writeable = False
        return pi_raw, pi_c, self.polytope.model_at(pi_c)

    def _attempt(self, ref: RefPoint) -> tuple[bool, tuple, int]:
        """Decide this sample for ``ref``: ``(certified, found, iterations)`` with ``found``
        the online ``(outcome, certificate)`` or, without an online part, the backup's
        selection."""
        if self.online is not None:
            out, cert = self.solve(self.request(ref, self.model_k))
            return cert is not None and cert.ok, (out, cert), out.iterations
        sel = self.backup.select(self.deviation(ref), ref.tail)
        return sel.certified, sel, 0

    def _online_law(self, ref: RefPoint, outcome: SolveOutcome, cert: Certificate | None
                    ) -> tuple[np.ndarray, Status, float, str]:
        """The online part's command: the certified move, else the fallback law."""
        if cert is not None and cert.ok:
            sol = outcome.solution
            u = self._clip(ref.u_ff + sol.u)
            self._F, self._gamma, self._sol = sol.F, sol.gamma, sol
            if self.governor_iters is not None:
                self._gov_z = ref.z
            return u, Status.CERTIFIED, sol.gamma, outcome.solver_status
        status = (Status.FALLBACK_INFEASIBLE if outcome.kind == "infeasible"
                  else Status.FALLBACK_UNCERTIFIED)
        detail = outcome.solver_status if cert is None else cert.reason
        if self.fallback == "trim":
            u = ref.u_ff
        elif self._F is None:
            u, status = ref.u_ff, Status.NO_GAIN
        else:
            xs0 = self._xh[0] - (self._rh[0] if self.planner.shape_history else ref.x_ref)
            u = ref.u_ff + self._F @ xs0
        return self._clip(u), status, 0.0, detail

    def _govern(self, target: float, x: np.ndarray) -> tuple[RefPoint, tuple, int, int]:
        """Reference governor (see :func:`~scv_qmm.reference.govern`)."""
        last = float(x[0]) if self._gov_z is None else self._gov_z
        tally = [0, 0]

        def attempt(z: float):
            ref = self.planner.point(z)
            ok, found, iters = self._attempt(ref)
            tally[0], tally[1] = tally[0] + 1, tally[1] + iters
            return ok, (ref, found)

        ref, found = govern(target, last, attempt, self.governor_iters, retreat=float(x[0]))
        return ref, found, tally[0], tally[1]

    # -- helpers --------------------------------------------------------------------------
    def _deviations(self, ref: RefPoint) -> np.ndarray:
        """``x(k-i) - x_r(k-i)`` as the rows ``i = 0..d`` of one read-only array: once per
        sample and reference (the histories' newest entries are new arrays at every push, so
        they key the sample)."""
        x0 = self._xh[0] if self._xh else None
        r0 = self._rh[0] if self._rh else None
        c = self._devs
        if c is not None and c[0] is ref and c[1] is x0 and c[2] is r0:
            return c[3]
        devs = np.subtract(self._xh, self._rh if self.planner.shape_history else ref.x_ref)
        devs.flags.writeable = False
        self._devs = (ref, x0, r0, devs)
        return devs

    def _push(self, hist: list, x: np.ndarray) -> None:
        if not hist:
            hist.extend(x.copy() for _ in range(self.d + 1))
        else:
            hist.insert(0, x.copy())
            del hist[self.d + 1:]

    def _hold(self, status: Status, detail: str) -> list:
        """Bad input: repeat the last command (trim before the first) and hold the history."""
        if self._xh:
            self._push(self._xh, self._xh[0])
            self._push(self._rh, self._rh[0])
        u = self.model.u_trim if self._u_last is None else self._u_last
        u = self._clip(u)
        self._u_last = u
        z = float(self._rh[0][0]) if self._rh else 0.0
        return [u.copy(), int(status), 0.0, z, False, 0, 0, (0.0, 0.0), detail, -1.0]

    def _clip(self, u: np.ndarray) -> np.ndarray:
        """``u`` saturated to ``+-u_max`` (the same values as ``np.clip``)."""
        return np.minimum(np.maximum(u, self._lo), self.u_max)

    def _solution(self, d: dict) -> Solution:
        if self.solver is None:
            raise SettingsError("controller state: mode 'augmented' stores no LMI solution")
        r = self.solver.Nb.shape[1]
        vals = {}
        for k, shape in _SOL_FIELDS:
            a = np.array(d[k], dtype=float)
            want = (r, r) if shape is None else shape
            if a.shape != want:
                raise SettingsError(f"controller state: 'sol.{k}' must have shape {want}")
            vals[k] = float(a) if k == "gamma" else a
        return Solution(**vals)


def _vec(x: object, n: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=float)
    if a.shape != (n,):
        raise SettingsError(f"controller state: '{name}' entries must have {n} values")
    return a

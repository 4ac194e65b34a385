"""The QMM controller: history, scheduling, reference shaping, solve, certificate, fallback.

Sampling semantics: ``step(t_k, x_meas, z_ref)`` reads the measurement taken at ``t_k`` and
returns the command to hold over ``[t_k, t_k + Ts)``. Call it once per sample (the delayed
states are the measurements of the previous ``d`` calls; before the first call the history
is the first measurement, as the plant's constant pre-history).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model.
.. [2] Y. Lu, Y. Arkun, "Quasi-Min-Max MPC algorithms for LPV systems", Automatica 36 (2000).
.. [3] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import importlib
import math
import time

import numpy as np

from .certificate import Certificate, Solution, certify
from .exact import ExactStrategy
from .solver import SolveOutcome, SolveRequest
from .model import DesignModel
from .polytope import Polytope
from .realtime import RealtimeStrategy
from .reference import ConstantPlanner, QuinticPlanner, RateLimitPlanner, RefPoint, govern
from .settings import ControllerSettings, SettingsError
from .state import decode_state, encode_state
from .status import Status, StepResult

__all__ = ["QMMController", "STRATEGIES"]

STRATEGIES = {"exact": ExactStrategy, "realtime": RealtimeStrategy,
              "realtime_augmented": RealtimeStrategy, "exact_augmented": ExactStrategy,
              "augmented": None}
"""Solver strategy per ``ControllerSettings.mode``: ``from_settings(settings, vertices)`` and
``solve(request, previous_solution, check) -> (SolveOutcome, Certificate | None)``, plus the
attributes ``Q1h``, ``Rh``, ``Nb`` used by the certificate and ``handles_zero_deviation``;
None: the mode solves nothing online."""

CONTROLLERS = {"augmented": "augmented_controller.AugmentedController",
               "realtime_augmented": "augmented_controller.ExactAugmentedController",
               "exact_augmented": "augmented_controller.ExactAugmentedController"}
"""``mode`` values served by a subclass of :class:`QMMController` ("module.Class" in this
package, imported on first use): ``QMMController(settings)`` returns an instance of it."""

Z_REF_MAX = 1.0e4
"""Largest commanded depth magnitude [m] (beyond it a sample is BAD_INPUT: the reference plan's
arithmetic would overflow; the FMU declares it as the input's min/max)."""
X_MAX = 1.0e6
"""Largest magnitude of a measured state entry in SI units (BAD_INPUT beyond it)."""
_STATE_KEYS = ("k", "xh", "rh", "planner", "gov_z", "F", "gamma", "u_last", "counts", "sol")
_SOL_FIELDS = (("gamma", ()), ("u", (2,)), ("Q", (4, 4)), ("W", None), ("Y", (2, 4)),
               ("X", (2, 2)))


class QMMController:
    """Quasi-min-max robust MPC of the supercavitating vehicle (online mode per ``settings.mode``).

    Parameters
    ----------
    settings : ControllerSettings, optional
        Validated at construction; defaults to ``ControllerSettings()``.

    Raises
    ------
    SettingsError
        Listing every problem of ``settings.problems()``.

    Attributes
    ----------
    model : DesignModel
        The controller's own design model.
    polytope : Polytope
        Vertex set with the discrete vertex models.
    strategy : RealtimeStrategy or ExactStrategy
        Solver strategy of ``settings.mode`` (:data:`STRATEGIES`).
    build_time : float
        Wall time of the construction [s].
    """

    def __new__(cls, settings: ControllerSettings | None = None) -> "QMMController":
        """Dispatch the modes of :data:`CONTROLLERS` to their subclass."""
        mode = getattr(settings, "mode", None)
        target = CONTROLLERS.get(mode) if cls is QMMController and isinstance(mode, str) else None
        if target is not None:
            module, name = target.rsplit(".", 1)
            cls = getattr(importlib.import_module(f".{module}", __package__), name)
        return super().__new__(cls)

    def __init__(self, settings: ControllerSettings | None = None) -> None:
        t0 = time.perf_counter()
        s = ControllerSettings() if settings is None else settings
        if not isinstance(s, ControllerSettings):
            raise SettingsError(f"settings must be ControllerSettings, got {type(s).__name__}")
        probs = s.problems()
        if probs:
            raise SettingsError("invalid ControllerSettings: " + "; ".join(probs))
        self.settings = s
        self.d = s.delay
        self.u_max = s.u_max_vec
        self.model = DesignModel(V=s.V, L=s.L, R=s.R, Rn=s.Rn, m=s.m, n=s.n, sigma=s.sigma,
                                 Cx0=s.Cx0, g=s.g, k_Rc=s.k_Rc, cavitator_in_A=s.cavitator_in_A)
        self.polytope = Polytope(s.polytope, self.model, s.Ts)
        self.vertices = [(v.Phi, v.Gd, v.G) for v in self.polytope.models]
        strategy = STRATEGIES[s.mode]
        self.strategy = None if strategy is None else strategy.from_settings(s, self.vertices)
        if s.reference == "quintic":
            self.planner = QuinticPlanner(self.model, self.u_max, s.Tm, s.ff_fraction)
        elif s.reference == "rate_limit":
            self.planner = RateLimitPlanner(self.model, self.u_max, s.rate, s.Ts)
        else:
            self.planner = ConstantPlanner(self.model, self.u_max)
        self._sol0: Solution | None = None
        self.reset()
        if s.initial_gain and self.strategy is not None:
            out, cert = self._probe(self.polytope.discrete(self.polytope.weights(np.zeros(2))))
            self._sol0 = out.solution if cert is not None and cert.ok else None
            self.reset()
        self.build_time = time.perf_counter() - t0

    # -- public API -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget history, planner state, governor state and gains (back to construction)."""
        self._k = 0
        self._xh: list[np.ndarray] = []   # measurements, newest first, length d+1
        self._rh: list[np.ndarray] = []   # state references, newest first, length d+1
        self.planner = type(self.planner)(*self._planner_args())
        self._gov_z: float | None = None
        self._sol = self._sol0              # last certified solution (normalisation hint)
        self._F = None if self._sol0 is None else self._sol0.F
        self._gamma = 0.0
        self._u_last: np.ndarray | None = None
        self.counts = {s.name: 0 for s in Status}

    def initial_command(self) -> np.ndarray:
        """Command before the first sample: the trim, saturated to ``u_max`` [rad], shape (2,)."""
        return np.clip(self.model.u_trim, -self.u_max, self.u_max)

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
        """
        t_start = time.perf_counter()
        snapshot = (list(self._xh), list(self._rh))
        try:
            res = self._step(t, x_meas, z_ref, pi)
        except Exception as exc:  # last-resort guard: step() must never raise (see docs)
            self._xh, self._rh = snapshot
            res = self._hold(Status.FALLBACK_UNCERTIFIED, f"internal error: {exc!r}")
        res = StepResult(**{**res.__dict__, "solve_time": time.perf_counter() - t_start})
        self.counts[Status(res.status).name] += 1
        self._k += 1
        return res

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
            xh = [self._vec(x, 4, "xh") for x in p["xh"]]
            rh = [self._vec(x, 4, "rh") for x in p["rh"]]
            if len(xh) not in (0, self.d + 1) or len(rh) not in (0, self.d + 1):
                raise SettingsError(f"controller state: histories must hold {self.d + 1} "
                                    "entries")
            F = None if p["F"] is None else np.array(p["F"], dtype=float)
            if F is not None and F.shape != (2, 4):
                raise SettingsError("controller state: 'F' must be 2x4")
            u_last = None if p["u_last"] is None else self._vec(p["u_last"], 2, "u_last")
            counts = {s.name: int(p["counts"][s.name]) for s in Status}
            planner = type(self.planner)(*self._planner_args())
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

    # -- internals ------------------------------------------------------------------------
    def _planner_args(self) -> tuple:
        s = self.settings
        if isinstance(self.planner, QuinticPlanner):
            return (self.model, self.u_max, s.Tm, s.ff_fraction)
        if isinstance(self.planner, RateLimitPlanner):
            return (self.model, self.u_max, s.rate, s.Ts)
        return (self.model, self.u_max)

    def _solution(self, d: dict) -> Solution:
        r = self.strategy.Nb.shape[1]
        vals = {}
        for k, shape in _SOL_FIELDS:
            a = np.array(d[k], dtype=float)
            want = (r, r) if shape is None else shape
            if a.shape != want:
                raise SettingsError(f"controller state: 'sol.{k}' must have shape {want}")
            vals[k] = float(a) if k == "gamma" else a
        return Solution(**vals)

    @staticmethod
    def _vec(x: object, n: int, name: str) -> np.ndarray:
        a = np.array(x, dtype=float)
        if a.shape != (n,):
            raise SettingsError(f"controller state: '{name}' entries must have {n} values")
        return a

    def _parse(self, t: object, x_meas: object, z_ref: object, pi: object):
        """Validated ``(t, x, z_ref, pi)`` or a reason string."""
        try:
            x = np.array(x_meas, dtype=float).reshape(-1)
            tf, zf = float(t), float(z_ref)
        except (TypeError, ValueError):
            return "malformed measurement, time or reference"
        if x.shape != (4,):
            return f"measurement must have 4 entries, got {x.size}"
        if not (np.all(np.isfinite(x)) and math.isfinite(tf) and math.isfinite(zf)):
            return "non-finite measurement, time or reference"
        if abs(zf) > Z_REF_MAX or float(np.max(np.abs(x))) > X_MAX:
            return (f"reference beyond +-{Z_REF_MAX:g} m or measurement beyond +-{X_MAX:g} "
                    "(SI units): outside the vehicle model's range")
        p = None
        if self.settings.scheduling == "input":
            try:
                p = np.array(pi, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                return "malformed scheduling input pi"
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                return "scheduling input pi must be 2 finite numbers"
        return tf, x, zf, p

    def _push(self, hist: list, x: np.ndarray) -> None:
        if not hist:
            hist.extend(x.copy() for _ in range(self.d + 1))
        else:
            hist.insert(0, x.copy())
            del hist[self.d + 1:]

    def _hold(self, status: Status, detail: str) -> StepResult:
        """Bad input: repeat the last command (trim before the first) and hold the history."""
        if self._xh:
            self._push(self._xh, self._xh[0])
            self._push(self._rh, self._rh[0])
        u = self.model.u_trim if self._u_last is None else self._u_last
        u = np.clip(u, -self.u_max, self.u_max)
        self._u_last = u
        z = float(self._rh[0][0]) if self._rh else 0.0
        return StepResult(u.copy(), int(status), 0.0, 0.0, z, False, 0, 0, (0.0, 0.0), detail)

    def _begin(self, t: object, x_meas: object, z_ref: object, pi: object
               ) -> StepResult | tuple:
        """Parse the sample's inputs and record the measurement.

        Returns the held ``BAD_INPUT`` result for bad inputs, else ``(t, x, z_ref, pi_c)`` with
        the scheduling parameters clipped to the polytope (shared by every mode's ``_step``).
        The sample's unclipped ``pi`` and its weighted vertex model ``(Phi, Gd, G)`` are kept in
        ``self._pi_raw`` and ``self._current`` (the latency detector reads them too).
        """
        parsed = self._parse(t, x_meas, z_ref, pi)
        if isinstance(parsed, str):
            return self._hold(Status.BAD_INPUT, parsed)
        t, x, z_ref, p_in = parsed
        self._push(self._xh, x)
        pi_raw = p_in if p_in is not None else np.array(
            self.model.pi_from_states(self._xh[0], self._xh[self.d]))
        pi_c = self.polytope.clip(pi_raw)
        self._pi_raw = pi_raw
        self._current = self.polytope.discrete(self.polytope.weights(pi_c))
        return t, x, z_ref, pi_c

    def _step(self, t: object, x_meas: object, z_ref: object, pi: object) -> StepResult:
        begun = self._begin(t, x_meas, z_ref, pi)
        if isinstance(begun, StepResult):
            return begun
        t, x, z_ref, pi_c = begun
        current = self._current
        if self.settings.reference == "governor":
            ref, outcome, cert, solves, iters = self._govern(z_ref, x, current)
            self._push(self._rh, ref.x_ref)
        else:
            ref = self.planner.sample(t, z_ref, x[0])
            self._push(self._rh, ref.x_ref)
            req = self._request(ref, current)
            outcome, cert = self._solve(req)
            solves, iters = 1, outcome.iterations
        self._ref_k = ref  # the sample's reference point (used by the augmented subclasses)
        xs0 = self._xh[0] - (self._rh[0] if self.planner.shape_history else ref.x_ref)
        if cert is not None and cert.ok:
            sol = outcome.solution
            u = np.clip(ref.u_ff + sol.u, -self.u_max, self.u_max)
            self._F, self._gamma, self._sol = sol.F, sol.gamma, sol
            status, gamma, detail = Status.CERTIFIED, sol.gamma, outcome.solver_status
            if self.settings.reference == "governor":
                self._gov_z = ref.z
        else:
            status = (Status.FALLBACK_INFEASIBLE if outcome.kind == "infeasible"
                      else Status.FALLBACK_UNCERTIFIED)
            detail = outcome.solver_status if cert is None else cert.reason
            if self.settings.fallback == "trim":
                u = ref.u_ff
            elif self._F is None:
                u, status = ref.u_ff, Status.NO_GAIN
            else:
                u = ref.u_ff + self._F @ xs0
            u, gamma = np.clip(u, -self.u_max, self.u_max), 0.0
        if not np.all(np.isfinite(u)):
            u, status = np.clip(self.model.u_trim, -self.u_max, self.u_max), Status.BAD_INPUT
        self._u_last = u
        return StepResult(u.copy(), int(status), float(gamma), 0.0, float(ref.z),
                          bool(ref.z != z_ref), solves, iters, (float(pi_c[0]), float(pi_c[1])),
                          detail)

    def _request(self, ref: RefPoint, current: tuple) -> SolveRequest:
        if self.planner.shape_history:
            xs = [xm - xr for xm, xr in zip(self._xh, self._rh)]
        else:
            xs = [xm - ref.x_ref for xm in self._xh]
        return SolveRequest(xs, current, -self.u_max - ref.u_ff, self.u_max - ref.u_ff,
                            ref.tail)

    def _solve(self, req: SolveRequest) -> tuple[SolveOutcome, Certificate | None]:
        st = self.strategy

        def check(sol: Solution) -> Certificate:
            return certify(sol, req.xs, req.current, self.vertices, st.Q1h, st.Rh, st.Nb,
                           req.u_lo, req.u_hi, req.tail, self.settings.cert_tol)

        if not st.handles_zero_deviation and \
                float(np.linalg.norm(np.concatenate(req.xs) * np.tile(st.Dx, self.d + 1))) \
                <= self.settings.norm_floor:
            return self._solve_zero(req, check)
        return st.solve(req, self._sol, check)

    def _solve_zero(self, req: SolveRequest, check):
        """Deviation below ``norm_floor``: ``u(k|k) = 0`` with a re-used (Q, W, Y, X).

        (18') and (19) do not depend on the state and are homogeneous, so the last
        certified solution (or a probe solved at a 1 mm depth error) scaled by ``c`` with
        ``rho <= c <= min_j tail_j^2 / X_jj`` (``rho`` = the (17) quadratic form at ``u = 0``)
        satisfies (17)-(20) for this sample; it is re-certified like any solution. When no
        such ``c`` exists the problem is solved normally.
        """
        cand, iters = self._sol, 0
        if cand is None:
            out, cert = self._probe(req.current)
            if cert is None or not cert.ok:
                return self.strategy.solve(req, None, check)
            cand, iters = out.solution, out.iterations
        st, x0 = self.strategy, req.xs[0]
        Phi, Gd, _ = req.current
        m = Phi @ x0 + Gd @ req.xs[self.d]
        rho = float(x0 @ (st.Q1h @ st.Q1h) @ x0) / cand.gamma \
            + float(m @ np.linalg.solve(cand.Q, m))
        for x in req.xs[:self.d]:
            r = st.Nb.T @ x
            rho += float(r @ np.linalg.solve(cand.W, r))
        c_max = 1.0 / max(float(np.max(np.diag(cand.X) / np.maximum(req.tail**2, 1e-300))),
                          1e-300)
        c = min(max(2.0 * rho, 1e-6), c_max)
        sol = Solution(c * cand.gamma, np.zeros(2), c * cand.Q, c * cand.W, c * cand.Y,
                       c * cand.X)
        cert = check(sol)
        if not cert.ok or c <= rho:
            return self.strategy.solve(req, self._sol, check)
        return SolveOutcome("solved", sol, "below norm_floor: u(k|k) = 0", iters, 0.0), cert

    def _probe(self, current: tuple) -> tuple[SolveOutcome, Certificate | None]:
        """Solve (17)-(20) at rest with a 1 mm depth error (trim bounds) for a gain."""
        ref = ConstantPlanner(self.model, self.u_max).point(0.0)
        xs = [np.array([-1e-3, 0.0, 0.0, 0.0])] * (self.d + 1)
        req = SolveRequest(xs, current, -self.u_max - ref.u_ff, self.u_max - ref.u_ff, ref.tail)
        return self._solve(req)

    def _govern(self, target: float, x: np.ndarray, current: tuple):
        """Reference governor (see :func:`~scv_qmm.reference.govern`)."""
        last = float(x[0]) if self._gov_z is None else self._gov_z
        tally = [0, 0]

        def attempt(z: float):
            ref = self.planner.point(z)
            out, cert = self._solve(self._request(ref, current))
            tally[0], tally[1] = tally[0] + 1, tally[1] + out.iterations
            return cert is not None and cert.ok, (ref, out, cert)

        ref, out, cert = govern(target, last, attempt, self.settings.governor_iters,
                                retreat=float(x[0]))
        return ref, out, cert, tally[0], tally[1]

"""Controller modes on the stored augmented-state sets: ``"augmented"`` and ``"exact_augmented"``.

``QMMController(ControllerSettings(mode="augmented"))`` returns an :class:`AugmentedController`
(``controller.CONTROLLERS``): no LMI is solved online. Each sample forms the augmented deviation
``xi = [x(k) - x_r(k); ...; x(k-d) - x_r(k-d)]`` (deviation from the trim and the shaped
reference, exactly as the exact mode's history), selects the smallest certified member of the
stored nested sets that contains ``xi`` (:class:`~scv_qmm.augmented.NestedSets`) and applies
``u = u_ff + F(level) xi``; status 0 and ``StepResult.aug_level`` name the certifying set. Outside
every set: status 1 and the fallback law (``fallback="last_gain"``: the outermost set's gain,
``sat(u_ff + F_0 xi)``; ``"trim"``: ``sat(u_ff)``).

``mode="exact_augmented"`` (:class:`ExactAugmentedController`) runs the paper's online LK QMM
step (exact mode) and combines it with the sets: inside them, the LK command is applied only
when it contracts the current augmented member at every vertex (else the augmented law), and
whenever the LK step is not certified the augmented law replaces the LK fallback (status 0 when
a set contains ``xi``, else the LK status 1/2 with the augmented fallback law).

The stored design is loaded from ``data/augmented_<polytope>.npz`` (created by
``fmu_controller/tools/design_augmented.py``) and checked against the settings: a different
``Ts``/delay or different vertex models (``V, L, R, Rn, m, n, sigma, Cx0, cavitator_in_A``,
``polytope``) raise :class:`~scv_qmm.settings.SettingsError`; a different ``u_max`` or trim
(``g``) only changes the available margin and is handled by the margin scale.

References
----------
.. [1] Z. Wan, M. V. Kothare, Automatica 39 (2003).
.. [2] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .augmented import (MODEL_FIELDS, AugmentedDesign, NestedSets, Selection, design_path,
                        load_design, set_eigs, settings_fingerprint)
from .controller import QMMController
from .polytope import Polytope
from .reference import RefPoint, govern
from .settings import ControllerSettings, SettingsError
from .status import Status, StepResult

__all__ = ["AugmentedController", "ExactAugmentedController", "load_for"]

DESIGN_COMMAND = ".venv/bin/python fmu_controller/tools/design_augmented.py --polytope {}"
LATENCY1_COMMAND = DESIGN_COMMAND + " --latency 1"


def load_for(s: ControllerSettings, poly: Polytope, latency: int = 0) -> AugmentedDesign:
    """The shipped design of ``s.polytope`` for a command latency [samples], checked against the
    settings and its certificate.

    Raises
    ------
    SettingsError
        Missing or unusable file, design inputs that do not match the settings, or a stored set
        that fails its eigenvalue check; the message names the fields and the fix.
    """
    path = design_path(s.polytope, latency=latency)
    fix = DESIGN_COMMAND.format(s.polytope) if latency == 0 else \
        LATENCY1_COMMAND.format(s.polytope)
    try:
        des = load_design(path)
    except FileNotFoundError:
        raise SettingsError(f"mode={s.mode!r}: no stored augmented design for polytope "
                            f"{s.polytope!r} ({path.name}); create it with `{fix}`") from None
    except (OSError, ValueError, KeyError) as exc:
        raise SettingsError(f"mode={s.mode!r}: unusable design file {path.name}: {exc}; "
                            f"regenerate it with `{fix}`") from exc
    inp = des.meta.get("inputs", {})
    bad = [f"{k} (design {inp.get(k)!r}, settings {getattr(s, k)!r})"
           for k in ("polytope", "Ts") + MODEL_FIELDS if inp.get(k) != getattr(s, k)]
    if des.d != s.delay:
        bad.append(f"delay (design {des.d}, settings {s.delay})")
    if des.latency != latency:
        bad.append(f"command latency (design {des.latency}, wanted {latency})")
    want = settings_fingerprint(s, s.polytope, latency)
    if des.meta.get("fingerprint") != want:
        bad.append(f"fingerprint (design {str(des.meta.get('fingerprint'))[:12]}, settings "
                   f"{want[:12]})")
    if not bad:
        for i, v in enumerate(poly.models):
            if not all(np.allclose(a, b, rtol=1e-9, atol=1e-12) for a, b in
                       ((des.Phi[i], v.Phi), (des.Gd[i], v.Gd), (des.G[i], v.G))):
                bad.append(f"vertex model {i} (pi = {v.pi.tolist()}) differs numerically")
    if bad:
        raise SettingsError(f"mode={s.mode!r}: the stored augmented design {path.name} was made "
                            f"for other settings: {'; '.join(bad)}. Use the design's values or "
                            f"re-run the design command (`{fix}`, see docs/augmented.md)")
    models = des.vertex_models()
    for j in range(des.Q.shape[0]):
        worst = min(set_eigs(des.P[j], des.F[j], des.rho[j], models, des.margins).values())
        if not worst >= 0.0:
            raise SettingsError(f"mode={s.mode!r}: stored set {j} of {path.name} fails its "
                                f"eigenvalue check ({worst:.3g}); regenerate it with `{fix}`")
    return des


def _deviation(ctl: QMMController, ref: RefPoint) -> np.ndarray:
    """Augmented deviation ``xi`` (same deviations as the exact mode's request)."""
    if ctl.planner.shape_history:
        return np.concatenate([xm - xr for xm, xr in zip(ctl._xh, ctl._rh)])
    return np.concatenate([xm - ref.x_ref for xm in ctl._xh])


def _law(ctl, ref: RefPoint, sel: Selection) -> tuple[np.ndarray, str]:
    """Command and detail of a selection (certified member, else the documented fallback)."""
    if sel.certified:
        return ref.u_ff + sel.u, f"augmented level {sel.level:.4f}"
    detail = f"outside the augmented sets (xi' P_0 xi / a^2 = {sel.value:.4g})"
    if ctl.settings.fallback == "trim":
        return ref.u_ff.copy(), detail + ", trim"
    return ref.u_ff + sel.u, detail + ", outermost gain saturated"


class _WithSets(QMMController):
    """A controller backed by the stored nested sets of ``settings.polytope``.

    Attributes
    ----------
    design : AugmentedDesign
        The stored design (``design.meta["inputs"]`` are its inputs).
    sets : NestedSets
        Online selection.
    """

    def __init__(self, settings: ControllerSettings | None = None) -> None:
        super().__init__(settings)
        t0 = time.perf_counter()
        self.design = load_for(self.settings, self.polytope)
        self.sets = NestedSets(self.design)
        self.build_time += time.perf_counter() - t0

    def _select(self, ref: RefPoint) -> Selection:
        return self.sets.select(_deviation(self, ref), self.sets.scale(ref.tail))


class AugmentedController(_WithSets):
    """``mode="augmented"``: the offline nested augmented-state sets (see module docstring);
    no LMI is solved online (``strategy`` is None)."""

    def _solution(self, d: dict):
        raise SettingsError("controller state: mode 'augmented' stores no LMI solution")

    def _step(self, t: object, x_meas: object, z_ref: object, pi: object) -> StepResult:
        begun = self._begin(t, x_meas, z_ref, pi)
        if isinstance(begun, StepResult):
            return begun
        t, x, z_ref, pi_c = begun
        tries = 1
        if self.settings.reference == "governor":
            ref, sel, tries = self._govern_sets(z_ref, x)
            self._push(self._rh, ref.x_ref)
        else:
            ref = self.planner.sample(t, z_ref, x[0])
            self._push(self._rh, ref.x_ref)
            sel = self._select(ref)
        self._ref_k = ref  # the sample's reference point (read by the latency composition)
        u, detail = _law(self, ref, sel)
        status = Status.CERTIFIED if sel.certified else Status.FALLBACK_INFEASIBLE
        if sel.certified and self.settings.reference == "governor":
            self._gov_z = ref.z
        u = np.clip(u, -self.u_max, self.u_max)
        if not np.all(np.isfinite(u)):
            u, status = np.clip(self.model.u_trim, -self.u_max, self.u_max), Status.BAD_INPUT
        self._u_last = u
        return StepResult(u.copy(), int(status), 0.0, 0.0, float(ref.z), bool(ref.z != z_ref),
                          tries, 0, (float(pi_c[0]), float(pi_c[1])), detail,
                          float(sel.level))

    def _govern_sets(self, target: float, x: np.ndarray) -> tuple[RefPoint, Selection, int]:
        """Reference governor on the sets: the largest step whose deviation is certified."""
        last = float(x[0]) if self._gov_z is None else self._gov_z
        tally = [0]

        def attempt(z: float):
            ref = self.planner.point(z)
            sel = self._select(ref)
            tally[0] += 1
            return sel.certified, (ref, sel)

        ref, sel = govern(target, last, attempt, self.settings.governor_iters,
                          retreat=float(x[0]))
        return ref, sel, tally[0]


class ExactAugmentedController(_WithSets):
    """``mode="exact_augmented"`` / ``"realtime_augmented"``: the online LK QMM step (exact or
    real-time strategy), checked against and backed by the sets.

    Per sample, with ``xi`` the augmented deviation and ``E(s)`` the smallest stored member
    containing it (:meth:`NestedSets.select`):

    * LK step certified and ``xi`` in the sets: its command is applied only if it maps ``xi``
      into ``rho_s E(s)`` at every vertex (:meth:`NestedSets.contracts`, the augmented set as
      a contraction constraint on the online step); otherwise the augmented law replaces it.
      Status 0, ``aug_level = s``; ``gamma > 0`` iff the LK command was applied.
    * LK step certified, ``xi`` outside every set: the LK command (status 0, ``aug_level = -1``).
    * LK step not certified: the augmented law (status 0) when ``xi`` is in a set, else the LK
      status (1/2; 1 for ``NO_GAIN``) with the augmented fallback law of :func:`_law`.

    So every sample in the sets obeys the invariance and contraction of the augmented design,
    whichever law produced it (docs/augmented.md, "exact_augmented").
    """

    def _step(self, t: object, x_meas: object, z_ref: object, pi: object) -> StepResult:
        res = super()._step(t, x_meas, z_ref, pi)
        if res.status not in (Status.CERTIFIED, Status.FALLBACK_INFEASIBLE,
                              Status.FALLBACK_UNCERTIFIED, Status.NO_GAIN):
            return res                                    # bad input: held command
        ref = self._ref_k                                 # the LK step's reference point
        xi = _deviation(self, ref)
        a = self.sets.scale(ref.tail)
        sel = self.sets.select(xi, a)
        if res.status == Status.CERTIFIED:
            if not sel.certified:
                return replace(res, detail=f"LK: {res.detail}; outside the augmented sets")
            if self.sets.contracts(xi, res.u - ref.u_ff, sel.level, a):
                return replace(res, aug_level=float(sel.level),
                               detail=f"LK: {res.detail}; contracts augmented level "
                                      f"{sel.level:.4f}")
            lk = "LK command does not contract the augmented set"
        else:
            lk = f"LK: {res.detail}"
        u, detail = _law(self, ref, sel)
        u = np.clip(u, -self.u_max, self.u_max)
        if not np.all(np.isfinite(u)):
            return res
        self._u_last = u
        if sel.certified:
            status = Status.CERTIFIED
        elif res.status in (Status.CERTIFIED, Status.NO_GAIN):
            status = Status.FALLBACK_INFEASIBLE
        else:
            status = res.status
        return replace(res, u=u.copy(), status=int(status), gamma=0.0,
                       aug_level=float(sel.level), detail=f"{lk}; {detail}")

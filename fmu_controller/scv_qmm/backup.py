"""The backup part of the pipeline: the stored nested augmented-state sets.

Any solver can be combined with it (``realtime_augmented``, ``exact_augmented``), or it runs
alone (``augmented``: no LMI solved online). Per sample, with ``xi`` the augmented deviation
``[x(k) - x_r(k); ...; x(k-d) - x_r(k-d)]`` and ``E(s)`` the smallest stored member containing it
(:meth:`~scv_qmm.augmented.NestedSets.select`):

* **alone** (:meth:`AugmentedBackup.alone`): ``u = u_ff + F(level) xi``, status 0 and
  ``aug_level = s``; outside every set status 1 and the fallback law (``"last_gain"``: the
  outermost gain saturated; ``"trim"``: the feed-forward).
* **behind an online solve** (:meth:`AugmentedBackup.refine`):

  - online step certified and ``xi`` in the sets: its command is applied only if it maps ``xi``
    into ``rho_s E(s)`` at every vertex (the augmented set as a contraction constraint on the
    online step); otherwise the set's law replaces it (status 0, ``aug_level = s``; ``gamma >
    0`` iff the online command was applied);
  - online step certified, ``xi`` outside every set: the online command (``aug_level = -1``);
  - online step not certified: the set's law (status 0) when ``xi`` is in a set, else the online
    status (1/2; 1 for ``NO_GAIN``) with the set's fallback law.

So every sample in the sets obeys the invariance and contraction of the augmented design,
whichever law produced it (docs/augmented.md).

The design is loaded from ``data/augmented_<polytope>[_lat1].npz`` (made by
``fmu_controller/tools/design_augmented.py``) and checked against the settings by
:func:`load_for`: its fingerprint, delay, command latency, vertex models and every stored set's
eigenvalue certificate. A different ``u_max`` or trim only changes the available margin and is
handled by the margin scale.

References
----------
.. [1] Z. Wan, M. V. Kothare, Automatica 39 (2003).
.. [2] Predictive control of supercavitating vehicles based on time-delay LPV model.
"""
from __future__ import annotations

import numpy as np

from .augmented import (MODEL_FIELDS, AugmentedDesign, NestedSets, Selection, design_path,
                        load_design, set_eigs, settings_fingerprint)
from .polytope import Polytope
from .reference import RefPoint
from .settings import ControllerSettings, SettingsError
from .status import Status

__all__ = ["AugmentedBackup", "load_for", "DESIGN_COMMAND"]

DESIGN_COMMAND = ".venv/bin/python fmu_controller/tools/design_augmented.py --polytope {}"
LATENCY1_COMMAND = DESIGN_COMMAND + " --latency 1"
_ONLINE = (Status.CERTIFIED, Status.FALLBACK_INFEASIBLE, Status.FALLBACK_UNCERTIFIED,
           Status.NO_GAIN)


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
    bad = _mismatches(des, s, poly, latency)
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


def _mismatches(des: AugmentedDesign, s: ControllerSettings, poly: Polytope, latency: int
                ) -> list[str]:
    """What makes ``des`` a design for other settings (empty: it fits)."""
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
    return bad


class AugmentedBackup:
    """The nested augmented-state sets as a pipeline part (see module docstring).

    Parameters
    ----------
    design : AugmentedDesign
        A design checked by :func:`load_for`.
    fallback : {"last_gain", "trim"}
        Law outside every set.
    name : str
        How details name a member (``"augmented"`` / ``"latency-1 set"``); the sets are
        ``"the augmented sets"`` / ``"the latency-1 sets"``.

    Attributes
    ----------
    design : AugmentedDesign
        The stored design (``design.meta["inputs"]`` are its inputs).
    sets : NestedSets
        Online selection.
    """

    def __init__(self, design: AugmentedDesign, fallback: str, name: str = "augmented") -> None:
        self.design = design
        self.sets = NestedSets(design)
        self.fallback = fallback
        self._member = f"{name} level"
        self._outside = f"outside the {name.removesuffix(' set')} sets"

    def select(self, xi: np.ndarray, tail: np.ndarray) -> Selection:
        """Smallest certified member containing ``xi`` for the available margin ``tail``."""
        return self.sets.select(xi, self.sets.scale(tail))

    def law(self, u_ff: np.ndarray, sel: Selection) -> tuple[np.ndarray, str]:
        """Unsaturated command and detail of a selection: ``u_ff + F(level) xi`` in a set,
        else the fallback law."""
        if sel.certified:
            return u_ff + sel.u, f"{self._member} {sel.level:.4f}"
        detail = f"{self._outside} (xi' P_0 xi / a^2 = {sel.value:.4g})"
        if self.fallback == "trim":
            return u_ff.copy(), detail + ", trim"
        return u_ff + sel.u, detail + ", outermost gain saturated"

    def alone(self, u_ff: np.ndarray, sel: Selection) -> tuple[np.ndarray, Status, str]:
        """Unsaturated command, status and detail of the sets' law alone (``mode="augmented"``,
        and the latency-1 law with the feed-forward of the interval the command acts over)."""
        u, detail = self.law(u_ff, sel)
        return u, (Status.CERTIFIED if sel.certified else Status.FALLBACK_INFEASIBLE), detail

    def refine(self, u: np.ndarray, status: Status, detail: str, ref: RefPoint, xi: np.ndarray,
               u_max: np.ndarray) -> tuple[np.ndarray, Status, bool, str, float] | None:
        """Combine an online decision with the sets.

        Returns None to keep the online decision as it is, else ``(u, status, applied_online,
        detail, level)``: ``applied_online`` False means the set's law replaced the command
        (gamma 0).
        """
        if status not in _ONLINE:
            return None                                   # bad input: held command
        a = self.sets.scale(ref.tail)
        if status == Status.CERTIFIED:
            sel, contracts = self.sets.select_contracts(xi, a, u - ref.u_ff)
            if not sel.certified:
                return u, status, True, f"LK: {detail}; outside the augmented sets", -1.0
            if contracts:
                return u, status, True, (f"LK: {detail}; contracts augmented level "
                                         f"{sel.level:.4f}"), float(sel.level)
            lk = "LK command does not contract the augmented set"
        else:
            sel = self.sets.select(xi, a)
            lk = f"LK: {detail}"
        u_set, how = self.law(ref.u_ff, sel)
        u_set = np.clip(u_set, -u_max, u_max)
        if not np.all(np.isfinite(u_set)):
            return None
        if sel.certified:
            new = Status.CERTIFIED
        elif status in (Status.CERTIFIED, Status.NO_GAIN):
            new = Status.FALLBACK_INFEASIBLE
        else:
            new = status
        return u_set, new, False, f"{lk}; {how}", float(sel.level)

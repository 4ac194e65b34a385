"""Fixed-step simulator of the plant: delay buffer, step policy, outputs, state save/restore.

Step policy
-----------
``step(u, h)`` holds ``u`` over ``[t, t+h]`` and takes ``n = ceil(h/dt - 1e-9)`` equal RK4
substeps of ``h/n``: exactly ``dt`` when ``dt`` divides ``h`` (default 0.5 ms under 8 ms), else the
largest substep ``<= dt`` that divides ``h``, so the step always ends exactly at ``t + h``
(no drift).  Time is ``t_anchor + k h`` with an integer ``k`` (re-anchored when ``h`` changes).
Substeps are processed in chunks of at most ``floor(tau/(h/n))`` so that every delayed value of a
chunk lies in already stored history.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from . import compiled
from .errors import InputError, ParameterError, PlantError
from .history import DelayBuffer, UniformWindow
from .integrator import reference_substeps, substep_count
from .kernels import LinearChunk, contact_loop
from .lpv import scheduling
from .params import VehicleParams
from .planing import planing, planing_force
from .state import Snapshot, config_vector, pack, unpack

__all__ = ["PlantOutputs", "PlantSimulator", "MAX_SUBSTEPS"]

class _StepPlan(NamedTuple):
    """What a step of ``h`` needs besides its start time (:meth:`PlantSimulator._step_plan`)."""

    h: float
    dt: float
    n: int                       # substeps
    dts: float                   # h / n
    m_max: int                   # substeps per contact-free chunk (at most tau)
    knot_offsets: np.ndarray     # dts * (1..n): the knots' times less the step's start
    query_offsets: np.ndarray    # dts/2 * (0..2n): the delayed queries' times less t - tau
    knot_address: int            # data address of knot_offsets (for the compiled chunk)


MAX_SUBSTEPS = 1_000_000
"""Largest number of internal steps one ``step`` call may take (guards against absurd ``h``)."""


@dataclass(frozen=True)
class PlantOutputs:
    """Plant outputs at the current time (all plain floats except ``contact``)."""

    z: float
    """Depth [m], positive down."""
    w: float
    """Vertical velocity [m/s], positive down."""
    theta: float
    """Pitch angle [rad], positive nose-up."""
    q: float
    """Pitch rate [rad/s]."""
    F_p: float
    """Planing force per mass unit [m/s^2], positive down."""
    contact: int
    """+1 bottom wall, -1 top wall, 0 inside the cavity."""
    pi1: float
    """LPV scheduling parameter pi1 [1/s^2] (0 inside the cavity)."""
    pi3: float
    """LPV scheduling parameter pi3 [1/s^2] (0 inside the cavity)."""
    h_imm: float
    """Normalised immersion h' [-] (0 inside the cavity)."""
    alpha: float
    """Planing angle [rad] (0 inside the cavity)."""
    Rc: float
    """Cavity radius at the transom (k_Rc included) [m]."""
    dRc: float
    """Cavity radius rate at the transom (k_Rc included) [m/s]."""
    Delta: float
    """Transom offset from the delayed cavity axis [m]."""
    z_delayed: float
    """z(t - tau) [m]."""
    w_delayed: float
    """w(t - tau) [m/s]."""
    theta_delayed: float
    """theta(t - tau) [rad]."""


def _finite_vector(name: str, v: object, size: int, labels: Sequence[str]) -> list[str]:
    try:
        arr = [float(a) for a in v]  # type: ignore[union-attr]
    except (TypeError, ValueError):
        return [f"{name} = {v!r}: must be a sequence of {size} real numbers"]
    if len(arr) != size:
        return [f"{name} has {len(arr)} elements, expected {size} ({', '.join(labels)})"]
    return [f"{name}[{i}] ({labels[i]}) = {a!r}: must be finite"
            for i, a in enumerate(arr) if not math.isfinite(a)]


class PlantSimulator:
    """The supercavitating vehicle with its memory effect, stepped at fixed internal steps.

    Parameters
    ----------
    p : VehicleParams
        Vehicle parameters (validated).
    x0 : sequence of float, shape (4,)
        Initial state ``[z [m], w [m/s], theta [rad], q [rad/s]]``; also the constant
        pre-history of ``(z, w, theta)`` for ``t < t0``.
    dt : float
        Maximum internal step [s], ``0 < dt <= tau = L/V`` (default 0.5 ms).
    u_limit : None, float or (float, float)
        Optional actuator limit [rad]: inputs are clipped to ``+-u_limit`` (per input if a pair;
        ``inf`` disables one).  ``None`` (default): inputs are applied exactly as given.
    t0 : float
        Initial time [s].
    fast : bool
        Use the optimised RK4 paths (default) or the straightforward numpy RK4 (baseline and
        cross-check; same scheme, equal up to rounding).

    Raises
    ------
    ParameterError
        Listing every problem of ``p``, ``x0``, ``dt``, ``u_limit`` and ``t0``.

    References
    ----------
    .. [1] Dzielski & Kurdila (2003); .. [2] Vanek, Bokor & Balas (2007).
    """

    def __init__(self, p: VehicleParams, x0: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
                 dt: float = 0.0005, u_limit: float | Sequence[float] | None = None, *,
                 t0: float = 0.0, fast: bool = True) -> None:
        probs = p.problems() if isinstance(p, VehicleParams) else [f"p = {p!r}: not VehicleParams"]
        probs += _finite_vector("x0", x0, 4, ("z", "w", "theta", "q"))
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            probs.append(f"dt = {dt!r}: internal step must be finite and > 0 [s]")
        elif not probs and dt > p.tau:
            probs.append(f"dt = {dt!r} s: internal step must not exceed the delay "
                         f"tau = L/V = {p.tau:.6g} s")
        if not (isinstance(t0, (int, float)) and math.isfinite(t0)):
            probs.append(f"t0 = {t0!r}: initial time must be finite [s]")
        lim = None
        if u_limit is not None:
            pair = [u_limit, u_limit] if np.ndim(u_limit) == 0 else list(u_limit)  # type: ignore
            if len(pair) != 2:
                probs.append(f"u_limit = {u_limit!r}: must be None, a float or 2 floats")
            else:
                for i, v in enumerate(pair):
                    if not (isinstance(v, (int, float, np.floating)) and v > 0.0):
                        probs.append(f"u_limit[{i}] = {v!r}: actuator limit must be > 0 [rad]")
                lim = tuple(float(v) for v in pair)
        if probs:
            raise ParameterError("invalid plant configuration: " + "; ".join(probs))
        self.p = p
        self._c = p.constants
        self._force = planing_force(self._c)
        self.dt = float(dt)
        self.t0 = float(t0)
        self.x0 = np.array(x0, dtype=float)
        self.u_limit: tuple[float, float] | None = lim  # type: ignore[assignment]
        self.fast = bool(fast)
        self._tau = p.tau
        self._chunks: dict[tuple[int, float], LinearChunk] = {}
        self._grids: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._plan: _StepPlan | None = None   # the last step's _step_plan
        self._out_windows: dict[float, UniformWindow] = {}
        self._io = np.zeros(13)   # the chunk kernel's in/out numbers (compiled.linear_chunk_numpy)
        self._io_addr = compiled.address(self._io)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to ``t0``, ``x0`` and the constant pre-history (parameters unchanged)."""
        self._t_anchor, self._h, self._k = self.t0, 0.0, 0
        self._x: tuple[float, float, float, float] = tuple(self.x0.tolist())  # type: ignore
        # room for many steps beyond the delay window: the buffer drops the knots no query
        # needs only when it is full (a copy of the window), about every 25 steps of 8 ms
        cap = 8 * int(self.p.tau / self.dt) + 64
        self._buf = DelayBuffer(self.t0, self.x0[:3], capacity=cap)
        self.n_linear = 0
        """Chunks advanced entirely by the linear (contact-free) map."""
        self.n_contact = 0
        """Chunks that needed the plain-float planing path."""
        self._uni_t, self._uni_dts = self.t0, 0.0  # knots since _uni_t are spaced _uni_dts

    @property
    def time(self) -> float:
        """Current time ``t_anchor + k h`` [s]."""
        return self._t_anchor + self._k * self._h

    @property
    def x(self) -> np.ndarray:
        """Current state ``[z, w, theta, q]`` (4,) (a copy)."""
        return np.array(self._x)

    @property
    def buffer(self) -> DelayBuffer:
        """The delay history (read only by convention)."""
        return self._buf

    def _config(self) -> np.ndarray:
        return config_vector(self.p, self.dt, self.t0, self.x0.tolist(), self.u_limit)

    def get_state(self) -> bytes:
        """Full state (time, x, delay buffer, counters) as bytes; see :mod:`scv_plant.state`."""
        buf = self._buf
        s, e = buf.first_needed(self.time - self._tau - self.dt), buf.end  # older: never read
        H = buf.H
        return pack(self._config(), Snapshot(
            self._t_anchor, self._h, self._k, self._x, self.n_linear, self.n_contact,
            self._uni_t, self._uni_dts, buf.T[s:e], H[s:e, 0:3], H[s:e, 3:6], H[s:e, 6:9]))

    def set_state(self, b: bytes) -> None:
        """Restore a state from :meth:`get_state`; raises ``StateError`` (a PlantError)."""
        s = unpack(b, self._config(), self.t0, self.dt)
        self._buf.load(s.T, s.Y, s.DR, s.DL)
        self._t_anchor, self._h, self._k, self._x = s.t_anchor, s.h, s.k, s.x
        self.n_linear, self.n_contact, self._uni_t, self._uni_dts = (
            s.n_linear, s.n_contact, s.uni_t, s.uni_dts)

    # ------------------------------------------------------------------ stepping
    def _check_input(self, u: Sequence[float], h: float) -> tuple[float, float, float]:
        try:
            uf, uc = u
            uf, uc, h = float(uf), float(uc), float(h)
        except (TypeError, ValueError):
            raise InputError(f"u = {u!r}, h = {h!r}: u must be 2 real numbers "
                             f"(delta_f, delta_c) [rad] and h a real number [s]") from None
        if not (math.isfinite(uf) and math.isfinite(uc) and math.isfinite(h) and h > 0.0):
            probs = _finite_vector("u", (uf, uc), 2, ("delta_f", "delta_c"))
            if not (math.isfinite(h) and h > 0.0):
                probs.append(f"h = {h!r}: communication step must be finite and > 0 [s]")
            raise InputError("invalid step input: " + "; ".join(probs))
        if self.u_limit is not None:
            lf, lc = self.u_limit
            uf, uc = min(max(uf, -lf), lf), min(max(uc, -lc), lc)
        return uf, uc, h

    def step(self, u: Sequence[float], h: float = 0.008) -> None:
        """Advance by ``h`` holding ``u = (delta_f, delta_c)`` [rad].

        Parameters
        ----------
        u : sequence of float, shape (2,)
            Inputs, applied as given (clipped only if ``u_limit`` is set).
        h : float
            Communication step [s], > 0; any value is accepted, see the step policy above.

        Raises
        ------
        InputError
            On nonfinite ``u``, nonfinite/non-positive ``h`` or ``h > MAX_SUBSTEPS dt``
            (state unchanged).
        PlantError
            If the state became nonfinite; the state before the step is kept.
        """
        uf, uc, h = self._check_input(u, h)
        plan = self._plan
        if plan is None or plan.h != h or plan.dt != self.dt:
            plan = self._step_plan(h)
        n, dts, m_max = plan.n, plan.dts, plan.m_max
        t_s = self.time
        if h == self._h:
            anchor, k_new = self._t_anchor, self._k + 1
        else:
            anchor, k_new = t_s, 1
        t_end = anchor + k_new * h
        c = self._c
        b11, b12, b21, b22 = c.b
        cw, cq = b11 * uf + b12 * uc + c.g1, b21 * uf + b22 * uc + c.g2
        buf = self._buf
        buf.reserve(n + 1, (t_s - self._tau) - self.dt)   # the oldest query, less dt
        e0, dr0 = buf.end, buf.H[buf.end - 1, 3:6].copy()
        saved = (self.n_linear, self.n_contact, self._uni_t, self._uni_dts)
        if dts != self._uni_dts:
            self._uni_t, self._uni_dts = t_s, dts
        x, checked = self._x, True
        try:
            i = 0
            while i < n:
                m = min(n - i, m_max)
                if self.fast:
                    x, written_finite = self._chunk_fast(x, i, m, n, dts, cw, cq, t_s, t_end)
                    checked = checked and written_finite
                else:
                    with np.errstate(all="ignore"):
                        times = np.concatenate(([buf.T[buf.end - 1]],
                                                self._knots(i, m, n, t_s, t_end)))
                        x = tuple(reference_substeps(self.p, buf, np.array(x),
                                                     np.array([uf, uc]), times, dts).tolist())
                    checked = False
                i += m
            # the buffer held only finite values before the step (set_state checks them)
            ok = (math.isfinite(x[0] + x[1] + x[2] + x[3])
                  and (checked or bool(np.isfinite(buf.H[e0 - 1:buf.end]).all())))
        except (OverflowError, ZeroDivisionError, FloatingPointError):
            ok = False
        if not ok:
            buf.end = e0
            buf.H[e0 - 1, 3:6] = dr0
            self.n_linear, self.n_contact, self._uni_t, self._uni_dts = saved
            raise PlantError(f"state became nonfinite during the step from t = {t_s!r} s with "
                             f"u = ({uf!r}, {uc!r}) rad, h = {h!r} s; state kept at t = {t_s!r} s")
        self._x, self._t_anchor, self._h, self._k = x, anchor, h, k_new

    def _step_plan(self, h: float) -> _StepPlan:
        """What a step of ``h`` needs besides the time, computed once per ``h`` (the offsets
        are the products the knot and query times add to the step's start, so the times are
        the same floats)."""
        n = substep_count(h, self.dt)
        if n > MAX_SUBSTEPS:
            raise InputError(f"h = {h!r} s needs {n} internal steps of at most dt = {self.dt!r} s "
                             f"(limit {MAX_SUBSTEPS}); use a shorter communication step")
        dts = h / n
        grid = self._grids.get(n)
        if grid is None:
            if len(self._grids) > 16:
                self._grids.clear()
            grid = self._grids[n] = (np.arange(1, n + 1, dtype=float),
                                     np.arange(2 * n + 1, dtype=float))
        offsets = dts * grid[0]
        self._plan = _StepPlan(h, self.dt, n, dts, max(1, int(self._tau / dts + 1e-9)),
                               offsets, (0.5 * dts) * grid[1], compiled.address(offsets))
        return self._plan

    def _chunk(self, m: int, dts: float) -> LinearChunk:
        lc = self._chunks.get((m, dts))
        if lc is None:
            if len(self._chunks) > 16:
                self._chunks.clear()
            lc = self._chunks[(m, dts)] = LinearChunk(self._c, m, dts, self._tau)
        return lc

    def _window_start(self, lo: int, dts: float) -> int:
        """Buffer index of a uniform window starting ``lo`` knots before the newest, or -1."""
        buf = self._buf
        i0 = buf.end - 1 - lo
        if (dts == self._uni_dts and i0 >= buf.start
                and buf.T[buf.end - 1] - (lo - 0.5) * dts >= self._uni_t):
            return i0
        return -1

    def _append(self, T: np.ndarray, d0: np.ndarray, rows: np.ndarray, inner: bool) -> None:
        """Append knots ``T`` with their buffer rows ``rows`` (len(T), 9) and set the newest
        knot's right derivative (and, inside a step, its left one) to ``d0`` (3,)."""
        buf = self._buf
        H, e, nk = buf.H, buf.end, len(T)
        H[e - 1, 3:6] = d0
        if inner:
            H[e - 1, 6:9] = d0
        if nk:
            buf.T[e:e + nk] = T
            H[e:e + nk] = rows
            buf.end = e + nk

    def _knots(self, i: int, k: int, n: int, t_s: float, t_end: float) -> np.ndarray:
        """Times of knots ``i+1..i+k`` of a step of ``n`` substeps from ``t_s`` (the last
        knot of the step is ``t_end``, the integer-count time)."""
        times = t_s + self._plan.knot_offsets[i:i + k]
        if i + k == n:
            times[-1] = t_end
        return times

    def _chunk_fast(self, x, i: int, m: int, n: int, dts: float, cw: float, cq: float,
                    t_s: float, t_end: float) -> tuple[tuple, bool]:
        """Advance ``m`` substeps from knot ``i`` of the step of ``n`` from ``t_s``.

        The linear map and its screening in one kernel call (:mod:`scv_plant.compiled`: the C
        library or its numpy twin, the same bits), then, if a stage comes within
        :data:`~scv_plant.kernels.CONTACT_MARGIN` of the wall, :func:`contact_loop` from that
        substep on.
        Returns the new state and whether everything written was checked finite.
        """
        c, buf = self._c, self._buf
        lc = self._chunk(m, dts)
        i0 = self._window_start(lc.window.lo, dts)
        zd = None
        if i0 < 0:   # the history is not uniform over the window: interpolate it
            q = (t_s - self._tau) + self._plan.query_offsets[2 * i:2 * (i + m) + 1]
            with np.errstate(all="ignore"):
                zd = buf.interp_z(q)[lc.stage_time]
        io, e = self._io, buf.end
        io[0:8] = (*x, cw, cq, t_s, t_end)
        if lc.kernel is not None:
            ks = lc.kernel(
                lc.ctx, self._io_addr, self._plan.knot_address + 8 * i, n - i,
                None if zd is None else compiled.address(zd), *buf.addresses, e, i0, i > 0)
        else:
            ks = compiled.linear_chunk_numpy(lc, lc.limit, io, self._plan.knot_offsets[i:],
                                             n - i, zd, buf.T, buf.H, e, i0, i > 0)
        buf.end = e + ks
        z, w, th, qk, finite = io[8:13].tolist()
        x = (z, w, th, qk)
        if ks == m:
            self.n_linear += 1
            return x, finite == 1.0
        with np.errstate(all="ignore"):
            delayed = (lc.window.W @ buf.H[i0:i0 + lc.window.nw].reshape(-1, 3))[2 * ks:] \
                if i0 >= 0 else buf.interp(q[2 * ks:])
            Xs, Ds = contact_loop(c, x, dts, cw, cq, delayed, self._force)
            rows = np.empty((len(Xs), 9))
            if Xs:
                rows[:, 0:3] = np.array(Xs)[:, :3]
                rows[:, 3:6] = rows[:, 6:9] = Ds[1:]
            self._append(self._knots(i + ks, m - ks, n, t_s, t_end), np.array(Ds[0]), rows,
                         i + ks > 0)
        self.n_contact += 1
        return (Xs[-1] if Xs else x), False

    # ------------------------------------------------------------------ outputs
    def delayed(self) -> list[float]:
        """``[z, w, theta]`` at ``time - tau`` (same interpolation as the step uses)."""
        dts = self._uni_dts
        if dts > 0.0:
            win = self._out_windows.get(dts)
            if win is None:
                win = self._out_windows[dts] = UniformWindow(1, dts, self._tau)
            i0 = self._window_start(win.lo, dts)
            if i0 >= 0:
                j, a, b, c, d = win.first
                y0, y1 = self._buf.H[i0 + j:i0 + j + 2].tolist()
                return [a * y0[0] + b * y0[3] + c * y1[0] + d * y1[6],
                        a * y0[1] + b * y0[4] + c * y1[1] + d * y1[7],
                        a * y0[2] + b * y0[5] + c * y1[2] + d * y1[8]]
        return self._buf.value(self.time - self._tau).tolist()

    def outputs(self) -> PlantOutputs:
        """Outputs at the current time with the current delayed values (never NaN)."""
        return PlantOutputs(*self.output_values())

    def output_values(self) -> tuple:
        """The fields of :meth:`outputs` as a plain tuple, in :class:`PlantOutputs`' field order
        (``z, w, theta, q, F_p, contact, pi1, pi3, h_imm, alpha, Rc, dRc, Delta, z_delayed,
        w_delayed, theta_delayed``); no object built, for a caller reading them every step."""
        c, x = self._c, self._x
        xd = self.delayed()
        pl = planing(x, xd, self.p, self._force)
        # inside the cavity scheduling() is (0, 0) by the same force's contact decision
        pi1, pi3 = scheduling(x, xd, self.p, self._force) if pl.contact else (0.0, 0.0)
        return (x[0], x[1], x[2], x[3], pl.F_p, int(pl.contact), pi1, pi3, pl.h_imm, pl.alpha,
                c.Rc, c.dRc, pl.Delta, xd[0], xd[1], xd[2])

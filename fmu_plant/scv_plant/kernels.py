"""Optimised RK4 paths (same scheme as :func:`scv_plant.integrator.rk4_step`).

Inside the cavity (``F_p = 0``) the plant is linear time invariant with a constant input term:
``dx/dt = A4 x + c``, ``c = [0, cw, 0, cq]``.  RK4 applied to it is a fixed linear map of
``v = [x, cw, cq]``, and so are all its stage states and knot derivatives.  :class:`LinearChunk`
precomputes those maps for ``m`` substeps of ``dt`` by running RK4 on the identity matrix, so a
chunk costs one small matrix-vector product (applied, screened and written into the delay
buffer in one call by :mod:`scv_plant.compiled`).  It is *RK4 itself* (not ``expm``), so it is
equal to the stage-by-stage scheme up to rounding, and it is used only after checking that no
stage state and no knot of the chunk is within :data:`CONTACT_MARGIN` of the cavity wall.  Otherwise
the chunk continues, from the first substep that touches, with :func:`contact_loop`, plain-float
RK4 with the full planing force of :func:`scv_plant.planing.planing_force` at every stage.

References
----------
.. [1] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
.. [2] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import compiled
from .history import UniformWindow
from .params import PlantConstants
from .planing import PlaningForce, delayed_angles, planing_force

__all__ = ["CONTACT_MARGIN", "LinearChunk", "contact_loop"]

CONTACT_MARGIN = 1e-9
"""[m] A chunk takes the linear path only if every stage has ``|Delta| < Rc - R - margin``, so
rounding differences between the two paths can never flip a contact decision."""


class LinearChunk:
    """RK4 of the contact-free dynamics over ``m`` substeps of ``dt`` as one linear map.

    Parameters
    ----------
    k : PlantConstants
    m : int
        Substeps in the chunk, ``1 <= m <= floor(tau/dt)``.
    dt : float
        Substep [s].
    tau : float
        Delay [s] (for the uniform-history weights, see :class:`UniformWindow`).

    Attributes
    ----------
    G : numpy.ndarray, shape (3 + 9m + m + 4m+1, 6)
        Rows in the order the step stores them, so that one product gives the delay buffer's
        rows without rearranging: ``d(z, w, theta)/dt`` at knot 0 (3); per knot 1..m its row of
        :attr:`DelayBuffer.H <scv_plant.history.DelayBuffer.H>`, ``[z, w, theta | DR | DL]``
        (9, ``DR = DL``: no input jump inside a chunk); ``q`` at knots 1..m (m);
        ``z + L theta`` of the 4 stage states of each substep and of the last knot (4m+1).
    rows, q, screen : slice
        Where the buffer rows of knots 1..m, their ``q`` and the screening rows are in
        ``G @ v``.
    stage_time : numpy.ndarray of int, shape (4m+1,)
        Index ``j`` of the stage's time ``t0 + j dt/2`` for each screening row.
    window : UniformWindow
        Delayed-value weights on a uniform history.
    Wz, Iz : numpy.ndarray, shape (4, 4m+1)
        The delayed ``z`` of screening row ``j`` is ``sum_k Wz[k, j] Hf[Iz[k, j]]`` (in the
        order of ``k``) with ``Hf`` the window's rows of ``H`` flattened: the nonzero weights
        of ``window.W`` for the row's stage time and where their ``z`` values are.
    """

    def __init__(self, k: PlantConstants, m: int, dt: float, tau: float) -> None:
        At = np.zeros((6, 6))
        At[:4, :4] = k.A4
        At[1, 4] = At[3, 5] = 1.0
        S = np.eye(6)
        X, D, W = [], [], []
        half = 0.5 * dt

        def dl(s: np.ndarray) -> np.ndarray:
            return s[0] + k.L * s[2]

        for _ in range(m):
            k1 = At @ S
            D.append(k1[:3])
            s2 = S + half * k1
            k2 = At @ s2
            s3 = S + half * k2
            k3 = At @ s3
            s4 = S + dt * k3
            k4 = At @ s4
            W.extend([dl(S), dl(s2), dl(s3), dl(s4)])
            S = S + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            X.append(S[:4])
        D.append((At @ S)[:3])
        W.append(dl(S))
        self.m, self.dt = m, dt
        rows = [np.vstack([X[j][:3], D[j + 1], D[j + 1]]) for j in range(m)]
        self.G = np.vstack([D[0], *rows, np.array([x[3] for x in X]), np.array(W)])
        self.GT = np.ascontiguousarray(self.G.T)
        """``G`` transposed (6, 4 + 14m), the layout of the step's product
        (:func:`scv_plant.compiled.mv`)."""
        self.rows = slice(3, 3 + 9 * m)
        self.q = slice(3 + 9 * m, 3 + 10 * m)
        self.screen = slice(3 + 10 * m, 4 + 14 * m)
        j = np.arange(m)[:, None] * 2 + np.array([0, 1, 1, 2])[None, :]
        self.stage_time = np.append(j.ravel(), 2 * m)
        self.window = UniformWindow(m, dt, tau)
        # the delayed z of each screening row from the four nonzero weights of its window row
        # (columns 3i, 3i+1, 3i+3, 3i+5, ascending), at flat offsets into the window's rows
        i = self.window.interval[self.stage_time]
        cols = np.stack([3 * i, 3 * i + 1, 3 * i + 3, 3 * i + 5])
        self.Wz = np.ascontiguousarray(self.window.W[self.stage_time][np.arange(len(i)), cols])
        self.Iz = np.ascontiguousarray(9 * (cols // 3) + 3 * (cols % 3))
        self.limit = k.gap - CONTACT_MARGIN
        """Screening threshold [m]: a stage with ``|z + L theta - z(t-tau)| >= limit`` may
        touch the wall."""
        lib = compiled.LIB
        self.kernel = lib.scv_linear_chunk if lib is not None else None
        """The compiled ``scv_linear_chunk``, or None (no library: the numpy form runs)."""
        self.ctx = compiled.ChunkContext.of(self, self.limit) if lib is not None else None
        """Its context for this chunk (None without the library)."""

    def run(self, v: np.ndarray) -> np.ndarray:
        """Apply the map to ``v = [z, w, theta, q, cw, cq]``: ``G @ v`` in the step's order
        (:func:`scv_plant.compiled.mv`), shape (4 + 14m,), read through :meth:`knot_rows`,
        :attr:`q` and :attr:`screen`."""
        return compiled.mv(self.GT, v)

    def knot_rows(self, out: np.ndarray) -> np.ndarray:
        """The delay-buffer rows ``[z, w, theta | DR | DL]`` of knots 1..m (m, 9) (a view)."""
        return out[self.rows].reshape(self.m, 9)

    def split(self, out: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``out`` as ``(X (m, 4) knot states 1..m, D (m+1, 3) d(z, w, theta)/dt at knots
        0..m, S (4m+1,) z + L theta at every stage and the last knot)`` (copies)."""
        rows = self.knot_rows(out)
        X = np.column_stack([rows[:, :3], out[self.q]])
        return X, np.vstack([out[:3], rows[:, 3:6]]), out[self.screen].copy()


Knots = list[tuple[float, float, float, float]]
Derivatives = list[tuple[float, float, float]]


def contact_loop(k: PlantConstants, x: Sequence[float], dt: float, cw: float, cq: float,
                 delayed: np.ndarray, force: PlaningForce | None = None,
                 ) -> tuple[Knots, Derivatives]:
    """Plain-float RK4 with the full planing force over ``(len(delayed) - 1)//2`` substeps.

    Every stage evaluates the planing force through :func:`scv_plant.planing.planing_force`,
    with the delayed parts of the planing angle (:func:`~scv_plant.planing.delayed_angles`)
    computed once for all stage times.

    Parameters
    ----------
    k : PlantConstants
    x : sequence of float, shape (4,)
        State ``[z, w, theta, q]`` at the start knot.
    dt : float
        Substep [s].
    cw, cq : float
        Constant accelerations ``M^-1 (B u + F_grav)`` [m/s^2, rad/s^2].
    delayed : numpy.ndarray, shape (2m+1, 3)
        Delayed ``[z, w, theta]`` at the stage times ``t0 + j dt/2 - tau``, ``j = 0..2m``.
    force : callable, optional
        ``planing_force(k)``, if the caller keeps one (saves building it).

    Returns
    -------
    X : list of tuple, length m
        Knot states 1..m.
    D : list of tuple, length m+1
        ``d(z, w, theta)/dt`` at knots 0..m.
    """
    fp = force or planing_force(k)
    L, V = k.L, k.V
    a11, a12, a21, a22 = k.a
    e1, e2 = k.e1, k.e2
    zd = delayed[:, 0].tolist()
    ab, at = (a.tolist() for a in delayed_angles(delayed[:, 1], delayed[:, 2], k))
    z, w, th, q = x
    half, sixth = 0.5 * dt, dt / 6.0
    f = fp(z + L * th - zd[0], th, ab[0], at[0])[0]
    dz = w - V * th
    dw = a11 * w + a12 * q + cw + e1 * f
    dq = a21 * w + a22 * q + cq + e2 * f
    X: Knots = []
    D: Derivatives = [(dz, dw, q)]
    for j in range(1, len(zd) - 1, 2):
        z2 = z + half * dz
        w2 = w + half * dw
        t2 = th + half * q
        q2 = q + half * dq
        f = fp(z2 + L * t2 - zd[j], t2, ab[j], at[j])[0]
        dz2 = w2 - V * t2
        dw2 = a11 * w2 + a12 * q2 + cw + e1 * f
        dq2 = a21 * w2 + a22 * q2 + cq + e2 * f
        z3 = z + half * dz2
        w3 = w + half * dw2
        t3 = th + half * q2
        q3 = q + half * dq2
        f = fp(z3 + L * t3 - zd[j], t3, ab[j], at[j])[0]
        dz3 = w3 - V * t3
        dw3 = a11 * w3 + a12 * q3 + cw + e1 * f
        dq3 = a21 * w3 + a22 * q3 + cq + e2 * f
        z4 = z + dt * dz3
        w4 = w + dt * dw3
        t4 = th + dt * q3
        q4 = q + dt * dq3
        f = fp(z4 + L * t4 - zd[j + 1], t4, ab[j + 1], at[j + 1])[0]
        dz4 = w4 - V * t4
        dw4 = a11 * w4 + a12 * q4 + cw + e1 * f
        dq4 = a21 * w4 + a22 * q4 + cq + e2 * f
        z = z + sixth * (dz + 2.0 * dz2 + 2.0 * dz3 + dz4)
        w = w + sixth * (dw + 2.0 * dw2 + 2.0 * dw3 + dw4)
        th = th + sixth * (q + 2.0 * q2 + 2.0 * q3 + q4)
        q = q + sixth * (dq + 2.0 * dq2 + 2.0 * dq3 + dq4)
        f = fp(z + L * th - zd[j + 1], th, ab[j + 1], at[j + 1])[0]
        dz = w - V * th
        dw = a11 * w + a12 * q + cw + e1 * f
        dq = a21 * w + a22 * q + cq + e2 * f
        X.append((z, w, th, q))
        D.append((dz, dw, q))
    return X, D

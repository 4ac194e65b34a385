"""The QMM online LMI problem: numeric blocks and the cvxpy problem built once.

Decision variables (original coordinates): ``gamma`` (scalar), ``u`` (2,), ``Q`` (4x4
symmetric), ``W`` (r x r symmetric), ``Y`` (2x4), ``X`` (2x2 symmetric). With the state
history ``x(k), ..., x(k-d)`` (deviations), the current discrete model ``(Phi, Gd, G)`` and
``m = Phi x(k) + Gd x(k-d) + G u``:

* (17)  ``[[1, (Q1h x)', (Rh u)', m', r(k)', ..., r(k-d+1)'], [Q1h x, gamma I, ...],
  [Rh u, ., gamma I], [m, ., ., Q], [r(k), ..., W], ..., [r(k-d+1), ..., W]] >= 0``
* (18') per vertex i: the 6x6 block matrix of qmm-controller.md
* (19)  ``[[X, Y], [Y', Q]] >= 0``, ``X_jj <= tail_j^2``
* (20)  ``u_lo <= u <= u_hi``

with ``r = Nb' x``. ``Nb = I`` (``r = 4``) is the paper's form. The delayed state enters the
model only through ``Gd x(k-d)``, and the rows of every vertex ``Gd_i`` lie in a common
2-dimensional subspace (the ``A_d`` rows are multiples of ``[pi3, -pi1/V, pi1, 0]``, whose
span over the polytope is ``{e_z, [0, -1/V, 1, 0]}``). Along the 2-dimensional common null
space (``e_q`` and ``[0, V, 1, 0]``) the optimum is only approached as ``W -> inf``. The
default ``delay_weight="subspace"`` takes that limit exactly: with ``Nb`` a basis of the row
space, ``Gd = H Nb'`` and the LK term ``sum (Nb' x)' S (Nb' x)`` (``S = gamma W^-1``, 2x2);
in (18') ``A_d W -> H W`` and the off-diagonal ``Q -> Q Nb``. The alternative
``"bounded"`` keeps the 4x4 W with ``W <= w_max I``.

``Q1h``, ``Rh`` are symmetric square roots of the weights. The functions ``lmi17``,
``lmi18``, ``lmi19`` assemble these matrices numerically; they are used by the certificate
(in original coordinates) and the tests.

The cvxpy problem (:class:`ScaledProblem`) is the exact reformulation in *scaled, normalised*
coordinates: ``xs = Dx x / s`` with the fixed diagonal state scaling ``Dx`` (a congruence)
and a per-solve normalisation ``s > 0`` (see ``exact.py``). Then (original from scaled)::

    gamma = s^2 g,  u = s v,  Q = s^2 Dx^-1 Qs Dx^-1,  Y = s^2 Ys Dx^-1,  X = s^2 Xs,
    W = s^2 Ws (subspace, r is scale-free) or s^2 Dx^-1 Ws Dx^-1 (bounded)

and the input bounds are divided by ``s`` (``X`` bounds by ``s^2``). Margins
``Qs >= eps I``, ``Ws >= eps I`` (and ``Ws <= w_max I`` for "bounded") hold in these
coordinates, i.e. scale with ``s^2`` in original units, which keeps the solution homogeneous
in the error size.

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model,
   eq. (17)-(20) (with (18) corrected to (18'), see qmm-controller.md).
.. [2] Y. Lu, Y. Arkun, "Quasi-Min-Max MPC algorithms for LPV systems", Automatica 36 (2000).
.. [3] M. V. Kothare, V. Balakrishnan, M. Morari, "Robust constrained model predictive
   control using linear matrix inequalities", Automatica 32 (1996).
"""
from __future__ import annotations

import numpy as np

__all__ = ["np_bmat", "arrow", "lmi17_parts", "lmi17_diag", "lmi17", "lmi17_value", "lmi18_layout", "lmi18", "lmi19_layout",
           "lmi19", "psd_sqrt", "delay_basis", "delay_gain", "ScaledProblem"]


def psd_sqrt(M: np.ndarray) -> np.ndarray:
    """Symmetric square root of a symmetric positive semidefinite matrix."""
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.clip(lam, 0.0, None))) @ V.T


def np_bmat(rows: list[list[np.ndarray]]) -> np.ndarray:
    """``np.block`` for a list of rows of 2-D blocks, by preallocation and assignment (the same
    matrix, several times faster for the small LMI blocks; a numpy ``bmat`` for the layouts)."""
    heights = [np.shape(r[0])[0] for r in rows]
    widths = [np.shape(b)[1] for b in rows[0]]
    M = np.empty((sum(heights), sum(widths)))
    i = 0
    for h, r in zip(heights, rows):
        j = 0
        for w, b in zip(widths, r):
            M[i:i + h, j:j + w] = b
            j += w
        i += h
    return M


def arrow(border: list, diag: list, bmat, col) -> object:
    """The block layout of (17): ``[[1, b_1', ..., b_n'], [b_1, D_1, 0, ...], ..., [b_n, 0, ..., D_n]]``.

    Generic over numpy and cvxpy: ``bmat`` is :func:`np_bmat` (``np.block``) or ``cp.bmat``, ``col`` turns a
    border vector into a column (``v.reshape(-1, 1)`` / ``cp.reshape(v, (n, 1))``).
    """
    first = [col(b) for b in border]
    sizes = [D.shape[0] for D in diag]
    rows = [[np.ones((1, 1))] + [c.T for c in first]]
    for i, (ci, si) in enumerate(zip(first, sizes)):
        rows.append([ci] + [diag[i] if j == i else np.zeros((si, sj))
                            for j, sj in enumerate(sizes)])
    return bmat(rows)


def lmi17_parts(gamma, Q, W, qx, ru, m, rs: list) -> tuple[list, list]:
    """Border and diagonal blocks of (17) in its row order (numpy or cvxpy operands).

    Border ``[Q1h x(k), Rh u, m, r(k), ..., r(k-d+1)]``, diagonal ``[gamma I4, gamma I2, Q, W,
    ..., W]`` (one ``W`` per delayed block). This is the only place where (17) is written:
    :func:`lmi17` (certificate), :class:`ScaledProblem` (cvxpy) and the real-time shapes
    (``realtime.py``) assemble it from here, :func:`lmi17_value` is its Schur complement.
    """
    return [qx, ru, m, *rs], lmi17_diag(gamma, Q, W, len(rs))


def lmi17_diag(gamma, Q, W, d: int) -> list:
    """Diagonal blocks of (17): ``[gamma I4, gamma I2, Q, W, ..., W]`` (``d`` times ``W``)."""
    return [gamma * np.eye(4), gamma * np.eye(2), Q] + [W] * d


def lmi17(gamma: float, u: np.ndarray, Q: np.ndarray, W: np.ndarray, xs: list[np.ndarray],
          Phi: np.ndarray, Gd: np.ndarray, G: np.ndarray, Q1h: np.ndarray, Rh: np.ndarray,
          Nb: np.ndarray | None = None) -> np.ndarray:
    """Numeric matrix of (17).

    Parameters
    ----------
    gamma : float
        Performance bound.
    u : ndarray, shape (2,)
        First move (deviation) [rad].
    Q : ndarray, shape (4, 4)
    W : ndarray, shape (r, r)
        Delayed-term matrix on the delay subspace (``r = 4`` and ``Nb = I`` for the paper's form).
    xs : list of ndarray, shape (4,)
        ``[x(k), x(k-1), ..., x(k-d)]`` (length d+1), deviations [SI].
    Phi, Gd, G : ndarray
        Current discrete model, shapes (4, 4), (4, 4), (4, 2).
    Q1h, Rh : ndarray
        Symmetric square roots of the weights, shapes (4, 4), (2, 2).
    Nb : ndarray, shape (4, r), optional
        Basis of the delay subspace (``Gd = Gd Nb (Nb' Nb)^-1 Nb'``); identity if omitted.

    Returns
    -------
    ndarray, shape (11 + r d, 11 + r d)
    """
    d = len(xs) - 1
    Nb = np.eye(4) if Nb is None else Nb
    m = Phi @ xs[0] + Gd @ xs[d] + G @ u
    border, diag = lmi17_parts(gamma, Q, W, Q1h @ xs[0], Rh @ u, m, [Nb.T @ x for x in xs[:d]])
    return arrow(border, diag, np_bmat, lambda v: v.reshape(-1, 1))


def lmi17_value(gamma: float, u: np.ndarray, Q: np.ndarray, W: np.ndarray,
                xs: list[np.ndarray], current: tuple, Q1h: np.ndarray, Rh: np.ndarray,
                Nb: np.ndarray) -> float:
    """Schur complement value of (17): ``rho = b' D^-1 b`` over its border and diagonal blocks.

    ``rho = x'Q1h Q1h x / gamma + u'Rh Rh u / gamma + m'Q^-1 m + sum_i r_i'W^-1 r_i`` with
    ``m = Phi x(k) + Gd x(k-d) + G u``, ``r_i = Nb' x(k-i)``; for ``gamma I, Q, W > 0``, (17)
    holds iff ``rho <= 1``, and the solution scaled by ``c > 0`` (``gamma, Q, W`` times ``c``)
    satisfies it iff ``c >= rho``. With ``gamma = 1`` and a shape ``(Q0, W0)`` this is the
    real-time mode's ``phi_S(u)`` (docs/realtime.md).

    Parameters
    ----------
    gamma, u, Q, W, xs, Nb, Q1h, Rh
        As :func:`lmi17`.
    current : tuple of ndarray
        Current discrete model ``(Phi, Gd, G)``.

    Returns
    -------
    float
        ``rho`` (at ``u = 0`` the operations, hence the bits, of the controller's
        zero-deviation path).
    """
    d = len(xs) - 1
    Phi, Gd, G = current
    x0 = xs[0]
    m = Phi @ x0 + Gd @ xs[d] + G @ u
    rho = float(x0 @ (Q1h @ Q1h) @ x0) / gamma + float(u @ (Rh @ Rh) @ u) / gamma \
        + float(m @ np.linalg.solve(Q, m))
    for x in xs[:d]:
        r = Nb.T @ x
        rho += float(r @ np.linalg.solve(W, r))
    return rho


def delay_gain(Gd: np.ndarray, Nb: np.ndarray) -> np.ndarray:
    """``H`` with ``Gd = H Nb'`` (exact when the rows of ``Gd`` lie in the range of ``Nb``)."""
    return Gd @ Nb @ np.linalg.inv(Nb.T @ Nb)


def lmi18_layout(gamma, Q, W, Y, A, B, H, N, Q1h, Rh, bmat) -> object:
    """The block layout of (18'), generic over numpy (``np.block``) and cvxpy (``cp.bmat``).

    ``A, B, H``: the vertex's ``Phi``, ``G`` and delay gain (``Gd = H N'``) in the coordinates
    of ``Q, W, Y``; ``N``: the delay basis there. The only place where (18') is written.
    """
    r = N.shape[1]
    AQ = A @ Q + B @ Y
    Z4, Z4r, Zr, Z42, Zr2 = (np.zeros(s) for s in ((4, 4), (4, r), (r, r), (4, 2), (r, 2)))
    return bmat([
        [Q, Z4r, AQ.T, Q @ N, Q @ Q1h, Y.T @ Rh],
        [Z4r.T, W, W @ H.T, Zr, Z4r.T, Zr2],
        [AQ, H @ W, Q, Z4r, Z4, Z42],
        [N.T @ Q, Zr, Z4r.T, W, Z4r.T, Zr2],
        [Q1h @ Q, Z4r, Z4, Z4r, gamma * np.eye(4), Z42],
        [Rh @ Y, Zr2.T, Z42.T, Zr2.T, Z42.T, gamma * np.eye(2)]])


def lmi18(gamma: float, Q: np.ndarray, W: np.ndarray, Y: np.ndarray, Phi: np.ndarray,
          Gd: np.ndarray, G: np.ndarray, Q1h: np.ndarray, Rh: np.ndarray,
          Nb: np.ndarray | None = None) -> np.ndarray:
    """Numeric matrix of the corrected vertex LMI (18'), shape (16 + 2r, 16 + 2r).

    With ``Nb = I`` (``r = 4``) this is (18') of qmm-controller.md; with a delay-subspace
    basis ``Nb`` the delayed blocks act on ``Nb' x`` (``A_d W -> H W``, ``Q -> Q Nb``).
    """
    Nb = np.eye(4) if Nb is None else Nb
    return lmi18_layout(gamma, Q, W, Y, Phi, G, delay_gain(Gd, Nb), Nb, Q1h, Rh, np_bmat)


def lmi19_layout(X, Y, Q, bmat) -> object:
    """The block layout of (19), ``[[X, Y], [Y', Q]]`` (numpy or cvxpy)."""
    return bmat([[X, Y], [Y.T, Q]])


def lmi19(X: np.ndarray, Y: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Numeric matrix of (19), shape (6, 6)."""
    return lmi19_layout(X, Y, Q, np_bmat)


def delay_basis(Gds: list[np.ndarray], tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis of the span of the rows of all ``Gd_i`` (the delay subspace).

    Parameters
    ----------
    Gds : list of ndarray, shape (4, 4)
        Delayed-state matrices of the vertices (in the coordinates of interest).
    tol : float
        Relative singular-value threshold.

    Returns
    -------
    ndarray, shape (4, r)
        ``N`` with ``Gd_i = Gd_i N N'`` for every vertex.
    """
    stack = np.vstack(Gds)
    _, sv, Vt = np.linalg.svd(stack)
    r = int(np.sum(sv > tol * max(sv[0], 1e-300)))
    return Vt[:max(r, 1)].T.copy()


class ScaledProblem:
    """(17), (18') at every vertex, (19), (20) as one DPP cvxpy problem, built once.

    Parameters
    ----------
    vertices : list of tuple of ndarray
        Discrete vertex models ``(Phi_i, Gd_i, G_i)`` in original coordinates.
    Dx : ndarray, shape (4,)
        Diagonal state scaling (``xs = Dx * x``).
    Ns : ndarray, shape (4, r)
        Orthonormal delay basis in *scaled* coordinates (``np.eye(4)`` for the paper's W);
        the original-coordinate basis is ``Nb = Dx Ns``, so that ``Nb' x = Ns' xs``.
    Q1, R : ndarray
        Weights (4x4, 2x2), symmetric PSD / PD, original coordinates.
    d : int
        Delay in samples (number of W blocks in (17)).
    w_max : float or None
        Upper bound ``Ws <= w_max I`` (needed when ``Ns = I``; ``None``: no bound).
    eps : float
        Margins ``Qs >= eps I``, ``Ws >= eps I``.

    Attributes
    ----------
    problem : cvxpy.Problem
        The parametrised problem (``is_dcp(dpp=True)`` is checked at construction).
    """

    def __init__(self, vertices: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                 Dx: np.ndarray, Ns: np.ndarray, Q1: np.ndarray, R: np.ndarray, d: int,
                 w_max: float | None, eps: float) -> None:
        self.d = d
        r = Ns.shape[1]
        Di = 1.0 / Dx
        Q1h = psd_sqrt(Di[:, None] * Q1 * Di[None, :])
        Rh = psd_sqrt(R)
        import cvxpy as cp  # imported here: the realtime and augmented modes never need it

        self.g = g = cp.Variable(name="gamma")
        self.u = u = cp.Variable(2, name="u")
        self.Q = Q = cp.Variable((4, 4), symmetric=True, name="Q")
        self.W = W = cp.Variable((r, r), symmetric=True, name="W")
        self.Y = Y = cp.Variable((2, 4), name="Y")
        self.X = X = cp.Variable((2, 2), symmetric=True, name="X")
        self.p_r = [cp.Parameter(r, name=f"r{i}") for i in range(d)]
        self.p_qx = cp.Parameter(4, name="Q1h_x")
        self.p_free = cp.Parameter(4, name="free")
        self.p_G = cp.Parameter((4, 2), name="G")
        self.p_lo = cp.Parameter(2, name="u_lo")
        self.p_hi = cp.Parameter(2, name="u_hi")
        self.p_tail = cp.Parameter(2, nonneg=True, name="tail2")
        col = lambda v: cp.reshape(v, (v.shape[0], 1), order="F")  # noqa: E731
        m = self.p_free + self.p_G @ u
        self.M17 = M17 = arrow(*lmi17_parts(g, Q, W, self.p_qx, Rh @ u, m, self.p_r), cp.bmat,
                               col)
        cons = [0.5 * (M17 + M17.T) >> 0]
        self.M18 = []
        for Phi, Gd, G in vertices:
            As, Bs = Dx[:, None] * Phi * Di[None, :], Dx[:, None] * G
            Hs = (Dx[:, None] * Gd * Di[None, :]) @ Ns
            M18 = lmi18_layout(g, Q, W, Y, As, Bs, Hs, Ns, Q1h, Rh, cp.bmat)
            self.M18.append(M18)
            cons.append(0.5 * (M18 + M18.T) >> 0)
        self.M19 = M19 = lmi19_layout(X, Y, Q, cp.bmat)
        cons += [0.5 * (M19 + M19.T) >> 0, cp.diag(X) <= self.p_tail,
                 u >= self.p_lo, u <= self.p_hi]
        if eps > 0.0:
            cons += [Q >> eps * np.eye(4), W >> eps * np.eye(r)]
        if w_max is not None:
            cons.append(W << w_max * np.eye(r))
        self.problem = cp.Problem(cp.Minimize(g), cons)
        if not self.problem.is_dcp(dpp=True):
            raise RuntimeError("QMM problem is not DPP")  # pragma: no cover
        self.Dx, self.Di, self.Ns, self.Q1h = Dx, Di, Ns, Q1h

"""History buffer of the delayed states ``(z, w, theta)`` with cubic Hermite interpolation.

Each knot ``t_i`` stores the value ``y_i`` and two one-sided derivatives: ``DR_i`` (right
derivative, used on ``[t_i, t_i+1]``) and ``DL_i`` (left derivative, used on ``[t_i-1, t_i]``).
They differ only where the input jumps (communication points), so the interpolant is exact for
cubic polynomials on each interval and does not smear the input's kinks.  Before the initial time
the history is the constant pre-history ``y(t) = y(t_init)``.

References
----------
.. [1] B. Vanek, J. Bokor, G. Balas and R. Arndt, "Longitudinal motion control of a high-speed
   supercavitation vehicle", Journal of Vibration and Control 13 (2007) 159-184 (memory effect).
.. [2] J. Dzielski and A. Kurdila, "A benchmark control problem for supercavitating vehicles and
   an initial investigation of solutions", Journal of Vibration and Control 9 (2003) 791-804.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite", "hermite_interval", "hermite_weights", "UniformWindow", "DelayBuffer"]


def hermite(q: np.ndarray, T: np.ndarray, Y: np.ndarray, DR: np.ndarray,
            DL: np.ndarray) -> np.ndarray:
    """Piecewise cubic Hermite interpolation with one-sided knot derivatives.

    Parameters
    ----------
    q : numpy.ndarray, shape (k,)
        Query times [s]; outside ``[T[0], T[-1]]`` the end cubic is extrapolated.
    T : numpy.ndarray, shape (N,), N >= 2
        Strictly increasing knot times [s].
    Y, DR, DL : numpy.ndarray, shape (N,) or (N, c)
        Knot values, right derivatives and left derivatives [unit, unit/s].

    Returns
    -------
    numpy.ndarray, shape (k,) or (k, c)
        Interpolated values; a query equal to a knot time returns the knot value exactly.
    """
    i = np.searchsorted(T, q, side="right") - 1
    np.clip(i, 0, T.shape[0] - 2, out=i)
    t0 = T[i]
    hk = T[i + 1] - t0
    s = (q - t0) / hk
    s1 = 1.0 - s
    h00 = (1.0 + 2.0 * s) * s1 * s1
    h10 = s * s1 * s1 * hk
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = -s * s * s1 * hk
    if Y.ndim == 2:
        h00, h10, h01, h11 = h00[:, None], h10[:, None], h01[:, None], h11[:, None]
    return h00 * Y[i] + h10 * DR[i] + h01 * Y[i + 1] + h11 * DL[i + 1]


def hermite_interval(r: np.ndarray, nw: int) -> np.ndarray:
    """Window knot ``i`` starting the interval of each position ``r`` (k,) -> (k,) int: row
    ``q`` of :func:`hermite_weights` is nonzero only in its columns ``3i, 3i+1`` (value and
    right derivative of knot ``i``) and ``3i+3, 3i+5`` (value and left derivative of
    ``i+1``)."""
    return np.minimum(np.floor(r).astype(int), nw - 2)


def hermite_weights(r: np.ndarray, nw: int, hk: float) -> np.ndarray:
    """Hermite weights on a uniform window of ``nw`` knots spaced ``hk``.

    Parameters
    ----------
    r : numpy.ndarray, shape (k,)
        Query positions in knot units from the window's first knot, ``0 <= r <= nw - 1``.
    nw : int
        Number of knots in the window (>= 2).
    hk : float
        Knot spacing [s].

    Returns
    -------
    numpy.ndarray, shape (k, 3 nw)
        ``W`` with ``values = W @ H[i:i+nw].reshape(3 nw, 3)`` (rows of the reshaped window are
        ``(knot, kind)``, kind 0/1/2 = value/right/left derivative).
    """
    i = hermite_interval(r, nw)
    s = r - i
    s1 = 1.0 - s
    W = np.zeros((r.shape[0], 3 * nw))
    rows = np.arange(r.shape[0])
    W[rows, 3 * i] += (1.0 + 2.0 * s) * s1 * s1
    W[rows, 3 * i + 1] += s * s1 * s1 * hk
    W[rows, 3 * (i + 1)] += s * s * (3.0 - 2.0 * s)
    W[rows, 3 * (i + 1) + 2] += -s * s * s1 * hk
    return W


class UniformWindow:
    """Delayed-value weights when the history is a uniform grid of step ``dt``.

    With ``tau/dt = N + phi`` (``phi`` snapped to 0 within 1e-9, i.e. a shift of at most
    ``1e-9 dt`` in the query time), the queries ``t_e + j dt/2 - tau`` (``t_e`` the newest
    knot, ``j = 0..2m``) sit at fixed positions of the window of ``m + 2`` knots that starts
    ``N + 1`` knots before ``t_e``.  When ``phi = 0`` the even queries hit knots exactly.

    Parameters
    ----------
    m : int
        Substeps covered, ``1 <= m <= N``.
    dt : float
        Knot spacing [s].
    tau : float
        Delay [s], ``>= dt``.
    """

    def __init__(self, m: int, dt: float, tau: float) -> None:
        P = tau / dt
        N = int(np.floor(P + 1e-9))
        phi = max(0.0, P - N)
        if phi < 1e-9:
            phi = 0.0
        self.N, self.phi, self.m = N, phi, m
        self.lo = N + 1
        """The window starts ``lo`` knots before the newest knot."""
        self.nw = m + 2
        r = 1.0 - phi + 0.5 * np.arange(2 * m + 1)
        self.W = hermite_weights(r, self.nw, dt)
        """``(2m+1, 3 nw)`` weights of the delayed values at ``j = 0..2m``."""
        self.interval = hermite_interval(r, self.nw)
        """``(2m+1,)`` window knot starting the interval of each query (see
        :func:`hermite_interval`: the four nonzero weights of its row)."""
        w0 = self.W[0]
        i0 = int(self.interval[0])
        self.first = (i0, float(w0[3 * i0]), float(w0[3 * i0 + 1]),
                      float(w0[3 * i0 + 3]), float(w0[3 * i0 + 5]))
        """Query ``j = 0`` as ``(knot offset in window, w_value, w_DR, w_value', w_DL')``."""


class DelayBuffer:
    """Growable knot store of ``(z, w, theta)`` over at least the delay window.

    Parameters
    ----------
    t_init : float
        Initial time [s]; queries ``<= t_init`` return the constant pre-history.
    y_init : array_like, shape (3,)
        Initial ``[z, w, theta]`` (the pre-history).
    capacity : int
        Initial number of knot slots (grows on demand).
    """

    def __init__(self, t_init: float, y_init, capacity: int = 128) -> None:
        self.t_init = float(t_init)
        self.y_init = np.array(y_init, dtype=float).reshape(3)
        cap = max(int(capacity), 4)
        self._alloc(cap)
        self.load(np.array([self.t_init]), self.y_init[None, :], np.zeros((1, 3)),
                  np.zeros((1, 3)))

    # ------------------------------------------------------------------ storage
    def _alloc(self, cap: int) -> None:
        self.T = np.empty(cap)
        self.H = np.empty((cap, 9))
        """Knot data ``[Y (3) | DR (3) | DL (3)]`` per row: a window ``H[i:j]`` reshaped to
        ``(3 (j-i), 3)`` is a view with rows ``(knot, kind)`` and columns ``(z, w, theta)``."""
        self.addresses = (self.T.ctypes.data, self.H.ctypes.data)
        """Data addresses of ``T`` and ``H`` (for the compiled step, which writes knots)."""

    @property
    def Y(self) -> np.ndarray:
        """Knot values ``(cap, 3)`` (view)."""
        return self.H[:, 0:3]

    @property
    def DR(self) -> np.ndarray:
        """Right derivatives ``(cap, 3)`` (view)."""
        return self.H[:, 3:6]

    @property
    def DL(self) -> np.ndarray:
        """Left derivatives ``(cap, 3)`` (view)."""
        return self.H[:, 6:9]

    @property
    def size(self) -> int:
        """Number of live knots."""
        return self.end - self.start

    def live(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Views ``(T, Y, DR, DL)`` of the live knots, oldest first."""
        s, e = self.start, self.end
        return self.T[s:e], self.H[s:e, 0:3], self.H[s:e, 3:6], self.H[s:e, 6:9]

    def load(self, T, Y, DR, DL) -> None:
        """Replace the content by the given knots (copied; caller validated them)."""
        n = len(T)
        if n > self.T.shape[0]:
            self._alloc(2 * n)
        self.T[:n] = T
        self.H[:n, 0:3], self.H[:n, 3:6], self.H[:n, 6:9] = Y, DR, DL
        self.start, self.end = 0, n

    def first_needed(self, t_oldest_query: float) -> int:
        """Index of the knot at or before ``t_oldest_query`` (or the oldest live knot)."""
        s, e = self.start, self.end
        return s + max(0, int(np.searchsorted(self.T[s:e], t_oldest_query, side="right")) - 1)

    def reserve(self, n_new: int, t_oldest_query: float) -> None:
        """Make room for ``n_new`` knots, dropping knots not needed for queries at
        ``>= t_oldest_query`` only when space runs out.

        The knot at or before ``t_oldest_query`` is kept, so every later query sees the same
        intervals as before: dropping is invisible to the results.
        """
        if self.end + n_new <= self.T.shape[0]:
            return
        s, e = self.first_needed(t_oldest_query), self.end
        n = e - s
        cap = self.T.shape[0]
        if n + n_new > cap // 2:
            cap = 2 * (n + n_new)
        T, H = self.T, self.H
        self._alloc(cap)
        self.T[:n], self.H[:n] = T[s:e], H[s:e]
        self.start, self.end = 0, n

    # ------------------------------------------------------------------ queries
    def interp(self, q: np.ndarray) -> np.ndarray:
        """Delayed ``[z, w, theta]`` at the times ``q`` (k,) -> (k, 3)."""
        q = np.asarray(q, dtype=float)
        if self.end - self.start < 2:
            return np.broadcast_to(self.y_init, (q.shape[0], 3)).copy()
        T, Y, DR, DL = self.live()
        out = hermite(q, T, Y, DR, DL)
        pre = q <= self.t_init
        if pre.any():
            out[pre] = self.y_init
        return out

    def interp_z(self, q: np.ndarray) -> np.ndarray:
        """Delayed ``z`` only at the times ``q`` (k,) -> (k,) (fast contact screening)."""
        s, e = self.start, self.end
        if e - s < 2:
            return np.full(q.shape[0], self.y_init[0])
        H = self.H
        out = hermite(q, self.T[s:e], H[s:e, 0], H[s:e, 3], H[s:e, 6])
        if q[0] <= self.t_init:
            out[q <= self.t_init] = self.y_init[0]
        return out

    def value(self, t: float) -> np.ndarray:
        """Delayed ``[z, w, theta]`` at one time ``t`` [s] -> (3,)."""
        return self.interp(np.array([t]))[0]

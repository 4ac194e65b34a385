"""Scheduling polytopes, vertex weights and zero-order-hold discretisation of each vertex.

Two vertex sets are offered (qmm-controller.md, "Design model"):

``"box"``  the paper's box ``pi1 in [0, 865.625]``, ``pi3 in [0, 1416.35]`` with the bilinear
           weights of eq. (12); vertex order ``(lo, lo), (hi, lo), (lo, hi), (hi, hi)``.
``"hull"`` the 5-vertex hull of the reachable ``(pi1, pi3)`` curves for ``k_Rc`` in 0.8..1.2
           (counter-clockwise); weights are barycentric in a fan triangulation from vertex 0.

The discrete vertex model holds the delayed state over the sample::

    x(k+1) = Phi_i x(k) + Gd_i x(k-d) + G_i u(k),
    [Phi_i, Gd_i, G_i] = top rows of expm([[A_i, A_di, B], [0, 0, 0], [0, 0, 0]] T).

References
----------
.. [1] Predictive control of supercavitating vehicles based on time-delay LPV model, eq. (11)-(12).
.. [2] C. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23 (1978).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .matrix_exp import expm
from .model import DesignModel

__all__ = ["BOX_VERTICES", "HULL_VERTICES", "Polytope", "VertexModel", "zoh_delay"]

PI1_MAX = 865.625
PI3_MAX = 1416.35
BOX_VERTICES = np.array([[0.0, 0.0], [PI1_MAX, 0.0], [0.0, PI3_MAX], [PI1_MAX, PI3_MAX]])
HULL_VERTICES = np.array([[794.6, 0.0], [967.5, 354.5], [925.8, 950.8], [419.7, 634.6],
                          [-8.3, 0.0]])


def zoh_delay(A: np.ndarray, A_d: np.ndarray, B: np.ndarray, T: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH discretisation with the delayed state and the input held over one sample.

    Parameters
    ----------
    A, A_d : ndarray, shape (n, n)
        Continuous current- and delayed-state matrices [1/s].
    B : ndarray, shape (n, m)
        Continuous input matrix.
    T : float
        Sample time [s].

    Returns
    -------
    Phi, Gd : ndarray, shape (n, n)
    G : ndarray, shape (n, m)
    """
    n, mu = B.shape
    Mbig = np.zeros((2 * n + mu, 2 * n + mu))
    Mbig[:n, :n] = A
    Mbig[:n, n:2 * n] = A_d
    Mbig[:n, 2 * n:] = B
    E = expm(Mbig * T)
    return E[:n, :n].copy(), E[:n, n:2 * n].copy(), E[:n, 2 * n:].copy()


@dataclass(frozen=True)
class VertexModel:
    """Continuous and discrete matrices of one polytope vertex.

    Attributes
    ----------
    pi : ndarray, shape (2,)
        ``(pi1, pi3)`` of the vertex.
    A, A_d, B : ndarray
        Continuous matrices, shapes (4, 4), (4, 4), (4, 2).
    Phi, Gd, G : ndarray
        Discrete matrices over one sample, shapes (4, 4), (4, 4), (4, 2).
    """

    pi: np.ndarray
    A: np.ndarray
    A_d: np.ndarray
    B: np.ndarray
    Phi: np.ndarray
    Gd: np.ndarray
    G: np.ndarray


class Polytope:
    """Vertex set of the scheduling parameters with clipping and convex weights.

    Parameters
    ----------
    kind : {"box", "hull"}
        Vertex set (see module docstring).
    model : DesignModel
        Design model providing ``A(pi)``, ``A_d(pi)``, ``B``.
    T : float
        Sample time [s] for the ZOH vertex models.
    """

    def __init__(self, kind: str, model: DesignModel, T: float) -> None:
        if kind == "box":
            self.vertices = BOX_VERTICES.copy()
        elif kind == "hull":
            self.vertices = HULL_VERTICES.copy()
        else:
            raise ValueError(f"unknown polytope {kind!r}; use 'box' or 'hull'")
        self.kind = kind
        self._lo, self._hi = BOX_VERTICES[0].tolist(), BOX_VERTICES[3].tolist()
        self.models = []
        for p1, p3 in self.vertices:
            A, Ad, B = model.A(p1, p3), model.A_d(p1, p3), model.B
            Phi, Gd, G = zoh_delay(A, Ad, B, T)
            self.models.append(VertexModel(np.array([p1, p3]), A, Ad, B, Phi, Gd, G))
        self._Phi = np.stack([v.Phi for v in self.models])
        self._Gd = np.stack([v.Gd for v in self.models])
        self._G = np.stack([v.G for v in self.models])
        n = len(self.models)
        self._flat = np.concatenate([self._Phi.reshape(n, 16), self._Gd.reshape(n, 16),
                                     self._G.reshape(n, 8)], axis=1)  # one product per sample

    def clip(self, pi: np.ndarray) -> np.ndarray:
        """Nearest point of the polytope to ``pi`` (box: per-coordinate clipping)."""
        pi = np.asarray(pi, dtype=float)
        if self.kind == "box":           # np.clip(pi, lo, hi), per coordinate in floats
            return np.array([lo if p < lo else (hi if p > hi else p) for p, lo, hi in
                             zip(pi.tolist(), self._lo, self._hi)])
        if self._in_hull(pi):
            return pi
        best, best_d = pi, np.inf
        V = self.vertices
        for i in range(len(V)):
            a, b = V[i], V[(i + 1) % len(V)]
            t = np.clip(np.dot(pi - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            c = a + t * (b - a)
            d = float(np.dot(pi - c, pi - c))
            if d < best_d:
                best, best_d = c, d
        return best

    def _in_hull(self, pi: np.ndarray) -> bool:
        V = self.vertices
        for i in range(len(V)):
            a, b = V[i], V[(i + 1) % len(V)]
            if (b[0] - a[0]) * (pi[1] - a[1]) - (b[1] - a[1]) * (pi[0] - a[0]) < -1e-9:
                return False
        return True

    def weights(self, pi: np.ndarray) -> np.ndarray:
        """Convex vertex weights ``eta`` reproducing a point ``pi`` of the polytope.

        Parameters
        ----------
        pi : ndarray, shape (2,)
            Point of the polytope (clip first).

        Returns
        -------
        ndarray, shape (n_vertices,)
            Non-negative weights summing to one with ``eta @ vertices = pi``.
        """
        pi = np.asarray(pi, dtype=float)
        if self.kind == "box":
            p1, p3 = pi.tolist()
            s1 = (p1 - self._lo[0]) / (PI1_MAX - self._lo[0])
            s3 = (p3 - self._lo[1]) / (PI3_MAX - self._lo[1])
            return np.array([(1 - s1) * (1 - s3), s1 * (1 - s3), (1 - s1) * s3, s1 * s3])
        V = self.vertices
        eta = np.zeros(len(V))
        for i in range(1, len(V) - 1):
            T = np.column_stack([V[i] - V[0], V[i + 1] - V[0]])
            lam = np.linalg.solve(T, pi - V[0])
            if lam.min() >= -1e-9 and lam.sum() <= 1 + 1e-9:
                lam = np.clip(lam, 0.0, 1.0)
                lam = lam / max(1.0, lam.sum())
                eta[0], eta[i], eta[i + 1] = 1.0 - lam.sum(), lam[0], lam[1]
                return eta
        raise ValueError(f"pi = {pi} is outside the hull; clip it first")

    def model_at(self, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``discrete(weights(pi))`` for a point of the polytope (clip first), read-only (the
        controller keeps the model of the cavity's ``pi`` across samples)."""
        model = self.discrete(self.weights(pi))
        for a in model:
            a.flags.writeable = False
        return model

    def discrete(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weighted discrete model ``(Phi, Gd, G) = sum_i eta_i (Phi_i, Gd_i, G_i)``."""
        m = np.asarray(eta, dtype=float) @ self._flat   # = tensordot(eta, ., 1) per matrix
        return m[:16].reshape(4, 4), m[16:32].reshape(4, 4), m[32:].reshape(4, 2)

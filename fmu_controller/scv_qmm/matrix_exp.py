"""The matrix exponential in numpy: scaling and squaring with Pade approximants [1].

The controller needs ``expm`` for the zero-order hold of each polytope vertex (a 10x10 matrix
per vertex, at construction). This is Higham's algorithm [1], the one behind
``scipy.linalg.expm``: the degree ``m`` in (3, 5, 7, 9, 13) is the smallest whose
``theta_m`` bounds the 1-norm (backward error below the unit roundoff), else the matrix is
scaled by ``2^-s`` to ``theta_13`` and the result squared ``s`` times. Written here so that a
run does not import scipy (0.15-0.3 s of the FMU's start-up); agreement with scipy's
``expm`` is tested (tests/unit/controller/test_qmm_matrix_exp.py).

References
----------
.. [1] N. J. Higham, "The scaling and squaring method for the matrix exponential revisited",
   SIAM J. Matrix Anal. Appl. 26(4) (2005), Table 2.3 and Algorithm 2.3.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["expm"]

_THETA = ((3, 1.495585217958292e-2), (5, 2.539398330063230e-1), (7, 9.504178996162932e-1),
          (9, 2.097847961257068e0))
_THETA13 = 5.371920351148152e0
_B = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0,
        110880.0, 3960.0, 90.0, 1.0),
    13: (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
         129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
         40840800.0, 960960.0, 16380.0, 182.0, 1.0),
}


def expm(A: np.ndarray) -> np.ndarray:
    """``exp(A)`` of a square float matrix (Higham 2005, Algorithm 2.3).

    Raises
    ------
    ValueError
        ``A`` is not square or not finite.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"expm: a square matrix is needed, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError("expm: the matrix is not finite")
    n = A.shape[0]
    eye = np.eye(n)
    norm = float(np.abs(A).sum(axis=0).max()) if n else 0.0
    for m, theta in _THETA:
        if norm <= theta:
            return _pade(A, m, eye)
    s = max(0, math.ceil(math.log2(norm / _THETA13)))
    X = _pade(A / 2.0**s, 13, eye)
    for _ in range(s):
        X = X @ X
    return X


def _pade(A: np.ndarray, m: int, eye: np.ndarray) -> np.ndarray:
    """``r_m(A) = (V - U)^-1 (V + U)`` of the diagonal Pade approximant of degree ``m``."""
    b = _B[m]
    A2 = A @ A
    if m < 13:
        powers = [eye, A2]
        while len(powers) < (m + 1) // 2:
            powers.append(powers[-1] @ A2)
        U = A @ sum(b[2 * k + 1] * P for k, P in enumerate(powers))
        V = sum(b[2 * k] * P for k, P in enumerate(powers))
    else:
        A4 = A2 @ A2
        A6 = A4 @ A2
        U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4
                 + b[3] * A2 + b[1] * eye)
        V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 \
            + b[0] * eye
    return np.linalg.solve(V - U, V + U)

"""E_orth (paper Eq. 1): the two diagonals of every control quad are orthogonal."""

from __future__ import annotations

import numpy as np

from checker_cad.solve.residuals.base import Term, vertex_cols

__all__ = ["OrthTerm", "diagonal_cos"]


def diagonal_cos(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed cosine of the angle between the diagonals of each quad.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64

    Returns
    -------
    (m,) float64
        ``d1 . d2 / (|d1| |d2|)`` with ``d1 = v0 - v2`` and ``d2 = v1 - v3``; NaN where a
        diagonal has zero length.
    """
    d1 = V[F[:, 0]] - V[F[:, 2]]
    d2 = V[F[:, 1]] - V[F[:, 3]]
    den = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.einsum("ij,ij->i", d1, d2) / den


class OrthTerm(Term):
    """Residual ``r_k = (v_k1 - v_k3) . (v_k2 - v_k4)`` per quad ``k`` (one row each).

    Parameters
    ----------
    F : (m, 4) int64
        Control quads.
    """

    name = "orth"
    hard = True

    def __init__(self, F: np.ndarray) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        m = self.F.shape[0]
        self.n_rows = m
        # row k: columns of v0, v1, v2, v3 (3 each) -> (m, 12)
        self.cols = vertex_cols(self.F).reshape(m, 12).ravel()
        self.rows = np.repeat(np.arange(m, dtype=np.int64), 12)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F = self.F
        d1 = V[F[:, 0]] - V[F[:, 2]]
        d2 = V[F[:, 1]] - V[F[:, 3]]
        r = np.einsum("ij,ij->i", d1, d2)
        # dr/dv0 = d2, dr/dv1 = d1, dr/dv2 = -d2, dr/dv3 = -d1
        vals = np.stack([d2, d1, -d2, -d1], axis=1).ravel()
        return r, vals

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        F = self.F
        d1 = V[F[:, 0]] - V[F[:, 2]]
        d2 = V[F[:, 1]] - V[F[:, 3]]
        return np.einsum("ij,ij->i", d1, d2)

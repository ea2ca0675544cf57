"""Closeness terms: to the input positions, or point-to-plane to a reference surface."""

from __future__ import annotations

from typing import Callable

import numpy as np

from checker_cad.solve.residuals.base import Term, vertex_cols

__all__ = ["AnchorTerm"]


class AnchorTerm(Term):
    """Residual ``v_i - p_i`` (three rows per vertex): stay near target positions ``P``.

    Parameters
    ----------
    P : (k, 3) float64
        Target positions.
    vertices : (k,) int64
        The vertices that are pulled to ``P``.
    name : str
    """

    hard = False
    identity = True

    def __init__(self, P: np.ndarray, vertices: np.ndarray, name: str = "close") -> None:
        self.name = name
        self.P = np.array(P, dtype=np.float64).reshape(-1, 3)
        self.vertices = np.asarray(vertices, dtype=np.int64)
        k = self.vertices.shape[0]
        self.n_rows = 3 * k
        self.cols = vertex_cols(self.vertices).ravel()
        self.rows = np.arange(3 * k, dtype=np.int64)
        self._vals = np.ones(3 * k)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (V[self.vertices] - self.P).ravel(), self._vals

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return (V[self.vertices] - self.P).ravel()

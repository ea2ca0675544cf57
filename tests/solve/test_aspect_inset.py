"""The aspect guard with a joint gap (``aspect_inset``) holds the black plates as cut: each
rectangle side |d| / 2 less the gap, in the input's units whatever the mesh's scale."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import SolverError
from checker_cad.mesh import QuadMesh
from checker_cad.solve import optimize


def _plates(V: np.ndarray, F: np.ndarray, g: float) -> np.ndarray:
    """Aspect of each black plate as cut: sides |d1| / 2 - g and |d2| / 2 - g."""
    a = 0.5 * np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1) - g
    b = 0.5 * np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1) - g
    return np.maximum(a, b) / np.minimum(a, b)


def _rhombi(nx: int, ny: int, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Rhombi of edges (1, r) and (-1, r), gently bumped: diagonals 2 and 2 r, so the black
    rectangles' aspect is near 1 / r."""
    i, j = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="ij")
    x, y = i - j, r * (i + j)
    z = 0.05 * np.sin(x) * np.cos(2.0 * y)
    V = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


@pytest.mark.parametrize("unit", [1.0, 1000.0])
def test_guard_holds_the_plates_as_cut(unit):
    V, F = _rhombi(4, 3, 1.0 / 3.5)
    V = V * unit  # rectangles near 3.5, plates as cut near 3.9
    g = 0.04 * unit
    A = 3.6
    before = _plates(V, F, g)
    rect = np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1) / np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1)
    assert np.maximum(rect, 1 / rect).max() < A < before.max()  # only the plates are over
    res = optimize(QuadMesh(V, F), aspect_limit=A, aspect_inset=g, planar=0.0, max_iter=60,
                   close=1.0)
    assert res.success
    after = _plates(res.V, F, g)
    assert after.max() <= A * (1 + 1e-8)
    # without the inset the plates are not held (the rectangles alone are)
    plain = optimize(QuadMesh(V, F), aspect_limit=A, planar=0.0, max_iter=60, close=1.0)
    assert _plates(plain.V, F, g).max() > A * (1 + 1e-3)


def test_bad_inset_refused(grid):
    V, F = grid(2, 2)
    with pytest.raises(SolverError, match="aspect_inset"):
        optimize(QuadMesh(V, F), aspect_limit=4.0, aspect_inset=-1.0, max_iter=1)

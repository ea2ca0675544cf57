"""The white-face planarity figures of checker_cad.solve.residuals.planar."""

from __future__ import annotations

import numpy as np

from checker_cad.solve.residuals.planar import max_ring_planarity, ring_planarity
from checker_cad.solve.residuals.stars import white_quads

from .conftest import grid_mesh


def _svd_planarity(Q: np.ndarray) -> np.ndarray:
    """Largest corner distance from the least-squares plane of each 4-point ring, by SVD
    (independent of the eigen-solve used by the package)."""
    C = Q - Q.mean(axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(C)
    return np.abs(np.einsum("ksj,kj->ks", C, vt[:, -1, :])).max(axis=1)


def test_max_ring_planarity_is_the_maximum_over_all_rings():
    V, F = grid_mesh(30, 24, amp=0.25, bump=1.2, seed=2)
    ring = white_quads(F, V.shape[0], boundary=False).poly
    rng = np.random.default_rng(7)
    flat = V.copy()
    flat[:, 2] = 0.0
    nearly = flat + np.concatenate([np.zeros((len(V), 2)), rng.normal(scale=1e-9, size=(len(V), 1))], 1)
    one_bad = flat.copy()
    one_bad[ring[57, 2], 2] = 0.3  # a single non-planar white face among flat ones
    for X in (V, flat, nearly, one_bad):
        for lam in (0.5, 0.3):
            full = ring_planarity(X, ring, lam)[0]
            assert max_ring_planarity(X, ring, lam) == full.max()  # the same number
            ref = _svd_planarity(X[ring]).max() * (1.0 - lam)
            assert abs(full.max() - ref) <= 1e-12 + 1e-9 * ref
    assert max_ring_planarity(V, ring[:0]) == 0.0

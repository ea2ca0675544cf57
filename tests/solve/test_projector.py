"""The triangle-mesh projector of the optimizer (checker_cad.solve.projector)."""

from __future__ import annotations

import numpy as np

from checker_cad.solve.projector import (
    TriangleMeshProjector,
    closest_point_on_triangles,
    quads_to_triangles,
)

from .conftest import grid_mesh


def _brute_force_distance(V: np.ndarray, F: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Exact distance of each point to every triangle, the smallest kept (independent)."""
    T = quads_to_triangles(F)
    A, B, C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    out = np.empty(P.shape[0])
    for i, p in enumerate(P):
        Q = closest_point_on_triangles(np.repeat(p[None], len(T), 0), A, B, C)
        out[i] = np.sqrt(((Q - p) ** 2).sum(axis=1)).min()
    return out


def test_max_distance_equals_the_maximum_of_all_distances():
    V, F = grid_mesh(14, 11, amp=0.3, bump=1.5, seed=4)
    rng = np.random.default_rng(5)
    proj = TriangleMeshProjector(V, F)
    # near the surface (an optimised mesh), off it, and a few far away
    for P in (V + rng.normal(scale=0.05, size=V.shape),
              V + rng.normal(scale=0.6, size=V.shape),
              np.concatenate([V, rng.uniform(-20, 30, (7, 3))])):
        full = proj.distance(P)
        assert proj.max_distance(P) == full.max()  # the same number, not an estimate
        exact = _brute_force_distance(V, F, P)
        assert np.all(full >= exact - 1e-12)  # each candidate distance bounds the true one
        assert abs(full.max() - exact.max()) <= 1e-9 * max(exact.max(), 1.0)
    assert proj.max_distance(np.zeros((0, 3))) == 0.0

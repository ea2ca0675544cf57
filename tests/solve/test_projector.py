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


def _candidates_by_search(proj: TriangleMeshProjector, P: np.ndarray) -> np.ndarray:
    """The k nearest triangle centroids of every point, by a full sort (independent)."""
    d = np.linalg.norm(P[:, None, :] - proj.centroid[None, :, :], axis=2)
    return np.sort(np.argsort(d, axis=1, kind="stable")[:, :proj.k], axis=1)


def test_repeated_projections_reuse_their_candidates_exactly():
    """The closeness term projects the same vertices at every step: points that moved less
    than their margin keep their k candidates (re-sorted, not queried again), and every
    projection equals a fresh one, bit for bit, with the same candidates as a full search."""
    V, F = grid_mesh(14, 11, amp=0.3, bump=1.5, seed=4)
    rng = np.random.default_rng(7)
    proj = TriangleMeshProjector(V, F)
    queried: list[int] = []
    query = proj._query

    def counting(P, pool):
        queried.append(P.shape[0])
        return query(P, pool)

    proj._query = counting  # type: ignore[method-assign]
    P = V.copy()
    per_call = []
    for scale in (0.0, 0.05, 1e-3, 1e-5, 1e-7, 0.3):
        P = P + rng.normal(scale=scale, size=P.shape)
        queried.clear()
        foot, nrm = proj(P)
        per_call.append(sum(queried))
        fresh = TriangleMeshProjector(V, F)
        f2, n2 = fresh._project(P)
        assert np.array_equal(foot, f2) and np.array_equal(nrm, n2)
        _, idx = proj._candidates(P)
        assert np.array_equal(np.sort(idx, axis=1), _candidates_by_search(proj, P))
    n = V.shape[0]
    assert per_call[0] == n  # the first call queries every point
    # the small moves re-query (almost) no point, the large one most
    assert max(per_call[3:5]) < 0.1 * n and per_call[-1] > 0.5 * n


def test_report_reuses_the_closeness_projector_of_the_same_mesh():
    V, F = grid_mesh(6, 5, amp=0.3, bump=1.5, seed=1)
    proj = TriangleMeshProjector(V, F)
    assert TriangleMeshProjector.of(V, F, proj) is proj
    assert TriangleMeshProjector.of(V.copy(), F, proj) is not proj  # other arrays: a new one
    assert TriangleMeshProjector.of(V, F, None).source[0] is V

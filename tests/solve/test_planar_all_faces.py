"""E_plan on every white face: boundary ones, n-gons of irregular vertices, exempt ones."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import SolverError
from checker_cad.solve import optimize
from checker_cad.solve.residuals.stars import white_quads


def star_mesh(k: int = 5, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``k`` quads round one interior vertex of valence ``k``, gently curved and jittered."""
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * np.arange(2 * k) / (2 * k)
    r = np.where(np.arange(2 * k) % 2 == 0, 1.0, 1.5)
    V = np.concatenate([np.zeros((1, 3)), np.stack([r * np.cos(a), r * np.sin(a), 0 * a], 1)])
    V[:, 2] = 0.15 * (V[:, 0] ** 2 - 0.5 * V[:, 1] ** 2)
    V[1:, :2] += rng.normal(scale=0.05, size=(2 * k, 2))
    F = np.array([[0, 1 + 2 * j, 2 + 2 * j, 1 + (2 * j + 2) % (2 * k)] for j in range(k)])
    return V, F


def svd_planarity(Q: np.ndarray) -> float:
    C = Q - Q.mean(axis=0)
    n = np.linalg.svd(C)[2][-1]
    e = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
    return float(np.abs(C @ n).max() / e)


def test_ngon_windows_make_the_pentagon_flat():
    V, F = star_mesh(5)
    wq = white_quads(F, len(V), boundary=True, ngons=True)
    assert np.count_nonzero(wq.center == 0) == 5  # five windows of the valence-5 ring
    assert np.count_nonzero(white_quads(F, len(V), boundary=True).center == 0) == 0
    res = optimize(V, F, planar=1.0, planar_boundary=True, planar_ngons=True, max_iter=60)
    assert res.success and res.max_abs_cos <= 1e-10
    # independent check: the centre's white face is a homothetic copy of its ring of five
    ring = np.unique(F[:, [1, 3]])  # the centre's edge neighbours
    assert ring.size == 5
    # order the ring by angle round the centre in its tangent plane
    P = res.V[ring] - res.V[0]
    ang = np.arctan2(P[:, 1], P[:, 0])
    assert svd_planarity(res.V[ring[np.argsort(ang)]]) <= 1e-8
    # without planar_ngons the pentagon stays bent
    res0 = optimize(V, F, planar=1.0, planar_boundary=True, max_iter=60)
    P0 = res0.V[ring] - res0.V[0]
    assert svd_planarity(res0.V[ring[np.argsort(np.arctan2(P0[:, 1], P0[:, 0]))]]) > 1e-6


def test_exempt_white_faces_leave_the_rows():
    V, F = star_mesh(5)
    all_ = optimize(V, F, planar=1.0, planar_boundary=True, planar_ngons=True, max_iter=0)
    ex = optimize(V, F, planar=1.0, planar_boundary=True, planar_ngons=True, max_iter=0,
                  planar_exempt=[0])
    assert all_.extra["n_planar_faces"] - ex.extra["n_planar_faces"] == 5
    mask = np.zeros(len(V), dtype=bool)
    mask[[0, 1]] = True
    ex2 = optimize(V, F, planar=1.0, planar_boundary=True, planar_ngons=True, max_iter=0,
                   planar_exempt=mask)
    assert ex2.extra["n_planar_faces"] < ex.extra["n_planar_faces"]
    with pytest.raises(SolverError, match="out of range"):
        optimize(V, F, planar=1.0, planar_exempt=[len(V) + 3], max_iter=0)

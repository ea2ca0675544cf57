"""E_plan on the chord convention's boundary white faces (``planar_boundary="chord"``) and
on the pentagon of a valence-5 vertex: the faces the pattern builds are the faces made flat."""

from __future__ import annotations

import numpy as np

from checker_cad.mesh import QuadMesh, checkerboard_pattern
from checker_cad.mesh.topology import chord_keeps_vertex
from checker_cad.solve import optimize
from checker_cad.solve.residuals.stars import white_quads
from tests.solve.test_planar_all_faces import star_mesh, svd_planarity


def boundary_fan(k: int = 3, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``k`` quads round a boundary vertex (valence ``k + 1``), curved and jittered."""
    rng = np.random.default_rng(seed)
    a = np.pi * np.arange(2 * k + 1) / (2 * k)
    r = np.where(np.arange(2 * k + 1) % 2 == 0, 1.0, 1.5)
    V = np.concatenate([np.zeros((1, 3)), np.stack([r * np.cos(a), r * np.sin(a), 0 * a], 1)])
    V[1:, :2] += rng.normal(scale=0.05, size=(2 * k + 1, 2))
    V[:, 2] = 0.2 * (V[:, 0] ** 2 - 0.4 * V[:, 1] ** 2) + 0.05 * V[:, 0] * V[:, 1]
    F = np.array([[0, 1 + 2 * j, 2 + 2 * j, 3 + 2 * j] for j in range(k)])
    return V, F


def white_of(V: np.ndarray, F: np.ndarray, v: int, boundary: str, corners=None) -> np.ndarray:
    """The corners of control vertex ``v``'s white face, as the pattern builds it."""
    p = checkerboard_pattern(QuadMesh(V, F), boundary=boundary, corners=corners)
    j = int(np.flatnonzero(np.asarray(p.white_vertex) == v)[0])
    return p.vertices[p.white[j]]


def test_chord_window_of_a_valence_4_boundary_vertex_is_made_flat():
    V, F = boundary_fan(3)
    wq = white_quads(F, len(V), boundary="chord")
    assert sorted(wq.poly.ravel().tolist()) == [1, 3, 5, 7]  # one window: the 4 neighbours, not 0
    before = white_of(V, F, 0, "chord")
    assert len(before) == 4 and svd_planarity(before) > 1e-3
    res = optimize(V, F, planar=1.0, planar_boundary="chord", max_iter=80)
    assert res.success
    after = white_of(res.V, F, 0, "chord")
    assert svd_planarity(after) <= 1e-8
    # the exact face [v, p1..p4] of the same mesh is still bent: a different panel
    assert svd_planarity(white_of(res.V, F, 0, "vertex")) > 1e-6
    # without the boundary rows the chord face stays bent
    res0 = optimize(V, F, planar=1.0, planar_boundary=False, max_iter=80)
    assert svd_planarity(white_of(res0.V, F, 0, "chord")) > 1e-6


def test_pentagon_is_flat_with_the_chord_boundary():
    V, F = star_mesh(5)
    # the star's outline turns by about 36-72 deg at its vertices: which of them are corners
    # (keep their vertex) is decided once, on the input, for E_plan and the pattern alike
    corners = np.flatnonzero(chord_keeps_vertex(V, F))
    assert 0 < corners.size < 10
    res = optimize(V, F, planar=1.0, planar_boundary="chord", planar_ngons=True,
                   planar_corners=corners, max_iter=60)
    assert res.success and res.max_abs_cos <= 1e-10
    pent = white_of(res.V, F, 0, "chord", corners)
    assert len(pent) == 5 and svd_planarity(pent) <= 1e-8
    # the boundary white faces: triangles of edge points, or closed through the corners
    p = checkerboard_pattern(QuadMesh(res.V, F), boundary="chord", corners=corners)
    sizes = sorted(len(w) for w in p.white)
    assert sizes[-1] == 5 and set(sizes[:-1]) <= {3, 4} and 3 in sizes
    assert max(svd_planarity(p.vertices[w]) for w in p.white) <= 1e-8
    # the default (corners decided on the input) is the same set
    res2 = optimize(V, F, planar=1.0, planar_boundary="chord", planar_ngons=True, max_iter=60)
    np.testing.assert_allclose(res2.V, res.V, atol=1e-12)

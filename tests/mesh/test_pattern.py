import warnings

import numpy as np
import pytest

from checker_cad.errors import NotBipartiteWarning
from checker_cad.mesh import checkerboard_pattern, pattern_metrics, quad_areas
from checker_cad.mesh.metrics import black_corner_angles
from checker_cad.mesh.primitives import grid, rhombic_grid, torus


def polygon_area_2d(P):
    x, y = P[:, 0], P[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize("lam", [0.5, 0.3, 0.8])
def test_planar_pattern_tiles_control_mesh_exactly(lam):
    rng = np.random.default_rng(3)
    m = grid(5, 4)
    V = m.V.copy()
    V[:, :2] += 0.15 * rng.standard_normal((m.n_vertices, 2))
    m = m.copy(V)
    p = checkerboard_pattern(m, lam=lam)
    assert p.n_black == m.n_faces and p.n_white == m.n_vertices
    P = p.vertices
    black = np.array([polygon_area_2d(P[b]) for b in p.black])
    white = np.array([polygon_area_2d(P[w]) for w in p.white])
    assert np.all(black > 0) and np.all(white > 0)  # CCW like the control mesh
    control = np.array([polygon_area_2d(V[f]) for f in m.F])
    assert np.isclose(black.sum() + white.sum(), control.sum())
    # black parallelogram area is 2 lam (1 - lam) times the control quad area
    assert np.allclose(black, 2 * lam * (1 - lam) * control)


def test_black_faces_are_parallel_to_diagonals():
    m = rhombic_grid(3, 3, angle_deg=50)
    V = m.V.copy()
    V[:, 2] = 0.1 * V[:, 0] ** 2
    m = m.copy(V)
    p = checkerboard_pattern(m, lam=0.35)
    Q = p.vertices[p.black]
    F = m.F
    d1 = V[F[:, 2]] - V[F[:, 0]]
    d2 = V[F[:, 3]] - V[F[:, 1]]
    # points on edges (v0,v1) and (v1,v2) share v1: their difference is parallel to v2 - v0
    s01 = Q[:, 1] - Q[:, 0]
    s12 = Q[:, 2] - Q[:, 1]
    assert np.allclose(np.cross(s01, d1), 0, atol=1e-12)
    assert np.allclose(np.cross(s12, d2), 0, atol=1e-12)
    assert np.all(np.linalg.norm(s01, axis=1) > 0.1)


def test_rhombic_grid_gives_rectangles_of_the_right_aspect():
    m = rhombic_grid(4, 3, angle_deg=60)
    p = checkerboard_pattern(m)
    ang = black_corner_angles(p.vertices, p.black)
    assert np.allclose(ang, 90.0, atol=1e-9)
    met = pattern_metrics(p, m)
    assert met.max_abs_cos < 1e-12
    assert np.isclose(met.aspect_min, np.sqrt(3)) and np.isclose(met.aspect_max, np.sqrt(3))


def test_square_grid_lambda_changes_aspect():
    m = grid(3, 3)
    for lam in (0.5, 0.25):
        met = pattern_metrics(checkerboard_pattern(m, lam=lam), m)
        assert met.max_angle_dev_deg < 1e-9
        assert np.isclose(met.aspect_max, max(lam, 1 - lam) / min(lam, 1 - lam))


def test_boundary_white_faces_include_the_vertex():
    m = grid(2, 2)
    p = checkerboard_pattern(m)
    corner = int(np.flatnonzero(p.white_vertex == 0)[0])
    w = p.white[corner]
    assert w.size == 3  # corner vertex + two edge midpoints
    assert np.allclose(p.vertices[w[0]], m.V[0])
    interior = int(np.flatnonzero(p.white_vertex == 4)[0])
    assert p.white[interior].size == 4


def test_closed_mesh_pattern_counts_and_area():
    m = torus(8, 6)
    p = checkerboard_pattern(m)
    assert p.vertices.shape[0] == m.edges.shape[0]
    assert all(w.size == 4 for w in p.white)
    # Varignon: black area = half the (planar-ish) quad area, measured by the diagonal cross product
    Q = p.vertices[p.black]
    black_area = 0.5 * np.linalg.norm(np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]), axis=1)
    assert np.allclose(black_area, 0.5 * quad_areas(m.V, m.F))


def test_non_bipartite_warns_and_uses_half():
    m = torus(5, 4)
    with pytest.warns(NotBipartiteWarning):
        p = checkerboard_pattern(m, lam=0.3)
    assert p.lam == 0.5 and not p.bipartite
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p2 = checkerboard_pattern(m, lam=0.5)
    e = m.edges
    assert np.allclose(p2.vertices[: e.shape[0]], 0.5 * (m.V[e[:, 0]] + m.V[e[:, 1]]))


@pytest.mark.parametrize("lam", [1.5, 0.0, 1.0, -0.2, float("nan")])
def test_bad_lambda(lam):
    from checker_cad.errors import ParameterError

    with pytest.raises(ParameterError, match="strictly between 0 and 1"):
        checkerboard_pattern(grid(1, 1), lam=lam)


def test_round_trip_dict():
    from checker_cad.mesh import Pattern

    p = checkerboard_pattern(grid(2, 3), lam=0.4)
    q = Pattern.from_dict(p.to_dict())
    assert np.array_equal(q.black, p.black) and np.allclose(q.vertices, p.vertices)
    assert all(np.array_equal(a, b) for a, b in zip(p.white, q.white)) and q.lam == 0.4

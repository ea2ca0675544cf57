"""Exact Z[sqrt3] predicates against float references on random lattice configurations."""

from __future__ import annotations

import numpy as np

from checker_cad.tiling.geometry2d import (
    cross_z3,
    is_lattice_point,
    loop_self_intersections,
    orient,
    points_in_polygon,
    segments_intersect,
)
from checker_cad.tiling.lattice import DIRECTIONS_4D, to_xy
from checker_cad.tiling.shapes import dodecagon

RNG = np.random.default_rng(7)


def _random_points(n: int, span: int = 6) -> np.ndarray:
    return RNG.integers(-span, span + 1, size=(n, 4))


def test_cross_matches_float_and_orient_is_exact():
    u, v = _random_points(2000), _random_points(2000)
    a, b = cross_z3(u, v)
    fu, fv = to_xy(u), to_xy(v)
    ref = fu[:, 0] * fv[:, 1] - fu[:, 1] * fv[:, 0]
    assert np.allclose(a + b * np.sqrt(3), ref, atol=1e-9)
    # an exactly collinear triple whose float evaluation is not exactly zero
    p = np.array([0, 0, 0, 0])
    q = np.array([7, 4, 4, 7]) * 3
    r = 2 * q
    assert orient(p, q, r) == 0
    s = orient(p, q, r + np.array([0, 0, 0, 1]))
    assert s == 1
    # agreement with floats where floats are unambiguous
    P, Q, R = _random_points(3000), _random_points(3000), _random_points(3000)
    o = orient(P, Q, R)
    fp, fq, fr = to_xy(P), to_xy(Q), to_xy(R)
    fl = (fq[:, 0] - fp[:, 0]) * (fr[:, 1] - fp[:, 1]) - (fq[:, 1] - fp[:, 1]) * (fr[:, 0] - fp[:, 0])
    clear = np.abs(fl) > 1e-7
    assert np.array_equal(o[clear], np.sign(fl[clear]).astype(np.int64))


def test_segments_intersect_cases():
    O = np.zeros(4, dtype=np.int64)
    E = DIRECTIONS_4D
    # crossing at (1, 0): direction-0 edge and a vertical edge from (1, -sqrt3)
    a0 = np.array([1, 0, 0, -1])
    assert segments_intersect(O, E[0], a0, a0 + E[3])
    # touching at an endpoint, collinear overlap, disjoint collinear, parallel
    assert segments_intersect(O, E[0], E[0], E[0] + E[3])
    assert segments_intersect(O, 2 * E[0], E[0], 3 * E[0])
    assert not segments_intersect(O, E[0], 2 * E[0], 3 * E[0])
    assert not segments_intersect(O, E[0], E[3], E[3] + E[0])
    # disjoint, not parallel
    assert not segments_intersect(O, E[1], E[0], E[0] + E[2])


def test_points_in_polygon_against_float():
    V = dodecagon(3).vertices4d()
    P = _random_points(4000, span=12)
    where = points_in_polygon(P, V)
    from matplotlib.path import Path as MPath

    inside = MPath(to_xy(V)).contains_points(to_xy(P))
    # distance to the boundary, to skip points on or extremely near it
    xy, W = to_xy(P), to_xy(V)
    Wn = np.roll(W, -1, 0)
    AB = Wn - W
    t = np.clip(np.einsum("nkc,kc->nk", xy[:, None] - W[None], AB) / np.sum(AB * AB, 1), 0, 1)
    d = np.linalg.norm(xy[:, None] - (W[None] + t[..., None] * AB[None]), axis=-1).min(1)
    clear = d > 1e-6
    assert np.array_equal(where[clear] == 1, inside[clear])
    assert np.all(where[~clear] == 0)
    assert points_in_polygon(V, V).tolist() == [0] * len(V)


def test_loop_self_intersections_and_lattice():
    V = dodecagon(2).vertices4d()
    assert len(loop_self_intersections(V)) == 0
    eight = np.cumsum(DIRECTIONS_4D[[0, 3, 6, 9, 6, 9, 0, 3]], axis=0)
    eight = np.vstack([np.zeros(4, dtype=np.int64), eight[:-1]])
    bad = loop_self_intersections(eight)
    assert len(bad) > 0 and all(j - i != 1 for i, j in bad.tolist())
    assert is_lattice_point(V).all()
    assert not is_lattice_point([1, 0, 0, 0]) and is_lattice_point([1, 0, 0, 1])


def test_boundary_layer_imports_stay_light():
    import subprocess
    import sys

    code = (
        "import sys; import checker_cad.tiling.boundary, checker_cad.tiling.shapes, "
        "checker_cad.tiling.outline, checker_cad.tiling.edit, checker_cad.io.pattern2d, "
        "checker_cad.render.pattern2d; "
        "heavy = [m for m in ('ortools', 'ezdxf', 'matplotlib', 'build123d', 'OCP', 'cadquery') "
        "if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_split_pinched_vertices():
    from checker_cad.mesh import QuadMesh
    from checker_cad.tiling.geometry2d import split_pinched_vertices

    # two unit squares touching at vertex 2 only (a bow tie), plus an unused vertex 7
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 1, 0], [2, 2, 0], [1, 2, 0],
                  [9, 9, 9]], dtype=float)
    F = np.array([[0, 1, 2, 3], [2, 4, 5, 6]])
    V2, F2 = split_pinched_vertices(V, F)
    assert len(V2) == 8  # vertex 2 split in two, vertex 7 dropped
    assert np.allclose(V2[F2], V[F])  # every corner keeps its position
    QuadMesh(V2, F2)  # now manifold
    # a manifold grid keeps its vertex count and shared vertices
    G = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])
    Vg = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], dtype=float)
    V3, F3 = split_pinched_vertices(Vg, G)
    assert len(V3) == 6 and F3[0, 1] == F3[1, 0] and F3[0, 2] == F3[1, 3]

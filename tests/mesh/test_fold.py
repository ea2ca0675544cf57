"""Folding non-flat white faces into flat triangles: ids kept, area and corners preserved."""

from __future__ import annotations

import numpy as np

from checker_cad.mesh import checkerboard_pattern, white_planarity
from checker_cad.mesh.fold import fold_white_faces
from checker_cad.mesh.primitives import height_field


def _area(P: np.ndarray, face: np.ndarray) -> float:
    """Area of the fan triangulation from the face's first corner."""
    Q = P[face]
    return float(sum(0.5 * np.linalg.norm(np.cross(Q[i] - Q[0], Q[i + 1] - Q[0]))
                     for i in range(1, len(Q) - 1)))


def test_fold_makes_the_listed_faces_flat_and_keeps_every_other_id():
    mesh = height_field(5, 4, lambda x, y: 0.4 * np.sin(3 * x) * np.cos(2 * y))
    pat = checkerboard_pattern(mesh)
    pl = white_planarity(pat.vertices, pat.white)
    bad = np.flatnonzero(pl > 1e-6)
    assert len(bad) > 3
    chosen = bad[::2]
    out, pieces = fold_white_faces(pat, chosen)
    assert set(pieces) == set(chosen.tolist())
    new_pl = white_planarity(out.vertices, out.white)
    assert np.all(new_pl[[i for ids in pieces.values() for i in ids]] < 1e-12)
    untouched = [j for j in range(pat.n_white) if j not in pieces]
    for j in untouched:  # same face at the same index
        assert np.array_equal(out.white[j], pat.white[j])
    for j, ids in pieces.items():
        w = pat.white[j]
        assert ids[0] == j and len(ids) == len(w) - 2
        assert all(out.white_vertex[i] == pat.white_vertex[j] for i in ids)
        # the triangles cover the face: the same corners, the fan's area
        corners = set(np.concatenate([out.white[i] for i in ids]).tolist())
        assert corners == set(w.tolist())
        assert sum(_area(out.vertices, out.white[i]) for i in ids) == \
            np.float64(_area(pat.vertices, w)).item()
    assert out.n_white == pat.n_white + sum(len(v) - 1 for v in pieces.values())
    assert np.array_equal(out.black, pat.black)


def test_triangles_are_left_alone():
    mesh = height_field(2, 2, lambda x, y: x * y)
    pat = checkerboard_pattern(mesh)
    tri = [j for j, w in enumerate(pat.white) if len(w) == 3]
    assert tri  # the corner vertices of the grid
    out, pieces = fold_white_faces(pat, tri)
    assert pieces == {} and out.n_white == pat.n_white

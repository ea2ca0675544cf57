"""The chord convention of the boundary white faces (issue 14): flat by construction."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import ParameterError
from checker_cad.mesh import QuadMesh, checkerboard_pattern
from checker_cad.mesh.primitives import height_field


def fit_planarity(Q: np.ndarray) -> float:
    """Largest distance of the points from their best-fit plane / their mean edge (SVD)."""
    C = Q - Q.mean(axis=0)
    n = np.linalg.svd(C)[2][-1]
    return float(np.abs(C @ n).max() / np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean())


def dome(nu: int = 6, nv: int = 5) -> QuadMesh:
    """A doubly curved grid: every boundary row is a curved polyline."""
    return height_field(nu, nv, lambda x, y: 0.04 * (x - 3.0) ** 2 + 0.03 * (y - 2.5) ** 2 + 0.01 * x * y)




def test_chord_faces_drop_the_vertex_except_at_corners():
    m = dome()
    exact, chord = checkerboard_pattern(m), checkerboard_pattern(m, boundary="chord")
    bmask = m.boundary_vertex_mask
    val = np.bincount(m.F.ravel(), minlength=m.n_vertices)
    corners = bmask & (val == 1)
    E = m.edges.shape[0]
    # only the four corners keep a pattern vertex of their own
    assert chord.vertices.shape[0] == E + int(corners.sum())
    assert exact.vertices.shape[0] == E + int(bmask.sum())
    wv = np.asarray(chord.white_vertex)
    for w, v in zip(chord.white, wv):
        if corners[v]:
            assert len(w) == 3 and w[0] >= E  # [v, p1, p2]
            np.testing.assert_allclose(chord.vertices[w[0]], m.V[v])
        elif bmask[v]:
            assert len(w) == 3 and w.max() < E  # edge points only: a triangle, flat
    # the interior white faces and the black ones are the same as the exact pattern's
    inner = ~bmask[wv]
    for a, b in zip(np.array(chord.white, dtype=object)[inner], np.array(exact.white, dtype=object)[inner]):
        np.testing.assert_allclose(chord.vertices[a], exact.vertices[b])
    np.testing.assert_allclose(chord.vertices[chord.black], exact.vertices[exact.black])
    # the exact faces of the curved boundary are bent; the chord ones cannot be
    bent = [fit_planarity(exact.vertices[w]) for w, v in zip(exact.white, exact.white_vertex)
            if bmask[v] and not corners[v]]
    assert min(bent) > 1e-4
    assert chord.to_dict()["white_boundary"] == "chord"
    assert type(chord).from_dict(chord.to_dict()).boundary == "chord"


def test_chord_pattern_is_watertight_and_its_edge_joins_the_edge_points():
    m = dome()
    p = checkerboard_pattern(m, boundary="chord")
    faces = [*p.black, *p.white]
    edges = {}
    for f in faces:
        for a, b in zip(f, np.roll(f, -1)):
            edges[frozenset((int(a), int(b)))] = edges.get(frozenset((int(a), int(b))), 0) + 1
    assert set(edges.values()) <= {1, 2}
    seg = p.boundary_segments()
    assert len(seg) == sum(1 for c in edges.values() if c == 1)
    # one closed loop: every outer vertex in two outer edges
    assert set(np.bincount(seg.ravel()).tolist()) <= {0, 2}
    # the outer edge joins midpoints of boundary control edges (and the corners): the gap to
    # the control polygon at a boundary vertex v is |v - (p1 + p3) / 2| = |(x + y)/2 - v| / 2
    be = {frozenset(e) for e in map(tuple, m.edges[np.asarray(m.boundary_vertex_mask)[m.edges].all(axis=1)].tolist())}
    E = m.edges.shape[0]
    for a, b in seg:
        for q in (a, b):
            assert q >= E or frozenset(m.edges[q].tolist()) in be
    # covered area (projected on the height field's xy plane: exact for any polygon): the
    # exact pattern's minus one small triangle [p1, v, p3] per dropped boundary vertex
    def area(pp):
        tot = 0.0
        for f in [*pp.black, *pp.white]:
            x, y = pp.vertices[np.asarray(f)][:, :2].T
            tot += 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        return tot
    lost = area(checkerboard_pattern(m)) - area(p)
    assert lost == pytest.approx(0.0, abs=1e-9)  # a flat grid boundary loses nothing in xy


def test_unknown_boundary_convention_is_refused():
    with pytest.raises(ParameterError, match="boundary"):
        checkerboard_pattern(dome(), boundary="cut")


def test_projected_faces_are_flat_and_no_farther_than_the_chord():
    m = dome()
    exact = checkerboard_pattern(m)
    proj = checkerboard_pattern(m, boundary="projected")
    chord = checkerboard_pattern(m, boundary="chord")
    assert proj.vertices.shape == exact.vertices.shape  # the same faces, one vertex moved
    bmask = m.boundary_vertex_mask
    val = np.bincount(m.F.ravel(), minlength=m.n_vertices)
    n_moved = 0
    for wp, we, v in zip(proj.white, exact.white, proj.white_vertex):
        assert np.array_equal(wp, we)
        if not bmask[v]:
            continue
        if val[v] == 1:  # corners stay
            np.testing.assert_allclose(proj.vertices[wp[0]], m.V[v])
            continue
        Q = proj.vertices[wp]
        assert fit_planarity(Q) <= 1e-12  # flat by construction (valence 3)
        assert fit_planarity(exact.vertices[we]) > 1e-4
        # moved off v towards the chord p1 p3, never past its distance to it
        p1, p3, q = Q[1], Q[-1], m.V[v]
        d = p3 - p1
        to_chord = np.linalg.norm((q - p1) - np.dot(q - p1, d) / np.dot(d, d) * d)
        move = np.linalg.norm(Q[0] - q)
        assert 0 < move <= to_chord + 1e-12
        n_moved += 1
    assert n_moved == int((bmask & (val == 2)).sum())
    assert proj.to_dict()["white_boundary"] == "projected"
    assert len(chord.vertices) < len(proj.vertices)

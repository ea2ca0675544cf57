"""Mitred joints and the clash check, re-checked with manifold3d and plain numpy."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

manifold3d = pytest.importorskip("manifold3d")

from checker_cad.errors import ExportError, ParameterError  # noqa: E402
from checker_cad.fabrication import thicken_pattern  # noqa: E402
from checker_cad.fabrication.clash import check_clashes, find_clashes  # noqa: E402
from checker_cad.fabrication.joints import make_panels, mitre_panels  # noqa: E402
from checker_cad.mesh import checkerboard_pattern  # noqa: E402

from tests.fabrication.test_panels import grid_mesh, grid_normals, signed_volume  # noqa: E402

BEND, T = 3e-4, 8.0


@pytest.fixture(scope="module")
def curved():
    pattern = checkerboard_pattern(grid_mesh(6, 5, bend=BEND))
    return pattern, grid_normals(pattern.vertices, BEND)


def _curved(bend):
    pattern = checkerboard_pattern(grid_mesh(6, 5, bend=bend))
    return pattern, grid_normals(pattern.vertices, bend)


def _solid(p):
    return manifold3d.Manifold(manifold3d.Mesh64(np.ascontiguousarray(p.V), np.ascontiguousarray(p.F, np.uint64)))


def _edge_pairs(panels):
    """(a, b, v, w): panels a, b share the pattern edge v-w."""
    owner = {}
    for p in panels:
        r = p.pattern_face.tolist()
        for v, w in zip(r, r[1:] + r[:1]):
            owner.setdefault((min(v, w), max(v, w)), []).append(p.id)
    return [(ids[0], ids[1], v, w) for (v, w), ids in owner.items() if len(ids) == 2]


def _wall(p, v, w):
    k = len(p.pattern_face)
    r = p.pattern_face.tolist()
    i, j = r.index(v), r.index(w)
    return p.V[[i, j, k + j, k + i]]


# the corner lines of the four joint planes at a node differ by the pattern's twist (geodesic
# torsion x edge), so corner neighbours can overlap by a second-order sliver there: slopes up
# to 0.25 for the centred offset (slivers cancel about the mid-surface), 0.08 for the others
@pytest.mark.parametrize("offset, bend", [("centred", BEND), ("outside", 1e-4), ("inside", 1e-4)])
def test_mitred_neighbours_neither_overlap_nor_leave_gaps(offset, bend):
    pattern, normals = _curved(bend)
    panels = mitre_panels(pattern, normals, T, offset=offset)
    assert len(panels) == pattern.n_black + pattern.n_white and all(p.gap == 0 for p in panels)
    for p in panels:  # closed, outward, the stated volume
        assert signed_volume(p.V, p.F) == pytest.approx(p.volume, rel=1e-9) and p.volume > 0
    median = float(np.median([p.volume for p in panels]))
    pairs = _edge_pairs(panels)
    assert len(pairs) > 50
    size = float(np.ptp(np.concatenate([p.V for p in panels]), axis=0).max())
    for a, b, v, w in pairs:
        A, B = _wall(panels[a], v, w), _wall(panels[b], v, w)
        c = A.mean(axis=0)
        n = np.linalg.svd(A - c)[2][2]
        # both side faces lie on one plane: no gap between the two panels ...
        assert np.abs((A - c) @ n).max() <= 1e-9 * size
        assert np.abs((B - c) @ n).max() <= 1e-9 * size
        # ... and the panels lie on opposite sides of it: no overlap
        sa = (panels[a].V - c) @ n
        sb = (panels[b].V - c) @ n
        assert (sa.max() <= 1e-9 * size and sb.min() >= -1e-9 * size) or (
            sa.min() >= -1e-9 * size and sb.max() <= 1e-9 * size)
        assert (_solid(panels[a]) ^ _solid(panels[b])).volume() <= 1e-9 * median
    # corner neighbours too (a shared vertex): intersection volume ~ 0
    report = find_clashes(panels)
    assert report.ok and report.max_overlap <= 1e-6 * median
    # at the nodes the four corner lines stay within 5 % of the thickness on this curvature
    for v in range(len(pattern.vertices)):
        tops = [p.V[len(p.pattern_face) + p.pattern_face.tolist().index(v)]
                for p in panels if v in p.pattern_face.tolist()]
        if len(tops) > 1:
            assert np.ptp(np.array(tops), axis=0).max() <= 0.05 * T


def test_mitred_flat_plates_fill_the_slab_exactly():
    """On a flat pattern the mitred panels tile the slab: volumes add up to area x thickness."""
    pattern = checkerboard_pattern(grid_mesh(4, 3))
    up = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    panels = mitre_panels(pattern, up, 5.0, offset="centred")
    P = pattern.vertices
    def shoelace(Q):
        return 0.5 * abs(np.sum(Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1]))

    area = sum(shoelace(P[np.asarray(r)]) for r in [*pattern.black, *pattern.white])
    assert sum(p.volume for p in panels) == pytest.approx(5.0 * area, rel=1e-12)
    assert all(p.planar for p in panels[: pattern.n_black])
    assert np.allclose([p.V[:, 2].min() for p in panels], -2.5)


def test_gap_kit_is_clash_free_and_overlapping_boxes_are_named():
    pattern = checkerboard_pattern(grid_mesh(4, 3, bend=BEND))
    panels = thicken_pattern(pattern, grid_normals(pattern.vertices, BEND), T)
    report = check_clashes(panels)
    assert report.ok and report.n_pairs > 0

    def box(pid, x0, ring):
        V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) + [x0, 0, 0]
        V = np.concatenate([V, V + [0, 0, 1]])
        F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
        return SimpleNamespace(id=pid, V=V, F=F, pattern_face=np.array(ring), volume=1.0)

    apart = [box(7, 0.0, [0, 1, 2, 3]), box(9, 1.0, [1, 4, 5, 2])]  # touching faces
    ok = find_clashes(apart)
    assert ok.ok and ok.n_pairs == 1 and ok.n_boolean == 0  # a separating face plane
    clash = [box(7, 0.0, [0, 1, 2, 3]), box(9, 0.75, [1, 4, 5, 2])]
    with pytest.raises(ExportError, match=r"7-9 \(0\.25"):
        check_clashes(clash)


def test_make_panels_refuses_bad_joint_options(curved):
    pattern, normals = curved
    with pytest.raises(ParameterError, match="drop --gap"):
        make_panels(pattern, normals, T, joint="mitre", gap=1.0)
    with pytest.raises(ParameterError, match="joint"):
        make_panels(pattern, normals, T, joint="dovetail")
    with pytest.raises(ParameterError, match="offset"):
        make_panels(pattern, normals, T, offset="sideways")
    pattern, normals = _curved(1e-4)
    panels, info = make_panels(pattern, normals, T, joint="mitre", offset="inside")
    assert info["joint"] == "mitre" and info["clash"]["ok"] and info["corner_mismatch"] < 0.05 * T
    # inside: the pattern surface is the panels' outer face
    p = panels[0]
    k = len(p.pattern_face)
    assert np.allclose(p.V[k:2 * k], pattern.vertices[p.pattern_face], atol=1e-9)


def _unit_box(pid: int, x0: float, ring: list[int], volume: float = 1.0) -> SimpleNamespace:
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) + [x0, 0, 0]
    V = np.concatenate([V, V + [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return SimpleNamespace(id=pid, V=V, F=F, pattern_face=np.array(ring), volume=volume)


def test_a_few_clashing_slivers_are_left_out_and_named_many_refuse_the_kit():
    """Issue 15: a planar filleted box stopped at its iteration limit had 3 slivers overlapping
    a neighbour among 1,346 panels; the kit is made without the smaller of each pair."""
    from checker_cad.fabrication.clash import drop_clashing

    # a row of 60 touching boxes (panel ids 0..59), box 70 overlapping box 3 by 0.25
    row = [_unit_box(i, float(i), [2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3]) for i in range(60)]
    sliver = _unit_box(70, 3.75, [7, 500, 501, 502], volume=0.5)
    kept, info = drop_clashing([*row, sliver])
    assert [p.id for p in kept] == list(range(60))
    (d,) = info["dropped"]
    assert d["id"] == 70 and d["overlaps"] == 3 and d["volume"] == pytest.approx(0.25)
    assert find_clashes(kept).ok and info["ok"]
    # clashes on more than 2 % of the panels: the pattern is at fault, the kit is refused
    many = [_unit_box(i, 0.75 * i, [i, i + 1, 100 + i, 101 + i]) for i in range(10)]
    with pytest.raises(ExportError, match="overlap"):
        drop_clashing(many)


@pytest.mark.parametrize("offset", ["outside", "centred", "inside"])
def test_pencil_axes_meet_exactly_at_every_node_of_a_twisted_pattern(offset):
    """On one pencil of node axes every panel at a vertex has its corners on the same line, so
    neighbours meet on planes with no gap and no overlap even where the bisector planes do not
    share a line (bend 1e-3: slopes up to 0.9 on this grid)."""
    from checker_cad.fabrication.joints import pencil_axes

    pattern, normals = _curved(1e-3)
    axes, info = pencil_axes(pattern.vertices, normals, T)
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0)
    assert np.all(np.einsum("pi,pi->p", axes, normals) > np.cos(np.radians(info["axis_angle"])) - 1e-12)
    panels = mitre_panels(pattern, normals, T, offset=offset, axes="pencil")
    P = pattern.vertices
    for p in panels:
        assert signed_volume(p.V, p.F) == pytest.approx(p.volume, rel=1e-9) and p.volume > 0
        k = len(p.pattern_face)
        for level in (p.V[:k], p.V[k:]):  # every corner on its vertex's axis
            d = level - P[p.pattern_face]
            assert np.abs(np.cross(d, axes[p.pattern_face])).max() <= 1e-9 * T
    size = float(np.ptp(np.concatenate([p.V for p in panels]), axis=0).max())
    for a, b, v, w in _edge_pairs(panels):
        A, B = _wall(panels[a], v, w), _wall(panels[b], v, w)
        c = A.mean(axis=0)
        n = np.linalg.svd(A - c)[2][2]
        assert np.abs((B - c) @ n).max() <= 1e-9 * size  # one plane: no gap
    median = float(np.median([p.volume for p in panels]))
    report = find_clashes(panels)
    assert report.ok and report.max_overlap <= 1e-9 * median


def test_make_panels_falls_back_to_the_pencil_when_the_bisector_planes_clash():
    pattern, normals = _curved(1e-3)
    bisector = mitre_panels(pattern, normals, 3 * T, offset="outside")
    assert not find_clashes(bisector).ok  # the hard case
    _, info = make_panels(pattern, normals, 3 * T, joint="mitre")
    assert info["mitre_axes"] == "pencil" and info["bisector_clashes"] > 0
    assert info["clash"]["ok"] and info["pencil"] in ("point", "parallel")


def test_a_mitred_kit_that_no_pencil_fits_names_the_clashing_panels(monkeypatch):
    """When the bisector planes clash and the pencil is refused (normals spread too far), the
    error names the overlapping pairs and says why neither construction is used."""
    import checker_cad.fabrication.joints as joints

    pattern, normals = _curved(1e-3)
    monkeypatch.setattr(joints, "MAX_AXIS_ANGLE", 1e-3)  # no pencil fits
    with pytest.raises(ExportError, match=r"on the bisector planes \d+ pair\(s\).*\d+-\d+ \(.*"
                                          r"pencil of node axes does not fit"):
        make_panels(pattern, normals, 3 * T, joint="mitre")

"""Thickened panels (checker_cad.fabrication.panels)."""

from __future__ import annotations

import numpy as np
import pytest

manifold3d = pytest.importorskip("manifold3d")

from checker_cad.fabrication import default_gap, thicken_pattern  # noqa: E402
from checker_cad.mesh import QuadMesh, checkerboard_pattern  # noqa: E402


def grid_mesh(nx: int, ny: int, h: float = 100.0, bend: float = 0.0) -> QuadMesh:
    """A (nx x ny)-quad grid of spacing h in XY, optionally bent into z = bend (x^2 + y^2)."""
    x, y = np.meshgrid(np.arange(nx + 1) * h, np.arange(ny + 1) * h, indexing="ij")
    x, y = x - x.mean(), y - y.mean()
    V = np.stack([x, y, bend * (x**2 - 0.5 * y**2)], axis=-1).reshape(-1, 3)
    idx = np.arange(V.shape[0]).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return QuadMesh(V, F)


def grid_normals(P: np.ndarray, bend: float) -> np.ndarray:
    """Exact unit normals of z = bend (x^2 - y^2 / 2)."""
    n = np.stack([-2 * bend * P[:, 0], bend * P[:, 1], np.ones(len(P))], axis=1)
    return n / np.linalg.norm(n, axis=1)[:, None]


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Independent volume by the divergence theorem."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_flat_grid_panels_have_exact_inset_volumes():
    mesh = grid_mesh(4, 3)
    pattern = checkerboard_pattern(mesh)
    normals = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    gap, t = 2.0, 10.0
    panels = thicken_pattern(pattern, normals, t, gap=gap)
    assert len(panels) == pattern.n_black + pattern.n_white
    assert [p.kind for p in panels[: pattern.n_black]] == ["black"] * pattern.n_black
    assert all(p.kind == "white" for p in panels[pattern.n_black:])
    # black: squares of side 100/sqrt(2) rotated 45 deg, inset by gap/2 on every edge
    side = 100.0 / np.sqrt(2.0)
    for p in panels[: pattern.n_black]:
        assert p.planar and len(p.faces) == 6
        assert p.area == pytest.approx(side**2, rel=1e-12)
        assert p.volume == pytest.approx((side - gap) ** 2 * t, rel=1e-9)
        assert signed_volume(p.V, p.F) == pytest.approx(p.volume, rel=1e-9)
    # interior white faces are the same squares; all panels are closed and outward oriented
    for p in panels:
        assert p.volume > 0 and signed_volume(p.V, p.F) == pytest.approx(p.volume, rel=1e-9)
        assert p.V[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        assert p.V[:, 2].max() == pytest.approx(t, abs=1e-12)
    interior = [p for p in panels if p.kind == "white" and len(p.pattern_face) == 4
                and not np.any(np.isin(p.pattern_face, np.arange(len(mesh.edges), len(pattern.vertices))))]
    assert interior and all(p.volume == pytest.approx((side - gap) ** 2 * t, rel=1e-9) for p in interior)
    # mid-surface areas tile the control mesh exactly
    assert sum(p.area for p in panels) == pytest.approx(400.0 * 300.0, rel=1e-12)


def test_curved_panels_keep_the_gap_and_never_touch():
    bend = 4e-4
    mesh = grid_mesh(6, 5, bend=bend)
    pattern = checkerboard_pattern(mesh)
    normals = grid_normals(pattern.vertices, bend)
    t = 20.0
    panels = thicken_pattern(pattern, normals, t)
    gap = panels[0].gap
    assert gap >= default_gap(pattern)
    solids = [manifold3d.Manifold(manifold3d.Mesh64(np.ascontiguousarray(p.V),
                                                   np.ascontiguousarray(p.F, dtype=np.uint64)))
              for p in panels]
    assert all(s.status() == manifold3d.Error.NoError for s in solids)
    # neighbours (panels sharing a pattern vertex) stay at least ~gap apart, so the union's
    # volume is the sum of the volumes
    owners: dict[int, list[int]] = {}
    for k, p in enumerate(panels):
        for v in p.pattern_face.tolist():
            owners.setdefault(v, []).append(k)
    pairs = {(a, b) for ks in owners.values() for a in ks for b in ks if a < b}
    assert len(pairs) > len(panels)
    closest = min(solids[a].min_gap(solids[b], 10 * gap) for a, b in pairs)
    assert closest > 0.3 * gap
    union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    assert union.volume() == pytest.approx(sum(p.volume for p in panels), rel=1e-9)
    # fitted (non-planar) white panels rise by t along the vertex normals, and their walls are
    # parallel to the black walls across the joint: the joint keeps its width through the
    # whole thickness
    curved = [p for p in panels if not p.planar]
    assert curved
    black_walls = {}
    for p in panels[: pattern.n_black]:
        B, T = p.V[:4], p.V[4:8]
        for j in range(4):
            a, b = p.pattern_face[j], p.pattern_face[(j + 1) % 4]
            w = np.cross(B[(j + 1) % 4] - B[j], T[j] - B[j])
            black_walls[frozenset((a, b))] = (w / np.linalg.norm(w), B[j])
    n_checked = exact = 0
    for p in curved:
        k = len(p.pattern_face)
        lift = p.V[k : 2 * k] - p.V[:k]
        np.testing.assert_allclose(np.einsum("ij,ij->i", lift, normals[p.pattern_face]), t,
                                   rtol=1e-9)
        for j in range(k):
            key = frozenset((p.pattern_face[j], p.pattern_face[(j + 1) % k]))
            if key not in black_walls:
                continue
            w, origin = black_walls[key]
            for c in (j, (j + 1) % k):
                d_bottom = abs((p.V[c] - origin) @ w)
                d_top = abs((p.V[k + c] - origin) @ w)
                assert d_top == pytest.approx(d_bottom, abs=1e-9 * t)
                assert 0.8 * gap < d_bottom < 1.2 * gap
                exact += abs(d_bottom - gap) < 1e-9 * gap
                n_checked += 1
    assert n_checked > 2 * len(curved)
    assert exact > 0.8 * n_checked  # the joint is exactly `gap` wide at fitted corners
    # black prisms: planar top and bottom at distance t
    for p in panels[: pattern.n_black]:
        bottom, top = p.V[:4], p.V[4:8]
        n = np.cross(bottom[1] - bottom[0], bottom[3] - bottom[0])
        n /= np.linalg.norm(n)
        np.testing.assert_allclose((bottom - bottom[0]) @ n, 0.0, atol=1e-9)
        np.testing.assert_allclose(np.abs((top - bottom) @ n), t, rtol=1e-12)


def test_vertex_extrusion_with_zero_gap_shares_walls():
    bend = 3e-4
    mesh = grid_mesh(3, 3, bend=bend)
    pattern = checkerboard_pattern(mesh)
    normals = grid_normals(pattern.vertices, bend)
    panels = thicken_pattern(pattern, normals, 5.0, gap=0.0, extrusion="vertex")
    assert not any(p.planar for p in panels)
    solids = [manifold3d.Manifold(manifold3d.Mesh64(np.ascontiguousarray(p.V),
                                                   np.ascontiguousarray(p.F, dtype=np.uint64)))
              for p in panels]
    union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    # the panels fill the thickened shell without overlap
    assert union.volume() == pytest.approx(sum(p.volume for p in panels), rel=1e-6)
    assert union.genus() == 0 and len(union.decompose()) == 1


def test_flipped_normals_and_alignment_still_give_outward_solids():
    mesh = grid_mesh(2, 2)
    pattern = checkerboard_pattern(mesh)
    down = np.tile([0.0, 0.0, -1.0], (len(pattern.vertices), 1))
    for align, (lo, hi) in {"bottom": (-4.0, 0.0), "center": (-2.0, 2.0), "top": (0.0, 4.0)}.items():
        panels = thicken_pattern(pattern, down, 4.0, gap=1.0, align=align)
        for p in panels:
            assert p.volume > 0 and signed_volume(p.V, p.F) == pytest.approx(p.volume, rel=1e-9)
            assert p.V[:, 2].min() == pytest.approx(lo) and p.V[:, 2].max() == pytest.approx(hi)


def test_bad_arguments_are_refused():
    mesh = grid_mesh(2, 2)
    pattern = checkerboard_pattern(mesh)
    up = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    with pytest.raises(ValueError, match="normals has shape"):
        thicken_pattern(pattern, up[:-1], 1.0)
    with pytest.raises(ValueError, match="thickness"):
        thicken_pattern(pattern, up, 0.0)
    with pytest.raises(ValueError, match="gap"):
        thicken_pattern(pattern, up, 1.0, gap=-1.0)
    bad = up.copy()
    bad[0] = 0.0
    with pytest.raises(ValueError, match="non-zero"):
        thicken_pattern(pattern, bad, 1.0)
    # a joint gap wider than the rectangles: slivers keep half their width, with a warning
    with pytest.warns(UserWarning, match="too narrow or badly shaped"):
        panels = thicken_pattern(pattern, up, 1.0, gap=200.0)
    side = 100.0 / np.sqrt(2.0)
    assert panels[0].volume == pytest.approx((0.5 * side) ** 2 * 1.0, rel=1e-9)


def test_a_needle_triangle_gets_a_reduced_joint_instead_of_failing():
    from types import SimpleNamespace

    P = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [50.0, 3.0, 0.0],
                  [0.0, -40.0, 0.0], [100.0, -40.0, 0.0]])
    pattern = SimpleNamespace(
        vertices=P,
        black=np.array([[3, 4, 1, 0]]),  # a 100 x 40 rectangle under the needle
        white=[np.array([0, 1, 2])],
        control_face=np.array([7]),
        white_vertex=np.array([5]),
    )
    up = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    with pytest.warns(UserWarning, match="too narrow or badly shaped"):
        panels = thicken_pattern(pattern, up, 2.0, gap=10.0)
    black, needle = panels
    assert black.volume == pytest.approx((100.0 - 10.0) * (40.0 - 10.0) * 2.0, rel=1e-9)
    assert 0.0 < needle.volume < needle.area * 2.0
    assert (needle.control_vertex, black.control_face) == (5, 7)


def test_a_concave_sliver_narrower_than_its_joint_still_gives_a_closed_panel():
    # regression (QA): a white quad of a collapsed control face, 1.6 long and 0.036 wide, non
    # planar by 5 %: its inset kept the edge directions but turned the area around, and the
    # ear-clipping fallback got no ears and crashed with an IndexError
    import trimesh
    from types import SimpleNamespace

    Q = np.array([[669.07633545, 195.34149004, -6.43334065], [668.71162161, 196.07544709, -6.32311983],
                  [668.43382525, 196.77574171, -5.92497797], [668.73827427, 196.10348941, -6.32503628]])
    n = np.array([-0.28323727, 0.20517627, -0.93684542])
    pattern = SimpleNamespace(vertices=Q, black=np.zeros((0, 4), np.int64), white=[np.arange(4)],
                              control_face=np.zeros(0, np.int64), white_vertex=np.array([200]))
    for gap in (3.75, 0.1):
        with pytest.warns(UserWarning, match="too narrow or badly shaped"):
            (panel,) = thicken_pattern(pattern, np.tile(n, (4, 1)), 6.0, gap=gap)
        mesh = trimesh.Trimesh(panel.V, panel.F, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert signed_volume(panel.V, panel.F) == pytest.approx(panel.volume, rel=1e-6)  # far from 0
        assert 0.0 < panel.volume <= panel.area * 6.0 * (1 + 1e-9)


def test_batched_brep_faces_are_the_per_panel_ones():
    """panels(): the faces of the non-planar panels made for all panels at once
    (brep_faces_batch) are those of _brep_faces, one panel at a time."""
    from checker_cad.fabrication.panel_geometry import _brep_faces, brep_faces_batch

    mesh = grid_mesh(5, 4, bend=0.05)
    pattern = checkerboard_pattern(mesh)
    panels = thicken_pattern(pattern, grid_normals(pattern.vertices, 0.05), 0.05)
    curved = [p for p in panels if not p.planar]
    assert len(curved) >= 5
    got = brep_faces_batch([(p.id, p.V, p.F, len(p.pattern_face)) for p in curved])
    n_quads = 0
    for p in curved:
        want = _brep_faces(p.V, p.F, len(p.pattern_face))
        assert [f.tolist() for f in got[p.id]] == [f.tolist() for f in want]
        assert [f.tolist() for f in p.faces] == [f.tolist() for f in want]
        n_quads += sum(len(f) == 4 for f in want)
    assert n_quads > 0  # some walls merged into quads: both branches are compared

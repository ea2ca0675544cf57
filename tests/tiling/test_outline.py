"""Outline approximation: exact round trip, tolerance on curves, SVG / DXF / CAD inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import Boundary, validate_loop
from checker_cad.tiling.edit import edit_boundary
from checker_cad.tiling.outline import fit_outline, outline_boundary, parse_svg_path, read_outline
from checker_cad.tiling.shapes import dodecagon, ellipse, hexagon, rectangle


def _seg_dist(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(n,) distance of points P to the closed polyline with edges A->B (brute force)."""
    AB = B - A
    t = np.clip(np.einsum("nkc,kc->nk", P[:, None] - A[None], AB) / np.sum(AB * AB, 1), 0, 1)
    D = P[:, None] - (A[None] + t[..., None] * AB[None])
    return np.sqrt(np.sum(D * D, axis=-1)).min(axis=1)


def _hausdorff(P: np.ndarray, Q: np.ndarray) -> float:
    """Independent symmetric Hausdorff distance between closed polylines (vertices + samples)."""
    def dense(X):
        Xn = np.roll(X, -1, 0)
        t = np.linspace(0, 1, 9)[:-1]
        return (X[:, None] + t[None, :, None] * (Xn - X)[:, None]).reshape(-1, 2)
    a = _seg_dist(dense(P), Q, np.roll(Q, -1, 0)).max()
    b = _seg_dist(dense(Q), P, np.roll(P, -1, 0)).max()
    return float(max(a, b))


@pytest.mark.parametrize(
    "b",
    [
        hexagon(3),
        dodecagon(3),
        ellipse(9, 4),
        Boundary("0x4,3x2,6x2,3x2,6x2,9x4"),  # an L
        edit_boundary(rectangle(6, 4), 0, 5, 2),  # irrational coordinates
        edit_boundary(dodecagon(3), 0, 5, -1),  # non-convex
    ],
    ids=["hexagon", "12gon", "ellipse", "L", "edited", "dent"],
)
def test_lattice_polygon_round_trip_is_exact(b):
    counts = np.bincount(b.dirs, minlength=12)
    is_balanced = bool(np.all(counts[:6] == counts[6:]))
    for balanced in (False, True) if is_balanced else (False,):
        r = fit_outline(b.vertices_xy(), edge_length=2.0, balanced=balanced)
        assert r.boundary.dirs == b.dirs
        assert r.hausdorff_edges < 1e-9
    # same at another scale and offset: coordinates in mm, 1 edge = 250 mm
    pts = 125.0 * b.vertices_xy() + np.array([1000.0, -300.0])
    r2 = fit_outline(pts, edge_length=250.0, balanced=False)
    assert r2.boundary.dirs == b.dirs
    assert np.allclose(r2.vertices_outline(), pts, atol=1e-6)


def _balanced(dirs) -> bool:
    c = np.bincount(np.asarray(dirs), minlength=12)
    return bool(np.all(c[:6] == c[6:]))


@pytest.mark.parametrize("n, balanced", [(40, False), (120, True), (300, False), (300, True)])
def test_circle_outline_within_tolerance(n, balanced):
    t = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    circ = np.c_[np.cos(t), np.sin(t)] * 7.0 + 3.0
    r = fit_outline(circ, size=n, balanced=balanced)
    b = r.boundary
    validate_loop(b.dirs)
    assert r.balanced == _balanced(b.dirs)
    assert _balanced(b.dirs) or not balanced
    assert abs(b.n_edges - n) <= 0.1 * n + 2
    V = r.vertices_outline()
    edge = 2.0 / r.scale  # one edge in outline units
    H = _hausdorff(circ, V)
    assert H <= 1.0 * edge  # within one edge length
    assert abs(H - r.hausdorff) <= 0.1 * edge  # the reported figure is right
    # area close to the disk's (independent shoelace)
    x, y = V[:, 0], V[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert abs(area / (np.pi * 49.0) - 1) < 4.0 / n


def test_irrational_triangle_closes_exactly():
    # legs 10*sqrt3 and 10: no lattice polygon has these directions with integer counts
    tri = np.array([[0.0, 0.0], [10 * np.sqrt(3), 0.0], [0.0, 10.0]])
    for n, balanced in ((60, False), (200, False), (60, True), (200, True)):
        r = fit_outline(tri, size=n, balanced=balanced)
        validate_loop(r.boundary.dirs)
        assert _balanced(r.boundary.dirs) or not balanced
        assert _hausdorff(tri, r.vertices_outline()) <= 1.1 * 2.0 / r.scale


def test_clockwise_input_and_svg_path():
    sq = np.array([[0, 0], [0, 10], [10, 10], [10, 0]], dtype=float)  # clockwise
    b = outline_boundary(sq, edge_length=2.0)
    assert b.dirs == (0,) * 5 + (3,) * 5 + (6,) * 5 + (9,) * 5  # made CCW, first point kept
    P = parse_svg_path("M0,0 h10 v5 a5,5 0 0 1 -10,0 z")
    assert P.shape[1] == 2 and np.allclose(P[0], 0)
    assert np.isclose(P[:, 1].max(), 10.0, atol=1e-2)  # the arc bulges to y = 10 (SVG y down)
    b2 = outline_boundary("M0,0 h10 v5 a5,5 0 0 1 -10,0 z", size=30)
    validate_loop(b2.dirs)


def test_svg_and_dxf_files(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    svg = tmp_path / "o.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><polygon points="0,0 40,0 40,20 0,20"/></svg>')
    r = fit_outline(svg, edge_length=4.0)
    assert r.boundary.twice_area() == (400, 0)  # 10 x 5 edges of length 2: area 20 * 10
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (3000, 0, 0, 0, 0), (3000, 1500), (0, 1500)], close=True)
    msp.add_lwpolyline([(0, 0), (10, 0), (10, 10)], close=False)  # ignored: open
    dxf = tmp_path / "o.dxf"
    doc.saveas(dxf)
    P = read_outline(dxf)
    assert np.isclose(abs(0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])), 4.5e6)
    r = fit_outline(dxf, edge_length=150.0)
    assert r.boundary.twice_area() == (2 * 40 * 20, 0)


def test_errors(tmp_path):
    sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    with pytest.raises(BoundaryError, match="not both"):
        fit_outline(sq, size=10, edge_length=1.0)
    with pytest.raises(BoundaryError, match="does not exist"):
        fit_outline(tmp_path / "missing.dxf")
    with pytest.raises(BoundaryError, match="at least 3"):
        fit_outline(np.array([[0, 0], [1, 1.0]]))
    with pytest.raises(BoundaryError, match="unknown type"):
        p = tmp_path / "x.txt"
        p.write_text("hi")
        fit_outline(p)


def test_dxf_inner_polylines_become_holes(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (4000, 0), (4000, 3000), (0, 3000)], close=True)
    msp.add_lwpolyline([(1000, 1000), (2000, 1000), (2000, 2000), (1000, 2000)], close=True)
    msp.add_lwpolyline([(9000, 0), (9500, 0), (9500, 500)], close=True)  # outside: ignored
    dxf = tmp_path / "w.dxf"
    doc.saveas(dxf)
    r = fit_outline(dxf, edge_length=250.0)
    b = r.boundary
    assert len(b.holes) == 1
    h = b.holes[0]
    assert h.start == (8, 0, 8, 0)  # the window corner (1000, 1000) mm, 1 edge = 250 mm
    assert h.dirs == (3,) * 4 + (0,) * 4 + (9,) * 4 + (6,) * 4  # clockwise 4 x 4 edges
    assert b.twice_area() == (2 * (32 * 24 - 8 * 8), 0)
    assert b.is_balanced()
    assert fit_outline(dxf, edge_length=250.0, holes=None).boundary.holes == ()
    # explicit hole outlines for point input
    outer = np.array([[0, 0], [16, 0], [16, 12], [0, 12.0]])
    hole = np.array([[4, 4], [8, 4], [8, 8], [4, 8.0]])
    r2 = fit_outline(outer, edge_length=2.0, holes=[hole])
    assert r2.boundary.holes[0].start == (4, 0, 4, 0)
    assert r2.boundary.twice_area() == (2 * (16 * 12 - 16), 0)


def test_build123d_face_with_hole_and_tilted_wire():
    bd = pytest.importorskip("build123d")
    sk = bd.Rectangle(20, 12) - bd.Rectangle(4, 4)  # centred 4 x 4 hole
    r = fit_outline(sk, edge_length=2.0)
    b = r.boundary
    assert r.hausdorff_edges < 1e-9  # both loops recovered exactly
    assert len(b.holes) == 1 and b.twice_area() == (2 * (240 - 16), 0)
    assert b.is_balanced()
    # a wire in the XZ plane: projected onto its own plane, same shape
    r2 = fit_outline(bd.Plane.XZ * bd.Rectangle(20, 10), edge_length=2.0)
    assert r2.boundary.twice_area() == (400, 0)
    with pytest.raises(Exception, match="not planar|closed"):
        fit_outline(bd.Wire.make_polygon([(0, 0, 0), (10, 0, 0), (10, 10, 5), (0, 10, 0)], close=True))


def test_spread_corrections_still_exact_and_balanced():
    arch = "M0,0 h9000 v6000 a12000,12000 0 0 1 -9000,0 z"
    for spread in (False, True):
        r = fit_outline(arch, edge_length=600.0, balanced=True, spread=spread)
        validate_loop(r.boundary.dirs)
        assert r.balanced and _balanced(r.boundary.dirs)
        assert r.hausdorff_edges <= 2.0


def test_svg_subpaths_and_shapes_become_holes(tmp_path):
    r = fit_outline("M0,0 h16 v12 h-16 z M4,4 h4 v4 h-4 z", edge_length=2.0)
    b = r.boundary
    assert len(b.holes) == 1 and b.twice_area() == (2 * (16 * 12 - 16), 0)
    assert r.hausdorff_edges < 1e-9
    svg = tmp_path / "w.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect x="0" y="0" width="40" '
                   'height="20"/><circle cx="10" cy="10" r="4"/><rect x="24" y="4" width="8" '
                   'height="8"/><rect x="50" y="0" width="4" height="4"/></svg>')
    b2 = fit_outline(svg, edge_length=2.0).boundary
    assert len(b2.holes) == 2  # the rect outside the outer one is ignored
    assert b2.holes[0].twice_area() == (2 * 64, 0)  # the 8 x 8 window, exactly


# --- issue 16: the fit gives an admissible domain (letter.svg, blob_hole.svg, two sizes each) ---

_OUTLINES = Path(__file__).resolve().parents[2] / "examples" / "data" / "outlines"


def _tiled_exactly(b):
    """Tile ``b`` (triangles allowed, one worker) and re-check the cover independently."""
    from checker_cad.tiling import TilingParams, tile
    from tests.tiling.test_front import assert_exact_cover

    r = tile(b, triangles=True, params=TilingParams(time_limit=12, workers=1))
    assert r.stats.success
    assert_exact_cover(b, r)
    assert r.stats.lower_bound is not None and r.stats.triangles >= r.stats.lower_bound
    assert r.stats.triangles == sum(1 for k in r.kinds if k == "triangle")
    return r


@pytest.mark.parametrize("size", [60, 120])
def test_letter_svg_fits_along_the_lines_and_tiles_with_squares(size):
    """letter.svg runs along the 0/90 degree lines: its fit does too (no irrational
    correction edges, whose notch left 120 edges untileable), within one edge, and is tiled
    by squares alone (zero triangles, the bound)."""
    r = fit_outline(_OUTLINES / "letter.svg", size=size)
    b = r.boundary
    assert not (np.asarray(b.dirs) % 3).any()
    assert r.hausdorff_edges < 1.0 and abs(b.n_edges - size) <= 0.1 * size
    t = _tiled_exactly(b)
    assert t.stats.triangles == 0 == t.stats.lower_bound


def test_axis_share_tells_letters_from_blobs():
    from checker_cad.tiling.outline import AXIS_SHARE, _axis_share, read_outline

    for name, along in (("letter.svg", True), ("facade.svg", True), ("blob_hole.svg", False)):
        P = read_outline(_OUTLINES / name)
        assert (_axis_share(P, _OUTLINES / name, "auto") >= AXIS_SHARE) is along, name


@pytest.mark.parametrize("size", [40, 80])
def test_blob_hole_svg_hole_sits_at_the_surface_height_and_tiles(size):
    """The fitted hole's vertices sit, on average, within 3/4 of a height unit of the outer
    loop's interpolated height (at 40 edges the start-only height was 2 off and CP-SAT
    proved the domain untileable), and the domain gets a complete exact tiling."""
    from checker_cad.tiling.divide import mvc_heights
    from checker_cad.tiling.lattice import loop_vertices, to_xy

    b = fit_outline(_OUTLINES / "blob_hole.svg", size=size).boundary
    assert len(b.holes) == 1
    h = b.holes[0]
    V = loop_vertices(h.dirs, h.start)[:-1]
    off = (mvc_heights([b.vertices4d()], to_xy(V)) - V[:, [1, 3]]).mean(axis=0)
    assert np.abs(off).max() < 0.75
    _tiled_exactly(b)


def test_outline_estimate_before_the_fit_is_close():
    """The size guard's estimate from the outline alone is within a few per cent of the
    fitted domain's (the fit rounds the area either way; the projection only adds area)."""
    from checker_cad.tiling.bounds import estimate_size
    from checker_cad.tiling.outline import estimate_outline

    for name, size in (("blob_hole.svg", 80), ("letter.svg", 120)):
        pre = estimate_outline(_OUTLINES / name, size=size)
        post = estimate_size(fit_outline(_OUTLINES / name, size=size).boundary, triangles=True)
        assert 0.75 * post.points <= pre.points <= 1.1 * post.points, name
        assert 0.75 * post.tiles <= pre.tiles <= 1.1 * post.tiles, name

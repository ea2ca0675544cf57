"""2D pattern writers (SVG, DXF) and the PNG renderer: re-read files and check their content."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from checker_cad.io.pattern2d import write_pattern_dxf, write_pattern_svg
from checker_cad.mesh import QuadMesh, checkerboard_pattern
from checker_cad.mesh.primitives import rhombic_grid
from checker_cad.tiling.shapes import rectangle

NS = {"s": "http://www.w3.org/2000/svg"}


@pytest.fixture(scope="module")
def pattern():
    # a 4 x 3 grid of unit squares scaled to edge length 2: 12 black squares, 20 white faces
    mesh = rhombic_grid(4, 3, angle_deg=90.0)
    V = mesh.V * (2.0 / mesh.mean_edge_length)
    return checkerboard_pattern(QuadMesh(V, mesh.F), 0.5)


def _svg_polys(root, gid):
    g = root.find(f".//s:g[@id='{gid}']", NS)
    out = []
    for p in g.findall("s:polygon", NS):
        xy = np.array([[float(v) for v in pt.split(",")] for pt in p.get("points").split()])
        out.append(xy)
    return out


def test_svg_counts_and_coordinates(tmp_path, pattern):
    tiles = [pattern.vertices[f, :2] for f in pattern.black[:3]]
    path = write_pattern_svg(tmp_path / "p.svg", pattern, tiles=tiles, boundary=rectangle(4, 3))
    root = ET.parse(path).getroot()
    black = _svg_polys(root, "black")
    white = _svg_polys(root, "white")
    assert len(black) == pattern.n_black == 12
    assert len(white) == pattern.n_white
    assert len(_svg_polys(root, "tiles")) == 3
    assert len(_svg_polys(root, "boundary")) == 1
    assert root.find(".//s:g[@id='black']", NS).get("fill") == "#000000"
    fills = [p.get("fill") for p in root.iter("{http://www.w3.org/2000/svg}polygon")]
    assert fills.count("#000000") == 12  # black fill on each rectangle, nowhere else
    # y axis up: SVG coordinates are (x - x0, y1 - y), so differences are preserved in x and
    # flipped in y; check on the first black rectangle
    P = pattern.vertices[pattern.black[0], :2]
    S = black[0]
    assert np.allclose(S[:, 0] - S[0, 0], P[:, 0] - P[0, 0], atol=1e-4)
    assert np.allclose(S[:, 1] - S[0, 1], -(P[:, 1] - P[0, 1]), atol=1e-4)
    # the whole drawing fits the viewBox
    vb = [float(v) for v in root.get("viewBox").split()]
    allp = np.concatenate(black + white)
    assert allp.min() >= 0 and np.all(allp.max(axis=0) <= np.array(vb[2:]) + 1e-9)
    # alias used by the tile CLI, and no temporary files left behind
    write_pattern_svg(tmp_path / "p.svg", pattern, tiles_xy=tiles)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.svg"]


def test_dxf_layers_reread(tmp_path, pattern):
    ezdxf = pytest.importorskip("ezdxf")
    tiles = [pattern.vertices[f, :2] for f in pattern.black]
    path = write_pattern_dxf(tmp_path / "p.dxf", pattern, tiles=tiles, boundary=rectangle(4, 3))
    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    by_layer = {}
    for e in msp.query("LWPOLYLINE"):
        assert e.closed
        by_layer.setdefault(e.dxf.layer, []).append(np.array([(x, y) for x, y, *_ in e.get_points()]))
    assert len(by_layer["BLACK"]) == 12
    assert len(by_layer["WHITE"]) == pattern.n_white
    assert len(by_layer["TILES"]) == 12
    assert len(by_layer["BOUNDARY"]) == 1
    # black polylines carry the pattern coordinates exactly; total black area is right
    area = sum(0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
               for p in by_layer["BLACK"])
    P = pattern.vertices[:, :2][pattern.black]
    ref = 0.5 * np.abs(np.sum(P[..., 0] * np.roll(P[..., 1], -1, 1) - np.roll(P[..., 0], -1, 1) * P[..., 1], 1)).sum()
    assert np.isclose(area, ref)
    assert np.isclose(area, 12 * 2.0)  # midpoint squares of 2 x 2 quads have area 2
    assert {"BLACK", "WHITE", "TILES", "BOUNDARY"} <= {layer.dxf.name for layer in doc.layers}


def test_png(tmp_path, pattern):
    from matplotlib.image import imread

    from checker_cad.render.pattern2d import render_pattern_png

    path = render_pattern_png(tmp_path / "p.png", pattern, title="test", dpi=50, boundary=rectangle(4, 3))
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    # both nearly black and nearly white pixels are present
    lum = img[..., :3].mean(axis=2)
    assert (lum < 0.15).mean() > 0.05 and (lum > 0.9).mean() > 0.2

"""Shape builders: exact closure and area, CCW simple loops, circle/ellipse quality."""

from __future__ import annotations

import math

import numpy as np
import pytest

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import validate_loop
from checker_cad.tiling.lattice import DIRECTIONS_4D, to_xy
from checker_cad.tiling.shapes import (
    SHAPES,
    circle,
    dodecagon,
    ellipse,
    hexagon,
    rectangle,
    shape_boundary,
    triangle,
)

S3 = math.sqrt(3.0)


def _float_checks(b):
    """Independent float checks: closure, CCW shoelace, all edges of length 2, no contact."""
    d = np.asarray(b.dirs)
    xy = np.cumsum(np.r_[[[0.0, 0.0]], to_xy(DIRECTIONS_4D[d])], axis=0)
    assert np.allclose(xy[-1], 0.0, atol=1e-9)
    P = xy[:-1]
    x, y = P[:, 0], P[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert area2 > 0
    # vertices pairwise distinct (distance >= 2 * sin(15 deg) * 2 / 2 > 0.5 for simple loops)
    D = np.linalg.norm(P[:, None] - P[None], axis=2) + np.eye(len(P)) * 10
    assert D.min() > 0.5
    return area2


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 8, 16])
def test_dodecagon_exact_area(n):
    b = dodecagon(n)
    s = 2 * n  # side length
    # regular 12-gon area = 3 (2 + sqrt3) s^2 -> twice area = 6 s^2 * 2 + 6 s^2 * sqrt3
    assert b.twice_area() == (12 * s * s, 6 * s * s)
    assert math.isclose(_float_checks(b), 6 * (2 + S3) * s * s, rel_tol=1e-12)
    assert b.n_edges == 12 * n


@pytest.mark.parametrize("n", [1, 2, 5])
def test_polygons_exact_area(n):
    s = 2 * n
    assert hexagon(n).twice_area() == (0, 3 * s * s)  # 2 * (3 sqrt3 / 2) s^2
    assert triangle(n).twice_area() == (0, 2 * n * n)  # 2 * (sqrt3 / 4) s^2 with s = 2n
    assert rectangle(n, n + 1).twice_area() == (2 * s * (s + 2), 0)
    for b in (hexagon(n), triangle(n), rectangle(n, 3)):
        _float_checks(b)
        validate_loop(b.dirs)


@pytest.mark.parametrize("spec", ["hexagon:3", "12gon:2", "dodecagon:2", "rectangle:4x2",
                                  "square:3", "triangle:4", "circle:5", "ellipse:6x3",
                                  "circle:2.5", "ellipse:9x2"])
def test_shape_specs_are_admissible(spec):
    b = shape_boundary(spec)
    area2 = _float_checks(b)
    p, q = b.twice_area()
    assert math.isclose(p + q * S3, area2, rel_tol=1e-12)


@pytest.mark.parametrize("r", [2, 3, 5, 8, 12, 20])
def test_circle_hausdorff(r):
    b = circle(r)
    xy = b.vertices_xy()
    c = 0.5 * (xy.max(axis=0) + xy.min(axis=0))
    # centrally symmetric: the centre is the midpoint of opposite vertices
    k = b.n_edges // 2
    assert np.allclose(xy[:k] + xy[k:], 2 * c, atol=1e-9)
    # vertex radii within a tolerance of 2r (the 12-gon's inherent 3.4 % plus rounding)
    R = np.linalg.norm(xy - c, axis=1)
    assert np.all(np.abs(R - 2 * r) <= 0.06 * 2 * r + 2.0)
    # area close to the disk's
    p, q = b.twice_area()
    assert abs(0.5 * (p + q * S3) / (math.pi * (2 * r) ** 2) - 1) < 0.08 + 2.0 / r


def test_ellipse_axes():
    b = ellipse(10, 4)
    xy = b.vertices_xy()
    w, h = xy.max(axis=0) - xy.min(axis=0)
    assert abs(w - 40) < 3 and abs(h - 16) < 3
    assert b.dirs == ellipse(10, 4).dirs  # deterministic


def test_shape_errors():
    with pytest.raises(BoundaryError) as ei:
        shape_boundary("octagon:3")
    for name in SHAPES:
        assert name in str(ei.value)
    for bad in ["hexagon", "hexagon:0", "hexagon:2x3", "rectangle:2x", "circle:-1", "12gon:1.5"]:
        with pytest.raises(BoundaryError):
            shape_boundary(bad)


def test_fine_circle_is_closer_for_large_radii():
    r = 30
    coarse, fine = circle(r), circle(r, fine=True)
    validate_loop(fine.dirs)
    c = np.bincount(np.asarray(fine.dirs), minlength=12)
    assert np.all(c[:6] == c[6:])  # balanced

    def radial_dev(b):
        xy = b.vertices_xy()
        cen = 0.5 * (xy.max(axis=0) + xy.min(axis=0))
        return float(np.abs(np.linalg.norm(xy - cen, axis=1) - 2 * r).max())

    assert radial_dev(fine) < 1.0 < radial_dev(coarse)  # lattice units (an edge is 2)

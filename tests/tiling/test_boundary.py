"""Exact boundary validation: closure, simplicity, orientation, holes, parsing."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import (
    Boundary,
    Hole,
    format_dirs,
    parse_dirs,
    parse_hole,
    reverse_dirs,
    validate_loop,
)
from checker_cad.tiling.lattice import DIRECTIONS_4D, to_xy

SQUARE4 = "0x4,3x4,6x4,9x4"  # 8 x 8 square, twice area 128


def test_parse_and_format_round_trip():
    d = parse_dirs("0x4, 1x4,3")
    assert d == (0, 0, 0, 0, 1, 1, 1, 1, 3)
    assert format_dirs(d) == "0x4,1x4,3"
    assert parse_dirs(format_dirs(d)) == d
    assert parse_dirs([0, 4, 8]) == (0, 4, 8)


@pytest.mark.parametrize(
    "text, index",
    [("0,12,3", 1), ("0,a,3", 1), ("0x0,3", 0), ("0,,3", 1), ("0,-1", 1), ("0x2x3", 0)],
)
def test_parse_errors_name_the_token(text, index):
    with pytest.raises(BoundaryError) as ei:
        parse_dirs(text)
    assert ei.value.index == index
    assert f"#{index}" in str(ei.value)


def test_non_closing_loop_names_gap():
    with pytest.raises(BoundaryError, match="does not close") as ei:
        validate_loop(parse_dirs("0x2,3x2,6x2,9"))
    # the end is 2 units above the start (one direction-9 edge is missing)
    assert ei.value.evidence["gap"] == (0, 0, 2, 0)
    assert ei.value.index == 6
    # irrational gap: a 12-gon missing its last edge
    dirs = list(range(12))[:-1]
    with pytest.raises(BoundaryError) as ei:
        validate_loop(dirs)
    assert ei.value.evidence["gap"] == (0, -1, 1, 0)  # -(direction 11) = direction 5


def test_self_intersection_names_edges():
    # square with a pinch: two squares touching at a vertex (figure eight)
    eight = parse_dirs("0,3,6,9") + parse_dirs("6,9,0,3")
    with pytest.raises(BoundaryError, match="not simple") as ei:
        validate_loop(eight)
    i, j = ei.value.evidence["pair"]
    verts = to_xy(np.cumsum(np.r_[[[0, 0, 0, 0]], DIRECTIONS_4D[list(eight)]], axis=0))
    # edges i and j really share a point (the origin): their endpoints coincide
    ends_i = verts[[i, i + 1]]
    ends_j = verts[[j, j + 1]]
    assert min(np.linalg.norm(a - b) for a in ends_i for b in ends_j) < 1e-12
    # a vertical run passing through the vertex between edges 1 and 2
    cross = parse_dirs("0,0,3,3,6,9,9,9,6,3")
    with pytest.raises(BoundaryError, match="not simple"):
        validate_loop(cross)
    # doubling back on itself
    with pytest.raises(BoundaryError, match="double back"):
        validate_loop(parse_dirs("0,6,0,3,6,9"))


def test_proper_crossing_inside_edges():
    # edge 5 (direction 9, from (1, 2-sqrt3) to (1, -sqrt3)) crosses edge 0 at (1, 0),
    # a point interior to both edges and not a lattice vertex
    dirs = (0, 0, 3, 6, 8, 9, 4)
    with pytest.raises(BoundaryError, match="not simple") as ei:
        validate_loop(dirs)
    assert ei.value.evidence["pair"] == (0, 5)


def test_orientation():
    with pytest.raises(BoundaryError, match="clockwise") as ei:
        validate_loop(reverse_dirs(parse_dirs(SQUARE4)))
    assert ei.value.evidence["twice_area"] == (-128, 0)
    v = validate_loop(reverse_dirs(parse_dirs(SQUARE4)), orientation="cw")
    assert v.shape == (16, 4)
    with pytest.raises(BoundaryError, match="must be clockwise"):
        validate_loop(parse_dirs(SQUARE4), orientation="cw")


def test_boundary_basics_and_dict_round_trip():
    b = Boundary(SQUARE4)
    V = b.vertices4d()
    assert V.shape == (16, 4) and np.all(V[0] == 0)
    assert b.twice_area() == (128, 0)
    assert Boundary.from_dict(b.to_dict()) == b
    assert b.to_dict() == {"boundary": list(parse_dirs(SQUARE4)), "holes": []}


def test_hole_area_and_checks():
    h = parse_hole("2,0,2,0:3,0,9,6")  # a clockwise unit square (side 2) at (2, 2)
    assert h.twice_area() == (8, 0)
    b = Boundary(SQUARE4, holes=[h])
    assert b.twice_area() == (128 - 8, 0)
    d = b.to_dict()
    assert d["holes"] == [{"start": [2, 0, 2, 0], "dirs": [3, 0, 9, 6]}]
    assert Boundary.from_dict(d) == b
    where = b.contains([[3, 0, 3, 0], [1, 0, 1, 0], [20, 0, 0, 0], [2, 0, 2, 0]])
    assert where.tolist() == [-1, 1, -1, 0]


def test_hole_errors():
    with pytest.raises(BoundaryError, match="outside") as ei:
        Boundary(SQUARE4, holes=["20,0,2,0:3,0,9,6"])
    assert ei.value.evidence["hole"] == 0
    with pytest.raises(BoundaryError, match="crosses or touches") as ei:
        Boundary(SQUARE4, holes=["2,0,2,0:3,0,9,6", "6,0,2,0:3,0,9,6"])  # second touches x=8
    assert ei.value.evidence["hole"] == 1
    with pytest.raises(BoundaryError, match="holes 0 and 1"):
        Boundary(SQUARE4, holes=["2,0,2,0:3,0,9,6", "2,0,2,0:3x2,0x2,9x2,6x2"])
    with pytest.raises(BoundaryError, match="counter-clockwise|must be clockwise"):
        Hole((2, 0, 2, 0), (0, 3, 6, 9))
    with pytest.raises(BoundaryError, match="not a lattice vertex"):
        Hole((1, 0, 2, 0), (3, 0, 9, 6))
    with pytest.raises(BoundaryError, match="A,B,C,D"):
        parse_hole("1,2:3,0,9,6")


def test_balance():
    assert Boundary(SQUARE4).is_balanced()
    assert Boundary(SQUARE4).direction_counts().tolist() == [4, 0, 0, 4, 0, 0, 4, 0, 0, 4, 0, 0]
    tri = Boundary("0x2,4x2,8x2")
    assert not tri.is_balanced()
    # holes count too: a hole's directions are opposite to an outer loop of the same shape
    b = Boundary(SQUARE4, holes=["2,0,2,0:3,0,9,6"])
    assert b.is_balanced() and b.direction_counts()[0] == 5


def test_closing_suggestion_closes_exactly():
    from checker_cad.tiling.boundary import closing_dirs

    rng = np.random.default_rng(3)
    for _ in range(40):
        d = rng.integers(0, 12, size=int(rng.integers(1, 15)))
        gap = DIRECTIONS_4D[d].sum(axis=0)
        fix = closing_dirs(gap)
        assert np.array_equal(DIRECTIONS_4D[list(d) + list(fix)].sum(axis=0), [0, 0, 0, 0])
        assert len(fix) <= len(d)  # never longer than walking back
    with pytest.raises(BoundaryError, match="appending '9x3'") as ei:
        validate_loop(parse_dirs("0x4,3x4,6x4,9"))
    assert ei.value.evidence["closing"] == (9, 9, 9)

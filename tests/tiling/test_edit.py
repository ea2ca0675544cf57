"""Boundary editing (Eq. 12): admissibility, area sign, circular runs, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import Boundary, validate_loop
from checker_cad.tiling.edit import boundary_runs, edit_boundary, run_directions
from checker_cad.tiling.lattice import DIRECTIONS_4D
from checker_cad.tiling.shapes import dodecagon, hexagon, rectangle

S3 = math.sqrt(3.0)


def _area(b: Boundary) -> float:
    p, q = b.twice_area()
    return 0.5 * (p + q * S3)


def _check_replacement(old: Boundary, new: Boundary, s: int, e: int, mag: int):
    """The unchanged part is kept verbatim, and the new run starts in d0 - x, ends in d1 + x."""
    d = old.dirs
    k = len(d)
    assert new.dirs[:s] == d[:s]
    tail = d[e + 1 :]
    assert new.dirs[len(new.dirs) - len(tail) :] == tail
    run = new.dirs[s : len(new.dirs) - len(tail)]
    assert run[0] == (d[s] - mag) % 12
    assert run[-1] == (d[e] + mag) % 12
    # same 4D offset as the replaced stretch
    assert np.array_equal(DIRECTIONS_4D[list(run)].sum(0), DIRECTIONS_4D[list(d[s : e + 1])].sum(0))
    # convex (or concave) run: consecutive turns all of one sign, by at most 30 degrees... or equal
    turns = [((b - a + 6) % 12) - 6 for a, b in zip(run, run[1:])]
    assert all(t >= 0 for t in turns) or all(t <= 0 for t in turns)
    assert k > 0


@pytest.mark.parametrize(
    "make, s, e, mag",
    [
        (lambda: rectangle(6, 4), 0, 5, 2),
        (lambda: rectangle(6, 4), 0, 5, 3),
        (lambda: rectangle(6, 4), 0, 5, -2),
        (lambda: dodecagon(4), 0, 7, 4),
        (lambda: dodecagon(4), 0, 7, -1),
        (lambda: hexagon(4), 0, 7, -2),
        (lambda: dodecagon(3), 4, 9, 1),
    ],
)
def test_edit_keeps_admissible_and_area_sign(make, s, e, mag):
    b = make()
    new = edit_boundary(b, s, e, mag)
    validate_loop(new.dirs)  # independent re-validation
    _check_replacement(b, new, s, e, mag)
    da = _area(new) - _area(b)
    assert da * mag > 0  # expansion grows, subtraction shrinks


def test_circular_uses_every_direction():
    b = dodecagon(4)
    new = edit_boundary(b, 0, 7, 4, circular=True)
    run = run_directions(b.dirs[0:8], 4)
    assert len(run) == 10
    present = set(new.dirs[: len(new.dirs) - (len(b.dirs) - 8)])
    assert set(run) <= present
    assert _area(new) > _area(b)


def test_wrapping_range_moves_origin_and_holes():
    b = Boundary(dodecagon(4).dirs, holes=["8,0,8,0:3x2,0x2,9x2,6x2"])
    k = b.n_edges
    new = edit_boundary(b, k - 2, 1, 2)
    validate_loop(new.dirs)
    # the hole keeps its absolute position: its start moved by -(old vertex k-2)
    shift = b.vertices4d()[k - 2]
    assert tuple(new.holes[0].start) == tuple(np.array([8, 0, 8, 0]) - shift)
    assert _area(new) > _area(b)


def test_edit_errors():
    b = rectangle(6, 4)
    with pytest.raises(BoundaryError, match="no convex run"):
        edit_boundary(b, 0, 5, 1)  # 11,0,1 cannot replace a rational straight run
    with pytest.raises(BoundaryError, match="non-zero integer"):
        edit_boundary(b, 0, 5, 0)
    with pytest.raises(BoundaryError, match="out of range"):
        edit_boundary(b, 0, 99, 1)
    with pytest.raises(BoundaryError, match="more than 330"):
        edit_boundary(dodecagon(1), 0, 10, 1)
    with pytest.raises(BoundaryError, match="each used at least once"):
        edit_boundary(b, 0, 5, 2, circular=True)


def test_boundary_runs():
    runs = boundary_runs(rectangle(6, 4))
    assert [(r.start, r.direction, r.length, r.stop) for r in runs] == [
        (0, 0, 6, 5), (6, 3, 4, 9), (10, 6, 6, 15), (16, 9, 4, 19)]

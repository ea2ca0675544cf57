"""Random direction sequences as tiler boundaries: a BoundaryError or a valid boundary, never
another exception or a hang (issue 18). Validity is re-checked here with independent exact
arithmetic in Z[sqrt 3]: closed, simple and counter-clockwise."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import Boundary, closing_dirs
from checker_cad.tiling.lattice import loop_vertices

pytestmark = pytest.mark.hypothesis_long

#: direction k (30k degrees, length 2) as (A, B, C, D): x = A + B*sqrt3, y = C + D*sqrt3
_HALF = [(2, 0, 0, 0), (0, 1, 1, 0), (1, 0, 0, 1), (0, 0, 2, 0), (-1, 0, 0, 1), (0, -1, 1, 0)]
STEP = _HALF + [tuple(-c for c in v) for v in _HALF]


def vertices(dirs: list[int]) -> list[tuple[int, int, int, int]]:
    """The loop's vertices from the origin (the last one is the end point)."""
    p = (0, 0, 0, 0)
    out = [p]
    for d in dirs:
        s = STEP[d % 12]
        p = tuple(a + b for a, b in zip(p, s))
        out.append(p)
    return out


def z3_mul(x: tuple[int, int], y: tuple[int, int]) -> tuple[int, int]:
    return x[0] * y[0] + 3 * x[1] * y[1], x[0] * y[1] + x[1] * y[0]


def z3_sign(v: tuple[int, int]) -> int:
    """Sign of p + q*sqrt3, exactly."""
    p, q = v
    if p >= 0 and q >= 0:
        return (p > 0 or q > 0) - 0
    if p <= 0 and q <= 0:
        return -1 if (p < 0 or q < 0) else 0
    # opposite signs: compare p^2 with 3 q^2
    return (1 if p > 0 else -1) * (1 if p * p > 3 * q * q else -1 if p * p < 3 * q * q else 0)


def cross(o, a, b) -> int:
    """Sign of (a - o) x (b - o), exactly."""
    ax, ay = (a[0] - o[0], a[1] - o[1]), (a[2] - o[2], a[3] - o[3])
    bx, by = (b[0] - o[0], b[1] - o[1]), (b[2] - o[2], b[3] - o[3])
    l, r = z3_mul(ax, by), z3_mul(ay, bx)
    return z3_sign((l[0] - r[0], l[1] - r[1]))


def twice_area(P) -> tuple[int, int]:
    s = (0, 0)
    for i in range(len(P)):
        a, b = P[i], P[(i + 1) % len(P)]
        l, r = z3_mul((a[0], a[1]), (b[2], b[3])), z3_mul((a[2], a[3]), (b[0], b[1]))
        s = (s[0] + l[0] - r[0], s[1] + l[1] - r[1])
    return s


def simple(P) -> bool:
    """No two non-adjacent edges meet, and no vertex repeats (exact orientation tests)."""
    n = len(P)
    if len(set(P)) != n:
        return False
    for i in range(n):
        a, b = P[i], P[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue
            c, d = P[j], P[(j + 1) % n]
            d1, d2 = cross(a, b, c), cross(a, b, d)
            d3, d4 = cross(c, d, a), cross(c, d, b)
            if d1 * d2 < 0 and d3 * d4 < 0:
                return False
            if 0 in (d1, d2, d3, d4):  # collinear contact: overlapping or touching edges
                for p, q, r in ((a, b, c), (a, b, d), (c, d, a), (c, d, b)):
                    if cross(p, q, r) == 0 and all(
                            min(p[k] + 1.7320508075688772 * p[k + 1], q[k] + 1.7320508075688772 * q[k + 1]) - 1e-9
                            <= r[k] + 1.7320508075688772 * r[k + 1]
                            <= max(p[k] + 1.7320508075688772 * p[k + 1], q[k] + 1.7320508075688772 * q[k + 1]) + 1e-9
                            for k in (0, 2)):
                        return False
    return True


def check(dirs: list[int]) -> None:
    try:
        b = Boundary(tuple(dirs))
    except BoundaryError as err:
        assert str(err)
        return
    P = vertices(list(b.dirs))
    assert all(0 <= d < 12 for d in b.dirs)
    assert P[-1] == (0, 0, 0, 0), "accepted a loop that is not closed"
    P = P[:-1]
    assert [tuple(v) for v in loop_vertices(list(b.dirs)).tolist()][:-1] == P
    assert z3_sign(twice_area(P)) > 0, "accepted a clockwise loop"
    assert twice_area(P) == b.twice_area()
    assert simple(P), "accepted a self-intersecting loop"


@given(st.lists(st.integers(-3, 14), min_size=0, max_size=40))
def test_random_sequences(dirs):
    check(dirs)


@given(st.lists(st.integers(0, 11), min_size=1, max_size=24))
def test_random_sequences_closed(dirs):
    # closing the random start makes closed loops: simple or not, either orientation
    try:
        tail = closing_dirs([sum(c) for c in zip(*[STEP[d] for d in dirs])])
    except BoundaryError:
        return
    check(list(dirs) + list(tail))


@given(st.integers(0, 5), st.integers(1, 4), st.integers(1, 4), st.integers(1, 5))
def test_zonogons_are_accepted(d0, a, b, step):
    d1 = d0 + step
    dirs = [d0] * a + [d1 % 12] * b + [(d0 + 6) % 12] * a + [(d1 + 6) % 12] * b
    Boundary(tuple(dirs))  # a parallelogram, counter-clockwise: always admissible

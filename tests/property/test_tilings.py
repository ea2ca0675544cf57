"""Random small tilings: an exact cover whose total tile area equals the domain's exactly
(issue 18). Areas are summed here in exact Z[sqrt 3] arithmetic from the 4D corners, the
domain's from its own direction loop; every edge of a tile is matched by a neighbour's
opposite edge or by the boundary, so that the tiles neither overlap nor leave gaps."""

from __future__ import annotations

from collections import Counter

import pytest
from hypothesis import given
from hypothesis import strategies as st

from checker_cad.errors import TilingInfeasibleError
from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.solve import tile
from tests.property.test_boundaries import twice_area, vertices, z3_sign

pytestmark = pytest.mark.hypothesis_long


def zonogon(dirs3: tuple[int, int, int], counts: tuple[int, int, int]) -> list[int]:
    """A centrally symmetric hexagon: counts[i] edges along dirs3[i], then the opposite sides
    (directions strictly increasing within a half turn: convex, counter-clockwise)."""
    half = [d for d, c in zip(dirs3, counts) for _ in range(c)]
    return half + [(d + 6) % 12 for d in half]


@st.composite
def domains(draw):
    d0 = draw(st.integers(0, 11))
    steps = sorted(draw(st.lists(st.integers(1, 5), min_size=2, max_size=2, unique=True)))
    counts = tuple(draw(st.integers(0, 2)) for _ in range(3))
    counts = (max(counts[0], 1), max(counts[1], 1), counts[2])
    return zonogon((d0, (d0 + steps[0]) % 12, (d0 + steps[1]) % 12), counts)


def check_tiling(dirs: list[int], res) -> None:
    P4 = [tuple(int(c) for c in v) for v in res.vertices4d.tolist()]
    total = (0, 0)
    half_edges: Counter = Counter()
    for t, kind in zip(res.tiles, res.kinds):
        corners = [P4[i] for i in t.tolist()]
        a = twice_area(corners)
        assert z3_sign(a) > 0, "a tile is clockwise or flat"
        assert a == {"square": (8, 0), "rhombus60": (0, 4), "rhombus30": (4, 0),
                     "triangle": (0, 2)}[kind], (kind, a)
        total = (total[0] + a[0], total[1] + a[1])
        for p, q in zip(corners, corners[1:] + corners[:1]):
            half_edges[(p, q)] += 1
    domain = vertices(dirs)[:-1]
    assert total == twice_area(domain), "the tiles' area differs from the domain's"
    boundary = Counter(zip(domain, domain[1:] + domain[:1]))
    for (p, q), n in half_edges.items():
        assert n == 1, "two tiles share a half-edge in the same direction (overlap)"
        if (q, p) not in half_edges:
            assert boundary[(p, q)] == 1, "a tile edge is matched neither by a tile nor the boundary"
    for (p, q) in boundary:
        assert half_edges[(p, q)] == 1, "a boundary edge is not covered"


@given(domains(), st.booleans())
def test_small_tilings_cover_exactly(dirs, triangles):
    # a zonogon is always tileable by rhombi: no error is acceptable here
    res = tile(Boundary(tuple(dirs)), triangles=triangles,
               params=TilingParams(time_limit=20.0, workers=1, seed=0))
    assert len(res.tiles) == sum(1 for _ in res.kinds) > 0
    check_tiling(dirs, res)


@given(st.integers(1, 3), st.booleans())
def test_triangle_domains(n, triangles):
    # an equilateral triangle of side n needs triangles: infeasible without, exact with
    dirs = [0] * n + [4] * n + [8] * n
    try:
        res = tile(Boundary(tuple(dirs)), triangles=triangles,
                   params=TilingParams(time_limit=20.0, workers=1, seed=0))
    except TilingInfeasibleError:
        assert not triangles
        return
    assert triangles
    check_tiling(dirs, res)

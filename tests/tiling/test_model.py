"""The CP-SAT model on its own (no warm start): exact cover, triangles, enumeration, bans."""

import pytest

from checker_cad.errors import TilingInfeasibleError
from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.enumerate import enumerate_tilings
from checker_cad.tiling.model import TilingParams, build_model
from checker_cad.tiling.placements import enumerate_placements
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.solve import tile, tile_solutions

COLD = TilingParams(time_limit=60, warm_start=False)


@pytest.mark.parametrize("space", ["p2", "4d"])
def test_cp_sat_tiles_12gon_side2_exactly(space):
    b = shape_boundary("12gon:2")
    r = tile(b, params=COLD, space=space)
    assert r.stats.method == "cp-sat" and r.stats.status == "OPTIMAL"
    chk = r.check()
    assert chk.ok and chk.twice_area == b.twice_area()
    assert r.stats.tiles == 60 and r.stats.triangles == 0
    # area forces 12 squares, 24 rhombi of 60 and 24 of 30 degrees
    assert r.kind_counts() == {"square": 12, "rhombus60": 24, "rhombus30": 24, "triangle": 0}


def test_hexagon_enumeration_matches_macmahon():
    # lozenge tilings of the hexagon with sides 2,2,2: MacMahon's formula gives 20
    pl = enumerate_placements(shape_boundary("hexagon:2"))
    status, sols = enumerate_tilings(build_model(pl), limit=100)
    assert status == "OPTIMAL" and len(sols) == 20
    assert len({s.tobytes() for s in sols}) == 20


def test_k_solutions_are_distinct_and_exact():
    b = shape_boundary("hexagon:2")
    res = tile_solutions(b, 5, params=COLD)
    assert len(res) == 5
    keys = {tuple(sorted(map(tuple, (r.vertices4d[t].sum(axis=0) for t in r.tiles)))) for r in res}
    assert len(keys) == 5
    assert all(r.check().ok for r in res)
    # asking for more solutions than exist stops at the true count
    assert len(tile_solutions(b, 25, params=COLD)) == 20


def test_triangle_needs_triangles_and_minimum_is_proven():
    b = shape_boundary("triangle:3")
    with pytest.raises(TilingInfeasibleError, match="--triangles"):
        tile(b, params=COLD)
    r = tile(b, triangles=True, params=COLD)
    # up/down unit-triangle imbalance of a side-3 triangle is 3: at least 3 triangles
    assert r.stats.triangles == 3 and r.stats.proven
    assert r.check().ok


def test_nonconvex_boundary_with_hole():
    # a 16 x 10 rectangle with a 4 x 4 notch at the top, and a 2 x 2 square hole
    dirs = "0x8,3x5,6x2,9x2,6x2,3x2,6x4,9x5"
    b = Boundary(dirs, ("4,0,2,0:3x1,0x1,9x1,6x1",))
    r = tile(b, triangles=True, params=COLD)
    chk = r.check()
    assert chk.ok, chk.message
    assert chk.twice_area == b.twice_area()
    # the hole's corners are tiling vertices (loop vertices are covered by their sectors)
    V = {tuple(v) for v in r.vertices4d.tolist()}
    assert {(4, 0, 2, 0), (4, 0, 4, 0), (6, 0, 4, 0), (6, 0, 2, 0)} <= V


def test_zone_arguments_refuse_impossible_domains_at_once():
    with pytest.raises(TilingInfeasibleError, match="opposite"):
        tile(shape_boundary("triangle:5"))
    with pytest.raises(TilingInfeasibleError, match="180 degree"):
        tile(shape_boundary("12gon:3"), symmetry="rot2")
    # even sides are fine, and so is the same odd domain with triangles allowed
    assert tile(shape_boundary("12gon:2"), symmetry="rot2").check().ok


def test_the_uncoverable_slice_hint_names_triangles_only_when_they_are_not_in_use():
    from checker_cad.tiling.model import _has_triangles

    b = shape_boundary("hexagon:2")
    assert not _has_triangles(enumerate_placements(b))
    assert _has_triangles(enumerate_placements(b, triangles=True))

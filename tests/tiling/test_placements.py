"""Placement enumeration: counts, exact containment, holes, lookup."""

import numpy as np
import pytest

from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.placements import (
    SHAPE_DIRS,
    enumerate_placements,
    find_placements,
)
from checker_cad.tiling.shapes import shape_boundary


def test_shape_table_is_the_paper_tile_set():
    kinds = [len(s) for s in SHAPE_DIRS]
    assert kinds.count(4) == 15 and kinds.count(3) == 4
    # 3 squares, 6 rhombi of 60 degrees, 6 of 30 degrees (Fig. 12)
    from checker_cad.tiling.placements import SHAPE_KIND

    assert np.bincount(SHAPE_KIND, minlength=4).tolist() == [3, 6, 6, 4]


@pytest.mark.parametrize("space", ["p2", "4d"])
def test_placements_lie_inside_and_are_symmetric_in_count(space):
    b = shape_boundary("12gon:2")
    pl = enumerate_placements(b, space=space, triangles=True)
    assert pl.n_placements > 0
    k = np.bincount(pl.kind, minlength=4)
    assert k[3] > 0
    # superset property: every tile of a (constructive, symmetric or not) tiling is a placement
    from checker_cad.tiling.placements import embed
    from checker_cad.tiling.warmstart import zonogon_tiling

    for group in (None, [(0, False), (4, False), (8, False)]):
        C, _ = zonogon_tiling(b, group=group, seed=3)
        assert (find_placements(pl, embed(C, space)) >= 0).all()
    if space == "4d":
        # every corner of every placement is inside or on the domain (exact test)
        C = pl.points[pl.corners[pl.corners >= 0]]
        assert (b.contains(C) >= 0).all()
        # a tile's centroid (sum of corners) is strictly inside
        quads = pl.corners[pl.corners[:, 3] >= 0]
        S = pl.points[quads].sum(axis=1)  # 4 * centroid: test on scaled loop
        from checker_cad.tiling.geometry2d import points_in_polygon

        assert (points_in_polygon(S, 4 * b.vertices4d()) == 1).all()


def test_hole_removes_placements_and_lookup_roundtrip():
    outer = shape_boundary("12gon:2")
    ring = Boundary(outer.dirs, ("1,0,2,1:5,4,3,2,1,0,11,10,9,8,7,6",))
    full = enumerate_placements(outer, space="4d")
    holed = enumerate_placements(ring, space="4d")
    assert holed.n_placements < full.n_placements
    # no placement of the ring has a corner strictly inside the hole
    C = holed.points[holed.corners[holed.corners >= 0]]
    assert (ring.contains(C) >= 0).all()
    ids = find_placements(holed, holed.points[holed.corners[:50]])
    np.testing.assert_array_equal(ids, np.arange(50))

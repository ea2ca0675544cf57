"""The exact cover check and the constructive zonogon tilings."""

import numpy as np
import pytest

from checker_cad.tiling.result import check_cover
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.warmstart import zonogon_runs, zonogon_tiling

NONE = np.zeros((0, 3, 4), np.int64)


@pytest.mark.parametrize("spec,n", [("12gon:2", 60), ("12gon:5", 375), ("hexagon:3", 27), ("rectangle:4x2", 8)])
def test_constructive_tiling_is_an_exact_cover(spec, n):
    b = shape_boundary(spec)
    C, _ = zonogon_tiling(b)
    assert len(C) == n
    chk = check_cover(b, C, NONE)
    assert chk.ok and chk.area_ok and chk.slices_ok
    assert chk.twice_area == b.twice_area()


def test_cover_check_rejects_gaps_overlaps_and_bad_shapes():
    b = shape_boundary("12gon:2")
    C, _ = zonogon_tiling(b)
    assert not check_cover(b, C[1:], NONE).ok  # gap
    dup = np.concatenate([C, C[:1]])
    chk = check_cover(b, dup, NONE)
    assert not chk.ok and not chk.area_ok  # overlap
    bad = C.copy()
    bad[0, 2] += np.array([2, 0, 0, 0])
    assert not check_cover(b, bad, NONE).shapes_ok


def test_zonogon_detection():
    assert zonogon_runs(shape_boundary("12gon:3").dirs)[2].tolist() == [3] * 6
    assert zonogon_runs(shape_boundary("triangle:3").dirs) is None

"""Triangle-pair windows (:mod:`checker_cad.tiling.triangle_lns`) on divided first tilings.

Outlines drawn here (:mod:`tests.tiling.test_divide`): a Fourier blob with an elliptic hole,
a facade with an arched top and three windows, and a letter C, at sizes the divide tiles (the
second sizes of the acceptance list are in :mod:`tests.tiling.test_divide`). The
first tiling comes from the divide and conquer (node and run budgets, no deadline); the
windows are bounded by a step count and CP-SAT's deterministic time, never by the clock.
Each result is re-checked independently: every needed slice row covered exactly once,
the 4D lift with the holes in place and the exact area in Z[sqrt3], and the zone-balance
bound.
"""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.tiling.bounds import triangle_lower_bound
from checker_cad.tiling.divide import DivideParams, divide_tiling
from checker_cad.tiling.placements import enumerate_placements
from checker_cad.tiling.triangle_lns import triangle_balance, triangle_lns
from tests.tiling.test_cover_dfs import _exact_rows
from tests.tiling.test_divide import _exact_area, blob_with_hole, facade, letter_c

CASES = {
    "blob-hole-90": lambda: (blob_with_hole(90), {}),
    "facade-100": lambda: (facade(100), {}),
    "letter-c-90": lambda: (letter_c(90), {"target_tiles": 100}),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_pair_windows_keep_an_exact_cover_with_fewer_triangles(name):
    b, kw = CASES[name]()
    pl = enumerate_placements(b, space="p2", triangles=True)
    ids, ds = divide_tiling(b, pl, deadline=np.inf, params=DivideParams(max_runs=20, **kw))
    assert ids is not None, ds.reason
    lb = triangle_lower_bound(b).value
    before = int(pl.is_triangle[ids].sum())
    out, st = triangle_lns(pl, ids, deadline=np.inf, target=lb, max_steps=25)
    _exact_rows(pl, out)
    _exact_area(pl, out, b)
    after = int(pl.is_triangle[out].sum())
    assert st.start == before and st.end == after
    assert lb <= after <= before
    if before > lb + 2:  # opposite pairs exist: the windows remove some
        assert after < before and st.annihilations >= 1
    # zone balance is invariant: the triangles' net balance equals the boundary's
    bal = triangle_balance(pl)
    assert (bal[out].sum(axis=0) == bal[ids].sum(axis=0)).all()


def test_balance_of_the_four_triangle_orientations():
    """Each triangle's balance is one of +-v0, +-v1 and the rhombi have none; on a domain
    with only rhombi possible the net balance of any tiling is the boundary's, 0."""
    b = facade(100)
    pl = enumerate_placements(b, space="p2", triangles=True)
    bal = triangle_balance(pl)
    tri = pl.is_triangle
    assert not bal[~tri].any()
    got = {tuple(v) for v in bal[tri].tolist()}
    assert got == {(1, 0), (0, 1), (-1, 0), (0, -1)}
    lb = triangle_lower_bound(b)
    ids, _ = divide_tiling(b, pl, deadline=np.inf, params=DivideParams(max_runs=20))
    assert ids is not None
    assert tuple(bal[ids].sum(axis=0)) in {(lb.k0, lb.k1), (-lb.k0, -lb.k1)}

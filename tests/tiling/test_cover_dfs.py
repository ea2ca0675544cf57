"""The compiled depth-first exact cover and the first tiling built on it (issue 16).

Outlines drawn here: smooth random blobs from a Fourier series of the radius (curved,
non-convex), fitted to admissible loops. Every cover is re-checked with independent code:
each needed slice row covered exactly once (from the placements' incidence), and, on the
lifted 4D corners, the exact area in Z[sqrt3] (integer arithmetic) against the boundary's.
Budgets are node counts and run counts, never wall-clock time.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from checker_cad.tiling._cover_dfs import BUDGET, DONE, EXHAUSTED, dfs_cover
from checker_cad.tiling.cover import dfs_tiling
from checker_cad.tiling.lattice import loop_vertices
from checker_cad.tiling.placements import enumerate_placements
from tests.tiling.test_front import _twice_area


def fourier_blob(seed: int = 0, k: int = 5, m: int = 400) -> np.ndarray:
    """A smooth closed curve ``r(t) = 1 + sum_j a_j cos(j t + phi_j)`` (m points, CCW)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    r = np.ones(m)
    for j in range(2, k + 1):
        r += rng.normal(0.0, 0.35 / j) * np.cos(j * t + rng.uniform(0.0, 2.0 * np.pi))
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)


def blob_boundary(seed: int, size: int):
    from checker_cad.tiling.outline import fit_outline

    return fit_outline(fourier_blob(seed), size=size).boundary


def _csr(keys: np.ndarray, vals: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(keys, kind="stable")
    return np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=n))]), vals[order]


def _exact_rows(pl, ids: np.ndarray) -> None:
    """Every slice row inside the domain covered exactly once, no other row covered."""
    N = pl.n_points
    need = ((pl.allowed[np.repeat(np.arange(N), 12)] >> np.tile(np.arange(12), N)) & 1) == 1
    sel = np.isin(pl.cover_cols, ids)
    hits = np.bincount(pl.cover_rows[sel], minlength=12 * N)
    assert (hits[need] == 1).all(), f"{int((hits[need] != 1).sum())} rows not covered once"
    assert (hits[~need] == 0).all()


def _exact_area(pl, ids: np.ndarray, b) -> None:
    """Lift the cover to 4D and compare the tiles' exact area with the boundary's."""
    from checker_cad.tiling._solve_problem import _lift_p2

    pos = _lift_p2(pl, ids, b)
    assert pos is not None, "the cover does not lift"
    p = q = 0
    for c in pl.corners[ids]:
        a, bq = _twice_area(pos[c[c >= 0]])
        assert (a, bq) in ((8, 0), (4, 0), (0, 4), (0, 2))
        p, q = p + a, q + bq
    assert (p, q) == _twice_area(loop_vertices(b.dirs)[:-1])


def test_kernel_small_exact_cover():
    """Rows 0..3; placements {0,1}, {2,3}, {1,2}, {0}, {3}: covers are {0,1}+{2,3} and
    {0}+{1,2}+{3}; without placement 3 and 0 ({0}, {0,1}) row 0 cannot be covered."""
    sets = [[0, 1], [2, 3], [1, 2], [0], [3]]
    cols = np.repeat(np.arange(len(sets)), [len(s) for s in sets])
    rows = np.concatenate(sets)
    cp, cr = _csr(cols, rows, len(sets))
    rp, rc = _csr(rows, cols, 4)
    need = np.ones(4, bool)
    scan = np.arange(4)
    pref = np.arange(len(sets))
    code, chosen, _, _ = dfs_cover(cp, cr, rp, rc, need, scan, pref, np.zeros(5, bool), 100)
    assert code == DONE
    cover = np.bincount(rows[np.isin(cols, np.flatnonzero(chosen))], minlength=4)
    assert (cover == 1).all()
    off = np.array([True, False, False, True, False])
    code, _, _, _ = dfs_cover(cp, cr, rp, rc, need, scan, pref, off, 100)
    assert code == EXHAUSTED
    fixed = np.array([False, False, True, False, False])  # {1,2} fixed: {0} and {3} complete
    code, chosen, _, _ = dfs_cover(cp, cr, rp, rc, need, scan, pref, np.zeros(5, bool), 100,
                                   fixed=fixed)
    assert code == DONE and chosen.tolist() == [False, False, True, True, True]
    code, _, nodes, _ = dfs_cover(cp, cr, rp, rc, need, scan, pref, np.zeros(5, bool), 1)
    assert code in (DONE, BUDGET) and nodes >= 1


@pytest.mark.parametrize("seed,size", [(0, 28), (3, 40)])
def test_first_tiling_of_a_fourier_blob_is_an_exact_cover(seed, size):
    b = blob_boundary(seed, size)
    pl = enumerate_placements(b, space="p2", triangles=True)
    ids, cs = dfs_tiling(pl, deadline=time.perf_counter() + 1e9, seed=0, max_runs=400)
    assert ids is not None, cs
    _exact_rows(pl, ids)
    _exact_area(pl, ids, b)
    assert cs.triangles == int(pl.is_triangle[ids].sum())


def test_first_tiling_is_deterministic():
    b = blob_boundary(1, 28)
    pl = enumerate_placements(b, space="p2", triangles=True)
    runs = [dfs_tiling(pl, deadline=time.perf_counter() + 1e9, seed=5, max_runs=50) for _ in range(2)]
    a, b2 = runs[0][0], runs[1][0]
    assert (a is None) == (b2 is None)
    if a is not None:
        assert np.array_equal(a, b2)
    assert runs[0][1].nodes == runs[1][1].nodes


def test_no_tiling_is_proven():
    """A triangle of side 3 has no tiling by rhombi alone: the search exhausts its tree."""
    from checker_cad.tiling.shapes import shape_boundary

    pl = enumerate_placements(shape_boundary("triangle:3"), space="p2", triangles=False)
    ids, cs = dfs_tiling(pl, deadline=time.perf_counter() + 1e9, max_runs=5)
    assert ids is None and cs.reason == "infeasible"


def test_tile_on_a_fourier_blob_meets_the_bound():
    """The public tiler on a curved outline: a verified cover, triangles >= lower bound."""
    from checker_cad.tiling import TilingParams, tile
    from tests.tiling.test_front import assert_exact_cover

    b = blob_boundary(2, 32)
    r = tile(b, triangles=True, params=TilingParams(time_limit=20, workers=1))
    assert_exact_cover(b, r)
    assert r.stats.triangles >= r.stats.lower_bound >= 0

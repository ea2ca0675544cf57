"""Noisy and sheared inputs (issue 21): jittered saddle grids and parallelogram grids converge
in few LM steps, without flipped quads, on the input surface."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from checker_cad.solve import Status, optimize
from checker_cad.solve import api as api_module


def jittered_saddle(n: int, jitter: float, seed: int, shear: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``n x n`` quads on ``z = (x^2 - y^2) / 2``, jittered and sheared (the benchmark's grids)."""
    from checker_cad.mesh.primitives import jittered_grid

    return jittered_grid(n, jitter, seed, shear=shear, curve="saddle")


def _cos(V, F):
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    return np.abs(np.einsum("ij,ij->i", d1, d2)) / (np.linalg.norm(d1, axis=1)
                                                    * np.linalg.norm(d2, axis=1))


def _n_flipped(V0, V, F):
    def area(P):
        return np.cross(P[F[:, 2]] - P[F[:, 0]], P[F[:, 3]] - P[F[:, 1]])
    return int(np.count_nonzero(np.einsum("ij,ij->i", area(V0), area(V)) <= 0))


def _surface_distance(V0, F, P, k=40):
    """Distance of ``P`` to dense samples of the input's triangles (>= the true distance)."""
    a, b = np.meshgrid(np.linspace(0, 1, k), np.linspace(0, 1, k), indexing="ij")
    keep = a + b <= 1
    a, b = a[keep], b[keep]
    pts = []
    for t in (F[:, [0, 1, 2]], F[:, [0, 2, 3]]):
        A, B, C = V0[t[:, 0]], V0[t[:, 1]], V0[t[:, 2]]
        pts.append((A[:, None] + a[None, :, None] * (B - A)[:, None]
                    + b[None, :, None] * (C - A)[:, None]).reshape(-1, 3))
    return cKDTree(np.concatenate(pts)).query(P)[0]


def _check(V0, F, res, max_steps, drift=1e-3):
    assert res.status == Status.CONVERGED, res.message
    assert res.iterations <= max_steps
    assert _cos(res.V, F).max() <= 1e-10
    assert _n_flipped(V0, res.V, F) == 0
    bbox = np.linalg.norm(np.ptp(V0, axis=0))
    # the sampling adds at most 1.3e-3 (k=40 on edges up to 0.1), a third of 1e-3 x bbox
    assert _surface_distance(V0, F, res.V).max() <= drift * bbox


@pytest.mark.parametrize("jitter, seed", [(0.2, 0), (0.2, 1), (0.3, 0)])
def test_jittered_saddle_with_surface_closeness(jitter, seed):
    """The CLI's first attempt (surface closeness 1, decay 0.5): plain damping ran into the
    orientation limit and the diagonal guard on these (10k quads: 20-28 steps, up to 96 quads
    at the guard, 0.6 % drift); the smoothed first steps converge in 7 here."""
    V, F = jittered_saddle(30, jitter, seed)
    res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12)
    _check(V, F, res, max_steps=9)
    assert res.extra["n_diagonal_guard"] == 0
    assert res.extra["max_diagonal_ratio"] < 6.0  # the input's largest is 2.6-3.1


def test_jittered_saddle_with_the_library_defaults():
    V, F = jittered_saddle(30, 0.2, 2)
    res = optimize(V, F)
    assert res.status == Status.CONVERGED and res.iterations <= 8
    assert _cos(res.V, F).max() <= 1e-12 and _n_flipped(V, res.V, F) == 0


def test_sheared_grid_converges_in_few_steps():
    """A parallelogram grid (shear 0.5, 10 % jitter): 91 steps with plain damping, 8 now."""
    V, F = jittered_saddle(30, 0.1, 0, shear=0.5)
    res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12)
    _check(V, F, res, max_steps=12)


def test_strongly_sheared_grid_converges_where_plain_damping_did_not():
    """Shear 1 (the diagonals 63 degrees apart): plain damping stops with max |cos| 0.68
    (status -4 with the step bounds, 100 steps without); the smoothed steps converge (the
    shape must change: the drift is reported, 2 % here)."""
    V, F = jittered_saddle(30, 0.1, 1, shear=1.0)
    kw = dict(reference="input", close=1.0, decay=0.5, tol_cos=1e-12, max_iter=60)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SMOOTH_WEIGHT", 0.0)
        plain = optimize(V, F, **kw)
    assert not plain.success and plain.max_abs_cos > 0.1
    res = optimize(V, F, **kw)
    _check(V, F, res, max_steps=35, drift=0.05)  # 29
    assert res.extra["max_surface_distance_rel_bbox"] <= 0.05


def _min_diagonal_fraction(V0, V, F):
    def lengths(P):
        return np.stack([np.linalg.norm(P[F[:, 2]] - P[F[:, 0]], axis=1),
                         np.linalg.norm(P[F[:, 3]] - P[F[:, 1]], axis=1)], axis=1)
    return float((lengths(V) / lengths(V0)).min())


@pytest.mark.parametrize("shear, max_steps", [(0.5, 18), (1.0, 28)])
def test_sheared_grids_converge_with_quads_resting_at_the_diagonal_guard(shear, max_steps):
    """50 x 50 parallelogram grids (10 % jitter), the command's first attempt: the boundary
    strips of quads end at the diagonal guard. The guard's rows kept a little above its limit
    (``DiagonalGuardTerm.BAND``) and no step bounds under the smoothed damping: 15 and 23
    steps measured; before, 21 steps and a stall at the input (max |cos| 0.74, the bounds
    refusing the steps of the quads at the guard)."""
    V, F = jittered_saddle(50, 0.1, 0, shear=shear)
    res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12)
    _check(V, F, res, max_steps=max_steps, drift=0.01)  # measured 5.9e-4, 6.0e-3 x bbox
    assert _min_diagonal_fraction(V, res.V, F) >= 0.1 * (1 - 1e-6)
    assert res.extra["n_diagonal_guard"] > 0  # the guard holds quads


def test_sheared_grid_stalls_with_the_old_guard_rows_and_step_bounds():
    """The failure the two changes remove (the 50 x 50 grid sheared by 1 as above): the guard's
    rows only below its limit and the step bounds with the smoothed damping."""
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm

    V, F = jittered_saddle(50, 0.1, 0, shear=1.0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(DiagonalGuardTerm, "BAND", 0.0)
        mp.setattr(api_module, "BARRIER_WITH_SMOOTH", True)
        old = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12,
                       max_iter=28)
    assert not old.success and old.max_abs_cos > 0.5


def test_step_bounds_keep_every_iterate_unfolded():
    """With the orientation limit as a bound of the step no accepted iterate is folded (plain
    damping's first step flipped 75 of 10k quads on the jittered saddle)."""
    V, F = jittered_saddle(30, 0.3, 1)
    flips = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SMOOTH_WEIGHT", 0.0)  # the bound alone
        res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12,
                       callback=lambda info: flips.append(info.figures["n_flipped"]))
    assert res.success and res.iterations <= 40
    assert flips and max(flips) == 0


def _white_planarity(V, F):
    """Largest planarity (distance from the best-fit plane / mean edge) of the 4-corner white
    faces of the interior grid vertices, measured independently (SVD)."""
    n = round(float(np.sqrt(F.shape[0])))
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    # the white face of vertex (i, j): the edge midpoints towards its four neighbours (flat
    # iff those neighbours are coplanar)
    worst = 0.0
    for i in range(1, n):
        for j in range(1, n):
            c = V[idx[i, j]]
            Q = np.array([(c + V[idx[i + a, j + b]]) / 2.0
                          for a, b in ((1, 0), (0, 1), (-1, 0), (0, -1))])
            C = Q - Q.mean(axis=0)
            e = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
            worst = max(worst, float(np.abs(C @ np.linalg.svd(C)[2][-1]).max() / e))
    return worst


def test_smooth_method_reaches_both_planar_targets_on_the_wave_facade():
    """The 50 x 50 parallelogram facade on a wave (diagonals ~33 deg off the principal
    directions), interior white faces planar, closeness decaying: plain LM stops after 100
    steps at max |cos| 9e-5, planarity 3e-5; the Laplacian in the damping converges in 14."""
    from checker_cad.mesh.primitives import jittered_grid

    V, F = jittered_grid(50, 0.05, 0, shear=0.5, curve="wave")
    kw = {"planar": 1.0, "close": 1.0, "decay": 0.1, "tol_cos": 1e-12, "tol_planarity": 1e-8}
    res = optimize(V, F, method="smooth", max_iter=40, **kw)
    assert res.status == Status.CONVERGED and res.iterations <= 20
    assert _cos(res.V, F).max() <= 1e-10 and _n_flipped(V, res.V, F) == 0
    assert bool(np.all(np.isfinite(res.V)))
    assert _white_planarity(res.V, F) <= 1e-6
    plain = optimize(V, F, max_iter=20, **kw)
    assert not plain.success  # the same budget without the smoothing


@pytest.mark.parametrize("n, jitter, seed", [(50, 0.3, 0), (50, 0.3, 1), (70, 0.2, 0)])
def test_surface_closeness_without_the_smoothed_damping(n, jitter, seed):
    """The command's first attempt above ``SMOOTH_MAX_FACES`` quads (the 100k-quad path: no
    smoothed damping), here on small grids: from ``mu`` 1e-4 the first step moved every vertex
    along the surface at once (the point-to-plane pull damps only normal moves) and the run
    crawled: 20, 38, 24 steps, drift up to 4.7e-3 x bbox (the 316 x 316 one stalled at its
    input); with ``api.SURFACE_MU0``, ``SURFACE_MU_SHRINK`` and ``SURFACE_NEAR_FROM``: 10, 7,
    9."""
    V, F = jittered_saddle(n, jitter, seed)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SMOOTH_MAX_FACES", 0)
        res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-10)
    _check(V, F, res, max_steps=13)
    assert res.extra["max_surface_distance_rel_bbox"] <= 1e-3


def _diagonal_ratio(V, F):
    """Long / short diagonal per quad (the black rectangle's aspect), measured here."""
    d1 = np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1)
    d2 = np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)
    return np.maximum(d1, d2) / np.minimum(d1, d2)


@pytest.mark.parametrize("shear, max_steps, max_ratio", [(0.5, 27, 14.0), (1.0, 31, 10.0)])
def test_sliver_guard_keeps_sheared_grids_free_of_slivers(shear, max_steps, max_ratio):
    """50 x 50 parallelogram grids (10 % jitter), the command's first attempt. By default
    (``api.SLIVER_GUARD`` off) the first, barely smoothed steps slide the interior along the
    surface and leave strips of slivers along the sheared sides, held by the diagonal guard:
    15 and 23 steps, 14 and 283 quads at the guard, long / short diagonal up to 30 and 39
    (checked below). With the sliver guard: 24 and 28 steps, none at the guard, up to 12.7
    and 8.9 (the input's largest: 2.8 and 3.5), drift 5.4e-3 and 1.9e-2 x bbox."""
    V, F = jittered_saddle(50, 0.1, 0, shear=shear)
    kw = dict(reference="input", close=1.0, decay=0.5, tol_cos=1e-12)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SLIVER_GUARD", True)
        res = optimize(V, F, **kw)
    _check(V, F, res, max_steps=max_steps, drift=0.03)
    assert _min_diagonal_fraction(V, res.V, F) >= 0.1 * (1 - 1e-6)
    assert res.extra["n_diagonal_guard"] == 0
    ratio = _diagonal_ratio(res.V, F)
    assert ratio.max() <= max_ratio
    assert res.extra["max_diagonal_ratio"] == pytest.approx(ratio.max(), rel=1e-9)
    if shear == 1.0:  # the default, for comparison: slivers pinned at the guard
        old = optimize(V, F, **kw)
        assert old.success and old.extra["n_diagonal_guard"] > 100
        assert _diagonal_ratio(old.V, F).max() > 30.0


def test_sliver_guard_keeps_the_jittered_saddle_converging():
    """The jittered saddle (30 x 30, 20 %) with the sliver guard: converged, unfolded, no
    quad at the diagonal guard (6 steps with it and without it; the 100 x 100 ones of the
    benchmark took 8, 14, 8 steps with it against 6, 6, 6)."""
    V, F = jittered_saddle(30, 0.2, 0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SLIVER_GUARD", True)
        res = optimize(V, F, reference="input", close=1.0, decay=0.5, tol_cos=1e-12)
    _check(V, F, res, max_steps=8)
    assert res.extra["n_diagonal_guard"] == 0


def test_inner_products_do_not_depend_on_the_blas_thread_count():
    """The LM's costs and predicted decreases are sums over 10k+ entries: ``a @ b`` (BLAS
    ddot) splits them over the BLAS threads, so the 400-step planar rounds of the wave facade
    took 418 steps at 1 thread and 597 at 2 (issue 21). ``_sparse.dot`` sums in one order."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from checker_cad.solve._sparse import dot

    a = np.random.default_rng(0).standard_normal(30000)
    b = np.random.default_rng(1).standard_normal(30000)
    with threadpoolctl.threadpool_limits(1):
        one = dot(a, b)
    with threadpoolctl.threadpool_limits(2):
        two = dot(a, b)
    assert one == two
    assert one == pytest.approx(float(a @ b), rel=1e-12)

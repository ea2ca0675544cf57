"""Convergence, statuses, options and bad input of checker_cad.solve.optimize."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from checker_cad.errors import (
    DegenerateFaceError,
    EmptyMeshError,
    NonFiniteError,
    NonQuadFaceError,
    SolverError,
    TargetError,
)
from checker_cad.solve import Status, optimize, random_ratios


def _angles_between_diagonals(V, F):
    d1 = V[F[:, 2]] - V[F[:, 0]]
    d2 = V[F[:, 3]] - V[F[:, 1]]
    c = np.einsum("ij,ij->i", d1, d2) / np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def test_rhombic_grid_needs_zero_iterations(rhombi):
    V, F = rhombi(6, 5)
    res = optimize(V, F)
    assert res.status == Status.CONVERGED and res.success
    assert res.iterations == 0
    np.testing.assert_array_equal(res.V, V)


def test_perturbed_rhombic_grid_converges_back(rhombi):
    V, F = rhombi(6, 5)
    rng = np.random.default_rng(1)
    Vp = V + np.concatenate([rng.uniform(-0.08, 0.08, (len(V), 2)), np.zeros((len(V), 1))], 1)
    res = optimize(Vp, F)
    assert res.success and res.iterations > 0
    assert res.max_abs_cos_initial > 1e-2
    assert res.max_abs_cos <= 1e-12
    # independent measure: angle between the diagonals is 90 degrees
    np.testing.assert_allclose(_angles_between_diagonals(res.V, F), 90.0, atol=1e-9)
    assert res.extra["flipped_faces"] == 0
    # stays planar (nothing pushes it out of z = 0) and near the input
    assert np.abs(res.V[:, 2]).max() < 1e-12
    assert np.abs(res.V - Vp).max() < 0.2



def test_regularisers_released_near_the_solution(rhombi):
    """Near orthogonality the decaying closeness pull is dropped, so the end converges
    quadratically: a 1e-5 perturbation needs at most 2 steps (it held the residual at the
    weight's size before, one decade per step); with decay=1 the pull stays and costs steps."""
    V, F = rhombi(8, 7)
    rng = np.random.default_rng(3)
    Vp = V + np.concatenate([rng.uniform(-1e-5, 1e-5, (len(V), 2)), np.zeros((len(V), 1))], 1)
    fast = optimize(Vp, F, tol_cos=1e-12)
    assert fast.success and 1 <= fast.iterations <= 2
    np.testing.assert_allclose(_angles_between_diagonals(fast.V, F), 90.0, atol=1e-9)
    assert np.abs(fast.V - Vp).max() < 1e-3  # moved by the perturbation's size only
    held = optimize(Vp, F, tol_cos=1e-12, decay=1.0, close=1e-2, max_iter=30)
    assert held.iterations > fast.iterations

def test_freeform_grid_history_and_result_fields(grid):
    V, F = grid(12, 10, amp=0.3, bump=1.0, seed=2)
    seen = []
    res = optimize(V, F, callback=lambda info: seen.append(info.iteration))
    assert res.success and res.max_abs_cos <= 1e-12
    assert seen == list(range(1, res.iterations + 1))
    h = res.history
    assert len(h["orth"]) == res.iterations + 1
    assert h["orth"][-1] < 1e-20 < h["orth"][0]
    assert h["max_abs_cos"][0] == pytest.approx(res.max_abs_cos_initial)
    assert res.max_planarity == 0.0 and res.max_ratio_error == 0.0
    d = res.to_dict()
    json.dumps(d, allow_nan=False)
    for key in ("status", "iterations", "max_abs_cos", "max_planarity", "wall_s", "message",
                "success", "history", "max_abs_cos_initial", "max_ratio_error",
                "flipped_faces", "n_faces"):
        assert key in d
    with pytest.raises(Exception):
        res.status = 3  # frozen


def test_quadmesh_input_gives_mesh(grid):
    from checker_cad.mesh import QuadMesh

    V, F = grid(5, 4, amp=0.2, seed=4)
    res = optimize(QuadMesh(V, F))
    assert res.mesh is not None and res.mesh.n_faces == len(F)
    np.testing.assert_array_equal(res.mesh.V, res.V)
    np.testing.assert_array_equal(res.mesh.F, F)


def test_scale_and_translation_invariance(grid):
    V, F = grid(6, 5, amp=0.25, bump=0.8, seed=5)
    a = optimize(V, F)
    b = optimize(V * 1000.0 + 5e4, F)
    assert a.success and b.success
    assert a.iterations == b.iterations
    np.testing.assert_allclose((b.V - 5e4) / 1000.0, a.V, atol=1e-7)


def test_fixed_vertices_do_not_move(grid):
    V, F = grid(8, 6, amp=0.3, bump=0.5, seed=6)
    fixed = np.array([0, 5, 20, 33])
    res = optimize(V, F, fixed=fixed)
    assert res.success
    np.testing.assert_array_equal(res.V[fixed], V[fixed])
    mask = np.zeros(len(V), bool)
    mask[fixed] = True
    res2 = optimize(V, F, fixed=mask)
    np.testing.assert_array_equal(res2.V[fixed], V[fixed])


def test_boundary_fixed_and_slide(grid):
    from checker_cad.solve import PolylineProjector
    from checker_cad.solve.residuals.stars import boundary_edges

    V, F = grid(8, 8, amp=0.25, bump=0.5, seed=7)
    be, bmask = boundary_edges(F)
    # a fixed generic boundary is infeasible for a 2-colourable grid (the alternating sum of
    # squared boundary edge lengths must vanish): reported as a conflict, best iterate kept
    res = optimize(V, F, boundary="fixed")
    assert res.status == Status.CONFLICT and not res.success
    np.testing.assert_array_equal(res.V[bmask], V[bmask])
    # a feasible one: an orthogonal mesh with its interior disturbed
    good = optimize(V, F).V
    rng = np.random.default_rng(0)
    bad = good + rng.uniform(-0.05, 0.05, good.shape) * ~bmask[:, None]
    res = optimize(bad, F, boundary="fixed")
    assert res.success and res.max_abs_cos <= 1e-12
    np.testing.assert_array_equal(res.V[bmask], good[bmask])
    res = optimize(V, F, boundary="slide")
    assert res.success and res.max_abs_cos <= 1e-12
    foot, _ = PolylineProjector(V, be)(res.V[bmask])
    # boundary vertices stay on the input boundary polyline, yet do slide along it
    assert np.abs(foot - res.V[bmask]).max() < 1e-8
    assert np.abs(res.V[bmask] - V[bmask]).max() > 1e-3


def test_closeness_to_reference_surface(grid):
    V, F = grid(10, 10, amp=0.3, bump=1.5, seed=8)
    bbox = np.linalg.norm(V.max(0) - V.min(0))
    from checker_cad.solve import TriangleMeshProjector

    proj = TriangleMeshProjector(V, F)
    for ref in ("input", proj):
        res = optimize(V, F, reference=ref, close=1.0, decay=0.5)
        assert res.success
        dist = proj.distance(res.V)
        assert dist.max() < 0.01 * bbox
        assert res.extra["max_surface_distance"] == pytest.approx(dist.max(), rel=1e-6, abs=1e-12)


def test_ratio_targets(grid):
    V, F = grid(8, 7, amp=0.2, bump=0.5, seed=9)
    target = random_ratios(len(F), seed=1)
    assert set(np.round(np.unique(target), 6)) <= {1.0, round(math.sqrt(2), 6), round(math.sqrt(3), 6)}
    res = optimize(V, F, ratio=target, max_iter=200)
    assert res.success, res.message
    d1 = np.linalg.norm(res.V[F[:, 0]] - res.V[F[:, 2]], axis=1)
    d2 = np.linalg.norm(res.V[F[:, 1]] - res.V[F[:, 3]], axis=1)
    np.testing.assert_allclose(d1 / d2, target, rtol=1e-7)
    assert res.max_ratio_error <= 1e-8
    # a type -> ratio mapping gives the same targets
    types = np.arange(len(F)) % 2
    res2 = optimize(V, F, ratio={0: 1.0, 1: 2.0}, face_types=types, max_iter=200)
    assert res2.success
    r2 = np.linalg.norm(res2.V[F[:, 0]] - res2.V[F[:, 2]], axis=1) / np.linalg.norm(
        res2.V[F[:, 1]] - res2.V[F[:, 3]], axis=1)
    np.testing.assert_allclose(r2, np.where(types == 0, 1.0, 2.0), rtol=1e-7)


def test_planar_white_quads_on_freeform_grid(grid):
    from checker_cad.mesh import QuadMesh, checkerboard_pattern, white_planarity

    V, F = grid(10, 9, amp=0.25, bump=1.0, seed=10)
    res = optimize(V, F, planar=1.0)
    assert res.success, res.message
    assert res.max_abs_cos <= 1e-12 and res.max_planarity <= 1e-8
    # independent measure on the subdivided pattern: the interior 4-corner white faces
    mesh = QuadMesh(res.V, F)
    pat = checkerboard_pattern(mesh)
    wp = white_planarity(pat.vertices, pat.white, scale=mesh.mean_edge_length)
    sizes = np.array([len(w) for w in pat.white])
    interior = ~mesh.boundary_vertex_mask[pat.white_vertex] & (sizes == 4)
    assert interior.sum() == res.extra["n_planar_faces"] > 50
    assert wp[interior].max() <= 1e-8
    assert res.extra["n_exempt_boundary_white_quads"] > 0


def test_congruence_makes_equal_rectangles(grid):
    V, F = grid(5, 5, amp=0.1, bump=0.4, seed=11)
    res = optimize(V, F, congruent=1.0, max_iter=200)
    d1 = np.linalg.norm(res.V[F[:, 0]] - res.V[F[:, 2]], axis=1)
    d2 = np.linalg.norm(res.V[F[:, 1]] - res.V[F[:, 3]], axis=1)
    assert res.success, res.message
    assert np.ptp(d1) / d1.mean() < 1e-7 and np.ptp(d2) / d2.mean() < 1e-7


def test_fairness_and_sobolev_converge(grid):
    V, F = grid(8, 8, amp=0.35, bump=0.8, seed=12)
    a = optimize(V, F, fair=1.0)
    assert a.success and "fair" in a.history
    b = optimize(V, F, method="sobolev", max_iter=300)
    assert b.success and b.max_abs_cos <= 1e-12
    assert b.extra["method"] == "sobolev"


def test_callback_can_stop(grid):
    V, F = grid(8, 8, amp=0.3, seed=13)
    res = optimize(V, F, callback=lambda info: info.iteration >= 2)
    assert res.status == Status.CALLBACK and not res.success and res.iterations == 2

    def stop(info):
        raise StopIteration

    res = optimize(V, F, callback=stop)
    assert res.status == Status.CALLBACK and res.iterations == 1
    assert np.all(np.isfinite(res.V))


def test_time_limit_status(grid):
    V, F = grid(8, 8, amp=0.3, seed=14)
    res = optimize(V, F, time_limit=0.0)
    assert res.status == Status.TIME_LIMIT and res.iterations == 1 and not res.success
    assert np.all(np.isfinite(res.V))


def test_max_iter_returns_best_iterate(grid):
    V, F = grid(8, 8, amp=0.3, seed=14)
    res = optimize(V, F, max_iter=2)
    assert res.status == Status.MAX_ITER and not res.success
    assert res.max_abs_cos < res.max_abs_cos_initial
    assert "max|cos|" in res.message


def test_nan_projector_diverges_without_nan_geometry(grid):
    V, F = grid(6, 6, amp=0.3, seed=15)
    calls = {"n": 0}

    def bad_projector(P):
        calls["n"] += 1
        if calls["n"] > 1:
            return np.full_like(P, np.nan), np.full_like(P, np.nan)
        return P.copy(), np.tile([0.0, 0.0, 1.0], (len(P), 1))

    res = optimize(V, F, reference=bad_projector, close=1.0)
    assert res.status in (Status.DIVERGED, Status.STALLED)
    assert not res.success and np.all(np.isfinite(res.V))


def test_conflicting_targets_are_reported(grid):
    """Fixing every boundary vertex of a skewed grid and asking for ratio 1 and planarity at
    once cannot be met: the run must end with a failure status and the best iterate."""
    V, F = grid(4, 4, amp=0.3, bump=1.0, seed=16, shear=0.6)
    res = optimize(V, F, boundary="fixed", planar=1.0, ratio=3.0, max_iter=60)
    assert not res.success and res.status in (Status.CONFLICT, Status.STALLED, Status.MAX_ITER)
    assert np.all(np.isfinite(res.V))
    assert res.message


def _tube(nu=24, nv=10, r=1.0, h=2.0):
    """An open cylinder of nu x nv rectangles (not squares): its diagonals are not
    orthogonal, and on the surface the easiest way to make them so is to collapse one."""
    t = np.arange(nu) * 2 * np.pi / nu
    T, Z = np.meshgrid(t, np.linspace(0.0, h, nv + 1), indexing="ij")
    V = np.stack([r * np.cos(T), r * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(nu * (nv + 1)).reshape(nu, nv + 1)
    nxt = np.roll(idx, -1, axis=0)
    F = np.stack([idx[:, :-1], nxt[:, :-1], nxt[:, 1:], idx[:, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


def _diag_lengths(V, F):
    return np.stack([np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1),
                     np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)], 1)


def test_diagonal_guard_prevents_collapse_on_a_tube():
    """QA F10: with surface closeness, orthogonality was met by collapsing a diagonal (long /
    short diagonal ~140 on this tube). The default guard keeps every diagonal >= 0.1 of its
    input length and the result reports the ratio and the quads at the guard."""
    V, F = _tube()
    L0 = _diag_lengths(V, F)
    free = optimize(V, F, reference="input", close=1.0, decay=0.5, min_diagonal=0.0)
    Lf = _diag_lengths(free.V, F)
    assert free.success and (Lf / L0).min() < 0.05  # the failure mode this guards against
    res = optimize(V, F, reference="input", close=1.0, decay=0.5)
    assert res.success and res.max_abs_cos <= 1e-12
    np.testing.assert_allclose(_angles_between_diagonals(res.V, F), 90.0, atol=1e-9)
    L = _diag_lengths(res.V, F)
    frac = L / L0
    assert frac.min() >= 0.1 * (1 - 1e-6)
    ratio = L.max(1) / L.min(1)
    assert ratio.max() < 0.25 * (Lf.max(1) / Lf.min(1)).max()
    assert res.extra["max_diagonal_ratio"] == pytest.approx(ratio.max(), rel=1e-9)
    assert res.extra["min_diagonal_fraction"] == pytest.approx(frac.min(), rel=1e-9)
    # held by the guard: within its band (the diagonals it holds rest up to 1.16x the limit)
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm

    n_at = int(np.count_nonzero((frac < 0.1 * np.exp(DiagonalGuardTerm.BAND / 2)
                                 * (1 + 1e-9)).any(1)))
    assert n_at > 0
    assert res.extra["n_diagonal_guard"] == n_at
    assert res.extra["min_diagonal_guard"] == 0.1
    assert free.extra["n_diagonal_guard"] == 0 and free.extra["max_diagonal_ratio"] > 50
    assert res.extra["flipped_faces"] == 0
    d = json.loads(json.dumps(res.to_dict()))
    assert d["max_diagonal_ratio"] == pytest.approx(ratio.max(), rel=1e-9)
    assert d["warnings"] == []  # within 1 % of the bbox diagonal of the input surface
    assert res.extra["max_surface_distance_rel_bbox"] <= 0.01


def test_drift_warning_in_result():
    """QA F11 at the API level: planarity on a tube (closeness to positions, decaying) moves
    the surface; the result keeps status converged and carries a drift warning."""
    V, F = _tube()
    res = optimize(V, F, planar=1.0)
    assert res.success
    bbox = np.linalg.norm(V.max(0) - V.min(0))
    assert np.abs(np.linalg.norm(res.V[:, :2], axis=1) - 1.0).max() > 0.02 * bbox
    assert len(res.extra["warnings"]) == 1 and "drifted" in res.extra["warnings"][0]
    assert res.to_dict()["warnings"] == res.extra["warnings"]
    assert "reference='input'" in res.extra["warnings"][0]  # the advice: measure to the surface
    # measured to the surface already (a weak pull lets it drift): no advice to do so
    ref = optimize(V, F, planar=1.0, reference="input", close=0.1, decay=0.5)
    assert ref.success and ref.extra["max_surface_distance_rel_bbox"] > 0.01
    assert len(ref.extra["warnings"]) == 1 and "drifted" in ref.extra["warnings"][0]
    assert "reference=" not in ref.extra["warnings"][0]


def test_diagonal_guard_with_planarity_keeps_diagonals(grid):
    """The guard also holds with E_plan (noisy doubly curved grid; without it the shortest
    diagonal ends at 0.77 of its input length, so a 0.9 guard is active)."""
    V, F = grid(10, 10, amp=0.3, bump=1.0, seed=5)
    res = optimize(V, F, planar=1.0, min_diagonal=0.9)
    assert res.success and res.max_planarity <= 1e-8
    frac = _diag_lengths(res.V, F) / _diag_lengths(V, F)
    assert frac.min() >= 0.9 * (1 - 1e-6)
    assert res.extra["n_diagonal_guard"] > 0
    assert res.extra["min_diagonal_fraction"] == pytest.approx(frac.min(), rel=1e-9)


def test_bad_input_errors(grid):
    V, F = grid(3, 3, amp=0.1, seed=17)
    with pytest.raises(EmptyMeshError):
        optimize(np.zeros((0, 3)), np.zeros((0, 4), np.int64))
    Vn = V.copy()
    Vn[4, 1] = np.nan
    with pytest.raises(NonFiniteError) as err:
        optimize(Vn, F)
    assert 4 in err.value.vertices
    Vd = V.copy()
    Vd[F[2, 2]] = Vd[F[2, 0]]  # zero-length diagonal in face 2
    with pytest.raises(DegenerateFaceError) as err:
        optimize(Vd, F)
    assert 2 in err.value.faces
    with pytest.raises(TargetError):
        optimize(V, F, ratio=0.0)
    with pytest.raises(TargetError):
        optimize(V, F, ratio=-1.0)
    with pytest.raises(TargetError):
        optimize(V, F, ratio=np.ones(len(F) + 1))
    with pytest.raises(TargetError):
        optimize(V, F, ratio={0: 1.0}, face_types=np.arange(len(F)) % 2)
    with pytest.raises(NonQuadFaceError):
        optimize(V, F[:, :3])
    with pytest.raises(SolverError):
        optimize(V, F, method="newton")
    with pytest.raises(SolverError):
        optimize(V, F, close=-1.0)
    with pytest.raises(SolverError):
        optimize(V)
    for bad in (-0.1, 1.0, math.nan):
        with pytest.raises(SolverError):
            optimize(V, F, min_diagonal=bad)


def test_linear_solver_backends_agree(grid, monkeypatch):
    """The CHOLMOD path (cvxopt) and SuperLU (CHECKER_CAD_LINSOLVE=superlu) give the same
    iterates, with E_plan (Schur form) and with E_orth alone (Woodbury form)."""
    V, F = grid(8, 8, amp=0.3, bump=1.0, seed=7)
    for planar in (1.0, 0.0):
        monkeypatch.setenv("CHECKER_CAD_LINSOLVE", "superlu")
        ref = optimize(V, F, planar=planar)
        assert ref.success and ref.extra["linear_solver"] == "superlu"
        monkeypatch.delenv("CHECKER_CAD_LINSOLVE")
        res = optimize(V, F, planar=planar)
        assert res.success and res.extra["linear_solver"] == "cholmod"
        assert res.iterations == ref.iterations
        np.testing.assert_allclose(res.V, ref.V, atol=1e-8)


def test_pardiso_agrees_with_cholmod_and_reuses_its_analysis(monkeypatch):
    """Above PARDISO_MIN_SIZE the E_plan normal equations go to PARDISO (single-precision
    factor + CG); it converges like CHOLMOD (CHECKER_CAD_LINSOLVE=cholmod), in as many steps,
    to a nearby solution (the solutions form a family: the steps differ by the CG tolerance),
    and one analysis serves every step."""
    pytest.importorskip("pypardiso")
    from checker_cad.solve import linsolve

    V, F = _freeform(24)
    monkeypatch.setattr(linsolve, "PARDISO_MIN_SIZE", 0)
    res = optimize(V, F, planar=1.0)
    assert res.success and res.extra["linear_solver"] == "pardiso"
    monkeypatch.setenv("CHECKER_CAD_LINSOLVE", "cholmod")
    ref = optimize(V, F, planar=1.0)
    assert ref.success and ref.extra["linear_solver"] == "cholmod"
    assert abs(res.iterations - ref.iterations) <= 1
    assert res.max_abs_cos <= 1e-10 and res.max_planarity <= 1e-8
    size = float(np.ptp(V, axis=0).max())
    np.testing.assert_allclose(res.V, ref.V, atol=1e-3 * size)

    import scipy.sparse as sp

    rng = np.random.default_rng(0)
    B = sp.random(60, 60, density=0.05, random_state=1, format="csr")
    A = (B @ B.T + sp.identity(60)).tocsr()
    for mixed in (True, False):
        f = linsolve.PardisoSPD(mixed=mixed)
        b = rng.normal(size=60)
        for k in (1.0, 3.0):
            x = f.factor((A * k).tocsr())(b)
            rtol = linsolve.PARDISO_REFINE_RTOL if mixed else 1e-14
            assert np.linalg.norm((A * k) @ x - b) <= rtol * np.linalg.norm(b)
        assert f.n_analysis == 1
        assert (f.n_double == 0) == mixed


def test_pardiso_mixed_precision_accuracy_and_fallback():
    """The float32 factor + CG meets PARDISO_REFINE_RTOL on a well-conditioned system and on
    a nearly singular one (as well as float64 does); values beyond float32's range fall back
    to the float64 factorisation. The thread's floating-point mode (FTZ/DAZ) is restored."""
    pytest.importorskip("pypardiso")
    import scipy.sparse as sp

    from checker_cad.solve import linsolve

    n = 400
    L = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")
    b = np.random.default_rng(3).normal(size=n)
    f = linsolve.PardisoSPD()
    well = (L + 0.5 * sp.identity(n)).tocsr()
    x = f.factor(well)(b)
    assert np.linalg.norm(well @ x - b) <= linsolve.PARDISO_REFINE_RTOL * np.linalg.norm(b)
    assert f.n_double == 0 and f.n_refine >= 1
    # the singular 1D Neumann Laplacian + 1e-12 I: condition ~4e12, far beyond float32's reach
    d = 2.0 * np.ones(n)
    d[[0, -1]] = 1.0
    neumann = sp.diags([-np.ones(n - 1), d, -np.ones(n - 1)], [-1, 0, 1], format="csr")
    ill = (neumann + 1e-12 * sp.identity(n)).tocsr()
    x = f.factor(ill)(b)
    ref = sp.linalg.spsolve(ill.tocsc(), b)
    assert np.linalg.norm(ill @ x - b) <= max(10 * np.linalg.norm(ill @ ref - b),
                                              linsolve.PARDISO_REFINE_RTOL * np.linalg.norm(b))
    # values beyond float32's range: the float64 factorisation takes over
    huge = (well * 1e40).tocsr()
    x = f.factor(huge)(b)
    assert np.linalg.norm(huge @ x - b) <= 1e-12 * np.linalg.norm(b)
    assert f.n_double >= 1
    tiny = np.float32(1e-38) * np.float32(1e-3)  # a float32 denormal: not flushed to zero
    assert tiny > 0


def test_pardiso_gram_upper_matches_scipy():
    """MKL's syrk gives the upper triangle of J^T J exactly as scipy's product does."""
    pytest.importorskip("pypardiso")
    import scipy.sparse as sp

    from checker_cad.solve import pardiso

    J = sp.random(300, 120, density=0.04, random_state=2, format="csr")
    J = (J + sp.eye(300, 120, format="csr")).tocsr()  # every column used: diagonal stored
    f = pardiso.PardisoSPD()
    U = f.gram_upper(J)
    assert U is not None and f._gram_ok
    ref = sp.triu((J.T @ J).tocsr(), format="csr")
    assert U.shape == ref.shape
    np.testing.assert_allclose(U.toarray(), ref.toarray(), rtol=1e-14, atol=1e-14)
    assert np.array_equal(U.indices[U.indptr[:-1]], np.arange(120))  # diagonal first
    # a column of J that nothing uses has no diagonal entry: None, the caller uses scipy
    J0 = J.tolil()
    J0[:, 7] = 0.0
    J0 = J0.tocsr()
    J0.eliminate_zeros()
    assert f.gram_upper(J0) is None


def test_cholmod_reuses_its_analysis():
    import scipy.sparse as sp

    from checker_cad.solve.linsolve import CholmodSPD

    rng = np.random.default_rng(0)
    B = sp.random(60, 60, density=0.05, random_state=1, format="csr")
    A = (B @ B.T + sp.identity(60)).tocsr()
    f = CholmodSPD()
    b = rng.normal(size=60)
    for k in (1.0, 3.0):  # same pattern, new values: one analysis
        x = f.factor(A * k)(b)
        np.testing.assert_allclose((A * k) @ x, b, atol=1e-10)
    assert f.n_analysis == 1
    A2 = (A + sp.diags(np.ones(59), 1) + sp.diags(np.ones(59), -1) + 4 * sp.identity(60)).tocsr()
    x = f.factor(A2, symmetric_csr=True)(b)
    np.testing.assert_allclose(A2 @ x, b, atol=1e-10)
    assert f.n_analysis == 2
    X = f.factor(A2)(np.stack([b, 2 * b], axis=1))  # several right-hand sides
    np.testing.assert_allclose(A2 @ X[:, 1], 2 * b, atol=1e-10)
    assert f.factor(-A2) is None  # not positive definite


def test_not_positive_definite_falls_back_to_superlu():
    import scipy.sparse as sp

    from checker_cad.solve.linsolve import factor_spd

    A = sp.diags([2.0, -1.0, 3.0], format="csc")  # indefinite, but regular
    x = factor_spd(A)(np.ones(3))
    np.testing.assert_allclose(A @ x, np.ones(3), atol=1e-12)


def _freeform(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n doubly curved grid, every vertex moved in plane by up to 0.3 edge lengths
    (the benchmark's freeform grid)."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    V = np.stack([u, v, 0.25 * np.sin(3 * u) * np.cos(2 * v) + 0.1 * u * v], -1).reshape(-1, 3)
    V[:, :2] += rng.uniform(-0.3 / n, 0.3 / n, (V.shape[0], 2))
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


@pytest.mark.parametrize("strict", [False, True])
def test_skew_guard_bounds_every_accepted_step(monkeypatch, strict):
    """With E_plan no accepted step raises the largest diagonal |cos| above
    max(SKEW_GUARD_COS, previous + SKEW_GUARD_STEP); with both set to 0 the largest |cos|
    never increases."""
    from checker_cad.solve import api
    from checker_cad.solve.residuals.orth import diagonal_cos

    if strict:
        monkeypatch.setattr(api, "SKEW_GUARD_COS", 0.0)
        monkeypatch.setattr(api, "SKEW_GUARD_STEP", 0.0)
    # a doubly curved 16 x 16 grid, every vertex moved by up to 0.3 edge lengths: unguarded,
    # two accepted steps of this run raise the largest |cos| (measured), so the strict variant
    # really exercises the guard
    V, F = _freeform(16)
    seen = [float(np.abs(diagonal_cos(V, F)).max())]

    def cb(info):
        if info.accepted:
            n = V.shape[0]
            X = info.x[: 3 * n].reshape(n, 3)
            seen.append(float(np.abs(diagonal_cos(X, F)).max()))  # independent of the figures

    res = optimize(V, F, planar=1.0, callback=cb, max_iter=60)
    assert len(seen) > 2
    allowed = [max(api.SKEW_GUARD_COS, a + api.SKEW_GUARD_STEP) for a in seen[:-1]]
    assert all(b <= lim + 1e-12 for b, lim in zip(seen[1:], allowed))
    assert res.success  # the strict guard shortens steps here, it does not stop convergence


def test_chord_steps_save_factorisations_without_changing_the_answer(monkeypatch):
    """With E_plan a chord step (the last factorisation reused) takes the place of a
    factorisation near convergence (off by default: ``api.CHORD_STEPS``); without chords the converged figures are
    the same."""
    from checker_cad.solve import api
    from checker_cad.solve.residuals.orth import diagonal_cos

    # measured: 9 steps and 9 factorisations without chords; 10 steps, 9 factorisations and
    # 1 chord with them (since E_plan runs lower the damping faster, api.PLANAR_MU_SHRINK,
    # chords no longer save a factorisation here: one reason they are off)
    V, F = _freeform(24)
    without = optimize(V, F, planar=1.0)
    monkeypatch.setattr(api, "CHORD_STEPS", True)
    with_chord = optimize(V, F, planar=1.0)
    assert with_chord.success and without.success
    assert without.extra["chord_steps"] == 0 and with_chord.extra["chord_steps"] >= 1
    # every step either factorised or reused the last factorisation
    assert without.extra["factorizations"] == without.iterations
    assert (with_chord.extra["factorizations"]
            == with_chord.iterations - with_chord.extra["chord_steps"])
    for res in (with_chord, without):  # independent check of the converged geometry
        assert np.abs(diagonal_cos(res.V, F)).max() <= 1e-12
        assert res.max_planarity <= 1e-8


def test_ratio_run_on_an_inconsistently_oriented_mesh_reports_no_topology():
    # optimize accepts meshes whose faces are not oriented alike; the genus in the report of
    # ratio runs is then undefined and must not turn into an error
    from checker_cad.mesh.primitives import grid as make_grid

    m = make_grid(3, 3)
    V, F = m.V.copy(), m.F.copy()
    V[:, 2] = 0.1 * np.sin(3.0 * V[:, 0])
    V[5, :2] += 0.05
    F[4] = F[4][::-1]
    res = optimize(V, F, ratio=1.0)
    assert res.success and res.extra["topology"] is None
    d1, d2 = res.V[F[:, 2]] - res.V[F[:, 0]], res.V[F[:, 3]] - res.V[F[:, 1]]
    ratio = np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)
    assert np.allclose(ratio, 1.0, atol=1e-8)
    ok = make_grid(3, 3)
    assert optimize(ok, ratio=1.0).extra["topology"]["genus"] == 0


def test_principal_alignment_makes_no_claim_on_a_sphere():
    # every direction is principal on a sphere: the figures are None, so a failed planar run
    # says nothing about curvature lines; on a cylinder with edges along its axis the
    # diagonals are 45 deg off
    from checker_cad.mesh.primitives import grid_faces
    from checker_cad.solve.api import _principal_alignment

    F = grid_faces(20, 20)
    i, j = np.meshgrid(np.arange(21), np.arange(21), indexing="ij")
    u, v = 0.3 + 0.12 * i, 0.15 * j
    S = 3.0 * np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1)
    a = _principal_alignment(S.reshape(-1, 3), F)
    assert a["diagonal_principal_angle_median_deg"] is None and a["n_principal_defined"] == 0
    C = np.stack([0.1 * i, 2.0 * np.cos(0.05 * j), 2.0 * np.sin(0.05 * j)], -1).reshape(-1, 3)
    a = _principal_alignment(C, F)
    assert abs(a["diagonal_principal_angle_median_deg"] - 45.0) < 0.01
    assert a["n_principal_defined"] == 18 * 18  # the interior quads


def test_planar_runs_lower_the_damping_faster_than_orth_runs():
    """Nielsen's rule ``mu *= max(floor, 1 - (2 rho - 1)^3)`` after an accepted step: the floor
    is 1/3 for E_orth alone while its closeness is on, ``api.HARD_MU_SHRINK`` (0.1) once it is
    0, and ``api.PLANAR_MU_SHRINK`` (0.1) with E_plan, read off the recorded damping (rejected
    steps raise it, backtracked ones double it)."""
    from checker_cad.solve import api

    V, F = _freeform(24)
    for planar, floor in ((0.0, api.HARD_MU_SHRINK), (1.0, api.PLANAR_MU_SHRINK)):
        res = optimize(V, F, planar=planar)
        assert res.success
        mu = np.asarray(res.history["mu"][1:])  # the first entry is the start (no mu)
        falls = mu[1:] / mu[:-1]
        assert np.all(falls >= floor * (1 - 1e-12))  # never lowered by more than the floor
        assert np.any(np.isclose(falls, floor, rtol=1e-9))  # and the floor is reached
        if not planar:
            # the closeness (weight x DECAY per step, cut below 1e-4 of its start) is on for
            # the first steps: there the damping falls by at most 3x
            n_soft = math.ceil(math.log(1e-4) / math.log(api.DECAY))
            assert np.all(falls[:n_soft - 1] >= (1.0 / 3.0) * (1 - 1e-12))

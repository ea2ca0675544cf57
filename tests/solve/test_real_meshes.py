"""Acceptance on the real meshes of ../shared/data/meshes (issue 3)."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.spatial import cKDTree

from checker_cad.solve import optimize
from checker_cad.solve import api as api_module

from tests.conftest import shared_mesh_dir

MESHES = shared_mesh_dir()
ALL = sorted(MESHES.glob("*.obj")) if MESHES.is_dir() else []
pytestmark = pytest.mark.skipif(not ALL, reason="shared meshes not available")


def _read(path):
    from checker_cad.io import read_obj

    return read_obj(path)


def _independent_cos(V, F):
    d1 = V[F[:, 2]] - V[F[:, 0]]
    d2 = V[F[:, 3]] - V[F[:, 1]]
    return np.abs(np.einsum("ij,ij->i", d1, d2)) / (
        np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))


def _signed_area_normals(V, F):
    # sum of the two triangle normals of each quad (independent of the solver's formula)
    a = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    b = np.cross(V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 0]])
    return a + b


@pytest.mark.parametrize("path", ALL, ids=[p.stem for p in ALL])
def test_orth_alone_reaches_1e10_without_flips(path):
    m = _read(path)
    res = optimize(m)
    assert res.success, res.message
    assert _independent_cos(res.V, m.F).max() <= 1e-10
    n0, n1 = _signed_area_normals(m.V, m.F), _signed_area_normals(res.V, m.F)
    assert np.all(np.einsum("ij,ij->i", n0, n1) > 0)
    assert res.extra["flipped_faces"] == 0


def _surface_samples(V, F, k=12):
    """Dense points on the input quads (bilinear patches' triangles), for an upper bound of
    the distance to the input surface."""
    u = np.linspace(0.0, 1.0, k + 1)
    U, W = np.meshgrid(u, u)
    keep = U + W <= 1.0
    U, W = U[keep], W[keep]
    pts = []
    for tri in ((0, 1, 2), (0, 2, 3)):
        A, B, C = V[F[:, tri[0]]], V[F[:, tri[1]]], V[F[:, tri[2]]]
        pts.append(A[:, None] + (B - A)[:, None] * U[None, :, None] + (C - A)[:, None] * W[None, :, None])
    return np.concatenate([p.reshape(-1, 3) for p in pts])


@pytest.mark.parametrize("name", ["knet1", "tubemesh", "hypar"])
def test_disk_like_input_stays_on_its_surface(name):
    m = _read(MESHES / f"{name}.obj")
    # the figure, 1e-10: tubemesh ends with quads at the diagonal guard and the
    # orientation limit, where the last digits below 1e-12 depend on rounding (seen both ways)
    res = optimize(m, reference="input", close=1.0, decay=0.5, tol_cos=1e-10)
    assert res.success, res.message
    assert _independent_cos(res.V, m.F).max() <= 1e-10
    bbox = np.linalg.norm(m.V.max(0) - m.V.min(0))
    samples = _surface_samples(m.V, m.F)
    dist, _ = cKDTree(samples).query(res.V)
    # sampled distance >= true distance, so this bounds the true one
    assert dist.max() <= 0.01 * bbox


def test_constant_surface_pull_with_sobolev_keeps_the_bubble_on_its_surface():
    # plain damping (surface closeness, constant) folds the bubble in its first steps; LM with
    # the smoothed first steps (issue 21) does not; the Laplacian-preconditioned steps with a
    # constant pull converge on the surface (258 steps)
    m = _read(MESHES / "botanic-garden-bubble-0.obj")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api_module, "SMOOTH_WEIGHT", 0.0)
        lm = optimize(m, reference="input", close=1.0, decay=1.0, max_iter=60)
    assert not lm.success
    smooth = optimize(m, reference="input", close=1.0, decay=1.0, max_iter=60)
    assert smooth.success and smooth.extra["flipped_faces"] == 0
    res = optimize(m, reference="input", close=1.0, decay=1.0, method="sobolev", max_iter=400)
    assert res.success, res.message
    assert _independent_cos(res.V, m.F).max() <= 1e-10
    n0, n1 = _signed_area_normals(m.V, m.F), _signed_area_normals(res.V, m.F)
    assert np.all(np.einsum("ij,ij->i", n0, n1) > 0)
    bbox = np.linalg.norm(m.V.max(0) - m.V.min(0))
    dist, _ = cKDTree(_surface_samples(m.V, m.F)).query(res.V)
    assert dist.max() <= 0.01 * bbox
    assert res.extra["warnings"] == []


def test_drift_warning_suggests_the_constant_surface_pull():
    # closeness to the positions with a weak pull lets the bubble drift ~3 %: the warning
    # names the settings of the test above
    m = _read(MESHES / "botanic-garden-bubble-0.obj")
    res = optimize(m)
    assert res.success and res.extra["max_surface_distance_rel_bbox"] > 0.01
    (w,) = res.extra["warnings"]
    assert "method='sobolev', reference='input', decay=1" in w


def test_planar_sobolev_on_the_torus_does_not_blow_the_mesh_up():
    # E_orth and E_plan are scale-invariant with planarity: once the pull had decayed the
    # Laplacian-preconditioned steps grew the torus 94x while its energy fell, and that was
    # handed back as the best iterate; the size guard refuses such steps
    m = _read(MESHES / "catmark_torus.obj")
    res = optimize(m, planar=1.0, method="sobolev")
    grow = np.linalg.norm(np.ptp(res.V, axis=0)) / np.linalg.norm(np.ptp(m.V, axis=0))
    assert grow <= 3.0 + 1e-9
    assert res.success or "conflict" in res.message or "planarity" in res.message
    assert np.all(np.isfinite(res.V))


def test_planar_on_real_mesh_converges_or_says_why():
    m = _read(MESHES / "tubemesh.obj")
    res = optimize(m, planar=1.0)
    if res.success:
        assert res.max_planarity <= 1e-6 and res.max_abs_cos <= 1e-10
    else:
        assert "planarity" in res.message or "max|cos|" in res.message
    assert np.all(np.isfinite(res.V))


@pytest.mark.parametrize("name", ["botanic-garden-bubble-0", "free_negshell_marc_anet"])
def test_a_failed_planar_run_names_the_principal_directions(name):
    # planar white faces with orthogonal diagonals need the diagonals along the curvature
    # lines (Sec. 3.3); these inputs' diagonals are 30-40 deg off them, and a failed run says so
    m = _read(MESHES / f"{name}.obj")
    res = optimize(m, planar=1.0, max_iter=30)
    assert not res.success
    med = res.extra["diagonal_principal_angle_median_deg"]
    assert med > 20.0
    assert f"median {med:.0f} deg" in res.message and "principal curvature" in res.message


def test_the_meshes_that_become_planar_follow_their_principal_directions():
    from checker_cad.mesh.curvature import diagonal_principal_angle

    for name in ("hypar", "knet1"):
        m = _read(MESHES / f"{name}.obj")
        assert np.nanmedian(diagonal_principal_angle(m.V, m.F)) < 5.0
        assert optimize(m, planar=1.0).success


def test_a_failed_run_is_not_more_skewed_than_its_input():
    """QA (session 3): a failed --planar run ranked its iterates by energy alone and could hand
    back a mesh whose worst quad was more skewed than the input's (bubble: 0.916 -> 0.928; a
    6k saddle grid: 0.69 -> 0.998). The best iterate is now never worse in max |cos|."""
    m = _read(MESHES / "botanic-garden-bubble-0.obj")
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm

    with pytest.MonkeyPatch.context() as mp:
        # the guard's rows only below its limit (as before issue 21's band): this run then
        # fails (with the band it meets both targets)
        mp.setattr(DiagonalGuardTerm, "BAND", 0.0)
        res = optimize(m, planar=1.0)
    assert not res.success
    assert _independent_cos(res.V, m.F).max() <= _independent_cos(m.V, m.F).max() + 1e-12
    assert res.max_abs_cos <= res.max_abs_cos_initial + 1e-12


@pytest.mark.parametrize("max_iter", [1, 2, 3])
def test_unfinished_runs_return_an_unflipped_iterate(max_iter):
    # QA F19: stopped early, the returned "best iterate" must not be folded when the input
    # is not (the input itself is always a candidate)
    m = _read(MESHES / "spot_quadrangulated.obj")
    res = optimize(m, reference="input", close=1.0, decay=0.5, max_iter=max_iter)
    assert not res.success
    n0, n1 = _signed_area_normals(m.V, m.F), _signed_area_normals(res.V, m.F)
    assert np.all(np.einsum("ij,ij->i", n0, n1) > 0)
    assert res.extra["flipped_faces"] == 0


def test_an_unregularised_failure_does_not_blame_the_targets():
    # without the closeness regulariser the bubble's first steps fold quads against the
    # orientation limit; the same targets are met with the default weight, so the message
    # must not claim that they need a fold
    m = _read(MESHES / "botanic-garden-bubble-0.obj")
    with pytest.MonkeyPatch.context() as mp:
        # plain damping, hinges as walls: the smoothed first steps (issue 21) converge here
        # without the regulariser too, and the step bounds keep quads off the limit
        mp.setattr(api_module, "SMOOTH_WEIGHT", 0.0)
        mp.setattr(api_module, "BARRIER_GUARD", False)
        # and the damping falling 3x per step: with no soft weight at all the 10x floor of
        # HARD_MU_SHRINK applies from the first step, and the bubble then converges
        mp.setattr(api_module, "HARD_MU_SHRINK", 1.0 / 3.0)
        # and the guard's rows only below its limit (with its band, issue 21, this converges)
        from checker_cad.solve.residuals.orth import DiagonalGuardTerm

        mp.setattr(DiagonalGuardTerm, "BAND", 0.0)
        res = optimize(m, close=0.0, tol_cos=1e-10, max_iter=200)
    assert not res.success
    assert "may need a fold" in res.message and "no regulariser" in res.message
    assert optimize(m).success


@pytest.mark.parametrize("name, forced", [("catmark_torus", True), ("spot_quadrangulated", False)])
def test_ratio_drift_warning_names_the_topology(name, forced):
    # squares on a torus must change its shape (the combinatorics fixes the conformal class,
    # Sec. 3.2 (5), Fig. 24); on a sphere they need not, and the warning says which
    m = _read(MESHES / f"{name}.obj")
    res = optimize(m, ratio=1.0)
    assert res.success and res.max_ratio_error <= 1e-8
    topo = res.extra["topology"]
    assert (topo["genus"], topo["n_boundary_loops"]) == ((1, 0) if forced else (0, 0))
    (w,) = res.extra["warnings"]
    assert ("has to change shape in general" in w) == forced
    assert ("a disk or a sphere can keep its shape" in w) == (not forced)
    assert "planar white faces" not in w  # not a planar run


def test_a_planar_run_that_moved_far_says_why():
    # tubemesh converges with planar white faces, but only after moving ~16 % of its bounding
    # box: its diagonals are ~35 deg off the principal directions, and the warning says so
    m = _read(MESHES / "tubemesh.obj")
    res = optimize(m, planar=1.0)
    assert res.success and res.extra["max_surface_distance_rel_bbox"] > 0.05
    med = res.extra["diagonal_principal_angle_median_deg"]
    assert med > 20.0
    (w,) = [w for w in res.extra["warnings"] if "drifted" in w]
    assert f"median {med:.0f} deg" in w and "principal curvature" in w
    # a planar run that stays on its surface makes no such claim
    h = optimize(_read(MESHES / "hypar.obj"), planar=1.0)
    assert h.success and not any("principal" in w for w in h.extra["warnings"])

"""Every energy's analytic sparse Jacobian against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.solve.problem import Problem
from checker_cad.solve.projector import PolylineProjector, TriangleMeshProjector
from checker_cad.solve.residuals.base import Layout
from checker_cad.solve.residuals.close import AnchorTerm, MidpointReferenceTerm, ReferenceTerm, SlideTerm
from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm, OrthTerm
from checker_cad.solve.residuals.planar import PlanarTerm, UnitNormalTerm, initial_normals
from checker_cad.solve.residuals.shape import (AspectGuardTerm, CongruenceTerm, FairTerm, RatioTerm,
                                              cut_diagonal_ratio, diagonal_ratio)
from checker_cad.solve.residuals.stars import boundary_edges, regular_stars, white_quads


def _mesh(grid):
    V, F = grid(4, 3, amp=0.25, bump=0.7, seed=3)
    return V, F


def _fd_check(layout, term, x, free=None):
    free = np.ones(layout.n_vars, dtype=bool) if free is None else free
    prob = Problem(layout, [term], {term.name: 1.0}, free)
    r, J = prob.evaluate(x)
    Jd = J.toarray()
    assert Jd.shape == (term.n_rows, int(free.sum()))
    idx = np.flatnonzero(free)
    h = 1e-6
    fd = np.zeros_like(Jd)
    for c, k in enumerate(idx):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd[:, c] = (prob.residual(xp) - prob.residual(xm)) / (2 * h)
    scale = max(1.0, float(np.abs(fd).max()))
    np.testing.assert_allclose(Jd, fd, atol=1e-6 * scale, rtol=1e-5)
    np.testing.assert_allclose(r, prob.residual(x), rtol=0, atol=1e-14)
    # the Jacobian is not trivially zero
    assert np.abs(Jd).max() > 1e-3


@pytest.mark.parametrize("normalized", [False, True])
def test_orth_jacobian(grid, normalized):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    _fd_check(layout, OrthTerm(F, normalized=normalized), V.ravel().copy())


def test_orth_residual_is_eq1(grid):
    V, F = _mesh(grid)
    t = OrthTerm(F)
    r = t.residual(V, np.zeros((0, 3)))
    k = 5
    d1 = V[F[k, 0]] - V[F[k, 2]]
    d2 = V[F[k, 1]] - V[F[k, 3]]
    assert r[k] == pytest.approx(float(d1 @ d2), abs=1e-14)


def test_orient_hinge_jacobian(grid):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    # tau above 1 makes every face active so that the hinge's gradient is exercised
    _fd_check(layout, OrientTerm(V, F, tau=1.5), (V * 1.1).ravel())
    # inactive at the reference with tau < 1
    t = OrientTerm(V, F, tau=0.1)
    assert np.all(t.residual(V, np.zeros((0, 3))) == 0.0)


def test_aspect_guard_jacobian_and_limit(grid):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    rng = np.random.default_rng(5)
    X = V + rng.normal(0, 0.05, V.shape)
    ratio = diagonal_ratio(X, F)
    lr = np.abs(np.log(ratio))
    # a limit below every quad's ratio (but for a margin): all rows active, both signs of ln
    t = AspectGuardTerm(F, float(np.exp(0.5 * lr.min())) if lr.min() > 0.02 else 1.0 + 1e-3)
    assert t.n_rows == len(F)
    _fd_check(layout, t, X.ravel().copy())
    r = t.residual(X, np.zeros((0, 3)))
    # the residual is the log excess of the longer over the shorter diagonal (any unit)
    np.testing.assert_allclose(r, np.minimum(t.bound - 2 * lr, 0.0), atol=1e-12)
    np.testing.assert_allclose(t.residual(1000.0 * X, np.zeros((0, 3))), r, atol=1e-12)
    # inactive where every quad is within the limit
    big = AspectGuardTerm(F, float(np.exp(lr.max())) * 1.01)
    assert np.all(big.residual(X, np.zeros((0, 3))) == 0.0)


def test_aspect_guard_inset_holds_the_plates_as_cut(grid):
    """With ``inset`` g the guard's ratio is the plate's as cut, the rectangle's sides
    |d| / 2 each less g (measured here from the inset rectangle itself), and its rows are
    active on quads whose rectangle is within the limit but whose plate is not."""
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    rng = np.random.default_rng(6)
    X = V + rng.normal(0, 0.05, V.shape)
    L1 = np.linalg.norm(X[F[:, 0]] - X[F[:, 2]], axis=1)
    L2 = np.linalg.norm(X[F[:, 1]] - X[F[:, 3]], axis=1)
    g = 0.1 * float(np.minimum(L1, L2).min())
    sides = np.stack([0.5 * L1 - g, 0.5 * L2 - g], axis=1)  # the plate after the joint gap
    plate = sides.max(axis=1) / sides.min(axis=1)
    rect = np.maximum(L1 / L2, L2 / L1)
    assert (plate > rect).all()
    np.testing.assert_allclose(cut_diagonal_ratio(X, F, g), plate, rtol=1e-12)
    np.testing.assert_allclose(cut_diagonal_ratio(X, F), rect, rtol=1e-12)
    A = float(np.sqrt(rect.max() * plate.max()))  # every rectangle within, a plate over
    assert rect.max() < A < plate.max()
    t = AspectGuardTerm(F, A, g)
    r = t.residual(X, np.zeros((0, 3)))
    np.testing.assert_allclose(r, np.minimum(2 * np.log(A) - 2 * np.log(plate), 0.0), atol=1e-12)
    assert (r < 0).any() and np.all(AspectGuardTerm(F, A).residual(X, np.zeros((0, 3))) == 0.0)
    low = AspectGuardTerm(F, 1.0 + 1e-3, g)  # every row active
    _fd_check(layout, low, X.ravel().copy())


def test_diagonal_guard_jacobian(grid):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    # tau above 1 makes every diagonal active so that the log-hinge's gradient is exercised
    rng = np.random.default_rng(4)
    _fd_check(layout, DiagonalGuardTerm(V, F, tau=1.5), (V + rng.normal(0, 0.05, V.shape)).ravel())
    t = DiagonalGuardTerm(V, F, tau=0.1)
    none = np.zeros((0, 3))
    assert t.n_rows == 2 * len(F)
    assert np.all(t.residual(V, none) == 0.0)  # inactive at the reference
    # a diagonal shrunk to 5% of its input length: row 2k is ln(0.05^2 / 0.1^2) = ln(1/4)
    Vs = V.copy()
    k = 3
    mid = 0.5 * (V[F[k, 0]] + V[F[k, 2]])
    Vs[F[k, 0]] = mid + 0.05 * (V[F[k, 0]] - mid)
    Vs[F[k, 2]] = mid + 0.05 * (V[F[k, 2]] - mid)
    r = t.residual(Vs, none)
    assert r[2 * k] == pytest.approx(np.log(0.25), abs=1e-12)
    assert t.fractions(Vs)[k, 0] == pytest.approx(0.05, rel=1e-12)


def test_ratio_jacobian(grid):
    V, F = _mesh(grid)
    target = np.linspace(0.5, 2.0, len(F))
    layout = Layout(len(V), np.zeros(0, np.int64))
    _fd_check(layout, RatioTerm(F, target), V.ravel().copy())


def test_congruence_jacobian(grid):
    V, F = _mesh(grid)
    types = np.arange(len(F)) % 3
    t = CongruenceTerm(F, types)
    t.refresh(V * 0.9, np.zeros((0, 3)))  # targets held constant within a step
    layout = Layout(len(V), np.zeros(0, np.int64))
    _fd_check(layout, t, V.ravel().copy())


@pytest.mark.parametrize("normalized", [False, True])
@pytest.mark.parametrize("boundary", [False, True])
def test_planar_and_unit_jacobians(grid, normalized, boundary):
    V, F = _mesh(grid)
    wq = white_quads(F, len(V), boundary=boundary)
    assert wq.center.size > 0
    layout = Layout(len(V), wq.center)
    N = initial_normals(V, wq.poly) * 1.3
    x = np.concatenate([V.ravel(), N.ravel()])
    _fd_check(layout, PlanarTerm(wq, len(V), normalized=normalized), x)
    _fd_check(layout, UnitNormalTerm(wq.center.shape[0], len(V)), x)


def test_planar_rows_exclude_center_vertex(grid):
    """Interior white quads constrain only the ring, never v_i itself (Sec. 3.3 of the brief)."""
    V, F = _mesh(grid)
    wq = white_quads(F, len(V), boundary=False)
    centers = wq.center[wq.slot]
    assert not np.any(wq.a == centers) and not np.any(wq.b == centers)


def test_fair_jacobian(grid):
    V, F = _mesh(grid)
    stars = regular_stars(F, len(V))
    layout = Layout(len(V), np.zeros(0, np.int64))
    _fd_check(layout, FairTerm(stars), V.ravel().copy())


def test_anchor_reference_slide_jacobians(grid):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    x = (V + 0.05).ravel()
    # the anchor has an identity Jacobian and is folded into the diagonal: check its
    # gradient (dwr) and curvature (dw) against finite differences of the total cost
    prob = Problem(layout, [AnchorTerm(V, np.arange(len(V)))], {"close": 0.7},
                   np.ones(layout.n_vars, dtype=bool))
    dw, dwr, cost = prob.identity_part(x)
    assert cost == pytest.approx(0.7 * np.sum((x - V.ravel()) ** 2))
    h = 1e-6
    for k in (0, 7, 20):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        assert (prob.cost(xp) - prob.cost(xm)) / (2 * h) == pytest.approx(2 * dwr[k], rel=1e-6)
    np.testing.assert_allclose(dw, 0.7)
    ref = ReferenceTerm(TriangleMeshProjector(V, F), np.arange(len(V)),
                        point_rows=np.arange(len(V)) % 3 == 0)
    ref.refresh(*layout.split(x))
    _fd_check(layout, ref, x)
    E = np.unique(np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1), axis=0)
    mid = MidpointReferenceTerm(TriangleMeshProjector(V, F), E, row_weight=0.5)
    mid.refresh(*layout.split(x))
    _fd_check(layout, mid, x)
    # its rows are half the midpoints' signed distances to the tangent planes at their feet:
    # of the whole distance on interior edges (the foot is orthogonal), at most at the boundary
    M = 0.5 * (x.reshape(-1, 3)[E[:, 0]] + x.reshape(-1, 3)[E[:, 1]])
    r, dist = 2 * np.abs(mid.residual(*layout.split(x))), np.linalg.norm(M - mid.foot, axis=1)
    inner = ~boundary_edges(F)[1][E].any(axis=1)
    assert inner.sum() > 5 and np.all(r <= dist + 1e-12)
    np.testing.assert_allclose(r[inner], dist[inner], rtol=1e-9, atol=1e-12)
    be, bmask = boundary_edges(F)
    slide = SlideTerm(PolylineProjector(V, be), np.flatnonzero(bmask))
    slide.refresh(*layout.split(x))
    _fd_check(layout, slide, x)


def test_fixed_columns_are_dropped(grid):
    V, F = _mesh(grid)
    layout = Layout(len(V), np.zeros(0, np.int64))
    free = np.ones(layout.n_vars, dtype=bool)
    free[:12] = False  # vertices 0..3 fixed
    _fd_check(layout, OrthTerm(F), V.ravel().copy(), free=free)

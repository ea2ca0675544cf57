"""Problem assembly: the reduced system without inactive hinge rows, and the kept trial."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.solve.linsolve import active_rows
from checker_cad.solve.problem import Problem
from checker_cad.solve.residuals.base import Layout
from checker_cad.solve.residuals.close import AnchorTerm
from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm, OrthTerm
from checker_cad.solve.residuals.shape import RatioTerm


def _problem(grid, fixed_every=0):
    V, F = grid(6, 5, amp=0.25, bump=0.7, seed=5)
    n = V.shape[0]
    terms = [OrthTerm(F), OrientTerm(V, F, tau=0.5), DiagonalGuardTerm(V, F, tau=0.8),
             RatioTerm(F, np.full(F.shape[0], 1.3)), AnchorTerm(V, np.arange(n))]
    free = np.ones(3 * n, dtype=bool)
    if fixed_every:
        free[: 3 * n].reshape(n, 3)[::fixed_every] = False
    w = {"orth": 1.0, "orient": 2.0, "diagonal": 0.5, "ratio": 1.5, "close": 0.1}
    return Problem(Layout(n, np.zeros(0, dtype=np.int64)), terms, w, free), V


@pytest.mark.parametrize("fixed_every", [0, 4])
@pytest.mark.parametrize("with_sticky", [False, True])
def test_evaluate_active_equals_active_rows_of_evaluate(grid, fixed_every, with_sticky):
    # the hinges are tight (tau 0.5 / 0.8) and the points perturbed, so that some rows of
    # each hinge are active and most are not; the reduced system must be the same arrays
    prob, V = _problem(grid, fixed_every)
    rng = np.random.default_rng(1)
    seen_active = 0
    for scale in (0.0, 0.2, 0.5):
        x = (V + rng.normal(scale=scale, size=V.shape)).ravel()
        sticky = (rng.random(prob.n_rows) < 0.2) if with_sticky else None
        r1, J1, k1 = active_rows(*prob.evaluate(x), sticky)
        r2, J2, k2 = prob.evaluate_active(x, sticky)
        np.testing.assert_array_equal(r1, r2)
        assert J1.shape == J2.shape
        for a in ("data", "indices", "indptr"):
            np.testing.assert_array_equal(getattr(J1, a), getattr(J2, a))
        assert (k1 is None) == (k2 is None)
        if k1 is not None:
            np.testing.assert_array_equal(k1, k2)
            sl = prob.term_slices()
            seen_active += int(k2[sl["orient"]].sum() + k2[sl["diagonal"]].sum())
            # an inactive hinge row is dropped unless sticky
            assert not k2[sl["orient"]].all()
    assert seen_active > 0


def test_trial_evaluation_is_reused_with_the_new_weights(grid):
    prob, V = _problem(grid)
    x = (V + np.random.default_rng(2).normal(scale=0.2, size=V.shape)).ravel()
    c = prob.trial_cost(x)
    assert c == pytest.approx(prob.cost(x), rel=1e-12)
    prob.set_weights({"orth": 3.0, "close": 0.0})
    r, J = prob.evaluate(x)  # from the kept trial, rescaled
    fresh, _ = _problem(grid)
    fresh.set_weights({"orth": 3.0, "close": 0.0})
    r2, J2 = fresh.evaluate(x)
    np.testing.assert_allclose(r, r2, rtol=1e-15, atol=0)
    np.testing.assert_allclose(J.toarray(), J2.toarray(), rtol=1e-15, atol=0)


def test_shared_quad_diagonals_give_the_same_values(grid):
    # E_orth and its two hinges gather the quad diagonals once per evaluation; the values
    # must be exactly those of each term on its own
    V, F = grid(6, 5, amp=0.25, bump=0.7, seed=7)
    Vp = V + np.random.default_rng(3).normal(scale=0.4, size=V.shape)
    N = np.zeros((0, 3))
    shared: dict = {}
    orth = OrthTerm(F, normalized=True)
    r0, v0 = orth.evaluate(Vp, N)
    r1, v1 = orth.evaluate(Vp, N, shared=shared)
    assert len(shared) == 1
    for term in (OrientTerm(V, F, tau=0.5), DiagonalGuardTerm(V, F, tau=0.8)):
        a = term.evaluate_active(Vp, N)
        b = term.evaluate_active(Vp, N, shared=shared)
        assert a[1].size > 0  # some rows active
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    assert len(shared) == 1  # gathered once for the three terms
    np.testing.assert_array_equal(r0, r1)
    np.testing.assert_array_equal(v0, v1)


def test_active_rows_keeps_exactly_the_rows_that_are_not_zero_in_both():
    # an independent dense check: a row is dropped iff its residual is 0 and every stored
    # entry of its Jacobian row is 0 (explicit zeros included), unless it is sticky
    import scipy.sparse as sp

    rng = np.random.default_rng(3)
    dense = rng.normal(size=(40, 12)) * (rng.random((40, 12)) < 0.3)
    dense[::5] = 0.0  # empty rows
    J = sp.csr_matrix(dense)
    J.data[::7] = 0.0  # explicit zeros, some rows entirely so
    r = rng.normal(size=40)
    r[rng.random(40) < 0.6] = 0.0
    sticky = rng.random(40) < 0.1
    for st in (None, sticky):
        r2, J2, keep = active_rows(r, J, st)
        want = (r != 0.0) | (np.abs(J.toarray()).sum(axis=1) > 0)
        if st is not None:
            want |= st
        assert keep is not None and 0 < want.sum() < 40
        np.testing.assert_array_equal(keep, want)
        np.testing.assert_array_equal(r2, r[want])
        np.testing.assert_array_equal(J2.toarray(), J.toarray()[want])


class _ShuffledOrth(OrthTerm):
    """E_orth with its entries listed in a scrambled order (rows not grouped): the CSR layout
    must then take its general path."""

    name = "shuffled"

    def __init__(self, F: np.ndarray, seed: int = 0) -> None:
        super().__init__(F)
        self._order = np.random.default_rng(seed).permutation(self.cols.shape[0])
        self.cols = self.cols[self._order]
        self.rows = self.rows[self._order]

    def evaluate(self, V, N, shared=None):
        r, v = super().evaluate(V, N, shared)
        return r, v[self._order]


@pytest.mark.parametrize("fixed_every", [0, 3])
def test_jacobian_equals_the_terms_assembled_independently(grid, fixed_every):
    # every term's (rows, cols, values) summed into a dense matrix by hand, weighted, fixed
    # unknowns' columns dropped: the problem's CSR assembly (row-major terms sorted row by
    # row, others by one global sort) must give the same matrix and residuals
    from checker_cad.solve.residuals.shape import FairTerm
    from checker_cad.solve.residuals.stars import regular_stars

    V, F = grid(5, 4, amp=0.25, bump=0.7, seed=2)
    n = V.shape[0]
    terms = [OrthTerm(F), _ShuffledOrth(F), OrientTerm(V, F, tau=1.5),
             RatioTerm(F, np.full(F.shape[0], 1.2)), FairTerm(regular_stars(F, n))]
    w = {"orth": 1.0, "shuffled": 0.7, "orient": 2.0, "ratio": 1.5, "fair": 0.3}
    free = np.ones(3 * n, dtype=bool)
    if fixed_every:
        free.reshape(n, 3)[::fixed_every] = False
    prob = Problem(Layout(n, np.zeros(0, dtype=np.int64)), terms, w, free)
    x = V.ravel() + np.random.default_rng(4).normal(scale=0.1, size=3 * n)
    r, J = prob.evaluate(x)
    Vx = x.reshape(-1, 3)
    N0 = np.zeros((0, 3))
    want_J, want_r, row0 = [], [], 0
    for t in terms:
        if t.hinge:
            rt, act, va = t.evaluate_active(Vx, N0)
            vals = np.zeros((t.n_rows, t.width))
            vals[act] = va
            vals = vals.ravel()
        else:
            rt, vals = t.evaluate(Vx, N0)
        D = np.zeros((t.n_rows, 3 * n))
        np.add.at(D, (t.rows, t.cols), vals)
        s = np.sqrt(w[t.name])
        want_J.append(s * D[:, free])
        want_r.append(s * rt)
        row0 += t.n_rows
    np.testing.assert_allclose(J.toarray(), np.vstack(want_J), rtol=0, atol=1e-14)
    np.testing.assert_allclose(r, np.concatenate(want_r), rtol=0, atol=1e-14)
    assert J.has_sorted_indices and np.all(np.diff(J.indptr) >= 0)
    # CSR order: strictly increasing columns within every row
    rows = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
    same = rows[1:] == rows[:-1]
    assert np.all(np.diff(J.indices)[same] > 0)

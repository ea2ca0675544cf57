"""The push-through step with vertex-local rows in the damping (checker_cad.solve.linsolve)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from checker_cad.solve import linsolve
from checker_cad.solve.linsolve import StepSolver, local_rows


def _jacobian(nv: int, seed: int) -> sp.csr_matrix:
    """Rows over 4 random vertices (E_orth-like), one point-to-plane row per vertex and three
    point-to-point rows on every 7th vertex (the closeness rows of a reference surface)."""
    rng = np.random.default_rng(seed)
    rows, cols, vals, m = [], [], [], 0
    for _ in range(nv):
        for v in rng.choice(nv, 4, replace=False):
            rows += [m] * 3
            cols += [3 * v, 3 * v + 1, 3 * v + 2]
            vals += list(rng.normal(size=3))
        m += 1
    for v in range(nv):
        n = rng.normal(size=3)
        rows += [m] * 3
        cols += [3 * v, 3 * v + 1, 3 * v + 2]
        vals += list(n / np.linalg.norm(n))
        m += 1
    for v in range(0, nv, 7):
        for a in range(3):
            rows.append(m)
            cols.append(3 * v + a)
            vals.append(2.0)
            m += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * nv))


def test_local_rows_are_the_rows_within_one_vertex():
    J = _jacobian(40, 0)
    loc = local_rows(J)
    assert not loc[:40].any() and loc[40:].all()


@pytest.mark.parametrize("seed", [0, 1])
def test_block_damped_step_equals_the_normal_equations(seed):
    """``(J^T J + diag(M)) dx = -c`` solved by the block-damped push-through form equals a
    dense solve of the normal equations (and the plain push-through form)."""
    J = _jacobian(900, seed)  # 2,187 rows: the block form is used from LOCAL_ROWS_MIN (2,000)
    rng = np.random.default_rng(seed + 10)
    M = rng.uniform(1e-3, 1.0, J.shape[1])
    c = rng.normal(size=J.shape[1])
    ref = -np.linalg.solve((J.T @ J).toarray() + np.diag(M), c)  # dense, independent
    calls = []
    orig = StepSolver._woodbury_blocks

    def spy(self, *args):
        calls.append(1)
        return orig(self, *args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(StepSolver, "_woodbury_blocks", spy)
        dx = StepSolver(0, reuse=False).step(J, M, c)
        mp.setattr(linsolve, "LOCAL_ROWS_MIN", 0)  # the plain push-through form
        plain = StepSolver(0, reuse=False).step(J, M, c)
    assert calls == [1]  # the block form was taken (and only for the first solve)
    scale = np.abs(ref).max()
    assert np.abs(dx - ref).max() <= 1e-10 * scale
    assert np.abs(plain - ref).max() <= 1e-10 * scale

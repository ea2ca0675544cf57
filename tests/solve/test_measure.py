"""solve.measure: the figures of a zero-step run, without running the optimizer."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.solve import UnknownTermError, measure, optimize
from checker_cad.solve.residuals.orth import diagonal_cos


def test_measure_gives_the_figures_of_a_zero_step_run(grid):
    V, F = grid(7, 6, amp=0.25, bump=0.6, seed=4)
    ratio = np.linspace(1.0, 1.5, F.shape[0])
    m = measure(V, F, planar=1.0, ratio=ratio)
    z = optimize(V, F, planar=1.0, ratio=ratio, max_iter=0, close=0.0)
    assert m.iterations == 0 and m.status == 0 and not m.success
    for k in ("max_abs_cos", "max_abs_cos_initial", "max_planarity", "max_planarity_face",
              "max_ratio_error"):
        assert getattr(m, k) == getattr(z, k)
    np.testing.assert_array_equal(m.V, z.V)
    # independent checks of two figures
    assert m.max_abs_cos == pytest.approx(np.abs(diagonal_cos(V, F)).max(), rel=1e-12)
    r = np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1) / np.linalg.norm(V[F[:, 1]] - V[F[:, 3]],
                                                                          axis=1)
    assert m.max_ratio_error == pytest.approx(np.max(np.abs(r - ratio) / ratio), rel=1e-12)
    assert m.max_planarity > 1e-3  # a bumped, perturbed grid has non-planar white faces
    np.testing.assert_allclose(m.V, V, rtol=0, atol=1e-12)  # nothing moved


def test_measure_without_planar_reports_no_planarity(grid):
    V, F = grid(4, 4, amp=0.2, seed=1)
    m = measure(V, F)
    assert m.max_planarity == 0.0 and m.extra["n_planar_faces"] == 0
    assert m.history["max_abs_cos"] == [m.max_abs_cos_initial]


def test_measure_of_a_converged_mesh_says_so(rhombi):
    V, F = rhombi(4, 3)  # orthogonal diagonals already
    assert measure(V, F).status == 1


def test_measure_takes_term_keywords_only(grid):
    V, F = grid(3, 3)
    with pytest.raises(UnknownTermError, match="max_iter"):
        measure(V, F, max_iter=3)

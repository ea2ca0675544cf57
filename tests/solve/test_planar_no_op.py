"""Issue 15 item 3: a planar run that folds a quad no longer hands back its input unchanged."""

from __future__ import annotations

import numpy as np

from checker_cad.mesh.primitives import jittered_grid
from checker_cad.solve import measure, optimize
from checker_cad.solve.result import Status


def _case():
    # with E_plan at weight 100 the first steps fold one quad of this grid over
    return jittered_grid(8, 0.3, seed=2)


def test_planar_run_moves_and_converges():
    V, F = _case()
    res = optimize(V, F, planar=100.0, max_iter=60)
    moved = float(np.linalg.norm(res.V - V, axis=1).max())
    assert moved > 0.1
    assert res.max_abs_cos < 1e-6 < res.max_abs_cos_initial
    assert res.success


def test_accepted_steps_ending_at_the_input_are_a_stall(monkeypatch):
    from checker_cad.solve import api

    # without the fold refusal (as before): every accepted iterate ranks below the input
    monkeypatch.setattr(api._SkewGuard, "_flipped", lambda self, Vx: 0)
    V, F = _case()
    res = optimize(V, F, planar=100.0, max_iter=30)
    assert np.array_equal(res.V, V) or float(np.abs(res.V - V).max()) < 1e-12
    assert res.status == Status.STALLED and not res.success
    assert "none improved on the input" in res.message
    assert res.to_dict()["accepted_steps"] > 0


def test_measure_is_not_a_stall():
    V, F = _case()
    m = measure(V, F, planar=1.0)
    assert m.status != Status.STALLED
    assert m.max_planarity > 0

"""The tolerance band and the early-stop callback of the closeness schedule (issue 5)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from checker_cad.pipeline.closeness import ProgressStop, TrackedReference


def plane_reference(P):
    """Projector onto the plane z = 0 (normal +z)."""
    P = np.asarray(P, dtype=np.float64)
    foot = P.copy()
    foot[:, 2] = 0.0
    return foot, np.tile([0.0, 0.0, 1.0], (len(P), 1))


def test_band_residual_is_a_hinge_and_drift_is_recorded():
    P = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, -0.9], [2.0, 1.0, 3.0], [0.0, 2.0, -2.5]])
    tr = TrackedReference(plane_reference, band=1.0)
    foot, normal = tr(P)
    assert tr.max_distance == 3.0
    # the optimizer's point-to-plane residual n . (P - foot)
    r = np.einsum("ij,ij->i", P - foot, normal)
    np.testing.assert_allclose(r, [0.0, 0.0, 2.0, -1.5])
    # no Jacobian inside the band, unit normals outside
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), [0.0, 0.0, 1.0, 1.0])
    # without a band it is the plain projector
    tr.band = None
    foot2, n2 = tr(P)
    np.testing.assert_allclose(foot2[:, 2], 0.0)
    np.testing.assert_allclose(n2[:, 2], 1.0)


def test_untracked_view_keeps_the_drift_and_has_the_wider_band():
    """The edge-midpoint rows see the reference through ``untracked``: the recorded drift stays
    the control vertices', and the band is UNTRACKED_BAND_FACTOR (1.25) x theirs."""
    from checker_cad.pipeline.closeness import UNTRACKED_BAND_FACTOR

    tr = TrackedReference(plane_reference, band=1.0)
    tr(np.array([[0.0, 0.0, 0.5]]))
    calls = tr.calls
    P = np.array([[0.0, 0.0, 1.1], [1.0, 0.0, -1.2], [2.0, 1.0, 3.0], [0.0, 2.0, -0.2]])
    foot, normal = tr.untracked(P)
    assert tr.max_distance == 0.5 and tr.calls == calls
    r = np.einsum("ij,ij->i", P - foot, normal)
    b = 1.0 * UNTRACKED_BAND_FACTOR
    np.testing.assert_allclose(r, [0.0, 0.0, 3.0 - b, 0.0])
    np.testing.assert_allclose(np.linalg.norm(normal, axis=1), [0.0, 0.0, 1.0, 0.0])
    # the tracked call on the same points: the control vertices' band (1.0)
    foot, normal = tr(P)
    np.testing.assert_allclose(np.einsum("ij,ij->i", P - foot, normal), [0.1, -0.2, 2.0, 0.0],
                               atol=1e-12)
    assert tr.max_distance == 3.0


def info(merit, total=None, cos=1.0, plan=1.0, accepted=True):
    return SimpleNamespace(accepted=accepted, figures={
        "merit": merit, "total": merit if total is None else total,
        "max_abs_cos": cos, "max_planarity": plan})


def test_progress_stop_reasons():
    tr = TrackedReference(plane_reference)
    stop = ProgressStop(reference=tr, drift_limit=1.0)
    tr(np.array([[0.0, 0.0, 0.5]]))
    assert not stop(info(1.0))
    tr(np.array([[0.0, 0.0, 1.5]]))
    assert not stop(info(1.0, accepted=False))  # rejected steps are not judged
    assert stop(info(1.0)) and stop.reason == "drift"

    near = ProgressStop(near_cos=1e-4, near_planarity=1e-5)
    assert not near(info(1.0, cos=1e-5, plan=1e-3))
    assert near(info(1.0, cos=1e-5, plan=1e-6)) and near.reason == "near"

    # stalled: less than 1 % decrease over 3 accepted steps, only once no soft weight is left
    st = ProgressStop(stall_window=3, stall_factor=0.99)
    for m in (1.0, 0.9, 0.8, 0.7):
        assert not st(info(m, total=m + 1.0))  # a soft term still weighted: no test
    for m in (0.6, 0.5, 0.4, 0.3):  # falling fast: no stop
        assert not st(info(m))
    for m in (0.299, 0.298):
        assert not st(info(m))  # compared with 0.5 and 0.4 three steps before
    assert st(info(0.2995)) and st.reason == "stall"  # 0.2995 > 0.99 x 0.3

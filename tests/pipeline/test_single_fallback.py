"""The gmsh quality fallback of :func:`checker_cad.pipeline.single.remesh_and_optimise`
(issue 15): not run for a budget stop, and its mesh kept only at the density asked for."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

bd = pytest.importorskip("build123d")

from checker_cad.pipeline.single import _density_ok, _wants_fallback  # noqa: E402


def _control(n_faces: int, source, h: float = 10.0, algorithm: str = "11"):
    return SimpleNamespace(method="gmsh", info={"algorithm": algorithm}, seconds=1.0,
                           mesh=SimpleNamespace(n_faces=n_faces), edge_length=h, source=source)


def _opt(success: bool, status: int, distance: float = 1e-5):
    return SimpleNamespace(result=SimpleNamespace(success=success, status=status),
                           max_distance_rel=distance)


def test_a_budget_stop_is_not_meshed_again_other_failures_are():
    box = bd.Box(100, 100, 100).wrapped  # 60,000 area: 600 quads at edge length 10
    first = _control(620, box)
    assert not _wants_fallback(first, _opt(False, 0), 1e-3)  # max_iter: any mesh stops there
    assert not _wants_fallback(first, _opt(False, -5), 1e-3)  # time limit
    assert _wants_fallback(first, _opt(False, -2), 1e-3)  # stalled: another mesh may do
    assert _wants_fallback(first, _opt(True, 1, distance=5e-3), 1e-3)  # off the surface
    assert not _wants_fallback(first, _opt(True, 1), 1e-3)
    assert not _wants_fallback(_control(620, box, algorithm="6"), _opt(False, -2), 1e-3)


def test_a_fallback_mesh_off_the_density_is_not_kept():
    box = bd.Box(100, 100, 100).wrapped
    first = _control(620, box)
    assert _density_ok(_control(700, box), first)  # within 25 % of 600
    assert not _density_ok(_control(953, box), first)  # the fillet strips' minimum
    # both off: the closer one to area / h^2 stands
    far = _control(1000, box)
    assert _density_ok(_control(900, box), far) and not _density_ok(far, _control(900, box))

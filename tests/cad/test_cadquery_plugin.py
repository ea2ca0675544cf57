"""cadquery: a Workplane in, a coloured cq.Assembly out (checker_cad.cad.cadquery_plugin)."""

from __future__ import annotations

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")

from checker_cad.cad.cadquery_plugin import checkerboard_assembly, register  # noqa: E402


def test_workplane_plugin_gives_coloured_assembly(tmp_path):
    register()
    assy = cq.Workplane().sphere(1000.0).checkerboard(edge_length=450.0, thickness=30.0)
    assert isinstance(assy, cq.Assembly)
    assert [c.name for c in assy.children] == ["black", "white"]
    res = assy.checker_result
    black, white = assy.children
    assert len(black.children) == res.pattern.n_black
    assert len(white.children) == res.pattern.n_white == res.mesh.n_vertices  # closed: one per vertex
    assert black.children[0].color.toTuple()[:3] == pytest.approx((0.08, 0.08, 0.1), abs=1e-6)
    assert sum(white.children[0].color.toTuple()[:3]) > 2.5
    assert all(c.obj.isValid() and c.obj.Volume() > 0 for c in black.children)
    # the control mesh stays on the sphere; panels sit on it (inside a chord, below r + t)
    r_v = np.linalg.norm(res.mesh.V, axis=1)
    assert np.abs(r_v - 1000.0).max() <= 1e-3 * 2000.0
    c = np.array([ch.obj.Center().toTuple() for ch in black.children])
    r = np.linalg.norm(c, axis=1)
    assert np.all((r > 700.0) & (r < 1000.0 + 30.0))
    # a STEP export of the assembly works (what CQ-editor users do next)
    path = tmp_path / "assy.step"
    assy.export(str(path))
    assert path.stat().st_size > 0


def test_function_on_a_selected_face():
    wp = cq.Workplane().box(1000, 600, 10).faces(">Z")
    assy = checkerboard_assembly(wp, edge_length=100.0)
    res = assy.checker_result
    assert res.control.method == "uv-grid"
    assert res.mesh.n_faces == 60  # 10 x 6 grid on the 1000 x 600 top face
    assert len(assy.children[0].children) == 60
    np.testing.assert_allclose(res.pattern.vertices[:, 2], 5.0, atol=1e-9)

"""Issue 15: the planar route's control mesh of a closed torus is the diamond UV grid
(closed over both seams, diagonals along the curvature lines), not a principal lattice
with seams, nor the square grid."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.pipeline.remeshing import remesh  # noqa: E402


def _torus():
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    return bd.Solid(BRepBuilderAPI_NurbsConvert(bd.Torus(300, 100).wrapped, True).Shape())


def test_planar_remesh_of_a_torus_is_a_closed_diamond_grid():
    torus = _torus()
    h = 70.0
    control = remesh(torus, edge_length=h, planar=True)
    mesh = control.mesh
    assert control.method == "uv-grid" and control.info["diagonal"] is True
    assert control.info["requested"] == "principal" and "both directions" in control.info["route"]
    assert not control.info.get("fallback_reason")  # a choice, not a failure
    assert not np.any(mesh.boundary_edge_mask)  # closed over both seams
    assert abs(mesh.n_faces / (torus.area / h**2) - 1) < 0.25
    # every vertex has four quads (no n-gon white faces) and lies on the torus
    assert np.all(np.bincount(mesh.F.ravel()) == 4)
    rho = np.hypot(mesh.V[:, 0], mesh.V[:, 1])
    np.testing.assert_allclose(np.hypot(rho - 300.0, mesh.V[:, 2]), 100.0, rtol=1e-6)
    plain = remesh(torus, edge_length=h)  # without planar: the square grid, as before
    assert plain.method == "uv-grid" and not plain.info.get("diagonal")

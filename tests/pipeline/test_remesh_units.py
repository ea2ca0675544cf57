"""The principal remesher does not depend on the model's unit: one face in mm and the same
face scaled to m (OCCT's exact scaling, edge length scaled with it) give the same quads and
the same vertices up to the scale, through the direct route and through the cone route."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")


def _scaled(face, k: float):
    """``face`` scaled by ``k`` about the origin (the same surface, in another unit)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Pnt, gp_Trsf

    tr = gp_Trsf()
    tr.SetScale(gp_Pnt(0.0, 0.0, 0.0), k)
    return bd.Face(BRepBuilderAPI_Transform(face.wrapped, tr, True).Shape())


def _same_up_to_scale(a, b, k: float) -> None:
    """Control meshes ``a`` (mm) and ``b`` (m, ``k`` = 1e-3): same route, quads and vertices."""
    assert a.method == b.method == "principal"
    assert a.info.get("route") == b.info.get("route")
    assert a.mesh.n_faces == b.mesh.n_faces and a.mesh.n_vertices == b.mesh.n_vertices
    np.testing.assert_array_equal(a.mesh.F, b.mesh.F)
    size = float(np.linalg.norm(np.ptp(a.mesh.V, axis=0)))
    # round-off only (measured 1.3e-12 and 2.3e-12 of the size)
    assert np.abs(a.mesh.V * k - b.mesh.V).max() <= 1e-9 * size * k
    assert a.info["coverage"] == pytest.approx(b.info["coverage"], abs=1e-9)
    ua = np.asarray(a.info.get("umbilics", []), dtype=float).reshape(-1, 3)
    ub = np.asarray(b.info.get("umbilics", []), dtype=float).reshape(-1, 3)
    assert ua.shape == ub.shape
    if ua.size:
        assert np.abs(ua * k - ub).max() <= 1e-6 * size * k


def test_direct_route_in_mm_and_in_m():
    """An umbilic-free saddle (4 x 3 m) at edge 400 mm / 0.4 m (the Delaunay of its UV grid
    used to split co-circular cells by round-off: vertices 1e-5 of the size apart)."""
    from checker_cad.pipeline import remesh
    from tests.cli.test_panelize_principal import saddle

    face = saddle()
    mm = remesh(face, edge_length=400.0, method="principal")
    m = remesh(_scaled(face, 1e-3), edge_length=0.4, method="principal")
    assert mm.info.get("route") == "direct"
    _same_up_to_scale(mm, m, 1e-3)


def test_cone_route_in_mm_and_in_m():
    """A facade with two umbilics at edge 400 mm / 0.4 m takes the cone route in both units
    (the 12 m facade at 350 gave 490 and 478 quads before)."""
    from checker_cad.pipeline import remesh
    from tests.adapters.test_cone_remesh import small_facade

    face = small_facade()
    mm = remesh(face, edge_length=400.0, method="auto", planar=True)
    m = remesh(_scaled(face, 1e-3), edge_length=0.4, method="auto", planar=True)
    assert mm.info.get("route") == "cones" and len(mm.info["umbilics"]) == 2
    _same_up_to_scale(mm, m, 1e-3)

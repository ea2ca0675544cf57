"""Lifting planar patterns onto surfaces with per-type aspect ratios (checker_cad.adapters.lift)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.adapters.lift import diagonal_ratios, lift_pattern, planar_control_mesh, rhombic_grid

bd = pytest.importorskip("build123d")


def _corner_dev_deg(P, quads):
    Q = P[quads]
    a = np.roll(Q, 1, axis=1) - Q
    b = np.roll(Q, -1, axis=1) - Q
    c = np.einsum("ijk,ijk->ij", a, b) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))
    return np.abs(np.degrees(np.arccos(np.clip(c, -1, 1))) - 90.0)


def test_rhombic_grid_is_rhombic_with_types():
    g = rhombic_grid(6, 4, angles_deg=(60.0, 90.0), row_angle_deg=120.0, size=2.0)
    E = g.V[g.edges[:, 1]] - g.V[g.edges[:, 0]]
    np.testing.assert_allclose(np.linalg.norm(E, axis=1), 2.0)  # all edges equal: rhombi
    V, F = g.V, g.F
    dots = np.einsum("ij,ij->i", V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]])
    np.testing.assert_allclose(dots, 0.0, atol=1e-12)
    r = diagonal_ratios(V, F)
    np.testing.assert_allclose(np.unique(np.round(r, 9)), [np.sqrt(3), 2 + np.sqrt(3)])


@pytest.mark.parametrize("kind", ["cap", "hypar"])
def test_lift_keeps_aspect_ratios_on_surface(kind):
    if kind == "cap":
        R = 1000.0
        g = np.linspace(-600, 600, 9)
        pts = [[(x, y, np.sqrt(R * R - x * x - y * y)) for y in g] for x in g]
    else:
        pts = [[(x, y, x * y / 1500.0) for y in np.linspace(-800, 800, 5)] for x in np.linspace(-1000, 1000, 5)]
    face = bd.Face.make_surface_from_array_of_points(pts)
    grid = rhombic_grid(10, 7, angles_deg=(60.0, 90.0), row_angle_deg=120.0)
    res = lift_pattern(grid, face)
    assert res.result.success
    # every rectangle type keeps its planar aspect ratio (independently recomputed)
    got = diagonal_ratios(res.mesh.V, res.mesh.F)
    np.testing.assert_allclose(got, diagonal_ratios(grid.V, grid.F), rtol=1e-6)
    assert len(np.unique(res.types)) == 2
    # the black faces are rectangles to 1e-6 degrees
    assert _corner_dev_deg(res.pattern.vertices, res.pattern.black).max() < 1e-6
    # on the surface (OCP's own distance), and really curved (not left planar)
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    d = [BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(), face.wrapped).Value()
         for p in res.mesh.V]
    diag = np.linalg.norm(res.mesh.V.max(0) - res.mesh.V.min(0))
    assert max(d) <= 1e-3 * diag
    assert np.ptp(res.mesh.V[:, 2]) > 0.05 * diag
    # sizes are free per rectangle (a conformal map), but stay sensible
    assert 0.3 < res.scale_range[0] <= 1.0 <= res.scale_range[1] < 3.0


def test_planar_source_checks():
    g = rhombic_grid(3, 3)
    V = g.V.copy()
    V[0, 2] = 0.5
    from checker_cad.errors import CadInputError

    with pytest.raises(CadInputError, match="not planar"):
        planar_control_mesh((V, g.F))
    flipped = planar_control_mesh((g.V[:, :2], g.F[:, ::-1]))
    P = flipped.V[flipped.F]
    d1, d2 = P[:, 2, :2] - P[:, 0, :2], P[:, 3, :2] - P[:, 1, :2]
    assert np.all(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] > 0)

"""Issue 15: a B-spline shell split into narrow faces, meshed as the region path meshes it
(gmsh transfinite grids), converges instead of stalling at its input.

gmsh's automatic transfinite counts gave such shells grids whose cells were about 1.6 : 1
(``shell45``: 45 x 29 cells on a square-ish surface); with the boundary vertices sliding on the
boundary curves no mesh of that grid has orthogonal diagonals, and the optimiser returned its
input (max |cos| 0.70 here). Each chain of opposite curves now gets ``round(mean length /
size)`` segments: near-square cells, converged in a few steps.
"""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")
pytest.importorskip("gmsh")


def _split_strip(nu: int = 6, nv: int = 2, size: float = 300.0, amp: float = 10.0):
    """A bumpy B-spline (5 x 5 points, ``size`` across) cut in its parameters into ``nu x nv``
    sewn faces (50 x 150 strips by default); the underlying surface too."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_Sewing

    z = amp * np.random.default_rng(4).standard_normal((5, 5))
    pts = [[bd.Vector(size * i / 4, size * j / 4, float(z[i, j])) for j in range(5)]
           for i in range(5)]
    surf = BRep_Tool.Surface_s(bd.Face.make_surface_from_array_of_points(pts).wrapped)
    u0, u1, v0, v1 = surf.Bounds()
    sew = BRepBuilderAPI_Sewing(1e-6)
    for i in range(nu):
        for j in range(nv):
            sew.Add(BRepBuilderAPI_MakeFace(surf, u0 + (u1 - u0) * i / nu,
                                            u0 + (u1 - u0) * (i + 1) / nu,
                                            v0 + (v1 - v0) * j / nv,
                                            v0 + (v1 - v0) * (j + 1) / nv, 1e-7).Face())
    sew.Perform()
    return bd.Shape.cast(sew.SewedShape()), surf


def _abs_cos(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    d1 = V[F[:, 2]] - V[F[:, 0]]
    d2 = V[F[:, 3]] - V[F[:, 1]]
    return np.abs(np.einsum("ij,ij->i", d1, d2)) / (
        np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))


def _surface_distance(surf, V: np.ndarray) -> float:
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    return max(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surf).LowerDistance()
               for p in V)


def test_split_strip_shell_transfinite_grid_converges():
    from checker_cad.pipeline.optimising import optimise
    from checker_cad.pipeline.remeshing import remesh

    shape, surf = _split_strip()
    h = 25.0
    control = remesh(shape, edge_length=h, method="auto", max_faces=None)
    mesh = control.mesh
    assert control.method == "gmsh" and control.info.get("algorithm") == "transfinite"
    # a structured grid: the 4 corners have 2 quads, every other vertex 4 (interior) or 2-3
    val = np.bincount(mesh.F.ravel(), minlength=mesh.n_vertices)
    b = np.asarray(mesh.boundary_vertex_mask)
    assert np.all(val[~b] == 4) and np.sum(val == 1) == 4
    # near-square cells (opposite edge sums), and about area / h^2 of them
    V, F = mesh.V, mesh.F
    e = [np.linalg.norm(V[F[:, (k + 1) % 4]] - V[F[:, k]], axis=1) for k in range(4)]
    aspect = (e[0] + e[2]) / (e[1] + e[3])
    assert np.median(np.maximum(aspect, 1 / aspect)) < 1.3
    area = sum(f.area for f in shape.faces())
    assert 0.75 * area / h ** 2 <= mesh.n_faces <= 1.25 * area / h ** 2

    opt = optimise(control, max_iter=50)
    res = opt.result
    assert res.success and int(res.status) == 1, res.message
    assert 0 < res.iterations <= 10  # measured: 2 steps (it stalled at its input after 25)
    assert opt.max_abs_cos_initial > 0.2  # there was work to do
    Vo = opt.mesh.V
    assert _abs_cos(Vo, opt.mesh.F).max() <= 1e-9
    diag = float(np.linalg.norm(Vo.max(0) - Vo.min(0)))
    assert _surface_distance(surf, Vo) <= 1e-5 * diag
    assert Vo.shape == V.shape and np.abs(Vo - V).max() > 1e-3 * h  # it moved


def test_box_face_uv_grid_counts_fit_its_modulus_within_the_density_band():
    """An 80 x 60 face at edge length 30 was a 3 x 2 grid (cells 26.7 x 30): a stationary
    point at max |cos| 0.026 after 24 steps (the 306-face assembly's 6-quad regions). Its
    exact fit, 4 x 3 squares, is 2.25 x its area / L^2: the density band keeps 3 x 2. A face
    of many cells gets its near fit within the band (the square grid is a curved face's:
    planes and cylinders get diamonds, below)."""
    from checker_cad.adapters.uvgrid import DENSITY_BAND, matched_counts

    assert matched_counts(80.0, 60.0, 3, 2, target=80 * 60 / 30 ** 2) == (3, 2)  # the band wins
    assert matched_counts(80.0, 60.0, 3, 2, target=12 / DENSITY_BAND) == (4, 3)  # within it
    assert matched_counts(100.0, 100.0, 3, 3) == (3, 3)  # already square: unchanged
    assert matched_counts(1000.0, 700.0, 29, 20, target=1000 * 700 / 34.5 ** 2) == (30, 21)
    assert matched_counts(100.0, 61.8, 3, 2) == (3, 2)  # no near fit in reach: unchanged



def _quad_areas(V, F):
    Q = V[F]
    return 0.5 * np.linalg.norm(np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]), axis=1)


@pytest.mark.parametrize("w, d, h", [(80.0, 60.0, 30.0), (80.0, 40.0, 35.0), (80.0, 40.0, 25.0),
                                     (1000.0, 700.0, 34.5)])
def test_plane_faces_get_diamonds_orthogonal_at_any_counts(w, d, h):
    """A rectangle's square grid has orthogonal diagonals only on square cells (the band
    keeps an 80 x 60 face at edge 30 off its 4 x 3 fit); its diamonds (diagonals along the
    sides, the boundary's half diamonds triangles with a straight angle) at any counts. The
    region converges at its input, the diamonds tile the face, within the density band."""
    from checker_cad.pipeline.optimising import optimise
    from checker_cad.pipeline.remeshing import remesh

    control = remesh(bd.Face.make_rect(w, d), edge_length=h, method="auto", max_faces=None)
    assert control.method == "uv-grid" and control.info["diagonal"]
    V, F = control.mesh.V, control.mesh.F
    assert _abs_cos(V, F).max() <= 1e-12
    assert np.abs(V[:, 2]).max() <= 1e-12  # in the plane, inside the rectangle
    assert np.abs(V[:, 0]).max() <= w / 2 + 1e-9 and np.abs(V[:, 1]).max() <= d / 2 + 1e-9
    assert _quad_areas(V, F).sum() == pytest.approx(w * d, rel=1e-12)  # no gap, no overlap
    want = w * d / h ** 2
    if want < 4 / 1.25:  # under the fewest diamonds of a rectangle: four triangles
        assert control.mesh.n_faces == 4
    else:
        assert 0.75 * want <= control.mesh.n_faces <= 1.25 * want
    opt = optimise(control, max_iter=20)
    assert opt.result.success and opt.iterations == 0, opt.result.message


def test_a_cylinder_gets_diamonds_along_its_rulings():
    from checker_cad.pipeline.optimising import optimise
    from checker_cad.pipeline.remeshing import remesh

    side = bd.Cylinder(25, 80).faces().filter_by(bd.GeomType.CYLINDER)[0]
    h = 10.0
    control = remesh(side, edge_length=h, method="auto", max_faces=None)
    V, F = control.mesh.V, control.mesh.F
    assert control.info["diagonal"] and _abs_cos(V, F).max() <= 1e-12
    assert np.allclose(np.linalg.norm(V[:, :2], axis=1), 25.0, rtol=1e-12)  # on the cylinder
    assert np.abs(V[:, 2]).max() == pytest.approx(40.0)  # from rim to rim
    area = 2 * np.pi * 25 * 80
    assert 0.75 * area / h ** 2 <= control.mesh.n_faces <= 1.25 * area / h ** 2
    # one diagonal of every quad along a ruling (constant x, y), the other horizontal
    Q = V[F]
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    ruling = np.where((np.abs(d1[:, :2]).max(axis=1) < 1e-9)[:, None], d1, d2)
    chord = np.where((np.abs(d1[:, :2]).max(axis=1) < 1e-9)[:, None], d2, d1)
    assert np.abs(ruling[:, :2]).max() < 1e-9 and np.abs(chord[:, 2]).max() < 1e-9
    opt = optimise(control, max_iter=20)
    assert opt.result.success and opt.iterations <= 1, opt.result.message

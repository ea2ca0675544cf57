"""Arc-length UV quad grids on untrimmed faces (checker_cad.adapters.uvgrid)."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.adapters import facade_surface, surface_normals, uv_grid_mesh  # noqa: E402
from checker_cad.errors import CadInputError, FaceTooSmallError  # noqa: E402


def _stretched_face(width: float = 3000.0, height: float = 1000.0):
    """A curved Bezier face with x = width * u^3 exactly: very non-uniform in u."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.Geom import Geom_BezierSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt

    poles = TColgp_Array2OfPnt(1, 4, 1, 3)
    xs = [0.0, 0.0, 0.0, width]
    for i in range(4):
        for j, (y, z) in enumerate([(0.0, 0.0), (0.5 * height, 300.0), (height, 0.0)]):
            poles.SetValue(i + 1, j + 1, gp_Pnt(xs[i], y, z))
    surface = Geom_BezierSurface(poles)
    return bd.Face(BRepBuilderAPI_MakeFace(surface, 1e-7).Face())


@pytest.fixture(scope="module")
def facade():
    return facade_surface(6000.0, 3000.0, 700.0)


def _brep_distances(face, P):
    """Independent check: BRepExtrema distance from each point (as a vertex) to the face."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    out = []
    for p in P:
        vertex = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex()
        ext = BRepExtrema_DistShapeShape(vertex, face.wrapped)
        assert ext.IsDone()
        out.append(ext.Value())
    return np.array(out)


def test_grid_points_lie_on_the_face(facade):
    mesh, info = uv_grid_mesh(facade, edge_length=400.0)
    size = float(np.ptp(mesh.V, axis=0).max())
    rng = np.random.default_rng(0)
    sample = rng.choice(mesh.n_vertices, size=60, replace=False)
    d = _brep_distances(facade, mesh.V[sample])
    assert d.max() <= 1e-7 * size
    # all vertices, second independent measure: ShapeAnalysis_Surface gap
    from OCP.BRep import BRep_Tool
    from OCP.gp import gp_Pnt
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    sas = ShapeAnalysis_Surface(BRep_Tool.Surface_s(facade.wrapped))
    gaps = []
    for p in mesh.V:
        sas.ValueOfUV(gp_Pnt(*p), 1e-9)
        gaps.append(sas.Gap())
    assert max(gaps) <= 1e-7 * size


def test_counts_follow_edge_length_and_info_reports_them(facade):
    mesh, info = uv_grid_mesh(facade, edge_length=500.0)
    assert info.n_u == round(info.length_u / 500.0)
    assert info.n_v == round(info.length_v / 500.0)
    assert mesh.n_faces == info.n_u * info.n_v == info.n_faces
    assert mesh.n_vertices == (info.n_u + 1) * (info.n_v + 1)
    assert abs(info.mean_edge_length - 500.0) < 0.1 * 500.0
    assert info.to_dict()["n_faces"] == mesh.n_faces
    explicit, info2 = uv_grid_mesh(facade, n_u=7, n_v=3)
    assert (info2.n_u, info2.n_v, explicit.n_faces) == (7, 3, 21)


def test_arc_length_spacing_is_near_uniform_on_a_stretched_surface():
    face = _stretched_face()
    mesh, info = uv_grid_mesh(face, edge_length=100.0)
    Q = mesh.V.reshape(info.n_u + 1, info.n_v + 1, 3)
    du = np.linalg.norm(np.diff(Q, axis=0), axis=-1)  # u-edges (n_u, n_v + 1)
    dv = np.linalg.norm(np.diff(Q, axis=1), axis=-1)  # v-edges (n_u + 1, n_v)
    ratio_u = du.max(axis=0) / du.min(axis=0)
    assert ratio_u.max() < 1.08  # equal 3D steps along every u-iso-curve
    assert 0.9 < du.mean() / dv.mean() < 1.1  # near-square quads
    assert 0.85 < info.aspect_min <= info.aspect_max < 1.15
    # the same counts spaced uniformly in UV would be far from uniform in 3D
    from checker_cad.adapters import SurfaceEvaluator

    ev = SurfaceEvaluator(face)
    u = np.linspace(ev.bounds[0], ev.bounds[1], info.n_u + 1)
    P = ev.points(u, np.full_like(u, 0.5 * (ev.bounds[2] + ev.bounds[3])))
    naive = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert naive.max() / naive.min() > 5.0


def test_mesh_orientation_matches_face_normals(facade):
    mesh, info = uv_grid_mesh(facade, edge_length=600.0)
    n = surface_normals(facade, uv=info.uv)
    assert np.all(np.einsum("ij,ij->i", mesh.vertex_normals, n) > 0.9)
    n_proj = surface_normals(facade, mesh.V)
    np.testing.assert_allclose(n_proj, n, atol=1e-6)
    # a reversed face gives the opposite orientation and normals
    rev = bd.Face(facade.wrapped.Reversed())
    mesh_r, info_r = uv_grid_mesh(rev, edge_length=600.0)
    n_r = surface_normals(rev, uv=info_r.uv)
    assert np.all(np.einsum("ij,ij->i", mesh_r.vertex_normals, n_r) > 0.9)
    assert np.all(np.einsum("ij,ij->i", n_r, n) < -0.999)


def test_closed_cylinder_face_merges_the_seam_and_normals_point_outward():
    cyl = bd.Solid.make_cylinder(500.0, 1200.0)
    lateral = [f for f in cyl.faces() if f.geom_type != bd.GeomType.PLANE][0]
    mesh, info = uv_grid_mesh(lateral, edge_length=150.0)
    assert info.closed_u and not info.closed_v
    assert len(mesh.boundary_loops) == 2  # top and bottom circles only, no seam
    radial = mesh.V.copy()
    radial[:, 2] = 0.0
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    n = surface_normals(lateral, uv=info.uv)
    assert np.all(np.einsum("ij,ij->i", n, radial) > 0.999)
    assert np.all(np.einsum("ij,ij->i", mesh.vertex_normals, radial) > 0.99)
    np.testing.assert_allclose(np.hypot(mesh.V[:, 0], mesh.V[:, 1]), 500.0, rtol=1e-9)


def test_face_too_small_for_the_edge_length(facade):
    with pytest.raises(FaceTooSmallError, match="too small for edge_length") as err:
        uv_grid_mesh(facade, edge_length=5000.0)
    assert isinstance(err.value, CadInputError)
    assert err.value.edge_length == 5000.0 and 2900.0 < err.value.size < 3200.0


def test_trimmed_and_singular_faces_are_refused():
    disc = bd.Face(bd.Wire.make_circle(300.0))
    with pytest.raises(CadInputError, match="trimmed|gmsh"):
        uv_grid_mesh(disc, edge_length=50.0)
    sphere_face = bd.Solid.make_sphere(400.0).faces()[0]
    with pytest.raises(CadInputError, match="pole|collapsed"):
        uv_grid_mesh(sphere_face, edge_length=100.0)
    holed = bd.Face(bd.Wire.make_rect(400, 400), [bd.Wire.make_circle(50.0)])
    with pytest.raises(CadInputError, match="holes"):
        uv_grid_mesh(holed, edge_length=50.0)
    with pytest.raises(CadInputError, match="edge_length"):
        uv_grid_mesh(disc, edge_length=-1.0)
    with pytest.raises(CadInputError, match="exactly one"):
        uv_grid_mesh(bd.Box(10, 10, 10), edge_length=1.0)


def test_located_faces_are_sampled_where_they_are(facade):
    moved = facade.moved(bd.Location((1000.0, 0.0, 500.0), (0, 0, 1), 30.0))
    mesh, info = uv_grid_mesh(moved, n_u=6, n_v=4)
    size = float(np.ptp(mesh.V, axis=0).max())
    assert _brep_distances(moved, mesh.V).max() <= 1e-7 * size
    base, _ = uv_grid_mesh(facade, n_u=6, n_v=4)
    assert np.linalg.norm(mesh.V.mean(axis=0) - base.V.mean(axis=0)) > 500.0
    n = surface_normals(moved, mesh.V)
    assert np.all(np.einsum("ij,ij->i", n, mesh.vertex_normals) > 0.9)


def test_diagonal_layout_of_a_torus_puts_the_diagonals_on_its_curvature_lines():
    """Issue 15: the planar route's UV grid on a closed torus lays its quads out as diamonds,
    so that their diagonals run along the meridians and parallels (the torus's curvature
    lines); the square grid needed a 45-degree shear that collapsed quads into slivers."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    torus = bd.Solid(BRepBuilderAPI_NurbsConvert(bd.Torus(300, 100).wrapped, True).Shape())
    face = torus.faces()[0]
    h = 80.0
    mesh, info = uv_grid_mesh(face, edge_length=h, diagonal=True)
    square, _ = uv_grid_mesh(face, edge_length=h)
    assert info.diagonal and info.n_u % 2 == 0 and info.n_v % 2 == 0
    assert mesh.n_faces == info.n_faces == info.n_u * info.n_v // 2
    assert not np.any(mesh.boundary_edge_mask)  # closed: the seams are merged
    assert abs(mesh.n_faces / (torus.area / h**2) - 1) < 0.25  # the density is kept
    assert abs(mesh.n_faces / square.n_faces - 1) < 0.25
    V, F = mesh.V, mesh.F
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    cos = np.abs(np.sum(d1 * d2, axis=1)) / (np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))
    assert cos.max() < 1e-3  # meridian and parallel are orthogonal (arc-length tables: 1e-4)
    # one diagonal in a meridian plane (through the z axis), the other horizontal
    c = V[F].mean(axis=1)
    radial = np.stack([c[:, 0], c[:, 1], np.zeros(len(c))], axis=1)
    tangential = np.cross([0.0, 0.0, 1.0], radial)
    along = np.minimum(np.abs(np.sum(d1 * tangential, axis=1)), np.abs(np.sum(d2 * tangential, axis=1)))
    assert np.all(along / (np.linalg.norm(d1, axis=1) * np.linalg.norm(tangential, axis=1)) < 1e-3)
    # outward normals, like the square grid's
    n = np.cross(d1, d2)
    centre = 300.0 * radial / np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.all(np.sum(n * (c - centre), axis=1) > 0)


def test_diagonal_layout_is_ignored_on_an_open_face(facade):
    mesh, info = uv_grid_mesh(facade, edge_length=500.0, diagonal=True)
    plain, _ = uv_grid_mesh(facade, edge_length=500.0)
    assert not info.diagonal and np.array_equal(mesh.F, plain.F)

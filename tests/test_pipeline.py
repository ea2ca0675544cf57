"""The one-call pipeline and its stages (checker_cad.pipeline)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import FaceTooSmallError, NoFacesError
from checker_cad.pipeline import checkerboard, make_pattern, optimise, remesh

bd = pytest.importorskip("build123d")


def _corner_dev_deg(P, quads):
    Q = P[quads]
    a = np.roll(Q, 1, axis=1) - Q
    b = np.roll(Q, -1, axis=1) - Q
    c = np.einsum("ijk,ijk->ij", a, b) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))
    return np.abs(np.degrees(np.arccos(np.clip(c, -1, 1))) - 90.0)


def _white_quad_planarity(P, white, interior_vertices):
    out = []
    for w, v in zip(white, interior_vertices):
        if len(w) != 4 or not v:
            continue
        Q = P[np.asarray(w)]
        c = Q - Q.mean(axis=0)
        n = np.linalg.svd(c)[2][2]
        size = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
        out.append(np.abs(c @ n).max() / size)
    return np.array(out)


@pytest.fixture(scope="module")
def facade():
    from checker_cad.adapters.build123d_surface import facade_surface

    return facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)


def test_uv_grid_points_lie_on_the_face(facade):
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    control = remesh(facade, edge_length=250.0)
    assert control.method == "uv-grid"
    surf = BRep_Tool.Surface_s(facade.wrapped)
    d = np.array([GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surf).LowerDistance() for p in control.mesh.V])
    assert d.max() <= 1e-7 * control.bbox_diagonal
    # near-square quads in 3D (arc-length aware spacing)
    V, F = control.mesh.V, control.mesh.F
    e01 = np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1)
    e12 = np.linalg.norm(V[F[:, 2]] - V[F[:, 1]], axis=1)
    assert 0.7 < np.median(e01 / e12) < 1.4
    assert abs(control.mesh.mean_edge_length - 250.0) < 0.2 * 250.0


def test_one_call_with_panels(facade):
    res = checkerboard(facade, edge_length=400.0, thickness=25.0)
    assert res.success
    P = res.pattern.vertices
    assert _corner_dev_deg(P, res.pattern.black).max() < 1e-6
    assert res.max_distance_rel <= 1e-3
    assert len(res.panels) == res.pattern.n_black + res.pattern.n_white
    assert all(p.volume > 0 for p in res.panels)
    # vertices on the facade's boundary curves stay on them (OCP distance to the outer wire)
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    wire = facade.outer_wire().wrapped
    b = res.mesh.boundary_vertex_mask
    d_b = [BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(), wire).Value()
           for p in res.mesh.V[b]]
    assert max(d_b) <= 1e-9 * res.control.bbox_diagonal
    rep = res.report()
    assert rep["distance"]["max_distance_rel"] == pytest.approx(res.max_distance_rel)
    assert rep["meshing"]["method"] == "uv-grid" and rep["optimizer"]["success"]
    # the stages called alone give the same result
    c = remesh(facade, edge_length=400.0)
    o = optimise(c)
    pattern, metrics, normals = make_pattern(o.mesh, projector=c.projector)
    np.testing.assert_allclose(pattern.vertices, res.pattern.vertices, atol=1e-6 * c.bbox_diagonal)
    assert normals.shape == pattern.vertices.shape
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_planar_hypar_roof():
    # z = x y / c is doubly ruled; a grid along the rulings has principal diagonals,
    # so planar white faces are reachable close to the surface
    pts = [[(x, y, x * y / 2000.0) for y in np.linspace(-1500, 1500, 5)] for x in np.linspace(-2000, 2000, 5)]
    face = bd.Face.make_surface_from_array_of_points(pts)
    res = checkerboard(face, edge_length=500.0, planar=True)
    assert res.success
    P = res.pattern.vertices
    assert _corner_dev_deg(P, res.pattern.black).max() < 1e-6
    interior = ~res.mesh.boundary_vertex_mask[res.pattern.white_vertex]
    pl = _white_quad_planarity(P, res.pattern.white, interior)
    assert len(pl) > 10 and pl.max() < 1e-6
    assert res.max_distance_rel < 1e-2


@pytest.mark.parametrize("kind, method", [("torus", "uv-grid"), ("sphere", "gmsh")])
def test_closed_surfaces(kind, method):
    shape = bd.Torus(1000.0, 350.0) if kind == "torus" else bd.Sphere(1000.0)
    res = checkerboard(shape, edge_length=300.0)
    # a torus face is a periodic UV grid (seams merged); the sphere's poles need gmsh
    assert res.control.method == method
    assert not np.any(res.mesh.boundary_edge_mask)
    assert res.pattern.n_white == res.mesh.n_vertices  # closed: one white face per vertex
    assert _corner_dev_deg(res.pattern.vertices, res.pattern.black).max() < 1e-6
    assert res.max_distance_rel <= 1e-3


def test_bad_input_errors(facade):
    with pytest.raises(FaceTooSmallError):
        checkerboard(facade, edge_length=10000.0)
    with pytest.raises(NoFacesError):
        checkerboard(bd.Wire.make_circle(10.0))


def test_far_too_dense_is_refused_before_meshing(facade, monkeypatch):
    import checker_cad.adapters.gmsh_quad as gq
    from checker_cad.errors import TooDenseError

    def no_gmsh(*args, **kwargs):
        raise AssertionError("gmsh was called for a request refused up front")

    area = facade.area
    monkeypatch.setattr(gq, "gmsh_quad_mesh", no_gmsh)  # refused before meshing, not after it
    with pytest.raises(TooDenseError) as ei:
        remesh(bd.Sphere(1000.0), edge_length=0.15)  # ~5.6e8 quads: would go to gmsh
    err = ei.value
    assert err.estimate > err.limit == 500_000
    sphere_area = 4.0 * np.pi * 1000.0**2
    assert err.min_edge_length == pytest.approx(np.sqrt(sphere_area / 500_000), rel=1e-3)
    assert f"{err.min_edge_length:.3g}" in str(err)
    with pytest.raises(TooDenseError):
        remesh(facade, n_faces=10_000, max_faces=1000)
    h = np.sqrt(area / 200)  # within a raised limit it meshes
    assert remesh(facade, edge_length=h, max_faces=None).mesh.n_faces > 50


def test_quad_mesh_file_kept_as_control_mesh(tmp_path):
    from checker_cad.io import write_obj
    from checker_cad.mesh import QuadMesh

    # a 6 x 6 grid on a paraboloid patch: used as it is unless a different density is asked
    x, y = np.meshgrid(np.linspace(0, 6, 7), np.linspace(0, 6, 7), indexing="ij")
    V = np.column_stack([x.ravel(), y.ravel(), (0.05 * ((x - 3) ** 2 + (y - 3) ** 2)).ravel()])
    idx = np.arange(49).reshape(7, 7)
    F = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    path = write_obj(tmp_path / "grid.obj", QuadMesh(V, F))
    res = checkerboard(path, edge_length=1.1)
    assert res.control.method == "as-is" and res.mesh.n_faces == 36
    assert _corner_dev_deg(res.pattern.vertices, res.pattern.black).max() < 1e-6
    res2 = remesh(path, edge_length=0.4)
    assert res2.method == "instant-meshes" and res2.mesh.n_faces > 100


def test_gmsh_quality_fallback():
    from checker_cad.pipeline import remesh_and_optimise

    # target_distance < 0 forces the retry with the deterministic gmsh attempts
    control, opt = remesh_and_optimise(bd.Sphere(1000.0), edge_length=400.0, target_distance=-1.0)
    assert control.method == "gmsh" and control.info["algorithm"] in {"11", "6", "8", "6+subdivide"}
    assert opt.result.success and opt.max_distance_rel <= 1e-3
    assert not np.any(control.mesh.boundary_edge_mask)


def test_polish_finishes_a_stalled_run_with_a_fully_held_quad():
    # QA F21: a quad whose four corners are all held cannot change, so the polish lets the
    # mesh-boundary vertices slide along the boundary and brings every |cos| below 1e-11
    from checker_cad.mesh.primitives import grid
    from checker_cad.pipeline import POLISH_COS, _polish
    from checker_cad.solve import optimize

    rng = np.random.default_rng(5)
    m = grid(4, 4)
    V = m.V.copy()
    inner = ~m.boundary_vertex_mask
    V[inner, :2] += 0.15 * rng.standard_normal((int(inner.sum()), 2))
    V[m.boundary_vertex_mask & (V[:, 1] == 0) & (V[:, 0] > 0) & (V[:, 0] < 4), 0] += 0.2  # skew the bottom row
    m = m.copy(V)
    hold = m.boundary_vertex_mask.copy()
    hold[6] = True  # vertex (1, 1) = index 1 * 5 + 1: corner quad 0 is now held at all four corners
    start = optimize(m, max_iter=0)
    assert start.max_abs_cos > 1e-3
    out = _polish(start, m, hold, {}, 30)
    assert out.max_abs_cos <= POLISH_COS
    W = out.V
    assert np.allclose(W[6], V[6])  # held interior vertex unchanged
    b = m.boundary_vertex_mask
    on_line = np.isclose(W[b, 0], 0) | np.isclose(W[b, 0], 4) | np.isclose(W[b, 1], 0) | np.isclose(W[b, 1], 4)
    assert np.all(on_line)  # boundary vertices slid along the (straight) boundary

"""Projection onto B-reps and triangle meshes (checker_cad.adapters.projector)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.adapters.mesh_projector import MeshProjector
from checker_cad.adapters.projector import BrepProjector

bd = pytest.importorskip("build123d")


def _random_dirs(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1)[:, None]


def test_sphere_feet_and_normals_are_exact():
    R = 1000.0
    proj = BrepProjector(bd.Sphere(R))
    d = _random_dirs(3000)
    P = d * R * np.random.default_rng(1).uniform(0.7, 1.3, size=(3000, 1))
    pr = proj.project(P)
    # independent truth: the foot on a sphere is R * P / |P|, the normal P / |P|
    np.testing.assert_allclose(pr.foot, R * d, atol=1e-5 * R)
    np.testing.assert_allclose(pr.normal, d, atol=1e-5)
    np.testing.assert_allclose(pr.distance, np.abs(np.linalg.norm(P, axis=1) - R), atol=1e-5 * R)


def test_bspline_face_matches_occ_projection():
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from checker_cad.adapters.build123d_surface import facade_surface

    face = facade_surface(6000.0, 3000.0, 600.0)
    proj = BrepProjector(face)
    rng = np.random.default_rng(2)
    # points above the interior of the face
    grid = proj.faces[0]
    u0, u1, v0, v1 = grid.bounds
    u = rng.uniform(u0 + 0.1 * (u1 - u0), u1 - 0.1 * (u1 - u0), 200)
    v = rng.uniform(v0 + 0.1 * (v1 - v0), v1 - 0.1 * (v1 - v0), 200)
    S, N = grid.evaluate_exact(u, v)
    P = S + N * rng.uniform(-200, 200, size=(200, 1))
    pr = proj.project(P)
    surf = BRep_Tool.Surface_s(face.wrapped)
    ref = np.array([GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), surf).LowerDistance() for p in P])
    np.testing.assert_allclose(pr.distance, ref, atol=1e-6 * 6000)
    # the foot points lie on the surface: projecting them again gives distance ~ 0
    assert proj.distance(pr.foot).max() < 1e-7 * 6000
    # normals are unit and agree with the offsets used to build the points
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", pr.normal, N)), 1.0, atol=1e-6)


def test_boundary_points_stay_on_boundary_curves():
    face = bd.Face.make_rect(4.0, 2.0)  # boundary: |x| = 2 or |y| = 1 in z = 0
    proj = BrepProjector(face)
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-2.5, 2.5, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-1, 1, 500)])
    b = proj.project_to_boundary(P)
    on_x = np.isclose(np.abs(b.foot[:, 0]), 2.0, atol=1e-9) & (np.abs(b.foot[:, 1]) <= 1 + 1e-9)
    on_y = np.isclose(np.abs(b.foot[:, 1]), 1.0, atol=1e-9) & (np.abs(b.foot[:, 0]) <= 2 + 1e-9)
    assert np.all(on_x | on_y)
    np.testing.assert_allclose(b.foot[:, 2], 0.0, atol=1e-12)
    # it is the closest boundary point: compare with a dense sampling of the rectangle
    t = np.linspace(0, 1, 4001)
    ring = np.concatenate([
        np.column_stack([-2 + 4 * t, -np.ones_like(t)]), np.column_stack([-2 + 4 * t, np.ones_like(t)]),
        np.column_stack([-2 * np.ones_like(t), -1 + 2 * t]), np.column_stack([2 * np.ones_like(t), -1 + 2 * t]),
    ])
    ring = np.column_stack([ring, np.zeros(len(ring))])
    dense = np.min(np.linalg.norm(P[:, None, :] - ring[None, :, :], axis=2), axis=1)
    np.testing.assert_allclose(b.distance, dense, atol=2e-3)
    # the optimizer's reference callable sends masked rows to the curves, others to the face
    mask = np.zeros(len(P), dtype=bool)
    mask[:100] = True
    foot, normal = proj.reference_for(mask)(P)
    np.testing.assert_allclose(foot[:100], b.foot[:100])
    np.testing.assert_allclose(foot[100:, :2], np.clip(P[100:, :2], [-2, -1], [2, 1]), atol=1e-9)
    np.testing.assert_allclose(np.abs(normal[100:, 2]), 1.0)
    # boundary rows: the normal points from the curve to the point (a point-to-curve pull)
    off = P[:100] - b.foot[:100]
    np.testing.assert_allclose(normal[:100], off / np.linalg.norm(off, axis=1)[:, None], atol=1e-12)


def test_multi_face_box():
    proj = BrepProjector(bd.Box(2, 2, 2))
    P = _random_dirs(1000, seed=4) * 3.0
    pr = proj.project(P)
    # closest point on the cube [-1, 1]^3 from outside: clip the coordinates
    np.testing.assert_allclose(pr.foot, np.clip(P, -1, 1), atol=1e-9)
    # the sphere is closed and smooth: no boundary or feature curve to project onto
    with pytest.raises(ValueError):
        BrepProjector(bd.Sphere(1.0)).project_to_boundary(P)


def test_mesh_projector_on_triangles():
    trimesh = pytest.importorskip("trimesh")
    tm = trimesh.creation.box(extents=(2, 2, 2))
    proj = MeshProjector(tm.vertices, tm.faces)
    P = _random_dirs(1000, seed=5) * 3.0
    pr = proj.project(P)
    np.testing.assert_allclose(pr.foot, np.clip(P, -1, 1), atol=1e-9)
    Q = np.random.default_rng(6).uniform(-0.9, 0.9, size=(200, 3))
    inside = proj.distance(Q)
    np.testing.assert_allclose(inside, 1 - np.abs(Q).max(axis=1), atol=1e-9)


def test_sharp_edges_are_feature_curves():
    proj = BrepProjector(bd.Box(2, 2, 2))
    assert len(proj.curves) == 12
    np.testing.assert_allclose(np.sort(np.abs(proj.corners), axis=0), 1.0)
    assert len(proj.corners) == 8
    # a point started on an edge of the cube is pulled back onto that edge line
    V0 = np.array([[1.0, 1.0, 0.3], [0.2, -0.1, 1.0]])  # on an edge / inside the top face
    ref = proj.reference_for(None, V0)
    P = V0 + np.array([[0.05, -0.2, 0.1], [0.1, 0.1, 0.3]])
    foot, normal = ref(P)
    np.testing.assert_allclose(foot[0], [1.0, 1.0, 0.4], atol=1e-9)  # along the edge x = y = 1
    np.testing.assert_allclose(foot[1], [0.3, 0.0, 1.0], atol=1e-9)  # onto the face z = 1
    np.testing.assert_allclose(normal[1], [0, 0, 1], atol=1e-9)
    # smooth (tangent) edges are not features: a filleted box has none
    rounded = bd.fillet(bd.Box(4, 4, 4).edges(), 0.5)
    assert len(BrepProjector(rounded).curves) == 0


def test_mesh_projector_finds_long_thin_triangles():
    trimesh = pytest.importorskip("trimesh")
    from checker_cad.mesh.closest import closest_point_on_triangles as _closest_on_triangles

    tm = trimesh.creation.cylinder(radius=1.0, height=20.0, sections=32)  # sides: slivers 20 x 0.2
    proj = MeshProjector(tm.vertices, tm.faces)
    rng = np.random.default_rng(7)
    # points near the surface (as control-mesh vertices are), up to 0.3 off it
    S, _ = trimesh.sample.sample_surface(tm, 300, seed=7)
    P = S + rng.normal(scale=0.15, size=S.shape)
    # brute force over every triangle
    T = np.asarray(tm.faces)
    A, B, C = (np.asarray(tm.vertices)[T[:, k]] for k in range(3))
    n, t = len(P), len(T)
    Q = _closest_on_triangles(np.repeat(P, t, axis=0), np.tile(A, (n, 1)), np.tile(B, (n, 1)), np.tile(C, (n, 1)))
    brute = np.linalg.norm(Q.reshape(n, t, 3) - P[:, None, :], axis=2).min(axis=1)
    np.testing.assert_allclose(proj.distance(P), brute, atol=1e-12)
    # far from the surface the answer is still a true point of the mesh (never too close)
    far = np.column_stack([rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.5, 0.5, 50), rng.uniform(-8, 8, 50)])
    Qf = _closest_on_triangles(np.repeat(far, t, axis=0), np.tile(A, (50, 1)), np.tile(B, (50, 1)), np.tile(C, (50, 1)))
    brute_f = np.linalg.norm(Qf.reshape(50, t, 3) - far[:, None, :], axis=2).min(axis=1)
    assert np.all(proj.distance(far) >= brute_f - 1e-12)


def test_projectors_satisfy_the_protocols():
    from checker_cad.projection import BrepSurfaceProjector, SurfaceProjector
    from checker_cad.solve.projector import TriangleMeshProjector

    brep = BrepProjector(bd.Box(4, 4, 4))
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    mesh = MeshProjector(V, np.array([[0, 1, 2], [0, 2, 3]]))
    assert isinstance(brep, BrepSurfaceProjector) and isinstance(brep, SurfaceProjector)
    assert isinstance(mesh, SurfaceProjector) and not isinstance(mesh, BrepSurfaceProjector)
    # the optimizer's plain callables are not surface projectors
    assert not isinstance(TriangleMeshProjector(V, np.array([[0, 1, 2, 3]])), SurfaceProjector)
    ref = mesh.reference_for(None, V)
    assert not isinstance(ref, SurfaceProjector)
    assert ref.on_curve.all()  # every vertex of the square is on its boundary polyline
    foot, normal = ref(V + [0.0, 0.0, 0.5])
    np.testing.assert_allclose(foot, V, atol=1e-12)
    # rows on a curve: point-to-plane along the offset from the curve acts as point-to-curve
    np.testing.assert_allclose(normal, np.tile([0.0, 0.0, 1.0], (4, 1)), atol=1e-12)


def test_face_bank_feet_on_a_50_face_shell_match_occ():
    """The all-faces-at-once Newton (FaceBank) against OCP's own point-on-surface projection
    of the one B-spline surface the 50 faces were cut from."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from tests.pipeline import _issue15_shapes as shapes

    shell = shapes.split_bspline_shell()
    proj = BrepProjector(shell)
    assert len(proj.faces) == 50
    surf = BRep_Tool.Surface_s(proj.faces[0].face)  # every face lies on the same surface
    rng = np.random.default_rng(5)
    fids = rng.integers(0, 50, 300)
    u = np.empty(300)
    v = np.empty(300)
    for k, f in enumerate(fids):  # points above the faces' interiors
        u0, u1, v0, v1 = proj.faces[f].bounds
        u[k] = rng.uniform(u0 + 0.1 * (u1 - u0), u1 - 0.1 * (u1 - u0))
        v[k] = rng.uniform(v0 + 0.1 * (v1 - v0), v1 - 0.1 * (v1 - v0))
    S = np.empty((300, 3))
    N = np.empty((300, 3))
    for f in np.unique(fids):
        sel = fids == f
        S[sel], N[sel] = proj.faces[f].evaluate_exact(u[sel], v[sel])
    P = S + N * rng.uniform(-30, 30, size=(300, 1))
    ref = np.array([GeomAPI_ProjectPointOnSurf(gp_Pnt(*p), surf).LowerDistance() for p in P])
    for exact in (True, False):
        pr = proj.project(P, exact=exact)
        np.testing.assert_allclose(pr.distance, ref, atol=1e-6 * 1000)
    # the model's points and derivatives on many faces at once = each face's exact ones
    X, Su, Sv = proj._bank.eval(fids, u, v)
    np.testing.assert_allclose(X, S, atol=1e-6 * 1000)
    for f in np.unique(fids)[:5]:
        sel = fids == f
        _, du, dv = proj.faces[f].exact_d1(u[sel], v[sel])
        np.testing.assert_allclose(Su[sel], du, rtol=1e-4, atol=1e-4 * np.abs(du).max())
        np.testing.assert_allclose(Sv[sel], dv, rtol=1e-4, atol=1e-4 * np.abs(dv).max())


def test_planes_and_cylinders_are_evaluated_like_occ():
    """The vectorised plane / cylinder formulas (surface_model.analytic_d1) against OCP's
    own D1, on moved solids (the faces carry locations)."""
    from OCP.gp import gp_Pnt, gp_Vec

    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.inputs import shape_faces
    from checker_cad.adapters.surface_model import FaceModel, analytic_d1

    shape = bd.Compound(children=[
        bd.Box(80, 60, 40).moved(bd.Location((120, -30, 7), (1, 2, 3), 35)),
        bd.Cylinder(25, 80).moved(bd.Location((-300, 40, 0), (0, 1, 1), 60)),
    ])
    rng = np.random.default_rng(3)
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    n_analytic = 0
    for face in shape_faces(shape):
        fm, ev = FaceModel(face, 9), SurfaceEvaluator(face)
        u0, u1, v0, v1 = fm.bounds
        u, v = rng.uniform(u0, u1, 40), rng.uniform(v0, v1, 40)
        n_analytic += analytic_d1(fm.adaptor, u, v) is not None
        for got, d1 in ((fm.exact_d1(u, v), fm.adaptor.D1), (ev.d1(u, v), ev.surface.D1)):
            ref = np.empty((40, 9))
            for k in range(40):
                d1(float(u[k]), float(v[k]), p, du, dv)
                ref[k] = (*p.Coord(), *du.Coord(), *dv.Coord())
            np.testing.assert_allclose(np.hstack(got), ref, atol=1e-9 * 300)
    assert n_analytic == 9  # 6 box planes, the cylinder's side and its 2 caps

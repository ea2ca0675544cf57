"""The demo facade B-spline surface and SurfaceEvaluator (checker_cad.adapters.build123d_surface)."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.adapters import SurfaceEvaluator, as_topods_face, facade_surface  # noqa: E402
from checker_cad.errors import CadInputError  # noqa: E402


@pytest.fixture(scope="module")
def facade():
    return facade_surface(8000.0, 4000.0, 800.0)


def test_facade_is_a_valid_doubly_curved_bspline_face(facade):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_BSplineSurface
    from OCP.GeomLProp import GeomLProp_SLProps

    assert isinstance(facade, bd.Face) and facade.is_valid
    assert BRepAdaptor_Surface(facade.wrapped).GetType() == GeomAbs_BSplineSurface
    bb = facade.bounding_box()
    assert 7900.0 < bb.size.X < 8500.0 and abs(bb.size.Z - 4000.0) < 1.0
    assert 500.0 < bb.size.Y < 1500.0
    ev = SurfaceEvaluator(facade)
    u0, u1, v0, v1 = ev.bounds
    # both principal curvatures are non-zero over the interior: Gaussian curvature != 0
    gauss = []
    for s in (0.3, 0.5, 0.7):
        for t in (0.3, 0.5, 0.7):
            props = GeomLProp_SLProps(ev.surface, u0 + s * (u1 - u0), v0 + t * (v1 - v0), 2, 1e-9)
            assert props.IsCurvatureDefined()
            k1, k2 = props.MaxCurvature(), props.MinCurvature()
            assert min(abs(k1), abs(k2)) > 1e-6  # radii below 1 km
            gauss.append(props.GaussianCurvature())
    assert np.all(np.abs(gauss) > 1e-12)


def test_evaluator_points_normals_and_projection_round_trip(facade):
    ev = SurfaceEvaluator(facade)
    u0, u1, v0, v1 = ev.bounds
    rng = np.random.default_rng(3)
    u = rng.uniform(u0, u1, 200)
    v = rng.uniform(v0, v1, 200)
    P, Su, Sv = ev.d1(u, v)
    n = ev.normals(u, v)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, Su), 0.0, atol=1e-9 * np.abs(Su).max())
    # the facade's normal faces -Y (out of the bulge)
    assert np.all(n[:, 1] < 0)
    # points lifted off the surface along the normal project back onto their parameters
    d = rng.uniform(-50.0, 50.0, 200)
    uv, dist = ev.project(P + d[:, None] * n)
    np.testing.assert_allclose(dist, np.abs(d), atol=1e-6)
    np.testing.assert_allclose(ev.points(uv[:, 0], uv[:, 1]), P, atol=1e-6)


def test_bad_inputs_name_the_problem():
    with pytest.raises(CadInputError, match="width, height"):
        facade_surface(-1.0, 100.0, 10.0)
    with pytest.raises(CadInputError, match="nu, nv >= 4"):
        facade_surface(100.0, 100.0, 10.0, nu=3)
    with pytest.raises(CadInputError, match="expected a build123d"):
        as_topods_face("not a face")
    with pytest.raises(CadInputError, match="6 faces"):
        as_topods_face(bd.Box(1, 2, 3))
    # cadquery faces and raw OCP faces are accepted too
    cq = pytest.importorskip("cadquery")
    wp_face = cq.Workplane("XY").rect(10, 20).extrude(1).faces(">Z").val()
    assert as_topods_face(wp_face).IsSame(wp_face.wrapped)
    assert as_topods_face(wp_face.wrapped).IsSame(wp_face.wrapped)

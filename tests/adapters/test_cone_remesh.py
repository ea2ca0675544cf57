"""The cone route of the principal remesher (issue 14): on faces with umbilics a principal cross
field with cones, integrated seamlessly; checked with code of its own (OCP curvatures, distances,
valences counted here)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.adapters.test_umbilic_split import curvature_gap, loft3
from tests.cli._checks import occ_distance
from tests.cli.test_panelize_principal import boundary_edge_distance, face_area, polygon_area

bd = pytest.importorskip("build123d")


def small_facade():
    """A 4 m x 2 m freeform facade (mm) with two star umbilics (index -1/2 each)."""
    from checker_cad.adapters.build123d_surface import facade_surface

    return facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)


def principal_angles(face, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per quad, the angle (degrees, in [0, 45]) between its diagonals and the principal
    directions at the surface point nearest its centre (OCP, evaluated here)."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.GeomLProp import GeomLProp_SLProps
    from OCP.gp import gp_Dir, gp_Pnt

    surf = BRep_Tool.Surface_s(face.wrapped)
    props = GeomLProp_SLProps(surf, 2, 1e-9)
    out = []
    for f in F:
        Q = V[f]
        u, v = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, Q.mean(axis=0))), surf).LowerDistanceParameters()
        props.SetParameters(u, v)
        dmax, dmin = gp_Dir(), gp_Dir()
        props.CurvatureDirections(dmax, dmin)
        e1 = np.array([dmax.X(), dmax.Y(), dmax.Z()])
        e2 = np.array([dmin.X(), dmin.Y(), dmin.Z()])
        worst = 0.0
        for d in (Q[2] - Q[0], Q[3] - Q[1]):
            a = np.degrees(np.arctan2(abs(d @ e2), abs(d @ e1)))  # in [0, 90]
            worst = max(worst, min(a, 90.0 - a))
        out.append(worst)
    return np.array(out)


def valences(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Valence and boundary flag of every vertex of a quad mesh."""
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, cnt = np.unique(e, axis=0, return_counts=True)
    bnd = np.zeros(n, dtype=bool)
    bnd[uniq[cnt == 1].ravel()] = True
    return np.bincount(uniq.ravel(), minlength=n), bnd


def rings_from_boundary(F: np.ndarray, bnd: np.ndarray) -> np.ndarray:
    """Edge hops of every vertex from the mesh boundary (0 on it)."""
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    e = np.unique(e, axis=0)
    hops = np.where(bnd, 0, len(bnd))
    for r in range(1, len(bnd)):
        prev = hops == r - 1
        if not prev.any():
            break
        hit = np.zeros(len(bnd), dtype=bool)
        hit[e[prev[e[:, 0]], 1]] = True
        hit[e[prev[e[:, 1]], 0]] = True
        hops[hit & (hops > r)] = r
    return hops


def test_the_boundary_layer_has_no_slivers_ears_or_notches():
    """Issue 14 part 1, on two freeform facades with two umbilics each (mm): every control quad
    of the cone route has a diagonal ratio (the black aspect) <= 3, none has three boundary
    edges (an ear) or a thin half cell (a boundary corner of about 180 degrees in one cell
    only, the fourth corner near the run: its white face is a collinear sliver), the quads cover the face (BRepGProp area) and every
    boundary vertex is on the boundary edges (OCP)."""
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import remesh

    for face, L in ((small_facade(), 200.0), (facade_surface(6000.0, 3000.0, 700.0), 400.0)):
        c = remesh(face, edge_length=L, method="principal")
        assert c.info["route"] == "cones"
        V, F = c.mesh.V, c.mesh.F
        Q = V[F]
        d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
        assert (np.maximum(d1, d2) / np.minimum(d1, d2)).max() <= 3.0
        e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
        _, inv, cnt = np.unique(e, axis=0, return_inverse=True, return_counts=True)
        boundary_edges = (cnt[inv] == 1).reshape(-1, 4)
        assert boundary_edges.sum(axis=1).max() <= 2  # no ears
        _, bnd = valences(F, len(V))
        one_cell = np.bincount(F.ravel(), minlength=len(V)) == 1
        for k, j in zip(*np.nonzero(one_cell[F] & bnd[F])):
            a, b = Q[k, j - 1] - Q[k, j], Q[k, (j + 1) % 4] - Q[k, j]
            if np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))) > 150.0:
                base = Q[k, (j + 1) % 4] - Q[k, j - 1]
                height = np.linalg.norm(np.cross(base, Q[k, (j + 2) % 4] - Q[k, j - 1])) / (base @ base)
                assert height >= 0.3
        assert 0.99 <= polygon_area(V, F) / face_area(face) <= 1.01
        bb = face.bounding_box()
        diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
        assert boundary_edge_distance(face, V[bnd]).max() <= 1e-6 * diag


@pytest.mark.parametrize("make, n_umbilics", [(small_facade, 2), (loft3, 1)], ids=["facade", "loft"])
def test_cones_at_the_umbilics_and_principal_diagonals_elsewhere(make, n_umbilics):
    from checker_cad.pipeline import remesh

    face, L = make(), 200.0
    c = remesh(face, edge_length=L, method="principal")
    assert c.method == "principal" and c.info["route"] == "cones"
    U = np.asarray(c.info["umbilics"], dtype=float)
    assert U.shape == (n_umbilics, 3) and curvature_gap(face, U).max() < 1e-4  # true umbilics
    # each -1/2 umbilic shows as two -1/4 singularities of the cross field
    cones = c.info["seams"]["cones"]
    assert sorted(cones["index"]) == [-0.25] * (2 * n_umbilics) and cones["folds"] == 0
    V, F = c.mesh.V, c.mesh.F
    val, bnd = valences(F, len(V))
    assert not (val[~bnd] > 5).any() and not (val[~bnd] < 3).any()
    # two valence-5 vertices within 1.5 edge lengths of every umbilic
    v5 = V[(val == 5) & ~bnd]
    near = np.linalg.norm(v5[:, None] - U[None], axis=2) < 1.5 * L
    assert (near.sum(axis=0) >= 2).all()
    # every vertex on the face, boundary vertices on its boundary curves
    bb = face.bounding_box()
    diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
    assert occ_distance(face.wrapped, V).max() <= 1e-6 * diag
    assert boundary_edge_distance(face, V[bnd]).max() <= 1e-5 * diag
    # away from the umbilics and the boundary layer (the boundary and the LAYER_RINGS rings
    # inside it, evened out around poor cells for their shape, not their directions) the
    # diagonals follow the principal directions (measured at this coarse edge, before and after
    # the layer's relaxation alike: median / p90 0.53 / 0.75 deg on the facade, 1.58 / 3.04 on
    # the loft)
    from checker_cad.mesh.boundary_layer import LAYER_RINGS

    layer = rings_from_boundary(F, bnd) <= LAYER_RINGS
    far = ~layer[F].any(axis=1) & (np.linalg.norm(V[F].mean(axis=1)[:, None] - U[None], axis=2).min(axis=1) > 3 * L)
    ang = principal_angles(face, V, F[far])
    med, p90 = (1.0, 3.0) if make is small_facade else (2.0, 3.5)
    assert far.sum() >= 10 and np.median(ang) < med and np.percentile(ang, 90) < p90
    cov = polygon_area(V, F) / face_area(face)
    assert 0.85 <= cov <= 1.01


def gaussian_bump(k: float = 1.0):
    """A Gaussian bump z = A exp(-r^2 / s^2) on a 3 m x 1.8 m rectangle (mm, times ``k``): an
    umbilic at its top, so the cone route."""
    w, h, a, s = 3000.0 * k, 1800.0 * k, 300.0 * k, 600.0 * k
    X, Y = np.meshgrid(np.linspace(0, w, 13), np.linspace(0, h, 13), indexing="ij")
    Z = a * np.exp(-((X - w / 2) ** 2 + (Y - h / 2) ** 2) / s**2)
    return bd.Face.make_surface_from_array_of_points(
        [[(float(X[i, j]), float(Y[i, j]), float(Z[i, j])) for j in range(13)] for i in range(13)])


def test_a_cone_route_face_is_covered_up_to_its_corners():
    """The cone route's boundary layer covers >= 99 % of the face (BRepGProp area) with the
    face's four corners (its B-rep vertices) as control vertices: the re-cut layer had cut them
    off the Gaussian bump (89.6 %, the mesh check then sent it to the UV grid)."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from checker_cad.pipeline import remesh

    face = gaussian_bump()
    c = remesh(face, edge_length=200.0, method="principal")
    assert c.method == "principal" and c.info["route"] == "cones"
    V, F = c.mesh.V, c.mesh.F
    assert 0.99 <= polygon_area(V, F) / face_area(face) <= 1.01
    corners, ex = [], TopExp_Explorer(face.wrapped, TopAbs_VERTEX)
    while ex.More():
        p = BRep_Tool.Pnt_s(TopoDS.Vertex_s(ex.Current()))
        corners.append((p.X(), p.Y(), p.Z()))
        ex.Next()
    corners = np.unique(np.round(np.array(corners), 6), axis=0)
    assert len(corners) == 4
    bb = face.bounding_box()
    diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
    _, bnd = valences(F, len(V))
    gap = np.linalg.norm(corners[:, None] - V[bnd][None], axis=2).min(axis=1)
    assert gap.max() <= 1e-6 * diag


def sine_bump(w: float = 3000.0, h: float = 2500.0, a: float = 350.0, n: int = 9):
    """A B-spline through an off-centre sine bump on a tilted sheet (mm): umbilics near its top."""
    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = a * np.sin(np.pi * s) ** 2 * np.sin(np.pi * (0.8 * t + 0.1)) ** 2 * (1 + 0.3 * s) + 120 * s * t
    return bd.Face.make_surface_from_array_of_points(
        [[(float(w * s[i, j]), float(h * t[i, j]), float(z[i, j])) for j in range(n)] for i in range(n)])


@pytest.mark.parametrize("make", [gaussian_bump, sine_bump, loft3], ids=["gauss", "sine", "loft"])
def test_cone_route_quads_at_the_asked_edge_length(make):
    """Issue 15's density rule on the cone route: the quad count within 25 % of the BRepGProp
    area / L^2 (the route gave 0.33-0.77 x: its seamless chart had shrunk), the cells covering
    99-101 % of the face. Measured at edge 200: 1.01 (Gaussian bump), 0.97 (sine bump), 1.06
    (loft)."""
    from checker_cad.pipeline import remesh

    face, L = make(), 200.0
    c = remesh(face, edge_length=L, method="principal")
    assert c.method == "principal" and c.info["route"] == "cones"
    V, F = c.mesh.V, c.mesh.F
    area = face_area(face)
    assert 0.75 <= len(F) / (area / L**2) <= 1.25
    assert 0.99 <= polygon_area(V, F) / area <= 1.01


def test_cone_route_on_a_bump_in_mm_and_in_m():
    """The Gaussian bump scaled exactly to m (OCCT's scaling; edge 0.2 m) gives the cone route's
    quads, irregular vertices and cones of the mm face. (A bump rebuilt in m by
    ``make_surface_from_array_of_points`` with its default absolute tolerance 1e-2 is another
    surface: 7 x 5 poles instead of 12 x 11, up to 5.5 mm off the mm face scaled.)"""
    from checker_cad.pipeline import remesh
    from tests.pipeline.test_remesh_units import _same_up_to_scale, _scaled

    face = gaussian_bump()
    mm = remesh(face, edge_length=200.0, method="principal")
    m = remesh(_scaled(face, 1e-3), edge_length=0.2, method="principal")
    assert mm.info["route"] == "cones"
    _same_up_to_scale(mm, m, 1e-3)
    assert len(mm.info["irregular_vertices"]) == len(m.info["irregular_vertices"])
    assert mm.info["seams"]["cones"]["index"] == m.info["seams"]["cones"]["index"]

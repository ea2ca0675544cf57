"""The direct principal route's boundary strip on umbilic-free B-rep faces (issue 14): faces
built here (an elongated bump, a saddle; in mm and in m), checked with OCP and code of our own:
no interior vertex of valence other than 4, boundary vertices on the boundary edges, the face's
corners kept, coverage, diagonal ratios next to the boundary and alignment with the principal
directions."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")
bd = pytest.importorskip("build123d")

from checker_cad.adapters.principal import diagonal_alignment  # noqa: E402
from checker_cad.adapters.principal_remesh import principal_quad_mesh  # noqa: E402
from checker_cad.adapters.projector import BrepProjector  # noqa: E402


def grid_face(fz, w: float, h: float, unit: float = 1.0, n: int = 9):
    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = fz(s, t)
    return bd.Face.make_surface_from_array_of_points(
        [[(unit * w * s[i, j], unit * h * t[i, j], unit * z[i, j]) for j in range(n)] for i in range(n)])


def bump(s, t):
    """An elongated elliptic bump (its umbilics lie far outside the face)."""
    return 250.0 * (1.0 - 0.6 * (2 * s - 1) ** 2 - (2 * t - 1) ** 2)


def saddle(s, t):
    return 600.0 * ((s - 0.45) ** 2 - 0.8 * (t - 0.55) ** 2) + 60.0 * s * t


def face_area(face) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face.wrapped, props)
    return props.Mass()


def edge_distance(face, P: np.ndarray) -> np.ndarray:
    """OCP distance of points to the face's boundary edges."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    wire = face.outer_wire().wrapped
    return np.array([BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(),
                                                wire).Value() for p in P])


CASES = [("bump mm", lambda: grid_face(bump, 3000.0, 1800.0), 150.0),
         ("bump m", lambda: grid_face(bump, 3000.0, 1800.0, unit=1e-3), 0.15),
         ("saddle mm", lambda: grid_face(saddle, 4000.0, 3000.0), 200.0)]


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def remeshed(request):
    _, make, h = request.param
    face = make()
    mesh, info = principal_quad_mesh(face, edge_length=h)  # raises UmbilicError on umbilics
    return face, np.asarray(mesh.V), np.asarray(mesh.F), info


def test_every_interior_vertex_is_regular(remeshed):
    _, V, F, info = remeshed
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    assert cnt.max() <= 2
    onb = np.zeros(len(V), dtype=bool)
    onb[edges[cnt == 1].ravel()] = True
    valence = np.bincount(edges.ravel(), minlength=len(V))
    assert np.all(valence[~onb] == 4)
    assert len(info.irregular_vertices) == 0
    assert set(valence[onb].tolist()) <= {2, 3, 4}


def test_boundary_on_the_edges_corners_kept_and_face_covered(remeshed):
    face, V, F, _ = remeshed
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    bverts = np.unique(edges[cnt == 1])
    assert edge_distance(face, V[bverts]).max() < 1e-6 * diag
    corners = np.array([tuple(v) for v in face.vertices()], dtype=float)
    assert np.linalg.norm(V[:, None] - corners[None], axis=2).min(axis=0).max() < 1e-6 * diag
    Q = V[F]
    c = Q.mean(axis=1, keepdims=True)
    area = 0.5 * np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=1) - c), axis=2).sum()
    assert 0.99 <= area / face_area(face) <= 1.01


def test_strip_shape_and_alignment(remeshed):
    face, V, F, _ = remeshed
    Q = V[F]
    d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    ratio = np.maximum(d1, d2) / np.minimum(d1, d2)
    assert ratio.max() < 3.0  # half cells along a side: about 2
    al = diagonal_alignment(V, F, BrepProjector(face.wrapped)).angle_deg
    assert np.nanmedian(al) < 0.5
    assert np.nanpercentile(al, 90) < 2.0
    assert np.nanmax(al) < 20.0


def test_the_unit_does_not_change_the_mesh():
    h = 150.0
    a, _ = principal_quad_mesh(grid_face(bump, 3000.0, 1800.0), edge_length=h)
    b, _ = principal_quad_mesh(grid_face(bump, 3000.0, 1800.0, unit=1e-3), edge_length=h * 1e-3)
    assert a.n_faces == b.n_faces
    # the same vertices up to solver tolerances (0.3 % of an edge measured)
    np.testing.assert_allclose(np.asarray(b.V) * 1e3, np.asarray(a.V), atol=1e-2 * h)


def test_the_re_cut_layer_stays_available():
    """``layer="re-cut"`` gives the old boundary layer (valence-3/5 vertices next to the
    boundary, counted here); an unknown name is refused."""
    face = grid_face(bump, 3000.0, 1800.0)
    mesh, info = principal_quad_mesh(face, edge_length=150.0, layer="re-cut")
    F = np.asarray(mesh.F)
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    onb = np.zeros(mesh.n_vertices, dtype=bool)
    onb[edges[cnt == 1].ravel()] = True
    irregular = int(((np.bincount(edges.ravel(), minlength=mesh.n_vertices) != 4) & ~onb).sum())
    assert irregular > 0 and len(info.irregular_vertices) == irregular
    with pytest.raises(ValueError, match="whole-cell"):
        principal_quad_mesh(face, edge_length=150.0, layer="zigzag")


def test_an_open_whole_cell_boundary_falls_back_to_the_re_cut_layer(monkeypatch, caplog):
    """A face whose whole-cell cells do not close into boundary loops (an ``OpenLoopError``
    from the layer) is meshed with the re-cut layer, with a warning: the same mesh as asking
    for ``layer="re-cut"``, not an error."""
    import logging

    from checker_cad.adapters import principal_remesh as pr
    from checker_cad.errors import OpenLoopError
    from checker_cad.mesh.regular_layer import _loops

    with pytest.raises(OpenLoopError) as err:  # the layer's own check, on an open chain
        _loops(np.array([[0, 1], [1, 2]], dtype=np.int64))
    assert err.value.vertices == (0, 1, 2)

    def open_layer(*args, **kwargs):
        raise OpenLoopError("open chain", vertices=(3, 4))

    face = grid_face(bump, 3000.0, 1800.0)
    ref, _ = principal_quad_mesh(face, edge_length=150.0, layer="re-cut")
    orig = pr._layer
    monkeypatch.setattr(pr, "_layer", lambda name: open_layer if name == "whole-cell"
                        else orig(name))
    with caplog.at_level(logging.WARNING):
        mesh, _ = principal_quad_mesh(face, edge_length=150.0)
    assert "re-cut" in caplog.text
    np.testing.assert_array_equal(np.asarray(mesh.F), np.asarray(ref.F))
    np.testing.assert_allclose(np.asarray(mesh.V), np.asarray(ref.V))


def wave(s, t):
    """A 3 x 2 m wave whose curvature lines cross its sides obliquely near the corners (the
    ``s t`` twist): the whole-cell layer's cells are cut by the sides at shallow angles."""
    return 200.0 * np.sin(np.pi * (0.9 * s + 0.05)) * (1 + 0.4 * t) + 150.0 * s * t


def diagonal_wave(s, t):
    """A wave whose crests run diagonally across the rectangle: its principal lines cross every
    side at 30-60 degrees."""
    return 250.0 * np.sin(np.pi * (0.45 * s + 0.3 * t + 0.1)) + 80.0 * (s - t) ** 2


@pytest.mark.parametrize("fz", [wave, diagonal_wave], ids=["wave", "diagonal wave"])
def test_oblique_sides_leave_no_sliver_cells(fz):
    """Where the sides cross the principal directions obliquely the whole-cell layer keeps its
    cells' diagonals within the black aspect limit (4; measured 3.32 and 2.09 at edge 150),
    covers the face (BRepGProp area), keeps the boundary vertices on the edges (OCP distance)
    and every interior vertex regular."""
    face = grid_face(fz, 3000.0, 2000.0)
    mesh, info = principal_quad_mesh(face, edge_length=150.0)
    V, F = np.asarray(mesh.V), np.asarray(mesh.F)
    Q = V[F]
    d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    assert (np.maximum(d1, d2) / np.minimum(d1, d2)).max() <= 4.0
    n = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])
    assert np.all(n[:, 2] * np.sign(n[:, 2].sum()) > 0)  # no cell flipped (the face is a height field)
    c = Q.mean(axis=1, keepdims=True)
    area = 0.5 * np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=1) - c), axis=2).sum()
    assert 0.99 <= area / face_area(face) <= 1.01
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    onb = np.zeros(len(V), dtype=bool)
    onb[edges[cnt == 1].ravel()] = True
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    assert edge_distance(face, V[onb]).max() < 1e-6 * diag
    assert np.all(np.bincount(edges.ravel(), minlength=len(V))[~onb] == 4)
    assert len(info.irregular_vertices) == 0

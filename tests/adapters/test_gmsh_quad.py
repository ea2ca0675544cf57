"""All-quad gmsh meshing in a subprocess (checker_cad.adapters.gmsh_quad)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.adapters.gmsh_quad import gmsh_quad_mesh, merge_close_vertices, orient_quads
from checker_cad.errors import FaceTooSmallError, MeshingError, OpenSurfaceError

bd = pytest.importorskip("build123d")
pytest.importorskip("gmsh")


def _signed_volume(V, F):
    p0, p1, p2, p3 = (V[F[:, k]] for k in range(4))
    return float(
        (np.einsum("ij,ij->i", p0, np.cross(p1, p2)) + np.einsum("ij,ij->i", p0, np.cross(p2, p3))).sum() / 6
    )


def _check_closed_quad_mesh(mesh):
    assert mesh.F.shape[1] == 4
    assert not np.any(mesh.boundary_edge_mask)  # closed: every edge has two quads
    # Euler characteristic from scratch: V - E + F
    return mesh.n_vertices - len(mesh.edges) + mesh.n_faces


def test_sphere_closed_all_quad():
    r = 1.0
    mesh, info = gmsh_quad_mesh(bd.Sphere(r), edge_length=0.35)
    assert _check_closed_quad_mesh(mesh) == 2  # genus 0
    assert info.closed and info.algorithm in {"11", "6", "8", "6+subdivide"}
    np.testing.assert_allclose(np.linalg.norm(mesh.V, axis=1), r, atol=1e-9)
    vol = _signed_volume(mesh.V, mesh.F)
    assert 0.85 * 4 / 3 * np.pi < vol < 4 / 3 * np.pi  # outward and inscribed
    assert info.tried[-1] == (info.algorithm, "ok")


def test_torus_closed_all_quad():
    mesh, info = gmsh_quad_mesh(bd.Torus(2.0, 0.6), edge_length=0.4)
    assert _check_closed_quad_mesh(mesh) == 0  # genus 1
    rho = np.hypot(mesh.V[:, 0], mesh.V[:, 1])
    np.testing.assert_allclose(np.hypot(rho - 2.0, mesh.V[:, 2]), 0.6, atol=1e-9)
    assert _signed_volume(mesh.V, mesh.F) > 0.8 * 2 * np.pi**2 * 2.0 * 0.36


def test_box_transfinite_is_structured():
    mesh, info = gmsh_quad_mesh(bd.Box(2, 2, 2), edge_length=0.5)
    assert info.algorithm == "transfinite"
    assert _check_closed_quad_mesh(mesh) == 2
    # exact grids: every vertex has valence 4 except the 8 cube corners (valence 3)
    val = np.bincount(mesh.edges.ravel(), minlength=mesh.n_vertices)
    assert np.sum(val == 3) == 8 and np.all((val == 3) | (val == 4))


def test_trimmed_face_with_hole_is_open():
    face = bd.Face.make_rect(4, 4) - bd.Face.make_rect(1, 1)
    mesh, info = gmsh_quad_mesh(face, edge_length=0.4)
    assert not info.closed
    assert len(mesh.boundary_loops) == 2
    np.testing.assert_allclose(mesh.V[:, 2], 0.0, atol=1e-12)
    # the quads cover the trimmed area exactly (planar quads)
    P = mesh.V[mesh.F]
    area = 0.5 * np.linalg.norm(np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1]), axis=1).sum()
    assert area == pytest.approx(15.0, rel=1e-9)


def test_crash_falls_back_and_total_failure_names_algorithms():
    # algorithm 8 with recombination segfaults on a sphere with gmsh 4.15: the worker dies,
    # we do not, and the next attempt is used
    mesh, info = gmsh_quad_mesh(bd.Sphere(1.0), edge_length=0.4, attempts=("8", "6"))
    names = [n for n, _ in info.tried]
    assert names[-1] == "6" and info.algorithm == "6"
    assert _check_closed_quad_mesh(mesh) == 2
    with pytest.raises(MeshingError) as err:
        gmsh_quad_mesh(bd.Sphere(1.0), edge_length=0.4, attempts=("8",))
    assert err.value.tried == ("8",)
    assert "8" in str(err.value) and "tried" in str(err.value)


def test_bad_requests():
    with pytest.raises(FaceTooSmallError) as err:
        gmsh_quad_mesh(bd.Box(1, 1, 1), edge_length=5.0)
    assert err.value.edge_length == 5.0
    with pytest.raises(OpenSurfaceError):
        gmsh_quad_mesh(bd.Face.make_rect(1, 1), edge_length=0.2, closed=True)


def test_n_faces_controls_density():
    mesh, info = gmsh_quad_mesh(bd.Box(1, 1, 1), n_faces=600)
    assert info.edge_length == pytest.approx(np.sqrt(6 / 600))
    assert 300 <= mesh.n_faces <= 1200


def test_merge_and_orient_helpers():
    # two quads sharing an edge, with duplicated vertices and one face flipped
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 2, 3], [7, 6, 5, 4]])
    V2, F2 = merge_close_vertices(V, F, 1e-9)
    assert len(V2) == 6
    F3, ok = orient_quads(V2, F2)
    assert ok
    n = [np.cross(V2[f[1]] - V2[f[0]], V2[f[2]] - V2[f[0]])[2] for f in F3]
    assert np.sign(n[0]) == np.sign(n[1])


def test_valence2_vertices_are_merged_away():
    from checker_cad.adapters.gmsh_quad import remove_valence2

    # a closed cube of quads whose top face is split into two quads around vertex 6, which
    # then has only two quads (and would give a two-sided white face)
    quads = np.array([[6, 0, 1, 2], [6, 2, 3, 0]])
    sides = [[0, 3, 7, 8], [3, 2, 9, 7], [2, 1, 10, 9], [1, 0, 8, 10], [8, 7, 9, 10]]
    F2, k = remove_valence2(np.vstack([quads, sides]), 11)
    assert k == 1 and len(F2) == 6
    assert not np.any(F2 == 6)
    assert any(sorted(f) == [0, 1, 2, 3] for f in F2.tolist())
    # every edge of the result has exactly two quads, traversed in opposite directions
    e = np.stack([F2, np.roll(F2, -1, axis=1)], -1).reshape(-1, 2)
    _, c = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    assert np.all(c == 2)
    assert len(np.unique(e, axis=0)) == len(e)


@pytest.mark.parametrize("attempt", ["6+subdivide", "11"])
def test_every_fallback_lands_near_area_over_edge_squared(attempt):
    """Issue 15: a closed B-spline torus got 7x the quads through the subdivision fallback;
    an off-density attempt is now made again at a corrected size."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    torus = bd.Solid(BRepBuilderAPI_NurbsConvert(bd.Torus(300, 100).wrapped, True).Shape())
    h = 60.0
    mesh, info = gmsh_quad_mesh(torus, edge_length=h, attempts=(attempt,))
    want = torus.area / h**2
    assert 0.75 * want <= mesh.n_faces <= 1.25 * want, (mesh.n_faces, want, info.tried)
    assert info.algorithm == attempt and info.tried[-1] == (attempt, "ok")
    assert _check_closed_quad_mesh(mesh) == 0


def test_attempt_timeout_grows_with_the_mesh_and_is_capped():
    from checker_cad.adapters.gmsh_quad import attempt_timeout

    assert attempt_timeout(100, 120.0) < attempt_timeout(2000, 120.0) < 120.0
    assert attempt_timeout(1e7, 120.0) == 120.0


def test_transfinite_cells_near_square_on_a_ruled_patch():
    """Issue 15: a 100 x 100 ruled patch at 25 is a 4 x 4 grid in one run (the size factor
    1.2 made it 3 x 3, corrected to 5 x 4: cells 20 x 25 whose diagonals at |cos| 0.22 the
    optimiser turned into slivers); the cells' diagonals near equal."""
    from tests.pipeline import _issue15_shapes as shapes

    face = shapes.patch_shell(1, 1)
    mesh, info = gmsh_quad_mesh(face, edge_length=25.0, attempts=("transfinite",))
    assert tuple(info.tried) == (("transfinite", "ok"),)
    assert mesh.n_faces == 16
    V, F = np.asarray(mesh.V), np.asarray(mesh.F)
    d1 = np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1)
    d2 = np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)
    assert np.maximum(d1 / d2, d2 / d1).max() < 1.1
    sides = np.linalg.norm(V[F] - V[np.roll(F, -1, axis=1)], axis=2)
    assert 0.8 * 25.0 <= sides.min() and sides.max() <= 1.2 * 25.0

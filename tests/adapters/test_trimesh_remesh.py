"""Quad remeshing of triangle meshes with Instant Meshes (checker_cad.adapters.trimesh_remesh)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.adapters.mesh_projector import MeshProjector
from checker_cad.adapters.trimesh_remesh import remesh_triangles, triangle_area
from checker_cad.errors import FaceTooSmallError, MeshKindError

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("pyinstantmeshes")


def test_closed_sphere_all_quads_on_surface():
    tm = trimesh.creation.icosphere(4, radius=2.0)
    mesh, info = remesh_triangles(tm.vertices, tm.faces, edge_length=0.35)
    assert mesh.F.shape[1] == 4 and not np.any(mesh.boundary_edge_mask)
    assert mesh.n_vertices - len(mesh.edges) + mesh.n_faces == 2
    # vertices near the input surface (a tessellated sphere of radius 2)
    d = MeshProjector(tm.vertices, tm.faces).distance(mesh.V)
    assert d.max() < 0.02 * 2.0
    # target density met within a factor of 1.5 and outward orientation
    assert 0.35 / 1.5 < info.mean_edge_length < 0.35 * 1.5
    c = mesh.V[mesh.F].mean(axis=1)
    assert np.mean(np.einsum("ij,ij->i", mesh.face_normals, c) > 0) > 0.99


def test_open_patch_keeps_input_orientation():
    x, y = np.meshgrid(np.linspace(0, 4, 30), np.linspace(0, 3, 25))
    z = 0.2 * np.sin(x) * np.cos(y)
    V = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(V.shape[0]).reshape(25, 30)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    T = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    mesh, info = remesh_triangles(V, T, n_faces=300)
    assert 150 <= mesh.n_faces <= 600
    assert np.any(mesh.boundary_edge_mask)
    assert np.all(mesh.face_normals[:, 2] > 0)  # the input faces point up
    P = mesh.V[mesh.F]
    area = (0.5 * np.linalg.norm(np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1]), axis=1)).sum()
    assert area == pytest.approx(triangle_area(V, T), rel=0.1)


def test_bad_inputs():
    tm = trimesh.creation.icosphere(2)
    with pytest.raises(FaceTooSmallError):
        remesh_triangles(tm.vertices, tm.faces, edge_length=10.0)
    with pytest.raises(MeshKindError):
        remesh_triangles(tm.vertices, np.zeros((3, 5), dtype=np.int64))

import numpy as np
import pytest

from checker_cad.errors import NotBipartiteError
from checker_cad.mesh import diagonal_meshes
from checker_cad.mesh.primitives import grid, torus


def test_grid_diagonal_meshes_partition_vertices():
    m = grid(4, 4)
    D1, D2 = diagonal_meshes(m)
    assert np.intersect1d(D1.vertices, D2.vertices).size == 0
    assert D1.vertices.size + D2.vertices.size == m.n_vertices
    colors = m.coloring[0]
    # every control quad contributes one diagonal to each diagonal mesh
    assert D1.edges.shape[0] + D2.edges.shape[0] == m.n_faces * 2 - 0
    assert np.all(colors[D1.edges] == 0) and np.all(colors[D2.edges] == 1)
    # faces of D1 are rings around interior colour-1 vertices: all colour 0
    for f, c in zip(D1.faces, D1.face_center):
        assert colors[c] == 1 and np.all(colors[f] == 0) and f.size == 4
    # diagonal lengths on a unit grid are sqrt(2)
    L = np.linalg.norm(m.V[D1.edges[:, 0]] - m.V[D1.edges[:, 1]], axis=1)
    assert np.allclose(L, np.sqrt(2))


def test_odd_torus_is_not_bipartite():
    m = torus(5, 4)
    assert not m.coloring[1]
    with pytest.raises(NotBipartiteError, match="not bipartite"):
        diagonal_meshes(m)


def test_even_torus_diagonal_meshes_are_closed_quads():
    m = torus(6, 4)
    D1, D2 = diagonal_meshes(m)
    assert len(D1.faces) == D2.vertices.size and len(D2.faces) == D1.vertices.size
    assert all(f.size == 4 for f in D1.faces + D2.faces)

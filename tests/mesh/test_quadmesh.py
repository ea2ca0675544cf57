import numpy as np
import pytest

from checker_cad.errors import (
    EmptyMeshError,
    IndexOutOfRangeError,
    NonFiniteError,
    NonManifoldError,
    NonQuadFaceError,
    OrientationError,
    RepeatedVertexError,
)
from checker_cad.mesh import QuadMesh
from checker_cad.mesh.primitives import grid, torus


def test_cube_is_closed_manifold(cube):
    V, F = cube
    m = QuadMesh(V, F)
    assert m.is_closed
    assert m.edges.shape == (12, 2)
    assert m.euler_characteristic == 2
    assert np.all(m.valence == 3)
    # outward normals: normal . (centroid - cube centre) > 0
    c = V[F].mean(axis=1) - 0.5
    assert np.all(np.einsum("ij,ij->i", m.face_normals, c) > 0)


def test_grid_topology_counts():
    m = grid(4, 3)
    assert m.n_vertices == 20 and m.n_faces == 12
    assert m.edges.shape[0] == 4 * 4 + 5 * 3
    assert m.boundary_edge_mask.sum() == 2 * (4 + 3)
    loops = m.boundary_loops
    assert len(loops) == 1 and loops[0].size == 14
    assert m.boundary_vertex_mask.sum() == 14
    assert np.isclose(m.mean_edge_length, 1.0)
    # every edge has two faces except the boundary ones
    assert np.all((m.edge_faces[:, 1] >= 0) == ~m.boundary_edge_mask)


def test_rings_are_ccw_on_a_grid():
    m = grid(3, 3)
    r = m.rings
    P = m.V[:, :2]
    for i in np.flatnonzero(r.closed):
        ring = r.ring(i)
        ang = np.arctan2(*(P[ring] - P[i])[:, ::-1].T)
        turn = np.diff(np.unwrap(ang))
        assert np.all(turn > 0), (i, ring)
    # open rings start and end at boundary neighbours
    for i in np.flatnonzero(~r.closed):
        ring = r.ring(i)
        assert m.boundary_vertex_mask[ring[0]] and m.boundary_vertex_mask[ring[-1]]


def test_torus_rings_closed():
    m = torus(6, 4)
    assert m.is_closed
    assert np.all(m.rings.closed) and np.all(m.valence == 4)
    assert m.euler_characteristic == 0


def test_non_quad_face_named():
    V = np.zeros((5, 3))
    with pytest.raises(NonQuadFaceError, match="face 1 has 3 vertices") as ei:
        QuadMesh(V, [[0, 1, 2, 3], [0, 1, 4]])
    assert ei.value.faces == (1,)


def test_index_out_of_range_named(unit_square):
    V, F = unit_square
    with pytest.raises(IndexOutOfRangeError, match="face 0") as ei:
        QuadMesh(V, [[0, 1, 2, 7]])
    assert ei.value.faces == (0,)


def test_repeated_vertex_named(unit_square):
    V, _ = unit_square
    with pytest.raises(RepeatedVertexError, match="face 0"):
        QuadMesh(V, [[0, 1, 1, 3]])


def test_nan_vertex_named(unit_square):
    V, F = unit_square
    V = V.copy()
    V[2, 1] = np.nan
    with pytest.raises(NonFiniteError, match="vertex 2") as ei:
        QuadMesh(V, F)
    assert ei.value.vertices == (2,)


def test_flat_face_list_and_unreadable_arrays_get_mesh_errors(unit_square):
    # regression (QA): a flat F crashed with "object of type 'numpy.int64' has no len()", text in
    # V gave a bare ValueError, and boolean F was read as indices 0/1
    from checker_cad.errors import MeshValidationError

    V, _ = unit_square
    with pytest.raises(NonQuadFaceError, match=r"face 0 is .*F must be \(m, 4\)") as ei:
        QuadMesh(V, np.array([0, 1, 2, 3]))
    assert ei.value.faces == (0,)
    with pytest.raises(MeshValidationError, match="cannot be read as"):
        QuadMesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], ["a", 1, 0]], [[0, 1, 2, 3]])
    with pytest.raises(MeshValidationError, match="booleans"):
        QuadMesh(V, np.array([[True, False, True, False]]))


def test_empty_mesh():
    with pytest.raises(EmptyMeshError):
        QuadMesh(np.zeros((0, 3)), np.zeros((0, 4), dtype=np.int64))


def test_non_manifold_edge_named():
    V = np.random.default_rng(0).random((8, 3))
    F = [[0, 1, 2, 3], [1, 0, 4, 5], [0, 1, 6, 7]]
    with pytest.raises((NonManifoldError, OrientationError)) as ei:
        QuadMesh(V, F)
    assert set(ei.value.vertices) == {0, 1}


def test_three_faces_on_an_edge_is_non_manifold():
    V = np.random.default_rng(0).random((8, 3))
    F = [[0, 1, 2, 3], [1, 0, 4, 5], [6, 7, 1, 0]]
    with pytest.raises(NonManifoldError, match=r"edge \(0, 1\) is shared by 3 faces"):
        QuadMesh(V, F)


def test_inconsistent_orientation_named():
    m = grid(2, 1)
    F = m.F.copy()
    F[1] = F[1][::-1]
    with pytest.raises(OrientationError) as ei:
        QuadMesh(m.V, F)
    assert set(ei.value.faces) == {0, 1}


def test_bowtie_vertex_is_non_manifold():
    V = np.random.default_rng(1).random((7, 3))
    F = [[0, 1, 2, 3], [0, 4, 5, 6]]  # two quads touching only at vertex 0
    with pytest.raises(NonManifoldError, match="vertex 0"):
        QuadMesh(V, F)


def test_copy_shares_topology_and_checks_finite():
    m = grid(2, 2)
    _ = m.rings
    m2 = m.copy(m.V * 2)
    assert m2.rings is m.rings
    assert np.isclose(m2.mean_edge_length, 2.0)
    with pytest.raises(NonFiniteError):
        m.copy(np.full_like(m.V, np.inf))


def test_arrays_are_read_only():
    m = grid(1, 1)
    with pytest.raises(ValueError):
        m.V[0, 0] = 5.0

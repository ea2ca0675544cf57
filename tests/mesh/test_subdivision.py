"""Catmull-Clark subdivision and the genus-2 primitive: topology, orientation, smoothness."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import MeshFormatError
from checker_cad.mesh.primitives import double_torus, grid, slab_with_holes
from checker_cad.mesh.subdivision import catmull_clark
from checker_cad.mesh.topology import edge_topology, surface_topology, two_coloring


def _volume(V: np.ndarray, F: np.ndarray) -> float:
    """Signed volume of a closed quad mesh (each quad split into two triangles)."""
    T = np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]])
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize("holes, genus", [([], 0), ([(1, 1, 3, 3)], 1), ([(1, 1, 3, 3), (5, 1, 7, 3)], 2)])
def test_slab_genus_and_outward_volume(holes, genus):
    s = slab_with_holes(8, 4, holes, thickness=2.0)
    topo = surface_topology(s.F, len(s.V))
    assert topo.genus == genus and topo.n_boundary_loops == 0 and topo.n_components == 1
    hole_cells = sum((i1 - i0) * (j1 - j0) for i0, j0, i1, j1 in holes)
    assert _volume(s.V, s.F) == pytest.approx(2.0 * (32 - hole_cells))


def test_catmull_clark_keeps_topology_and_counts():
    s = slab_with_holes(8, 4, [(1, 1, 3, 3), (5, 1, 7, 3)])
    n_edges = len(edge_topology(s.F, len(s.V)).edges)
    V, F = catmull_clark(s.V, s.F)
    assert len(F) == 4 * len(s.F) and len(V) == len(s.V) + n_edges + len(s.F)
    assert surface_topology(F, len(V)).genus == 2
    # edge points on one side, vertex and face points on the other: D1, D2 exist
    assert two_coloring(edge_topology(F, len(V)).edges, len(V))[1]
    # a smoothing scheme: the limit lies inside the control polyhedron, volume shrinks but stays positive
    assert 0 < _volume(V, F) < _volume(s.V, s.F)


def test_catmull_clark_of_a_cube_is_symmetric_and_shrinks_towards_the_centre():
    s = slab_with_holes(1, 1, [], thickness=1.0)
    V, F = catmull_clark(s.V - 0.5, s.F, steps=3)
    r = np.linalg.norm(V, axis=1)
    assert len(F) == 6 * 4 ** 3
    assert r.max() < np.sqrt(3) * 0.5 and r.min() > 0.3  # corners cut, no collapse
    assert np.allclose(np.sort(V[:, 0]), np.sort(V[:, 1]))  # the cube's symmetry survives


def test_catmull_clark_refuses_a_mesh_with_boundary():
    g = grid(2, 2)
    with pytest.raises(MeshFormatError, match="closed"):
        catmull_clark(g.V, g.F)


def test_double_torus_is_a_smooth_genus_2_mesh():
    d = double_torus(2, size=0.5)
    assert surface_topology(d.F, len(d.V)).genus == 2
    assert np.ptp(d.V[:, 0]) == pytest.approx(4.0)
    Q = d.V[d.F]
    n1 = np.cross(Q[:, 1] - Q[:, 0], Q[:, 3] - Q[:, 0])
    assert np.all(np.linalg.norm(n1, axis=1) > 0)  # no degenerate quad

"""Topological type of quad meshes: Euler characteristic, boundary loops, components, genus."""

import numpy as np
import pytest

from checker_cad.mesh.primitives import grid_faces
from checker_cad.mesh.topology import surface_topology


@pytest.mark.parametrize("wrap_u, wrap_v, genus, loops", [
    (False, False, 0, 1),   # a disk
    (True, False, 0, 2),    # a cylinder (annulus)
    (True, True, 1, 0),     # a torus
])
def test_grids_of_known_type(wrap_u, wrap_v, genus, loops):
    nu, nv = 6, 5
    F = grid_faces(nu, nv, wrap_u=wrap_u, wrap_v=wrap_v)
    n = int(F.max()) + 1
    t = surface_topology(F, n)
    assert (t.genus, t.n_boundary_loops, t.n_components) == (genus, loops, 1)
    # Euler characteristic counted independently: V - E + F, E from the sorted edge pairs
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], -1).reshape(-1, 2), axis=1)
    assert t.euler == n - np.unique(e, axis=0).shape[0] + F.shape[0] == 2 - 2 * genus - loops
    assert t.disk_or_sphere == (genus == 0 and loops <= 1)


def test_two_disks_are_two_components():
    F = grid_faces(3, 3)
    n = int(F.max()) + 1
    t = surface_topology(np.vstack([F, F + n]), 2 * n)
    assert (t.n_components, t.genus, t.n_boundary_loops, t.euler) == (2, 0, 2, 2)
    assert not t.disk_or_sphere

"""Small flat discs (a cylinder's caps) get a mapped-square quad mesh, not gmsh's."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.adapters.disc_grid import MAX_CELLS, disc_grid_mesh  # noqa: E402
from checker_cad.errors import CadInputError  # noqa: E402


def _cap(radius: float = 25.0):
    """The top cap of a cylinder of ``radius`` (axis z, centred, 80 high: top at z = 50 once
    moved), off the origin."""
    cyl = bd.Cylinder(radius, 80).moved(bd.Location((300, -40, 10)))
    return cyl.faces().sort_by(bd.Axis.Z)[-1]


@pytest.mark.parametrize("h, n", [(25.0, 2), (12.0, 4)])
def test_disc_mesh_lies_on_the_disc_with_its_boundary_on_the_circle(h, n):
    cap = _cap()
    mesh, info = disc_grid_mesh(cap, edge_length=h)
    assert info.n == n and mesh.n_faces == n * n and mesh.n_vertices == (n + 1) ** 2
    centre = np.array([300.0, -40.0, 50.0])
    r = np.linalg.norm(mesh.V[:, :2] - centre[:2], axis=1)
    assert np.allclose(mesh.V[:, 2], centre[2], atol=1e-12)  # in the cap's plane
    assert r.max() == pytest.approx(25.0, rel=1e-12)  # no vertex outside the disc
    b = mesh.boundary_vertex_mask
    assert b.sum() == 4 * n and np.allclose(r[b], 25.0, rtol=1e-12)  # the boundary on the circle
    assert (r[~b] < 25.0 - 1e-9).all()
    # every quad has positive area around the cap's normal (+z): no fold
    Q = mesh.V[mesh.F]
    nz = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])[:, 2]
    assert (np.abs(nz) > 0).all() and (np.sign(nz) == np.sign(nz[0])).all()
    # the quads tile the disc's inscribed polygon: area near pi r^2
    area = 0.5 * np.abs(nz).sum()
    assert 0.9 * np.pi * 25.0 ** 2 <= area <= np.pi * 25.0 ** 2
    assert n * n == pytest.approx(np.pi * 25.0 ** 2 / h ** 2, rel=0.3)


def test_the_four_kites_have_orthogonal_diagonals():
    mesh, _ = disc_grid_mesh(_cap(), edge_length=25.0)
    Q = mesh.V[mesh.F]
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    cos = np.einsum("ij,ij->i", d1, d2) / np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)
    assert np.abs(cos).max() < 1e-12


def test_other_faces_and_large_discs_are_not_disc_grids():
    box = bd.Box(80, 60, 40)
    with pytest.raises(CadInputError, match="not a disc"):
        disc_grid_mesh(box.faces()[0], edge_length=20.0)  # four edges
    ring = bd.Cylinder(25, 10) - bd.Cylinder(10, 10)
    with pytest.raises(CadInputError, match="not a disc"):
        disc_grid_mesh(ring.faces().sort_by(bd.Axis.Z)[-1], edge_length=10.0)  # two wires
    cyl = bd.Cylinder(25, 80)
    with pytest.raises(CadInputError, match="not a disc"):
        disc_grid_mesh(cyl.faces().filter_by(bd.GeomType.CYLINDER)[0], edge_length=10.0)
    with pytest.raises(CadInputError, match=f"more than {MAX_CELLS}"):
        disc_grid_mesh(_cap(), edge_length=25.0 / (MAX_CELLS + 1))


def test_remesh_takes_the_disc_grid_and_the_optimiser_has_nothing_to_do():
    from checker_cad.pipeline.single import remesh_and_optimise

    control, opt = remesh_and_optimise(_cap(), edge_length=25.0, max_iter=20)
    assert control.method == "disc-grid" and control.info["guard"]["ok"]
    assert control.mesh.n_faces == 4
    assert opt.result.success and opt.iterations == 0
    # oriented like the cap's outward normal (+z)
    Q = opt.mesh.V[opt.mesh.F]
    assert (np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])[:, 2] > 0).all()

"""Trimmed planes and cylinders get rhombi of their own frame up to the trimmed boundary
(checker_cad.adapters.frame_grid), not gmsh's quads (issue 15: a rounded-rectangle plane's
gmsh mesh stalled the optimiser at its input)."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.adapters.frame_grid import frame_angle, frame_counts, frame_grid_mesh  # noqa: E402
from checker_cad.adapters.uvgrid import DENSITY_BAND, diamond_quads  # noqa: E402
from checker_cad.errors import CadInputError  # noqa: E402
from tests.pipeline._issue15_shapes import rounded_top  # noqa: E402


def _cos(mesh) -> np.ndarray:
    """|cos| of the angle between each quad's diagonals."""
    Q = mesh.V[mesh.F]
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    return np.abs(np.einsum("ij,ij->i", d1, d2)) / np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)


def _signed_areas(mesh, normal) -> np.ndarray:
    Q = mesh.V[mesh.F]
    return 0.5 * np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]) @ normal


@pytest.mark.parametrize("h", [40.0, 100.0, 250.0])
def test_rounded_rectangle_gets_orthogonal_rhombi_up_to_its_boundary(h):
    from checker_cad.adapters.projector import BrepProjector

    top = rounded_top()  # 1200 x 800 at z = 150, corners rounded with R60
    mesh, info = frame_grid_mesh(top, edge_length=h)
    assert info.kind == "plane" and info.n_faces == mesh.n_faces
    # the density: within the band of area / L^2
    assert 0.75 <= mesh.n_faces / (top.area / h ** 2) <= 1.25
    # every vertex on the plane, the boundary ones on the rounded rectangle's edges
    assert np.abs(mesh.V[:, 2] - 150.0).max() <= 1e-9
    b = mesh.boundary_vertex_mask
    assert BrepProjector(top).project_to_boundary(mesh.V[b]).distance.max() <= 1e-9
    inside = (np.abs(mesh.V[:, 0]) <= 600 + 1e-9) & (np.abs(mesh.V[:, 1]) <= 400 + 1e-9)
    assert inside.all()
    # a regular interior, no fold, and the quads tile the face (chords of the arcs excepted)
    assert (np.asarray(mesh.valence)[~b] == 4).all()
    area = _signed_areas(mesh, np.array([0.0, 0.0, 1.0]))
    assert (area > 0).all() or (area < 0).all()
    assert 0.97 <= np.abs(area).sum() / top.area <= 1.0 + 1e-9
    if h <= 100:
        assert np.abs(area).sum() / top.area >= 0.99
    # rhombi everywhere but at the rounded corners: exactly orthogonal, no optimiser needed
    Q = mesh.V[mesh.F]
    corner = ((np.abs(Q[..., 0]) > 540 + 1e-9) & (np.abs(Q[..., 1]) > 340 + 1e-9)).any(axis=1)
    assert _cos(mesh)[~corner].max() <= 1e-12
    assert corner.sum() <= 0.1 * mesh.n_faces + 8


def test_frame_turns_to_the_sides_of_a_turned_face():
    t = np.radians(20.0)
    R = np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
    rect = np.array([(0, 0), (300, 0), (300, 100), (0, 100)], dtype=float) @ R
    assert np.degrees(frame_angle([rect])) == pytest.approx(20.0, abs=1e-9)
    # arcs (rounded corners) add every direction evenly: the sides still decide
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    circle = np.stack([np.cos(a), np.sin(a)], axis=1) * 50 + 500
    assert np.degrees(frame_angle([rect, circle])) == pytest.approx(20.0, abs=1e-6)


@pytest.mark.parametrize("lu, lv, h", [(1200.0, 800.0, 50.0), (1200.0, 800.0, 300.0),
                                       (5000.0, 300.0, 100.0), (80.0, 60.0, 30.0)])
def test_frame_counts_are_even_within_the_band_and_near_square(lu, lv, h):
    target = lu * lv / h ** 2
    m, n = frame_counts(lu, lv, target)
    assert m % 2 == 0 and n % 2 == 0 and m >= 2 and n >= 2
    ratio = diamond_quads(m, n, False, False) / target
    if target >= 4:
        assert 2.0 - DENSITY_BAND <= ratio <= DENSITY_BAND
    # the rhombi's diagonals (2 steps each way) within 1.5 : 1 of square
    assert abs(np.log((lu / m) / (lv / n))) <= np.log(1.5)


def _holed_half_cylinder():
    """A half cylinder (r 300, 1000 long, x >= 0) with a hole of r 80 drilled along x: its
    curved face is a trimmed cylinder with an inner wire."""
    half = bd.split(bd.Cylinder(300, 1000), bd.Plane.YZ, keep=bd.Keep.TOP)
    part = half - bd.Cylinder(80, 2000, rotation=(0, 90, 0))
    return max((f for f in part.faces() if f.geom_type == bd.GeomType.CYLINDER), key=lambda f: f.area)


def test_holed_cylinder_gets_rhombi_along_its_axis_and_circles():
    face = _holed_half_cylinder()
    h = 60.0
    mesh, info = frame_grid_mesh(face, edge_length=h)
    assert info.kind == "cylinder" and info.angle_deg == 0.0
    assert 0.75 <= mesh.n_faces / (face.area / h ** 2) <= 1.25
    r = np.hypot(mesh.V[:, 0], mesh.V[:, 1])
    # on the cylinder (the hole's edge is an intersection curve, within 1e-8 of it)
    assert np.abs(r - 300.0).max() <= 1e-7 and (mesh.V[:, 0] >= -1e-9).all()
    b = mesh.boundary_vertex_mask
    X, Y, Z = mesh.V[b].T  # on the cut (x = 0), an end (z = +-500) or the hole's rim
    off = np.min([np.abs(X), np.abs(np.abs(Z) - 500.0), np.abs(np.hypot(Y, Z) - 80.0)], axis=0)
    assert off.max() <= 1e-7
    # the hole is left open: no vertex inside it (it is where the drill meets r = 300)
    assert (np.hypot(mesh.V[:, 1], mesh.V[:, 2]) >= 80.0 - 1e-7).all()
    # away from the hole every rhombus is exactly orthogonal on the cylinder, at the straight
    # cut and ends too
    Q = mesh.V[mesh.F]
    far = np.hypot(Q[..., 1], Q[..., 2]).min(axis=1) > 80 + 1.5 * h
    assert far.sum() > 0.8 * mesh.n_faces
    assert _cos(mesh)[far].max() <= 1e-9


def test_a_coarse_edge_gets_the_fewest_rhombi_and_other_faces_are_refused():
    mesh, info = frame_grid_mesh(rounded_top(), edge_length=5000.0)  # like the diamond UV grid
    assert (info.n_u, info.n_v) == (2, 2) and mesh.n_faces == 4 and (_cos(mesh) <= 1e-12).all()
    sphere = bd.Solid.make_sphere(300.0).faces()[0]
    with pytest.raises(CadInputError, match="plane or a cylinder"):
        frame_grid_mesh(sphere, edge_length=50.0)
    band = bd.Cylinder(100, 300).faces().filter_by(bd.GeomType.CYLINDER)[0]
    with pytest.raises(CadInputError, match="closes around its axis"):
        frame_grid_mesh(band, edge_length=50.0)
    with pytest.raises(CadInputError, match="edge_length"):
        frame_grid_mesh(rounded_top(), edge_length=0.0)


def test_remesh_takes_the_frame_grid_for_a_trimmed_plane():
    from checker_cad.pipeline.remeshing import remesh

    control = remesh(rounded_top(), edge_length=100.0)
    assert control.method == "frame-grid" and control.info["guard"]["ok"]
    assert control.info["coverage"] >= 0.99
    # oriented like the face (+z: the box's top)
    assert (_signed_areas(control.mesh, np.array([0.0, 0.0, 1.0])) > 0).all()

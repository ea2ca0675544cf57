"""Principal directions of quad meshes, checked on surfaces whose curvature lines are known."""

import numpy as np
import pytest

from checker_cad.mesh.curvature import diagonal_principal_angle, face_curvature

R = 2.0
H = 0.1
N = 20


def _grid_faces(n):
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    return np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)


def _interior(n):
    fi, fj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return ((fi > 0) & (fi < n - 1) & (fj > 0) & (fj < n - 1)).ravel()


def _cylinder(s, t):
    # radius R about the x axis: s along the axis, t arc length around it
    return np.stack([s, R * np.cos(t / R), R * np.sin(t / R)], -1).reshape(-1, 3)


F = _grid_faces(N)
GI, GJ = np.meshgrid(np.arange(N + 1), np.arange(N + 1), indexing="ij")
INNER = _interior(N)


def test_cylinder_curvatures_and_directions():
    V = _cylinder(GI * H, GJ * H)
    c = face_curvature(V, F)
    assert np.allclose(np.abs(c.k_max[INNER]), 1.0 / R, rtol=1e-6)
    assert np.allclose(c.k_min[INNER], 0.0, atol=1e-6)
    # the direction of no curvature is the axis, the other goes around it
    assert np.allclose(np.abs(c.d_min[INNER, 0]), 1.0, atol=1e-9)
    assert np.allclose(c.d_max[INNER, 0], 0.0, atol=1e-9)
    assert np.allclose(np.einsum("ij,ij->i", c.d_max, c.normal), 0.0, atol=1e-12)
    assert c.defined[INNER].all()


# a quad with an axial edge H and an arc edge H: its diagonals' angle to the axis, from the
# chord of the arc (parallel to the tangent plane at the quad's centre)
CHORD = 2 * R * np.sin(H / (2 * R))
SQUARE_QUAD = np.degrees(np.arctan2(CHORD, H))  # 44.997 deg


@pytest.mark.parametrize("layout, expected", [("edges along the axis", SQUARE_QUAD),
                                              ("diagonals along the axis", 0.0)])
def test_cylinder_diagonal_angles(layout, expected):
    if layout == "edges along the axis":
        V = _cylinder(GI * H, GJ * H)
    else:  # edges at 45 degrees: one diagonal axial, the other around the cylinder
        V = _cylinder((GI - GJ) * H, (GI + GJ) * H)
    a = diagonal_principal_angle(V, F)
    assert np.allclose(a[INNER], expected, atol=1e-6)


def test_rotated_layout_gives_its_angle():
    # edges turned 20 deg from the axis: the diagonals (45 deg from the edges) are 25 deg off
    th = np.radians(20.0)
    s = (GI * np.cos(th) - GJ * np.sin(th)) * H
    t = (GI * np.sin(th) + GJ * np.cos(th)) * H
    a = diagonal_principal_angle(_cylinder(s, t), F)
    assert abs(np.median(a[INNER]) - 25.0) < 0.5


def test_sphere_and_plane_have_no_principal_directions():
    u, v = 0.3 + GI * 0.12, GJ * 0.15
    S = 3.0 * np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1)
    c = face_curvature(S.reshape(-1, 3), F)
    assert not c.defined[INNER].any()  # umbilic
    assert np.allclose(np.abs(c.k_max[INNER]), 1 / 3.0, rtol=2e-2)
    P = np.stack([GI * H, GJ * H, 0.0 * GI], -1).reshape(-1, 3)
    assert np.isnan(diagonal_principal_angle(P, F)).all()

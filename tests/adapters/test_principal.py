"""Principal directions at foot points and the diagonal-alignment diagnostic."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")
bd = pytest.importorskip("build123d")

from checker_cad.adapters.principal import diagonal_alignment, principal_frames  # noqa: E402
from checker_cad.adapters.projector import BrepProjector  # noqa: E402


def cylinder_face(r=1000.0, h=2000.0):
    faces = [f for f in bd.Cylinder(r, h).faces() if f.geom_type == bd.GeomType.CYLINDER]
    return faces[0]


def test_cylinder_frames():
    r = 1000.0
    proj = BrepProjector(cylinder_face(r))
    theta = np.linspace(0.3, 2.5, 5)
    P = np.stack([1.1 * r * np.cos(theta), 1.1 * r * np.sin(theta), np.linspace(-500, 500, 5)], axis=1)
    fr = principal_frames(proj, P)
    assert fr.defined.all()
    k = np.stack([fr.k_max, fr.k_min], axis=1)
    np.testing.assert_allclose(np.abs(k).max(axis=1), 1.0 / r, rtol=1e-6)
    np.testing.assert_allclose(np.abs(k).min(axis=1), 0.0, atol=1e-9)
    # the straight direction (zero curvature) is the axis
    straight = np.where((np.abs(fr.k_max) < np.abs(fr.k_min))[:, None], fr.d_max, fr.d_min)
    np.testing.assert_allclose(np.abs(straight[:, 2]), 1.0, atol=1e-9)


def quads_on_cylinder(r, rotate_deg, n=6, h=100.0):
    """Small quads on the cylinder, with edges along (0) or at 45 deg to the axis/circle."""
    a = np.radians(rotate_deg)
    centers = np.linspace(0.2, 2.8, n)
    V, F = [], []
    for k, t0 in enumerate(centers):
        for j, (du, dz) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
            u = h * (du * np.cos(a) - dz * np.sin(a))
            z = h * (du * np.sin(a) + dz * np.cos(a))
            t = t0 + u / r
            V.append([r * np.cos(t), r * np.sin(t), z])
        F.append([4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3])
    return np.array(V), np.array(F)


def test_alignment_angle_and_defect():
    r = 1000.0
    proj = BrepProjector(cylinder_face(r))
    # edges along the principal directions: the diagonals bisect them (45 deg, worst case)
    V, F = quads_on_cylinder(r, 0.0)
    al = diagonal_alignment(V, F, proj)
    np.testing.assert_allclose(al.angle_deg, 45.0, atol=0.5)
    h = 2 * 100.0  # edge length of these quads
    # |II(t1, t2)| = (k1 - k2) sin(2 a) / 2 = 1 / (2 r) for a = 45 deg
    np.testing.assert_allclose(al.conjugacy_defect, h / (2 * r), rtol=0.05)
    # rotated by 45 deg: the diagonals follow the axis and the circle
    V, F = quads_on_cylinder(r, 45.0)
    al = diagonal_alignment(V, F, proj)
    assert np.nanmax(al.angle_deg) < 1.0
    assert al.conjugacy_defect.max() < 0.02 * h / (2 * r)
    s = al.summary()
    assert s["fraction_over_10_deg"] == 0.0 and s["n_umbilic_quads"] == 0

"""CurveSlideTerm: boundary vertices slide along exact curves (``boundary_curve``), not chords."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import SolverError
from checker_cad.projection import Projection, boundary_curve_slide
from checker_cad.solve import optimize

R = 2.0


def circle(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Foot on the circle of radius R in z = 0 and its unit tangent."""
    xy = P[:, :2] / np.linalg.norm(P[:, :2], axis=1, keepdims=True)
    foot = np.column_stack([R * xy, np.zeros(len(P))])
    t = np.column_stack([-xy[:, 1], xy[:, 0], np.zeros(len(P))])
    return foot, t


def disc_grid() -> tuple[np.ndarray, np.ndarray]:
    """A 3 x 3-quad grid whose 12 boundary vertices lie on the circle, unevenly spaced (the
    diagonals of its quads are far from orthogonal)."""
    ang = np.deg2rad(np.array([0, 25, 70, 90, 120, 160, 180, 200, 235, 270, 300, 330]) + 45.0)
    ring = np.column_stack([R * np.cos(ang), R * np.sin(ang), np.zeros(12)])
    # grid (i, j), 0..3; boundary in counter-clockwise order from (3, 0)
    order = [(3, 0), (3, 1), (3, 2), (3, 3), (2, 3), (1, 3), (0, 3), (0, 2), (0, 1), (0, 0),
             (1, 0), (2, 0)]
    idx = {(i, j): 4 * j + i for j in range(4) for i in range(4)}
    V = np.zeros((16, 3))
    for k, ij in enumerate(order):
        V[idx[ij]] = ring[k]
    for i, j in ((1, 1), (2, 1), (1, 2), (2, 2)):
        V[idx[(i, j)]] = [0.55 * (i - 1.5) + 0.1 * j, 0.6 * (j - 1.5), 0.0]
    F = np.array([[idx[(i, j)], idx[(i + 1, j)], idx[(i + 1, j + 1)], idx[(i, j + 1)]]
                  for j in range(3) for i in range(3)], dtype=np.int64)
    return V, F


def on_circle(V: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.linalg.norm(V[b, :2], axis=1) - R) + np.abs(V[b, 2])


def test_boundary_vertices_slide_on_the_curve_not_its_chords():
    V, F = disc_grid()
    b = np.zeros(16, dtype=bool)
    b[[0, 1, 2, 3, 4, 7, 8, 11, 12, 13, 14, 15]] = True
    cos0 = optimize(V, F, max_iter=0).max_abs_cos
    res = optimize(V, F, boundary="free", boundary_curve=circle, max_iter=100)
    assert cos0 > 0.1 and res.success and res.max_abs_cos <= 1e-10
    # on the circle itself, measured here
    assert on_circle(res.V, b).max() <= 1e-10
    # and they slid along it (the start was not orthogonal)
    assert np.linalg.norm(res.V[b] - V[b], axis=1).max() > 1e-2
    # the polyline slide keeps them on the chords instead: off the circle
    poly = optimize(V, F, boundary="slide", max_iter=100)
    moved = np.linalg.norm(poly.V[b] - V[b], axis=1) > 1e-6
    assert moved.any() and on_circle(poly.V, b)[moved].max() > 1e-4


def test_bad_curve_option_is_refused():
    V, F = disc_grid()
    with pytest.raises(SolverError, match="boundary_curve"):
        optimize(V, F, boundary="free", boundary_curve=3.0, max_iter=1)


class CircleProjector:
    """The surface projector's boundary part for the circle (project_to_boundary only)."""

    bbox_diagonal = 2 * np.sqrt(2) * R

    def project_to_boundary(self, P: np.ndarray) -> Projection:
        foot, _ = circle(np.asarray(P, dtype=float))
        k = len(foot)
        return Projection(foot, np.tile([0.0, 0.0, 1.0], (k, 1)), np.zeros(k, np.int64),
                          np.zeros((k, 2)), np.linalg.norm(P - foot, axis=1))


def test_probed_tangent_is_the_curve_tangent():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 2 * np.pi, 40)
    P = np.column_stack([1.3 * R * np.cos(a), 1.3 * R * np.sin(a), rng.normal(0, 0.1, 40)])
    foot, t = boundary_curve_slide(CircleProjector())(P)
    f0, t0 = circle(P)
    assert np.abs(foot - f0).max() <= 1e-12
    assert np.allclose(np.linalg.norm(t, axis=1), 1.0)
    assert np.abs(np.abs(np.einsum("ij,ij->i", t, t0)) - 1.0).max() <= 1e-9

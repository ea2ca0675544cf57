"""The whole-cell boundary layer of the principal lattice (issue 14): on planar patches whose
lattice runs at 0, 7, 20 and 45 degrees to a square's sides (shifted), and on a disk, every
interior vertex is in four cells, the boundary vertices lie on the patch boundary, the square's
corners are vertices, no cell folds and the quads cover the patch; areas, distances and
valences are measured here from the positions the lattice gives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from checker_cad.mesh.principal_param import boundary_loop_edges
from checker_cad.mesh.regular_layer import extract_regular_lattice
from tests.mesh.test_principal_param import _boundary_distance, _mesh_positions, lattice_case

SIZE = 6.3


def shoelace(Q: np.ndarray) -> np.ndarray:
    """Signed areas ``(m,)`` of planar quads ``(m, 4, 2)``."""
    return 0.5 * np.sum(Q[..., 0] * np.roll(Q[..., 1], -1, 1) - np.roll(Q[..., 0], -1, 1) * Q[..., 1], 1)


def check(lat, P: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The layer's invariants; returns ``(X, signed areas, diagonal ratios)``."""
    X = _mesh_positions(lat, P, T)
    F = lat.F
    cells = np.bincount(F.ravel(), minlength=len(X))
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    bmask = np.zeros(len(X), dtype=bool)
    bmask[edges[cnt == 1].ravel()] = True
    assert np.array_equal(bmask, lat.on_boundary)
    assert np.all(cells[~bmask] == 4)  # no irregular interior vertex
    valence = np.bincount(edges.ravel(), minlength=len(X))
    assert np.all(valence[~bmask] == 4)
    assert cnt.max() <= 2  # manifold
    d = _boundary_distance(X[bmask], P, boundary_loop_edges(T))
    assert d.max() < 1e-9
    area = shoelace(X[F])
    Q = X[F]
    d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    return X, area, np.maximum(d1, d2) / np.minimum(d1, d2)


@pytest.mark.parametrize("angle, shift", [(45.0, 0.0), (45.0, 0.37), (7.0, 0.2), (20.0, 0.55), (0.0, 0.5)])
def test_square_patch(angle, shift):
    P, T, st, corners = lattice_case(angle, SIZE)
    lat = extract_regular_lattice(st - st[0] + shift, T, corners=corners)
    X, area, ratio = check(lat, P, T)
    assert area.min() > 0.2  # no fold, no collapsed cell (a full cell is 1; MIN_CELL_AREA)
    assert area.sum() / SIZE**2 > 0.9999
    # the square's corners are control vertices
    assert np.linalg.norm(X[:, None] - P[corners][None], axis=2).min(axis=0).max() < 1e-9
    assert ratio.max() < 3.0  # half cells along a 45-degree side: 2; beside a corner: up to 2.9


def test_disk_patch():
    """A disk of radius 4 in a lattice at 30 degrees: the boundary follows the circle."""
    r = np.linspace(0, 4.0, 17)[1:]
    ang = np.linspace(0, 2 * np.pi, 97)[:-1]
    ring = np.concatenate([np.stack([rr * np.cos(ang + 0.1 * k), rr * np.sin(ang + 0.1 * k)], 1)
                           for k, rr in enumerate(r)])
    P = np.concatenate([[[0.0, 0.0]], ring])
    T = Delaunay(P).simplices.astype(np.int64)
    e1, e2 = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    T = np.where((e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0)[:, None], T[:, ::-1], T)
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    lat = extract_regular_lattice(P @ np.array([[c, -s], [s, c]]) + 0.3, T)
    X, area, ratio = check(lat, P, T)
    assert area.min() > 0.2
    polygon = 0.5 * 96 * 16.0 * np.sin(2 * np.pi / 96)  # the boundary polygon's area
    assert area.sum() / polygon > 0.99
    assert ratio.max() < 3.0

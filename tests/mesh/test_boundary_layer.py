"""The boundary-layer relaxation of the principal control meshes (issue 14, part 1): checked
on a plane grid whose first rows were distorted as the lattice's re-cut boundary cells are,
with ratios, distances and orientations measured here."""

from __future__ import annotations

import numpy as np

from checker_cad.mesh.boundary_layer import GOOD_RATIO, relax_boundary_layer

N = 8  # cells per side of the square [0, N]^2


def grid() -> tuple[np.ndarray, np.ndarray]:
    """An ``N x N`` unit grid on the plane z = 0: ``V (n, 3)``, ``F (m, 4)`` counter-clockwise."""
    i, j = np.meshgrid(np.arange(N + 1), np.arange(N + 1), indexing="ij")
    V = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1).astype(float)
    idx = lambda a, b: a * (N + 1) + b  # noqa: E731
    F = np.array([[idx(a, b), idx(a + 1, b), idx(a + 1, b + 1), idx(a, b + 1)]
                  for a in range(N) for b in range(N)], dtype=np.int64)
    return V, F


def on_plane(P: np.ndarray) -> np.ndarray:
    return np.column_stack([P[:, 0], P[:, 1], np.zeros(len(P))])


def on_square(P: np.ndarray) -> np.ndarray:
    """Closest points on the boundary of the square ``[0, N]^2`` (z = 0)."""
    x, y = np.clip(P[:, 0], 0, N), np.clip(P[:, 1], 0, N)
    d = np.stack([x, N - x, y, N - y], axis=1)
    side = d.argmin(axis=1)
    out = np.column_stack([x, y, np.zeros(len(P))])
    out[side == 0, 0], out[side == 1, 0] = 0.0, N
    out[side == 2, 1], out[side == 3, 1] = 0.0, N
    return out


def ratio(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    Q = V[F]
    a, b = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    return np.maximum(a, b) / np.minimum(a, b)


def signed_area(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    Q = V[F][..., :2]
    x, y = Q[..., 0], Q[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def distorted() -> tuple[np.ndarray, np.ndarray]:
    """The grid with a step in its bottom layer: a boundary vertex slid 0.7 along the edge and
    the first-row vertex above it pulled down (a wedge beside a tall cell, ratio 2.9)."""
    V, F = grid()
    V[3 * (N + 1) + 0, 0] += 0.7          # boundary vertex (3, 0) -> (3.7, 0)
    V[3 * (N + 1) + 1] += (0.7, -0.8, 0)  # first-row vertex (3, 1) -> (3.7, 0.2)
    return V, F


def test_the_worst_ratio_shrinks_and_vertices_stay_on_the_boundary():
    V0, F = distorted()
    r0 = ratio(V0, F)
    assert r0.max() > 2.5  # the step is there
    V = relax_boundary_layer(V0, F, on_plane, on_square)
    r = ratio(V, F)
    assert r.max() < 0.6 * r0.max() and r.max() < 1.6
    assert np.all(signed_area(V, F) > 0)  # nothing flipped
    bnd = (V0[:, 0] == 0) | (V0[:, 0] == N) | (V0[:, 1] == 0) | (V0[:, 1] == N)
    assert np.abs(on_square(V[bnd]) - V[bnd]).max() < 1e-12  # the boundary stays on the square
    corners = [0, N, N * (N + 1), (N + 1) ** 2 - 1]
    assert np.array_equal(V[corners], V0[corners])  # the face's corners stay where they are
    # only the boundary and the two rings inside it move
    depth = np.minimum.reduce([V0[:, 0], N - V0[:, 0], V0[:, 1], N - V0[:, 1]])
    assert np.array_equal(V[depth > 2.5], V0[depth > 2.5])
    assert np.abs(V0 - relax_boundary_layer(V0, F, on_plane, on_square)).max() > 0.1
    assert np.array_equal(V0, distorted()[0])  # the input is not modified


def test_fixed_vertices_stay_and_a_regular_grid_is_left_as_it_is():
    V0, F = distorted()
    fixed = np.zeros(len(V0), dtype=bool)
    fixed[3 * (N + 1) + 1] = True
    V = relax_boundary_layer(V0, F, on_plane, on_square, fixed=fixed)
    assert np.array_equal(V[fixed], V0[fixed])
    # no cell ends worse than both its ratio before and GOOD_RATIO, none flips
    assert np.all(ratio(V, F) <= np.maximum(ratio(V0, F), GOOD_RATIO) + 1e-12)
    assert np.all(signed_area(V, F) > 0)
    G, F = grid()
    assert np.abs(relax_boundary_layer(G, F, on_plane, on_square) - G).max() < 1e-12

"""Per-face and per-vertex geometry of quad meshes (libigl-style free functions)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "mesh_area",
    "per_face_normals",
    "per_vertex_normals",
    "face_diagonals",
    "diagonal_abs_cos",
    "mean_edge_length",
    "quad_areas",
    "quad_flips",
]


def face_diagonals(V: NDArray[np.float64], F: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """The two diagonals of each quad.

    Returns
    -------
    d1 : (m, 3) float64
        ``V[F[:, 2]] - V[F[:, 0]]``
    d2 : (m, 3) float64
        ``V[F[:, 3]] - V[F[:, 1]]``
    """
    return V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]


def per_face_normals(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Unit normals of quads, from the cross product of the diagonals.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64

    Returns
    -------
    N : (m, 3) float64
        Zero rows for degenerate quads.
    """
    d1, d2 = face_diagonals(V, F)
    N = np.cross(d1, d2)
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > 0)


def quad_areas(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Vector area magnitude of each quad, ``|d1 x d2| / 2`` (exact for planar quads).

    Returns
    -------
    A : (m,) float64
    """
    d1, d2 = face_diagonals(V, F)
    return 0.5 * np.linalg.norm(np.cross(d1, d2), axis=1)


def mesh_area(V: NDArray[np.float64], F: NDArray[np.int64]) -> float:
    """Area of a triangle ``(m, 3)`` or quad ``(m, 4)`` mesh, quads split along 0-2."""
    F = np.asarray(F, dtype=np.int64)
    tris = F if F.shape[1] == 3 else np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]])
    a, b, c = V[tris[:, 0]], V[tris[:, 1]], V[tris[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def per_vertex_normals(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals.

    Returns
    -------
    N : (n, 3) float64
    """
    d1, d2 = face_diagonals(V, F)
    fn = np.cross(d1, d2)  # twice the vector area
    N = np.zeros_like(V)
    for k in range(4):
        np.add.at(N, F[:, k], fn)
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > 0)


def diagonal_abs_cos(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """``|cos|`` of the angle between the two diagonals of each quad.

    Zero means orthogonal diagonals, i.e. a black rectangle after subdivision.

    Returns
    -------
    c : (m,) float64
        NaN for quads with a zero-length diagonal.
    """
    d1, d2 = face_diagonals(V, F)
    den = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    num = np.abs(np.einsum("ij,ij->i", d1, d2))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def mean_edge_length(V: NDArray[np.float64], edges: NDArray[np.int64]) -> float:
    """Mean length of the given edges ``(E, 2)``."""
    if edges.shape[0] == 0:
        return 0.0
    return float(np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1).mean())


def quad_flips(V: NDArray[np.float64], F: NDArray[np.int64], normals: NDArray[np.float64]
               ) -> tuple[int, int]:
    """``(n_flipped, n_folded)`` of quads ``F (m, 4)`` against surface ``normals (m, 3)``.

    Flipped: the quad's normal (cross of its diagonals) points against the majority's side of
    the surface. Folded: a bow tie (corners on both diagonals point against the quad's own
    normal, beyond a tolerance); a merely non-convex quad is not counted."""
    Q = V[F]
    nq = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])
    size = np.linalg.norm(nq, axis=1)
    s = np.einsum("ij,ij->i", nq, normals)
    live = size > 1e-12 * max(float(size.max(initial=0.0)), 1e-300)
    side = 1.0 if (s[live] >= 0).sum() >= (s[live] < 0).sum() else -1.0
    flipped = live & (side * s < -0.05 * size * np.linalg.norm(normals, axis=1))
    # corner triangles (i-1, i, i+1) against the quad's normal: a non-convex quad has one
    # negative corner (one of its diagonals is inside), a bow tie negative corners on both
    # diagonals' splits (corners 0/2 and corners 1/3)
    corners = np.cross(np.roll(Q, -1, axis=1) - Q, np.roll(Q, 1, axis=1) - Q)  # (m, 4, 3)
    c = np.einsum("ikj,ij->ik", corners, nq) / np.maximum(size, 1e-300)[:, None]
    neg = c < -0.05 * size[:, None]
    folded = live & (neg[:, 0] | neg[:, 2]) & (neg[:, 1] | neg[:, 3])
    return int(flipped.sum()), int(folded.sum())

"""Closest points on triangles, vectorised (numpy only).

The one implementation used by :class:`~checker_cad.solve.projector.TriangleMeshProjector`
and :class:`~checker_cad.adapters.mesh_projector.MeshProjector`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["closest_point_on_triangles", "quads_to_triangles"]


def quads_to_triangles(F: np.ndarray) -> np.ndarray:
    """Split each quad ``(a, b, c, d)`` into ``(a, b, c)`` and ``(a, c, d)``: ``(m,4) -> (2m,3)``."""
    F = np.asarray(F, dtype=np.int64)
    return np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]], axis=0)


def closest_point_on_triangles(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray
                               ) -> np.ndarray:
    """Closest point of triangle ``(A_k, B_k, C_k)`` to ``P_k``, vectorised (Voronoi regions).

    Parameters
    ----------
    P, A, B, C : (k, 3) float64

    Returns
    -------
    (k, 3) float64

    Each pair's Voronoi region is found first and its closest point computed only for the
    pairs in it (the same arithmetic per pair as evaluating every region's point for every
    pair and selecting, bit for bit: ties between triangles break the same way).
    """
    ab, ac, ap = B - A, C - A, P - A
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = P - B
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = P - C
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    # the region of each pair: the last test that holds wins (vertices over edges over face)
    region = np.zeros(P.shape[0], dtype=np.int8)
    region[(vc <= 0) & (d1 >= 0) & (d3 <= 0)] = 1
    region[(vb <= 0) & (d2 >= 0) & (d6 <= 0)] = 2
    region[(va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)] = 3
    region[(d1 <= 0) & (d2 <= 0)] = 4
    region[(d3 >= 0) & (d4 <= d3)] = 5
    region[(d6 >= 0) & (d5 <= d6)] = 6
    out = np.empty_like(P)
    with np.errstate(divide="ignore", invalid="ignore"):
        i = np.flatnonzero(region == 0)
        den = va[i] + vb[i] + vc[i]
        v = np.where(den != 0, vb[i] / den, 0.0)
        w = np.where(den != 0, vc[i] / den, 0.0)
        out[i] = A[i] + ab[i] * v[:, None] + ac[i] * w[:, None]
        i = np.flatnonzero(region == 1)
        e = d1[i] - d3[i]
        out[i] = A[i] + ab[i] * np.where(e != 0, d1[i] / e, 0.0)[:, None]
        i = np.flatnonzero(region == 2)
        e = d2[i] - d6[i]
        out[i] = A[i] + ac[i] * np.where(e != 0, d2[i] / e, 0.0)[:, None]
        i = np.flatnonzero(region == 3)
        e = (d4[i] - d3[i]) + (d5[i] - d6[i])
        t = np.where(e != 0, (d4[i] - d3[i]) / e, 0.0)
        out[i] = B[i] + (C[i] - B[i]) * t[:, None]
    for code, X in ((4, A), (5, B), (6, C)):
        i = np.flatnonzero(region == code)
        out[i] = X[i]
    return out

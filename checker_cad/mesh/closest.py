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
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v = np.where(den != 0, vb / den, 0.0)
        w = np.where(den != 0, vc / den, 0.0)
        out = A + ab * v[:, None] + ac * w[:, None]  # interior
        # edge regions
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(m_ab[:, None], A + ab * t_ab[:, None], out)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(m_ac[:, None], A + ac * t_ac[:, None], out)
        den_bc = (d4 - d3) + (d5 - d6)
        t_bc = np.where(den_bc != 0, (d4 - d3) / den_bc, 0.0)
        m_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out = np.where(m_bc[:, None], B + (C - B) * t_bc[:, None], out)
    # vertex regions
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], A, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], B, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], C, out)
    return out

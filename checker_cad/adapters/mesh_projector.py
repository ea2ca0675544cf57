"""Closest points on a triangle mesh (the input surface of a mesh file), vectorised.

:class:`MeshProjector` has the interface of :class:`~checker_cad.adapters.projector.BrepProjector`
(``project``, ``__call__``, ``distance``, ``project_to_boundary``, ``reference_for``) with
the mesh's boundary polyline(s) in the role of the B-rep's boundary curves.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from checker_cad.mesh.closest import closest_point_on_triangles, quads_to_triangles
from checker_cad.projection import Projection, ProjectorFn, boundary_reference

__all__ = ["MeshProjector"]


class MeshProjector:
    """Closest points on a triangle mesh (the input surface of a mesh file).

    Exact point-triangle distances against the triangles of the ``k`` nearest sample points
    (vectorised). Every triangle is sampled on a grid no coarser than the median edge length
    along both its length and its width, so long thin triangles (CAD STL exports) are found
    as reliably as regular ones. Normals are the triangle normals.

    Parameters
    ----------
    V : (n, 3) float64
    T : (t, 3) int64  (quads are split into two triangles)
    k : int
        Nearest sample points (candidate triangles) per point.
    """

    def __init__(self, V: np.ndarray, T: np.ndarray, *, k: int = 16) -> None:
        V = np.asarray(V, dtype=np.float64)
        T = np.asarray(T, dtype=np.int64)
        if T.shape[1] == 4:
            T = quads_to_triangles(T)
        self.V, self.T = V, T
        self.A, self.B, self.C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
        n = np.cross(self.B - self.A, self.C - self.A)
        self.N = n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        samples, self._sample_tri = _triangle_samples(self.A, self.B, self.C)
        self._tree = cKDTree(samples)
        self.k = int(min(k, len(samples)))
        self.bbox_diagonal = float(np.linalg.norm(V.max(0) - V.min(0)))
        # boundary polyline(s): triangle edges used once
        e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
        uniq, counts = np.unique(e, axis=0, return_counts=True)
        self.boundary_edges = uniq[counts == 1]
        if len(self.boundary_edges):
            S0, S1 = V[self.boundary_edges[:, 0]], V[self.boundary_edges[:, 1]]
            self._seg = (S0, S1)
            self._seg_tree = cKDTree(0.5 * (S0 + S1))
        self.curves = list(range(len(self.boundary_edges)))  # non-empty when there is a boundary

    def project(self, P: np.ndarray, **_: Any) -> Projection:
        """Closest points on the triangles (keyword options of the B-rep version are ignored)."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        if len(P) == 0:  # e.g. a mesh without interior vertices
            return Projection(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64),
                              np.zeros((0, 2)), np.zeros(0))
        _, near = self._tree.query(P, k=self.k)
        cand = self._sample_tri[near.reshape(len(P), -1)]
        Q = closest_point_on_triangles(
            np.repeat(P, cand.shape[1], axis=0),
            self.A[cand.ravel()],
            self.B[cand.ravel()],
            self.C[cand.ravel()],
        ).reshape(len(P), -1, 3)
        d = np.linalg.norm(Q - P[:, None, :], axis=2)
        j = np.argmin(d, axis=1)
        rows = np.arange(len(P))
        tri = cand[rows, j]
        foot = Q[rows, j]
        return Projection(foot, self.N[tri], tri, np.full((len(P), 2), np.nan), d[rows, j])

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pr = self.project(P)
        return pr.foot, pr.normal

    def distance(self, P: np.ndarray) -> np.ndarray:
        return self.project(P).distance

    def project_to_boundary(self, P: np.ndarray) -> Projection:
        """Closest points on the mesh's boundary polyline(s); normals of the nearest triangles."""
        if not len(self.boundary_edges):
            raise ValueError("the mesh is closed: it has no boundary to project onto")
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        k = int(min(8, len(self.boundary_edges)))
        _, cand = self._seg_tree.query(P, k=k)
        cand = cand.reshape(len(P), -1)
        S0, S1 = self._seg[0][cand], self._seg[1][cand]  # (p, k, 3)
        d = S1 - S0
        t = np.einsum("pkj,pkj->pk", P[:, None, :] - S0, d) / np.maximum(np.einsum("pkj,pkj->pk", d, d), 1e-300)
        Q = S0 + np.clip(t, 0.0, 1.0)[..., None] * d
        dist = np.linalg.norm(Q - P[:, None, :], axis=2)
        j = np.argmin(dist, axis=1)
        rows = np.arange(len(P))
        foot = Q[rows, j]
        return Projection(foot, self.project(foot).normal, cand[rows, j], np.full((len(P), 2), np.nan), dist[rows, j])

    def reference_for(
        self, boundary_mask: np.ndarray | None, V0: np.ndarray | None = None, *, tol: float = 1e-6
    ) -> ProjectorFn:
        """Same interface as :meth:`BrepProjector.reference_for` (boundary polyline snapping)."""
        return boundary_reference(self, boundary_mask, V0, tol=tol)


def _triangle_samples(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample points covering every triangle at about the median edge length, and their triangles.

    From the vertex opposite the shortest edge (the tip), ``nl`` steps along the length and
    ``nw`` across the width: slivers get many points along, few across.
    """
    P = np.stack([A, B, C], axis=1)  # (t, 3 corners, 3)
    opp = np.stack([np.linalg.norm(B - C, axis=1), np.linalg.norm(C - A, axis=1), np.linalg.norm(A - B, axis=1)], 1)
    h = max(0.5 * float(np.median(opp)), 1e-300)
    tip = np.argmin(opp, axis=1)
    rows = np.arange(len(A))
    T0 = P[rows, tip]
    T1 = P[rows, (tip + 1) % 3]
    T2 = P[rows, (tip + 2) % 3]
    length = np.maximum(np.linalg.norm(T1 - T0, axis=1), np.linalg.norm(T2 - T0, axis=1))
    nl = np.clip(np.ceil(length / h), 1, 256).astype(np.int64)
    nw = np.clip(np.ceil(opp.min(axis=1) / h), 1, 64).astype(np.int64)
    count = (nl + 1) * (nw + 1)
    tri = np.repeat(rows, count)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    local = np.arange(int(count.sum())) - np.repeat(start, count)
    i = local // (nw[tri] + 1)
    j = local % (nw[tri] + 1)
    u = (i / nl[tri])[:, None]
    w = (j / nw[tri])[:, None]
    base = T1[tri] + w * (T2[tri] - T1[tri])
    return T0[tri] + u * (base - T0[tri]), tri

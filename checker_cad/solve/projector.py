"""Closest-point projection onto a triangle mesh and onto polylines (numpy + scipy cKDTree).

Used by the closeness term (foot points refreshed every iteration) and by sliding boundary
vertices. The CAD layer may pass any other callable with the same signature
``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))``.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.spatial import cKDTree

from checker_cad.mesh.closest import closest_point_on_triangles, quads_to_triangles
from checker_cad.solve._bounds import max_under_bound

__all__ = ["TriangleMeshProjector", "PolylineProjector", "closest_point_on_triangles",
           "quads_to_triangles"]


#: point count from which :class:`TriangleMeshProjector` splits a query over threads
PARALLEL_MIN_POINTS = 4096
_N_THREADS = max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                        else (os.cpu_count() or 1), 4))
_POOL: list[ThreadPoolExecutor] = []


def _pool() -> ThreadPoolExecutor | None:
    """The module's thread pool (made on first use), or None on one core."""
    if _N_THREADS < 2:
        return None
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(_N_THREADS, thread_name_prefix="checker_cad-projector"))
    return _POOL[0]


class TriangleMeshProjector:
    """Project points onto a triangle (or quad) mesh.

    Candidates are the ``k`` triangles with the nearest centroids (cKDTree); the exact closest
    point on each candidate is computed and the nearest kept. The normal is that triangle's
    unit normal.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) or (m, 4) int64
        Triangles, or quads (split along their first diagonal).
    k : int
        Number of candidate triangles per point.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, k: int = 8) -> None:
        self.source = (V, F)  # the arrays it was made of (see :meth:`of`)
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        T = quads_to_triangles(F) if F.shape[1] == 4 else F
        self.A, self.B, self.C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
        nrm = np.cross(self.B - self.A, self.C - self.A)
        ln = np.linalg.norm(nrm, axis=1)
        keep = ln > 0
        self.A, self.B, self.C = self.A[keep], self.B[keep], self.C[keep]
        self.N = nrm[keep] / ln[keep, None]
        self.k = int(min(k, self.A.shape[0]))
        centroid = (self.A + self.B + self.C) / 3.0
        self.tree = cKDTree(centroid)
        # per triangle: its largest distance from the centroid (for the lower bounds of
        # _project, with a margin), and the size of the mesh (the margin's absolute part)
        self.radius = np.sqrt(np.max(np.stack([np.einsum("ij,ij->i", X - centroid, X - centroid)
                                               for X in (self.A, self.B, self.C)]), axis=0)
                              ) * (1.0 + 1e-9) if self.A.shape[0] else np.zeros(0)
        self.extent = (float(np.linalg.norm(np.ptp(np.concatenate([self.A, self.B, self.C]),
                                                   axis=0))) if self.A.shape[0] else 0.0)
        self.centroid = centroid
        #: the last query's points, their candidates and how far each may move with the same
        #: candidates (:meth:`_candidates`)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(cls, V: np.ndarray, F: np.ndarray, known: object = None) -> "TriangleMeshProjector":
        """The projector onto the mesh ``(V, F)``: ``known`` when it is one made of these very
        arrays (the closeness term's, reused by the report), else a new one."""
        if isinstance(known, cls) and known.source[0] is V and known.source[1] is F:
            return known
        return cls(V, F)

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``P (q, 3) -> (foot (q, 3), normal (q, 3))``.

        Large queries (``q >= PARALLEL_MIN_POINTS``) are split over threads: the kd-tree query
        and numpy's array operations release the GIL (measured 47 -> 23 ms for 10k points
        on 2 cores).
        """
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        pool = _pool() if P.shape[0] >= PARALLEL_MIN_POINTS else None
        dc, idx = self._candidates(P, pool)
        if pool is not None:
            parts = list(pool.map(self._project, np.array_split(P, _N_THREADS),
                                  np.array_split(dc, _N_THREADS),
                                  np.array_split(idx, _N_THREADS)))
            return (np.concatenate([f for f, _ in parts]), np.concatenate([n for _, n in parts]))
        return self._project(P, dc, idx)

    def _query(self, P: np.ndarray, pool: ThreadPoolExecutor | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``k`` nearest centroids of every point (kd-tree; over threads with ``pool``)
        and half the gap to the next one: ``dc, idx (q, k)``, ``margin (q,)``."""
        q, k = P.shape[0], self.k
        kq = k + 1 if k < self.A.shape[0] else k
        if pool is not None and q:
            parts = list(pool.map(lambda X: self.tree.query(X, k=kq),
                                  np.array_split(P, _N_THREADS)))
            dc = np.concatenate([d.reshape(-1, kq) for d, _ in parts])
            idx = np.concatenate([i.reshape(-1, kq) for _, i in parts])
        else:
            dc, idx = self.tree.query(P, k=kq)
            dc, idx = dc.reshape(q, kq), idx.reshape(q, kq)
        if kq > k:
            margin = 0.5 * (dc[:, k] - dc[:, k - 1]) * (1.0 - 1e-9) - 1e-12 * self.extent
        else:  # every triangle is a candidate: the set never changes
            margin = np.full(q, np.inf)
        return dc[:, :k], idx[:, :k], margin

    def _candidates(self, P: np.ndarray, pool: ThreadPoolExecutor | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest centroids of every point, nearest first: ``dc, idx (q, k)``.

        A point that moved less than its margin since the last query (half the gap between
        its k-th and (k+1)-th nearest centroid distances there) has the same k nearest: they
        are re-sorted by their distances to it instead of queried again. The closeness term
        projects the same vertices at every step, and they move less and less (10k points:
        the kd-tree query was 18 of the 30 ms of a projection).
        """
        q = P.shape[0]
        last = self._last
        if last is None or last[0].shape != P.shape or q == 0:
            dc, idx, margin = self._query(P, pool)
            self._last = (P.copy(), idx, margin)
            return dc, idx
        P0, idx0, margin0 = last
        d = P - P0
        stay = np.einsum("ij,ij->i", d, d) < np.square(np.maximum(margin0, 0.0))
        idx = idx0.copy()
        diff = P[:, None, :] - self.centroid[idx]
        dc = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        order = np.argsort(dc, axis=1, kind="stable")
        dc, idx = np.take_along_axis(dc, order, 1), np.take_along_axis(idx, order, 1)
        moved = np.flatnonzero(~stay)
        if moved.size:
            dm, im, mm = self._query(P[moved], pool if moved.size >= PARALLEL_MIN_POINTS else None)
            dc[moved], idx[moved] = dm, im
            P0, idx0, margin0 = P0.copy(), idx0.copy(), margin0.copy()
            P0[moved], idx0[moved], margin0[moved] = P[moved], im, mm
            self._last = (P0, idx0, margin0)
        return dc, idx

    def _project(self, P: np.ndarray, dc: np.ndarray | None = None,
                 idx: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The nearest of the ``k`` candidates of every point (``dc, idx``: their centroid
        distances and indices, nearest first; queried when not given).

        The candidate with the nearest centroid is projected first. Another is projected only
        where a lower bound of the distance to it, the larger of the distance to its plane and
        the distance to its centroid less its radius about the centroid, does not exceed that
        first distance (margin 1e-9 relative). The ones left out are strictly farther, so the
        result is that of projecting every candidate, bit for bit, with about half of the
        projections (10k points near the surface).
        """
        q, k = P.shape[0], self.k
        if dc is None or idx is None:
            dc, idx = self.tree.query(P, k=k)
        idx, dc = idx.reshape(q, k), dc.reshape(q, k)
        i0 = idx[:, 0]
        Q0 = closest_point_on_triangles(P, self.A[i0], self.B[i0], self.C[i0])
        d = np.full((q, k), np.inf)
        d[:, 0] = np.einsum("ij,ij->i", Q0 - P, Q0 - P)
        foot = Q0
        if k > 1:
            rest = idx[:, 1:]
            plane = np.abs(np.einsum("ijk,ijk->ij", P[:, None, :] - self.A[rest], self.N[rest]))
            low = np.maximum(plane, dc[:, 1:] - self.radius[rest])
            reach = np.sqrt(d[:, 0]) * (1.0 + 1e-9) + 1e-9 * self.extent
            rows, cols = np.nonzero(low <= reach[:, None])
            if rows.size:
                t = rest[rows, cols]
                Pr = P[rows]
                Q = closest_point_on_triangles(Pr, self.A[t], self.B[t], self.C[t])
                d[rows, cols + 1] = np.einsum("ij,ij->i", Q - Pr, Q - Pr)
                pos = np.zeros((q, k), dtype=np.int64)
                pos[rows, cols + 1] = np.arange(rows.shape[0])
        best = np.argmin(d, axis=1)
        moved = np.flatnonzero(best > 0)
        if moved.size:
            foot = Q0.copy()
            foot[moved] = Q[pos[moved, best[moved]]]
        return foot, self.N[idx[np.arange(q), best]]

    def distance(self, P: np.ndarray) -> np.ndarray:
        """Distance of each point to the mesh: ``(q, 3) -> (q,)``."""
        foot, _ = self(P)
        return np.linalg.norm(np.asarray(P).reshape(-1, 3) - foot, axis=1)

    def max_distance(self, P: np.ndarray) -> float:
        """``distance(P).max()`` (0 for no points), without projecting every point fully.

        The distance to the triangle of the nearest centroid bounds each point's distance from
        above. The points are projected fully in order of that bound, and no further once the
        bound falls to the largest distance found: a point left out cannot exceed it, so the
        result equals ``distance(P).max()``. At 10k points: 10 ms instead of 35-45 ms.
        """
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        q = P.shape[0]
        if q == 0:
            return 0.0
        _, i1 = self.tree.query(P, k=1)
        Q1 = closest_point_on_triangles(P, self.A[i1], self.B[i1], self.C[i1])
        bound = np.linalg.norm(P - Q1, axis=1)
        return max_under_bound(bound, lambda idx: float(self.distance(P[idx]).max()),
                               max(64, q // 64))


class PolylineProjector:
    """Project points onto a set of segments (e.g. the boundary edges of the input mesh).

    Parameters
    ----------
    V : (n, 3) float64
    E : (s, 2) int64
        Segments as vertex pairs.
    k : int
        Candidate segments per point (nearest midpoints).
    """

    def __init__(self, V: np.ndarray, E: np.ndarray, k: int = 6) -> None:
        V = np.asarray(V, dtype=np.float64)
        E = np.asarray(E, dtype=np.int64)
        self.A, self.B = V[E[:, 0]], V[E[:, 1]]
        self.k = int(min(k, E.shape[0]))
        self.tree = cKDTree((self.A + self.B) / 2.0)

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``P (q, 3) -> (foot (q, 3), unit tangent (q, 3))``."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        _, idx = self.tree.query(P, k=self.k)
        idx = idx.reshape(P.shape[0], self.k)
        t = idx.ravel()
        A, B = self.A[t], self.B[t]
        Pr = np.repeat(P, self.k, axis=0)
        ab = B - A
        ll = np.einsum("ij,ij->i", ab, ab)
        s = np.clip(np.einsum("ij,ij->i", Pr - A, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
        Q = A + ab * s[:, None]
        d = np.einsum("ij,ij->i", Q - Pr, Q - Pr).reshape(-1, self.k)
        best = np.argmin(d, axis=1)
        rows = np.arange(P.shape[0])
        foot = Q.reshape(-1, self.k, 3)[rows, best]
        tan = ab.reshape(-1, self.k, 3)[rows, best]
        tan = tan / np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-300)
        return foot, tan

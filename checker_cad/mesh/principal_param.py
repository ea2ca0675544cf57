"""A principal parametrisation of a triangulated surface patch and its 45-degree quad lattice.

Planar white faces need control-mesh diagonals along the principal curvature directions
(paper Sec. 3.3). Given a triangulation of a surface patch and its principal directions, this
module

1. combs the two line fields into vector fields (:func:`comb_directions`) and finds the
   triangles where that is impossible (:func:`line_field_singularities`: umbilics, index 1/2);
2. solves two sparse least-squares problems for scalar functions ``a, b`` with ``grad a``
   along the first and ``grad b`` along the second principal direction
   (:func:`principal_parametrisation`);
3. turns the pair by 45 degrees, ``s, t = (a +- b) / (sqrt(2) L)``, so that the cells of the
   integer lattice of ``(s, t)`` are quads of edge length about ``L`` whose diagonals are
   chords of curvature lines, and extracts them up to the patch boundary
   (:func:`extract_lattice`): lattice cells that reach past the boundary have their outer
   corners moved onto it, so the quads cover the patch and the boundary vertices lie on the
   boundary polyline.

Pure numpy/scipy; the CAD side (sampling a B-rep face, exact frames, snapping onto the
boundary curves) is :mod:`checker_cad.adapters.principal_remesh`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = [
    "LatticeMesh",
    "triangle_gradients",
    "comb_directions",
    "line_field_singularities",
    "principal_parametrisation",
    "smooth_direction_field",
    "extract_lattice",
    "boundary_loop_edges",
    "finish_cells",
]

#: a lattice vertex closer than this (lattice units) to the boundary is moved onto it
SNAP_DISTANCE = 0.5
#: snapped vertices closer than this (lattice units) along the boundary are merged
MERGE_DISTANCE = 0.3
#: edge weight of :func:`smooth_direction_field` (the trusted vertices have weight 1)
SMOOTHNESS = 1.0
#: cells whose (s, t) area falls below this fraction of a full cell are dropped
MIN_CELL_AREA = 0.2


def triangle_gradients(X: NDArray[np.float64], T: NDArray[np.int64]) -> tuple[sp.csr_matrix, NDArray, NDArray]:
    """Per-triangle gradient operator of piecewise-linear functions.

    Parameters
    ----------
    X : (n, 3) float64
        Vertex positions.
    T : (t, 3) int64
        Triangles.

    Returns
    -------
    G : (3 t, n) sparse float64
        ``(G f)[3 k : 3 k + 3]`` is the gradient of ``f`` on triangle ``k`` (in its plane).
    area : (t,) float64
    normal : (t, 3) float64
        Unit triangle normals.
    """
    p0, p1, p2 = X[T[:, 0]], X[T[:, 1]], X[T[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    dbl = np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    n = n / dbl[:, None]
    rows, cols, vals = [], [], []
    r = np.arange(len(T)) * 3
    for i, (pj, pk) in enumerate(((p1, p2), (p2, p0), (p0, p1))):
        g = np.cross(n, pk - pj) / dbl[:, None]  # gradient of the hat function of vertex i
        for c in range(3):
            rows.append(r + c)
            cols.append(T[:, i])
            vals.append(g[:, c])
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * len(T), len(X)))
    return G, 0.5 * dbl, n


def _vertex_graph(T: NDArray[np.int64], n: int) -> sp.csr_matrix:
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return (A + A.T).tocsr()


def comb_directions(T: NDArray[np.int64], d: NDArray[np.float64], weight: NDArray[np.float64] | None = None
                    ) -> NDArray[np.float64]:
    """Give a per-vertex line field consistent signs (a vector field) by a breadth-first sweep.

    Parameters
    ----------
    T : (t, 3) int64
    d : (n, 3) float64
        Unit directions, defined up to sign.
    weight : (n,) float64, optional
        Confidence (e.g. the anisotropy ``|k1 - k2|``); the sweep starts at the most
        confident vertex and visits confident vertices first.

    Returns
    -------
    (n, 3) float64
        ``d`` with signs flipped so that neighbours agree (``d_i . d_j > 0``) along the sweep
        tree. Around a singularity no choice agrees everywhere; see
        :func:`line_field_singularities`.
    """
    n = len(d)
    out = d.copy()
    w = np.ones(n) if weight is None else np.asarray(weight, float)
    A = _vertex_graph(T, n)
    seen = np.zeros(n, dtype=bool)
    for start in np.argsort(-w):
        if seen[start]:
            continue
        seen[start] = True
        queue = deque([int(start)])
        while queue:
            i = queue.popleft()
            nb = A.indices[A.indptr[i]:A.indptr[i + 1]]
            nb = nb[~seen[nb]]
            if nb.size == 0:
                continue
            flip = out[nb] @ out[i] < 0
            out[nb[flip]] *= -1
            seen[nb] = True
            queue.extend(nb[np.argsort(-w[nb])].tolist())
    return out


def smooth_direction_field(T: NDArray[np.int64], d: NDArray[np.float64], normal: NDArray[np.float64],
                           weight: NDArray[np.float64], *, smoothness: float = SMOOTHNESS) -> NDArray[np.float64]:
    """A combed direction field kept where it is trusted and interpolated smoothly where it is not.

    Minimises ``sum_i w_i |z_i - d_i|^2 + smoothness * sum_(i,j) |z_i - z_j|^2`` over the
    vertex vectors ``z`` (edges of the triangulation), then projects each ``z_i`` onto its
    tangent plane and normalises it. Where ``w`` vanishes (near an umbilic, where the
    principal directions are noise) ``z`` is the harmonic interpolation of its surroundings.

    Parameters
    ----------
    T : (t, 3) int64
    d : (n, 3) float64
        Combed (sign-consistent) unit directions; zero rows where undefined.
    normal : (n, 3) float64
        Unit surface normals.
    weight : (n,) float64
        Trust in ``d`` (``>= 0``; 1 keeps ``d`` nearly exactly).
    smoothness : float
        Weight of the edge differences.

    Returns
    -------
    (n, 3) float64
        Unit tangent directions.
    """
    n = len(d)
    A = _vertex_graph(T, n)
    A.data[:] = 1.0
    Lap = sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A
    w = np.asarray(weight, float) + 1e-9
    Z = spla.factorized((sp.diags(w) + smoothness * Lap).tocsc())
    out = np.stack([Z(w * d[:, c]) for c in range(3)], axis=1)
    out -= np.einsum("ij,ij->i", out, normal)[:, None] * normal
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)


def line_field_singularities(uv: NDArray[np.float64], T: NDArray[np.int64], theta: NDArray[np.float64]
                             ) -> NDArray[np.int64]:
    """Triangles around which a line field turns (index +-1/2: an umbilic in its interior).

    Parameters
    ----------
    uv : (n, 2) float64
        A flat chart of the patch (the UV domain); the index is measured in it.
    T : (t, 3) int64
        Triangles, counter-clockwise in ``uv``.
    theta : (n,) float64
        Angle of the line field at each vertex, in the chart (defined modulo pi).

    Returns
    -------
    (k,) int64
        Indices of the triangles with non-zero index.
    """
    del uv  # the chart is flat: no connection angle enters the winding
    two = 2.0 * theta[T]
    turn = np.zeros(len(T))
    for i, j in ((0, 1), (1, 2), (2, 0)):
        turn += np.angle(np.exp(1j * (two[:, j] - two[:, i])))
    return np.flatnonzero(np.abs(turn) > np.pi)


def principal_parametrisation(
    X: NDArray[np.float64],
    T: NDArray[np.int64],
    d1: NDArray[np.float64],
    d2: NDArray[np.float64],
    *,
    weight: NDArray[np.float64] | None = None,
    scale_weight: float = 0.01,
    rounds: int = 4,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Functions ``a, b`` with ``grad a`` along ``d1`` and ``grad b`` along ``d2``.

    Minimises, for ``a`` (and likewise for ``b`` with ``d1, d2`` swapped),
    ``sum_t A_t [w_t (grad a . d2)^2 + scale_weight (grad a . d1 - m_t)^2]``
    with ``a = 0`` at vertex 0: the first term makes the level sets of ``a`` follow ``d2``
    (so ``grad a`` is along ``d1``), the second fixes the magnitude. ``m_t = 1`` in the first
    round; each further round takes ``m_t`` from the previous solution (averaged over the
    triangle's neighbours), so that the magnitude term stops pulling against the directions
    where curvature lines fan out.

    Parameters
    ----------
    X : (n, 3) float64
    T : (t, 3) int64
    d1, d2 : (t, 3) float64
        Combed (sign-consistent) orthonormal tangent directions per triangle.
    weight : (t,) float64, optional
        Per-triangle confidence in the directions (default 1).
    scale_weight : float
        Weight of the magnitude term relative to the direction term.
    rounds : int
        Solves per function (>= 1).

    Returns
    -------
    a, b : (n,) float64
    """
    G, area, _ = triangle_gradients(X, T)
    t = len(T)
    w = np.ones(t) if weight is None else np.asarray(weight, float)
    sa = np.sqrt(area)
    avg = _triangle_averaging(T, len(X))

    def directional(d: NDArray[np.float64]) -> sp.csr_matrix:
        D = sp.csr_matrix((d.ravel(), (np.repeat(np.arange(t), 3), np.arange(3 * t))), shape=(t, 3 * t))
        return (D @ G).tocsr()

    Gd1, Gd2 = directional(d1), directional(d2)
    out = []
    for along, across in ((Gd1, Gd2), (Gd2, Gd1)):
        M = sp.vstack([sp.diags(sa * np.sqrt(w)) @ across,
                       sp.diags(sa * np.sqrt(scale_weight)) @ along]).tocsc()[:, 1:]
        solve = spla.factorized((M.T @ M).tocsc())
        m = np.ones(t)
        x = np.zeros(len(X))
        for _ in range(max(int(rounds), 1)):
            rhs = np.concatenate([np.zeros(t), sa * np.sqrt(scale_weight) * m])
            x = np.concatenate([[0.0], solve(M.T @ rhs)])
            m = np.maximum(avg @ (along @ x), 1e-3 * np.abs(along @ x).mean())
        out.append(x)
    return out[0], out[1]


def _triangle_averaging(T: NDArray[np.int64], n: int) -> sp.csr_matrix:
    """``(t, t)`` operator: mean over the triangles sharing a vertex with each triangle."""
    t = len(T)
    VT = sp.csr_matrix((np.ones(3 * t), (T.ravel(), np.repeat(np.arange(t), 3))), shape=(n, t))
    A = (VT.T @ VT).tocsr()
    A.data[:] = 1.0
    return sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A


def boundary_loop_edges(T: NDArray[np.int64]) -> NDArray[np.int64]:
    """Directed boundary edges ``(i, j)`` of a triangulation (the triangles on their left).

    Returns
    -------
    (e, 2) int64
    """
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    key = np.minimum(e[:, 0], e[:, 1]) * (int(T.max()) + 1) + np.maximum(e[:, 0], e[:, 1])
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    return e[cnt[inv] == 1]


@dataclass(frozen=True)
class LatticeMesh:
    """Quads extracted from the ``(s, t)`` lattice of a triangulated patch.

    Vertices are given by where they sit in the triangulation, so that the caller can
    evaluate them exactly on its surface.

    Attributes
    ----------
    F : (m, 4) int64
        Quads, counter-clockwise in ``(s, t)``.
    st : (k, 2) float64
        Lattice coordinates of the vertices.
    tri : (k,) int64
        Triangle holding each vertex (-1 for boundary vertices).
    bary : (k, 3) float64
        Barycentric coordinates in ``tri`` (for boundary vertices: weights on the boundary
        edge's two ends in columns 0, 1 and 0 in column 2).
    edge : (k, 2) int64
        The boundary edge (triangulation vertices) of a boundary vertex, ``(-1, -1)`` else.
    on_boundary : (k,) bool
        The vertex was moved onto the patch boundary.
    n_dropped : int
        Cells left out because they had degenerated.
    """

    F: NDArray[np.int64]
    st: NDArray[np.float64]
    tri: NDArray[np.int64]
    bary: NDArray[np.float64]
    edge: NDArray[np.int64]
    on_boundary: NDArray[np.bool_]
    n_dropped: int

    def weights(self, T: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Triangulation vertex indices ``(k, 3)`` and weights ``(k, 3)`` of every vertex."""
        idx = np.where(self.tri[:, None] >= 0, T[np.maximum(self.tri, 0)], 0)
        idx[self.on_boundary, :2] = self.edge[self.on_boundary]
        idx[self.on_boundary, 2] = self.edge[self.on_boundary, 0]
        return idx, self.bary


def _locate(st: NDArray[np.float64], T: NDArray[np.int64]) -> dict[tuple[int, int], tuple[int, NDArray]]:
    """Integer points of the ``(s, t)`` image of the triangulation: ``(i, j) -> (tri, bary)``."""
    P = st[T]  # (t, 3, 2)
    lo, hi = np.ceil(P.min(axis=1) - 1e-12).astype(np.int64), np.floor(P.max(axis=1) + 1e-12).astype(np.int64)
    span = np.maximum(hi - lo + 1, 0)
    found: dict[tuple[int, int], tuple[int, NDArray]] = {}
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    for di in range(int(span[:, 0].max(initial=0))):
        for dj in range(int(span[:, 1].max(initial=0))):
            k = np.flatnonzero((span[:, 0] > di) & (span[:, 1] > dj) & (np.abs(det) > 1e-300))
            q = np.stack([lo[k, 0] + di, lo[k, 1] + dj], axis=1).astype(np.float64) - P[k, 0]
            l1 = (q[:, 0] * e2[k, 1] - q[:, 1] * e2[k, 0]) / det[k]
            l2 = (e1[k, 0] * q[:, 1] - e1[k, 1] * q[:, 0]) / det[k]
            ok = (l1 >= -1e-10) & (l2 >= -1e-10) & (l1 + l2 <= 1 + 1e-10)
            for kk, a1, a2 in zip(k[ok].tolist(), l1[ok].tolist(), l2[ok].tolist()):
                key = (int(lo[kk, 0] + di), int(lo[kk, 1] + dj))
                if key not in found:
                    found[key] = (kk, np.array([1.0 - a1 - a2, a1, a2]))
    return found


class _Boundary:
    """Closest points on the boundary polyline of the ``(s, t)`` image."""

    def __init__(self, st: NDArray[np.float64], edges: NDArray[np.int64]) -> None:
        self.edges = edges
        self.a, self.b = st[edges[:, 0]], st[edges[:, 1]]
        self.tree = cKDTree(0.5 * (self.a + self.b))
        self.k = min(12, len(edges))

    def closest(self, Q: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """Distance ``(q,)``, boundary edge index ``(q,)`` and parameter ``(q,)`` on it."""
        _, cand = self.tree.query(Q, k=self.k)
        cand = cand.reshape(len(Q), -1)
        a, b = self.a[cand], self.b[cand]
        ab = b - a
        tau = np.clip(np.einsum("qkc,qkc->qk", Q[:, None] - a, ab) / np.maximum(np.einsum("qkc,qkc->qk", ab, ab), 1e-300), 0, 1)
        dist = np.linalg.norm(a + tau[..., None] * ab - Q[:, None], axis=2)
        best = dist.argmin(axis=1)
        r = np.arange(len(Q))
        return dist[r, best], cand[r, best], tau[r, best]


def _merge_close(P: NDArray[np.float64], radius: float, unit: NDArray[np.float64] | None = None
                 ) -> NDArray[np.int64]:
    """Union-find representative of each point, merging points closer than ``radius`` (times the
    mean of the two points' ``unit``, when given)."""
    parent = np.arange(len(P))
    u = np.ones(len(P)) if unit is None else np.asarray(unit, float)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in cKDTree(P).query_pairs(radius * float(u.max(initial=1.0))) if len(P) > 1 else ():
        if np.linalg.norm(P[i] - P[j]) >= radius * 0.5 * (u[i] + u[j]):
            continue
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    return np.array([root(i) for i in range(len(P))], dtype=np.int64)


def _cell_area(Q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed shoelace area of ``(m, 4, 2)`` quads."""
    x, y = Q[..., 0], Q[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def _rel_area(F: NDArray[np.int64], pos: NDArray[np.float64], unit: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """Signed areas of cells ``F (m, 4)`` in units of the local cell size ``unit`` (per vertex;
    None: ``pos`` is in lattice units already)."""
    a = _cell_area(pos[F])
    return a if unit is None else a / np.mean(unit[F], axis=1) ** 2


def _quad_boundary_edges(F: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Boundary edges ``(e, 2)`` of a quad mesh and the number of them per face ``(m,)``."""
    e = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    n = int(F.max()) + 1
    key = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    is_b = cnt[inv] == 1
    return e[is_b], is_b.reshape(-1, 4).sum(axis=1)


def extract_lattice(
    st: NDArray[np.float64],
    T: NDArray[np.int64],
    *,
    corners: NDArray[np.int64] | None = None,
    max_passes: int = 4,
) -> LatticeMesh:
    """Quads of the integer ``(s, t)`` lattice over a triangulated patch, up to its boundary.

    Lattice points farther than :data:`SNAP_DISTANCE` inside the boundary are *interior*; every
    lattice cell with an interior corner is kept, and its other corners are moved to their
    closest points on the boundary polyline (merged when closer than :data:`MERGE_DISTANCE`,
    and the nearest one moved onto each patch corner). Cells that degenerate (below
    :data:`MIN_CELL_AREA`, repeated or folded corners) and "ears" (three boundary edges) are
    dropped; interior vertices that this leaves on the mesh boundary are moved onto the patch
    boundary too, for at most ``max_passes`` passes.

    Parameters
    ----------
    st : (n, 2) float64
        Lattice coordinates of the triangulation vertices (an orientation-preserving,
        fold-free map of the patch).
    T : (t, 3) int64
    corners : (c,) int64, optional
        Triangulation vertices at the patch's corners.
    max_passes : int

    Returns
    -------
    LatticeMesh
    """
    found = _locate(st, T)
    bnd = _Boundary(st, boundary_loop_edges(T))
    keys = np.array(sorted(found), dtype=np.int64).reshape(-1, 2)
    dist = bnd.closest(keys.astype(np.float64))[0] if len(keys) else np.zeros(0)
    inner = {tuple(k): i for i, k in enumerate(keys[dist > SNAP_DISTANCE].tolist())}
    ik = np.array(list(inner), dtype=np.int64).reshape(-1, 2)
    cells = np.unique(np.concatenate([ik - o for o in ((0, 0), (1, 0), (0, 1), (1, 1))]), axis=0)
    off = np.array([(0, 0), (1, 0), (1, 1), (0, 1)])
    ck = cells[:, None, :] + off[None]  # (m, 4, 2) corner keys
    uniq, inv = np.unique(ck.reshape(-1, 2), axis=0, return_inverse=True)
    is_in = np.array([tuple(k) in inner for k in uniq.tolist()], dtype=bool)
    # vertices: interior lattice points as they are, the others on the boundary
    pos = uniq.astype(np.float64)
    tri = np.full(len(uniq), -1, dtype=np.int64)
    bary = np.zeros((len(uniq), 3))
    for v in np.flatnonzero(is_in).tolist():
        tri[v], bary[v] = found[tuple(uniq[v].tolist())]
    return finish_cells(inv.reshape(-1, 4), pos, is_in, tri, bary, st, bnd, corners=corners,
                        max_passes=max_passes)


def finish_cells(F: NDArray[np.int64], pos: NDArray[np.float64], is_in: NDArray[np.bool_],
                 tri: NDArray[np.int64], bary: NDArray[np.float64], st: NDArray[np.float64],
                 bnd: "_Boundary", *, corners: NDArray[np.int64] | None = None,
                 max_passes: int = 4, unit: NDArray[np.float64] | None = None) -> LatticeMesh:
    """Lattice cells up to the boundary: the non-interior corners moved onto it, then merged,
    absorbed, split and evened out (the boundary layer of :func:`extract_lattice`).

    Parameters
    ----------
    F : (m, 4) int64
        Cells (counter-clockwise in ``pos``), each with at least one interior corner.
    pos : (k, 2) float64
        A planar chart of the vertices, in lattice units (the ``(s, t)`` lattice itself, or
        any chart of about unit cells).
    is_in : (k,) bool
        Interior vertices (kept where they are); the others are moved onto the boundary.
    tri, bary : (k,) int64, (k, 3) float64
        Where the interior vertices sit in the triangulation (modified in place).
    st : (n, 2) float64
        The triangulation vertices in the same chart as ``pos``.
    bnd : _Boundary
        The boundary polyline of ``st``.
    corners : (c,) int64, optional
    max_passes : int
    unit : (k,) float64, optional
        The local cell size in ``pos`` units at each vertex, where ``pos`` is not in lattice
        units (the area and merge thresholds are taken relative to it).

    Returns
    -------
    LatticeMesh
    """
    pos = pos.copy()
    edge = np.full((len(pos), 2), -1, dtype=np.int64)
    out = np.flatnonzero(~is_in)
    _snap(out, pos, bary, edge, bnd)
    pinned = _snap_corners(out, pos, bary, edge, st, bnd, corners)
    on_b = ~is_in
    n_cells = len(F)
    for _ in range(max_passes):
        F = _merge_boundary(F, pos, on_b, unit)
        F = _drop_bad_cells(_absorb_triangles(F, pos, on_b, pinned, unit), pos, unit)
        if len(F) == 0:
            break
        be, nb = _quad_boundary_edges(F)
        exposed = np.setdiff1d(np.unique(be), np.flatnonzero(on_b))
        ears = nb >= 3
        if exposed.size == 0 and not ears.any():
            break
        F = F[~ears]
        if exposed.size:
            _snap(exposed, pos, bary, edge, bnd)
            tri[exposed] = -1
            on_b[exposed] = True
    F = _drop_bad_cells(_absorb_triangles(_merge_boundary(F, pos, on_b, unit), pos, on_b, pinned, unit), pos, unit)
    F = _drop_bad_cells(_absorb_triangles(_split_half_cells(F, pos, on_b, pinned, unit), pos, on_b, pinned, unit), pos, unit)
    F = _remove_doublets(_merge_half_cells(F, pos, on_b, pinned, unit), pos, on_b, unit)
    _even_boundary(F, pos, bary, edge, on_b, pinned, bnd, unit=unit)
    used, F = np.unique(F, return_inverse=True)
    F = F.reshape(-1, 4)
    return LatticeMesh(F, pos[used], tri[used], bary[used], edge[used], on_b[used], n_cells - len(F))


def _merge_boundary(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                    unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Replace boundary vertices closer than :data:`MERGE_DISTANCE` by one of them in ``F``."""
    rows = np.flatnonzero(on_b)
    if rows.size < 2:
        return F
    rep = np.arange(len(pos))
    rep[rows] = rows[_merge_close(pos[rows], MERGE_DISTANCE, None if unit is None else unit[rows])]
    return rep[F]


def _snap(rows: NDArray[np.int64], pos: NDArray, bary: NDArray, edge: NDArray, bnd: _Boundary) -> None:
    """Move lattice vertices ``rows`` to their closest boundary points (in place)."""
    if rows.size == 0:
        return
    _, e, tau = bnd.closest(pos[rows])
    pos[rows] = bnd.a[e] + tau[:, None] * (bnd.b[e] - bnd.a[e])
    bary[rows] = np.stack([1.0 - tau, tau, np.zeros_like(tau)], axis=1)
    edge[rows] = bnd.edges[e]


def _snap_corners(rows: NDArray[np.int64], pos: NDArray, bary: NDArray, edge: NDArray,
                  st: NDArray, bnd: _Boundary, corners: NDArray[np.int64] | None) -> set[int]:
    """Put the boundary vertex nearest to each patch corner exactly on it (in place); the set of
    the vertices so pinned."""
    pinned: set[int] = set()
    if corners is None or len(corners) == 0 or rows.size == 0:
        return pinned
    tree = cKDTree(pos[rows])
    for c in np.asarray(corners, dtype=np.int64).tolist():
        d, k = tree.query(st[c])
        if d > 1.0:
            continue
        v = rows[k]
        e = np.flatnonzero(bnd.edges[:, 0] == c)
        if e.size == 0:
            continue
        pos[v] = st[c]
        bary[v] = (1.0, 0.0, 0.0)
        edge[v] = bnd.edges[e[0]]
        pinned.add(int(v))
    return pinned


def _absorb_triangles(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                      pinned: set[int], unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Merge each boundary cell that has collapsed into a triangle into its neighbour.

    Where the boundary crosses a lattice row obliquely (a *step* of the staircase), two snapped
    corners of one cell merge and leave a triangle ``(a, c, v)`` with ``a, c`` on the boundary.
    Dropping it would expose ``v``, snap it, and collapse the next cell: a cascade that ends
    in a notch (a boundary vertex in one cell, between collinear boundary edges, whose white
    face is degenerate). Instead, when the boundary vertex ``c`` belongs to the triangle and
    one other cell ``(v, c, d, w)`` only, the two become the quad ``(a, d, w, v)``: ``c`` is
    removed and ``v`` becomes an interior vertex of valence 3.

    Parameters
    ----------
    F : (m, 4) int64
        Cells; a triangle repeats one corner.
    pos : (k, 2) float64
    on_b : (k,) bool
    pinned : set of int
        Vertices on patch corners (never removed).

    Returns
    -------
    (m', 4) int64
    """
    F = F.copy()
    alive = np.ones(len(F), dtype=bool)
    cells_of: dict[int, list[int]] = {}
    for k, f in enumerate(F.tolist()):
        for v in set(f):
            cells_of.setdefault(v, []).append(k)
    for k, f in enumerate(F.tolist()):
        ring = [v for j, v in enumerate(f) if v != f[j - 1]]
        if not alive[k] or len(ring) != 3 or int(on_b[ring].sum()) != 2:
            continue
        i = next(j for j in range(3) if not on_b[ring[j]])
        v, a_, c_ = ring[i], ring[(i + 1) % 3], ring[(i + 2) % 3]  # ccw (v, a, c)
        for a, c, back in ((a_, c_, False), (c_, a_, True)):
            if c in pinned:
                continue
            other = [q for q in cells_of.get(c, []) if q != k and alive[q]]
            if len(other) != 1:
                continue
            g = F[other[0]].tolist()
            j = g.index(c)
            # the shared edge (c, v) runs the other way in the neighbour: v just before
            # (triangle edge c -> v) or just after (v -> c) c
            if not back and g[j - 1] != v or back and g[(j + 1) % 4] != v:
                continue
            quad = g[:j] + [a] + g[j + 1:]
            if _rel_area(np.array(quad)[None], pos, unit)[0] <= MIN_CELL_AREA or len(set(quad)) != 4:
                continue
            F[other[0]] = quad
            alive[k] = False
            cells_of.setdefault(a, []).append(other[0])
            break
    return F[alive]


def _drop_bad_cells(F: NDArray[np.int64], pos: NDArray[np.float64],
                    unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Drop cells with repeated corners, or an ``(s, t)`` area below :data:`MIN_CELL_AREA`."""
    distinct = np.array([len(set(f)) == 4 for f in F.tolist()], dtype=bool) if len(F) else np.zeros(0, bool)
    area = _rel_area(F, pos, unit) if len(F) else np.zeros(0)
    return F[distinct & (area > MIN_CELL_AREA)]


#: a boundary vertex in one cell whose boundary edges meet at more than this (degrees, in the
#: lattice chart) lies on a straight run: its cell is a *half cell*
STRAIGHT_DEG = 150.0


def _half_cells(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                pinned: set[int]) -> dict[int, int]:
    """Cells cut in half by the boundary: ``cell -> index of its lone boundary corner``.

    A lattice running at 45 degrees to the boundary leaves, along it, cells ``(p, c, p', q)``
    whose corner ``c`` was snapped onto the straight segment between ``p`` and ``p'``: ``c`` is
    in that cell only and its angle is about 180 degrees, so its white face would be a
    degenerate (collinear) triangle.
    """
    count = np.bincount(F.ravel(), minlength=len(pos))
    out: dict[int, int] = {}
    for k, f in enumerate(F.tolist()):
        for j, c in enumerate(f):
            p, pn, q = f[j - 1], f[(j + 1) % 4], f[(j + 2) % 4]
            if c in pinned or count[c] != 1 or not (on_b[c] and on_b[p] and on_b[pn]) or on_b[q]:
                continue
            a, b = pos[p] - pos[c], pos[pn] - pos[c]
            cosang = a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300)
            if cosang < np.cos(np.radians(STRAIGHT_DEG)):
                out[k] = j
    return out


def _split_half_cells(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                      pinned: set[int], unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Re-cut each "diamond" between two half cells so that no boundary vertex is in one cell only.

    A diamond ``(t, a, r, b)`` touches the boundary at its tip ``t``, and its edges ``t-a`` and
    ``b-t`` are shared with half cells ``U1 = (t, c1, p1, a)`` and ``U2 = (p2, c2, t, b)``
    (see :func:`_half_cells`). Cutting the diamond along ``r-t`` and each half cell from its
    apex to ``c`` gives two quads ``(t, c1, a, r)`` and ``(r, b, c2, t)``: every boundary
    vertex is then in two cells, ``r`` gets valence 5 and ``a, b`` valence 3. A half cell with
    only one such diamond keeps its other half as a triangle, for :func:`_absorb_triangles`.

    Returns
    -------
    (m', 4) int64
        Cells; leftover halves are triangles (one corner repeated).
    """
    half = _half_cells(F, pos, on_b, pinned)
    if not half:
        return F
    owner = {(f[j], f[(j + 1) % 4]): k for k, f in enumerate(F.tolist()) for j in range(4)}
    count = np.bincount(F.ravel(), minlength=len(pos))
    used_half: dict[int, set[str]] = {}
    new: list[list[int]] = []
    dead: set[int] = set()
    for k, f in enumerate(F.tolist()):
        if k in half:
            continue
        for j, t in enumerate(f):
            a, r, b = f[(j + 1) % 4], f[(j + 2) % 4], f[(j + 3) % 4]
            if t in pinned or not on_b[t] or count[t] != 3 or on_b[a] or on_b[b] or on_b[r]:
                continue
            u1, u2 = owner.get((a, t)), owner.get((t, b))
            if u1 not in half or u2 not in half or u1 == u2:
                continue
            g1, g2 = F[u1].tolist(), F[u2].tolist()
            c1, c2 = g1[half[u1]], g2[half[u2]]
            # t is p (before c1) in U1 and p' (after c2) in U2
            if g1[half[u1] - 1] != t or g2[(half[u2] + 1) % 4] != t:
                continue
            quads = [[t, c1, a, r], [r, b, c2, t]]
            if min(_rel_area(np.array(q)[None], pos, unit)[0] for q in quads) <= 0.1 * MIN_CELL_AREA:
                continue
            new.extend(quads)
            dead.add(k)
            used_half.setdefault(u1, set()).add("left")
            used_half.setdefault(u2, set()).add("right")
            break
    for u, sides in used_half.items():
        dead.add(u)
        if len(sides) == 2:
            continue
        g, j = F[u].tolist(), half[u]
        p, c, pn, q = g[j - 1], g[j], g[(j + 1) % 4], g[(j + 2) % 4]
        new.append([c, pn, q, q] if "left" in sides else [p, c, q, q])
    keep = np.array([k not in dead for k in range(len(F))], dtype=bool)
    return np.concatenate([F[keep], np.asarray(new, dtype=np.int64).reshape(-1, 4)])


def _remove_doublets(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                     unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Merge the two cells around each interior vertex that is in two cells only (a *doublet*).

    Cells ``(v, x, a, y)`` and ``(v, y, b, x)`` become ``(x, a, y, b)``; ``v`` (a vertex between
    two straight edges, left where a half-cell split meets a patch corner) drops out.
    """
    count = np.bincount(F.ravel(), minlength=len(pos))
    alive = np.ones(len(F), dtype=bool)
    rows = F.tolist()
    for v in np.flatnonzero((count == 2) & ~on_b).tolist():
        ks = [k for k in np.flatnonzero((F == v).any(axis=1)).tolist() if alive[k]]
        if len(ks) != 2:
            continue
        A, B = (np.roll(rows[k], -rows[k].index(v)).tolist() for k in ks)
        if A[1] != B[3] or A[3] != B[1]:
            continue
        quad = [A[1], A[2], A[3], B[2]]
        if len(set(quad)) != 4 or _rel_area(np.array(quad)[None], pos, unit)[0] <= MIN_CELL_AREA:
            continue
        rows[ks[0]] = quad
        alive[ks[1]] = False
    return np.asarray(rows, dtype=np.int64).reshape(-1, 4)[alive]


def _even_boundary(F: NDArray[np.int64], pos: NDArray, bary: NDArray, edge: NDArray, on_b: NDArray[np.bool_],
                   pinned: set[int], bnd: _Boundary, rounds: int = 4, unit: NDArray[np.float64] | None = None) -> None:
    """Slide the boundary vertices along the boundary towards even spacing (in place).

    Merged step cells leave boundary edges up to twice the lattice spacing, whose chords cut
    off the bulge of a curved boundary (coverage). Each round moves every boundary vertex
    (patch corners excepted) half-way to the midpoint of its two boundary neighbours and back
    onto the boundary; a round that would fold or shrink a cell below :data:`MIN_CELL_AREA`
    is undone.
    """
    if len(F) == 0:
        return
    be, _ = _quad_boundary_edges(F)
    nxt = dict(zip(be[:, 0].tolist(), be[:, 1].tolist()))
    prv = dict(zip(be[:, 1].tolist(), be[:, 0].tolist()))
    rows = np.array([v for v in nxt if on_b[v] and v not in pinned and v in prv
                     and on_b[nxt[v]] and on_b[prv[v]]], dtype=np.int64)
    if rows.size == 0:
        return
    a = np.array([prv[v] for v in rows.tolist()])
    b = np.array([nxt[v] for v in rows.tolist()])
    for _ in range(rounds):
        saved = pos[rows].copy(), bary[rows].copy(), edge[rows].copy()
        pos[rows] = 0.5 * pos[rows] + 0.25 * (pos[a] + pos[b])
        _snap(rows, pos, bary, edge, bnd)
        if (_rel_area(F, pos, unit) <= MIN_CELL_AREA).any():
            pos[rows], bary[rows], edge[rows] = saved
            return


def _merge_half_cells(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_],
                      pinned: set[int], unit: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
    """Merge each half cell left by :func:`_split_half_cells` into a neighbour along the boundary.

    A half cell ``(p, c, p', q)`` and the cell ``(q, p', x, y)`` next to it, when ``p'`` is in
    these two cells only, become ``(p, x, y, q)``: ``c`` and ``p'`` drop out, and the boundary
    edge ``p-x`` spans both (the boundary spacing is evened out afterwards).
    """
    half = _half_cells(F, pos, on_b, pinned)
    if not half:
        return F
    count = np.bincount(F.ravel(), minlength=len(pos))
    owner = {(f[j], f[(j + 1) % 4]): k for k, f in enumerate(F.tolist()) for j in range(4)}
    rows = F.tolist()
    alive = np.ones(len(F), dtype=bool)
    for k, j in half.items():
        if not alive[k]:
            continue
        f = rows[k]
        p, pn, q = f[j - 1], f[(j + 1) % 4], f[(j + 2) % 4]
        for side in (0, 1):
            if side == 0:  # through p': the neighbour holds q -> p'
                n, b = owner.get((q, pn)), pn
            else:  # through p: the neighbour holds p -> q
                n, b = owner.get((p, q)), p
            if n is None or not alive[n] or n == k or b in pinned or count[b] != 2 or not on_b[b]:
                continue
            g = rows[n]
            i = g.index(b)
            if side == 0:  # g = (q, p', x, y) rotated: p' at i, x after it, y before q
                quad = [p, g[(i + 1) % 4], g[(i + 2) % 4], q]
            else:  # g = (p, q, y, x) rotated: p at i, x before it
                quad = [g[i - 1], pn, q, g[i - 2]]
            if len(set(quad)) != 4 or _rel_area(np.array(quad)[None], pos, unit)[0] <= MIN_CELL_AREA:
                continue
            rows[n] = quad
            alive[k] = False
            break
    return np.asarray(rows, dtype=np.int64).reshape(-1, 4)[alive]

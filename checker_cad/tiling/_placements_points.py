"""Candidate points and exact incidence tests for :func:`~checker_cad.tiling.placements.enumerate_placements`.

* the loops of a boundary (outer loop and holes) as 4D vertices and directions;
* ``"p2"``: the integer points of the projected domain, and the P^2 lattice points on the
  edges / in the interior of one shape (its ``coverage="full"`` slice rows);
* ``"4d"``: the lattice points that survive the order-preserving projection filters
  (module docstring of :mod:`checker_cad.tiling.placements`), and which candidate points
  lie inside / on an edge of each placement (the model's optional point rows);
* the exact "a loop edge enters the tile" test.

Every name here is re-exported by :mod:`checker_cad.tiling.placements`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import TilingError
from checker_cad.tiling._placements_shapes import _FULL, embed
from checker_cad.tiling.geometry2d import orient, points_in_polygon
from checker_cad.tiling.lattice import is_lattice_vector, loop_vertices


def _loops(boundary: Any) -> list[tuple[NDArray[np.int64], NDArray[np.int64]]]:
    """(vertices4d (k, 4), dirs (k,)) of the outer loop and of every hole."""
    out = [(loop_vertices(boundary.dirs)[:-1], np.asarray(boundary.dirs, dtype=np.int64))]
    for h in boundary.holes:
        out.append((loop_vertices(h.dirs, h.start)[:-1], np.asarray(h.dirs, dtype=np.int64)))
    return out


def _grid_points_p2(loops) -> NDArray[np.int64]:
    outer = embed(loops[0][0], "p2")
    lo = outer.min(axis=0)
    hi = outer.max(axis=0)
    gx, gy = np.meshgrid(np.arange(lo[0] + 1, hi[0]), np.arange(lo[2] + 1, hi[2]), indexing="ij")
    G = np.zeros((gx.size, 4), dtype=np.int64)
    G[:, 0], G[:, 2] = gx.ravel(), gy.ravel()
    keep = points_in_polygon(G, outer) == 1
    for V, _ in loops[1:]:
        keep &= points_in_polygon(G, embed(V, "p2")) == -1
    return G[keep]


def _p2_inner_points(offsets: NDArray[np.int64], dirs: tuple[int, ...]) -> tuple[NDArray, NDArray]:
    """P^2 lattice points on edge interiors / in the interior of one shape, with slice masks."""
    xy = offsets[:, [0, 2]]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    G = np.stack([gx.ravel(), gy.ravel()], axis=1)
    k = len(xy)
    a, b = xy, np.roll(xy, -1, axis=0)
    cr = (b[None, :, 0] - a[None, :, 0]) * (G[:, None, 1] - a[None, :, 1]) - (
        b[None, :, 1] - a[None, :, 1]
    ) * (G[:, None, 0] - a[None, :, 0])
    inside = (cr > 0).all(axis=1)
    on_edge = (cr >= 0).all(axis=1) & ((cr == 0).sum(axis=1) == 1)
    pts, masks = [], []
    for g in np.flatnonzero(inside):
        pts.append(G[g])
        masks.append(_FULL)
    for g in np.flatnonzero(on_edge):
        e = int(np.flatnonzero(cr[g] == 0)[0])
        d = dirs[e] % 12
        pts.append(G[g])
        masks.append(sum(1 << ((d + j) % 12) for j in range(6)))
    if not pts:
        return np.zeros((0, 4), np.int64), np.zeros(0, np.int64)
    P = np.array(pts, dtype=np.int64)
    E = np.zeros((len(P), 4), np.int64)
    E[:, 0], E[:, 2] = P[:, 0], P[:, 1]
    del k
    return E, np.array(masks, dtype=np.int64)


#: rational projections (p, q): (A, B) -> q*A + p*B, i.e. x + (p/q - sqrt3)-ish shear of B
_PROJ = ((3, 2), (2, 1), (3, 1), (6, 1), (5, 4))


#: asymmetric projections (px, qx, py, qy): (q_x A + p_x B, q_y C + p_y D), p_x p_y > q_x q_y
_PROJ2 = ((1, 2, 4, 1), (4, 1, 1, 2), (1, 4, 8, 1), (8, 1, 1, 4), (1, 3, 6, 1), (6, 1, 1, 3))


def _proj(P: NDArray[np.int64], pq: tuple[int, ...]) -> NDArray[np.int64]:
    """Order-preserving projection of 4D points, embedded as ``(x, 0, y, 0)``."""
    if len(pq) == 2:
        px, qx, py, qy = pq[0], pq[1], pq[0], pq[1]
    else:
        px, qx, py, qy = pq
    out = np.zeros(P.shape, dtype=np.int64)
    out[..., 0] = qx * P[..., 0] + px * P[..., 1]
    out[..., 2] = qy * P[..., 2] + py * P[..., 3]
    return out


def _inside_int2d(Q: NDArray[np.int64], V: NDArray[np.int64], chunk: int = 1 << 21) -> NDArray[np.bool_]:
    """Exact integer test: points ``Q (n, 2)`` inside or on the integer polygon ``V (k, 2)``."""
    A, B = V, np.roll(V, -1, axis=0)
    out = np.zeros(len(Q), dtype=bool)
    step = max(1, chunk // max(1, len(V)))
    for s in range(0, len(Q), step):
        q = Q[s : s + step, None, :]
        o = (B[None, :, 0] - A[None, :, 0]) * (q[..., 1] - A[None, :, 1]) - (
            B[None, :, 1] - A[None, :, 1]
        ) * (q[..., 0] - A[None, :, 0])
        up = (A[None, :, 1] <= q[..., 1]) & (B[None, :, 1] > q[..., 1])
        down = (B[None, :, 1] <= q[..., 1]) & (A[None, :, 1] > q[..., 1])
        wind = (up & (o > 0)).sum(axis=1) - (down & (o < 0)).sum(axis=1)
        box = (
            (np.minimum(A[None, :, 0], B[None, :, 0]) <= q[..., 0])
            & (q[..., 0] <= np.maximum(A[None, :, 0], B[None, :, 0]))
            & (np.minimum(A[None, :, 1], B[None, :, 1]) <= q[..., 1])
            & (q[..., 1] <= np.maximum(A[None, :, 1], B[None, :, 1]))
        )
        out[s : s + step] = (wind != 0) | ((o == 0) & box).any(axis=1)
    return out


def _axis_pairs(lo: dict, hi: dict, i: int) -> NDArray[np.int64]:
    """Integer (A, B) pairs (i = 0) or (C, D) pairs (i = 2) inside every projection strip."""
    # B from projections (3, 2): 2A + 3B and (6, 1): A + 6B  ->  9B = 2(A + 6B) - (2A + 3B)
    b_lo = int(np.floor((2 * lo[(6, 1)][i] - hi[(3, 2)][i]) / 9)) - 1
    b_hi = int(np.ceil((2 * hi[(6, 1)][i] - lo[(3, 2)][i]) / 9)) + 1
    out = []
    for b in range(b_lo, b_hi + 1):
        a_lo, a_hi = -(10**9), 10**9
        for pq in _PROJ:
            p, q = pq
            a_lo = max(a_lo, int(np.ceil((lo[pq][i] - p * b) / q)))
            a_hi = min(a_hi, int(np.floor((hi[pq][i] - p * b) / q)))
        if a_lo <= a_hi:
            a = np.arange(a_lo, a_hi + 1)
            out.append(np.stack([a, np.full_like(a, b)], axis=1))
    return np.vstack(out) if out else np.zeros((0, 2), np.int64)


def _grid_points_4d(boundary: Any, loops, max_points: int) -> NDArray[np.int64]:
    outer = loops[0][0]
    projected = {pq: _proj(outer, pq) for pq in _PROJ + _PROJ2}
    lo = {pq: v.min(axis=0) for pq, v in projected.items()}
    hi = {pq: v.max(axis=0) for pq, v in projected.items()}
    AB = _axis_pairs(lo, hi, 0)
    CD = _axis_pairs(lo, hi, 2)
    n = len(AB) * len(CD)
    if n > 40 * max_points:
        raise TilingError(
            f"the exact 4D candidate box has {n} points, too many for the 4D model; use a "
            "symmetry that acts on P^2 (rot2, rot4, mirror-x, mirror-y, mirror-d, mirror-a) "
            "or a smaller domain"
        )
    P = np.zeros((len(AB), len(CD), 4), dtype=np.int64)
    P[:, :, 0] = AB[:, None, 0]
    P[:, :, 1] = AB[:, None, 1]
    P[:, :, 2] = CD[None, :, 0]
    P[:, :, 3] = CD[None, :, 1]
    P = P.reshape(-1, 4)
    P = P[is_lattice_vector(P)]
    for pq in _PROJ + _PROJ2:
        if len(P) == 0:
            break
        P = P[_inside_int2d(_proj(P, pq)[:, [0, 2]], projected[pq][:, [0, 2]])]
    # the same projections composed with the rotations by 30 k degrees are order-preserving
    # too: a tiling vertex v satisfies pi(R^k v) in pi(R^k outer) for every k
    from checker_cad.tiling.lattice import linear_map_4d

    for k in range(1, 12 if len(P) <= 40_000 else 1):  # skipped on big sets (cost > gain)
        M, den = linear_map_4d(k)
        Ok = (outer @ M.T) // den
        for pq in _PROJ + _PROJ2:
            if len(P) == 0:
                break
            Pk = (P @ M.T) // den
            P = P[_inside_int2d(_proj(Pk, pq)[:, [0, 2]], _proj(Ok, pq)[:, [0, 2]])]
    P = P[boundary.contains(P) == 1] if len(P) else P
    if len(P) > max_points:
        raise TilingError(
            f"the 4D model would have {len(P)} candidate vertices (limit {max_points}); use a "
            "symmetry that acts on P^2 (rot2, rot4, mirror-x/-y/-d/-a) or a smaller domain"
        )
    return P


def _tile_hit(
    pts: NDArray[np.int64], corners: NDArray[np.int64], q1: NDArray[np.int64], q2: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """Exact: does loop edge ``q1 q2`` enter the interior of the tile (per pair)?"""
    n = len(corners)
    tri = corners[:, 3] < 0
    C = pts[np.where(corners >= 0, corners, corners[:, :1])]  # (n, 4, 4), triangles repeat c0
    nxt = np.where(tri[:, None], np.array([1, 2, 0, 0])[None], np.array([1, 2, 3, 0])[None])
    Cn = np.take_along_axis(C, nxt[..., None], axis=1)
    hit = np.zeros(n, dtype=bool)
    valid_edge = np.ones((n, 4), bool)
    valid_edge[tri, 3] = False
    # proper crossings
    o1 = orient(C, Cn, q1[:, None, :])
    o2 = orient(C, Cn, q2[:, None, :])
    o3 = orient(q1[:, None, :], q2[:, None, :], C)
    o4 = orient(q1[:, None, :], q2[:, None, :], Cn)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0) & valid_edge
    hit |= proper.any(axis=1)
    # points strictly inside (scaled by 2 for the midpoint)
    for p in (2 * q1, 2 * q2, q1 + q2):
        s = orient(2 * C, 2 * Cn, p[:, None, :])
        inside = ((s > 0) | ~valid_edge).all(axis=1)
        hit |= inside
    return hit


def _inner_incidence(pts: NDArray[np.int64], corners: NDArray[np.int64]) -> tuple[NDArray, NDArray, NDArray]:
    """Exact (tile, point) pairs with the point strictly inside a tile or on an edge interior."""
    from scipy.spatial import cKDTree

    s3 = np.sqrt(3.0)
    xy = np.stack([pts[:, 0] + s3 * pts[:, 1], pts[:, 2] + s3 * pts[:, 3]], axis=1)
    valid = corners >= 0
    cen = (xy[np.where(valid, corners, 0)] * valid[..., None]).sum(axis=1) / valid.sum(axis=1)[:, None]
    pairs = cKDTree(cen).sparse_distance_matrix(cKDTree(xy), 1.95, output_type="ndarray")
    ti = pairs["i"].astype(np.int64)
    pi = pairs["j"].astype(np.int64)
    keep = ~(corners[ti] == pi[:, None]).any(axis=1)
    ti, pi = ti[keep], pi[keep]
    out_t, out_p, out_e = [], [], []
    step = 1 << 18
    for s0 in range(0, len(ti), step):
        t, p = ti[s0 : s0 + step], pi[s0 : s0 + step]
        C = corners[t]
        tri = C[:, 3] < 0
        P = pts[np.where(C >= 0, C, C[:, :1])]
        nxt = np.where(tri[:, None], np.array([1, 2, 0, 0])[None], np.array([1, 2, 3, 0])[None])
        Pn = np.take_along_axis(P, nxt[..., None], axis=1)
        o = orient(P, Pn, pts[p][:, None, :])
        o[tri, 3] = 1
        inside = (o > 0).all(axis=1)
        edge = (o >= 0).all(axis=1) & ((o == 0).sum(axis=1) == 1)
        m = inside | edge
        out_t.append(t[m])
        out_p.append(p[m])
        out_e.append(edge[m])
    return np.concatenate(out_t), np.concatenate(out_p), np.concatenate(out_e)

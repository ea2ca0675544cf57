"""Exact planar predicates on the 4D lattice (numbers of Z[sqrt 3]).

A point is an integer 4-vector ``(A, B, C, D)`` standing for ``(A + B*sqrt3, C + D*sqrt3)``
(see :mod:`checker_cad.tiling.lattice`). Every predicate here is exact integer arithmetic:
orientation, segment intersection (closed segments: touching counts), point in polygon and
loop self-intersection. Floats are used only to *pre-select* candidate pairs (a k-d tree on
edge midpoints with a generous radius); every decision is then taken exactly.

The tiler engineer may import these too (e.g. :func:`points_in_polygon` to keep the lattice
points inside a domain, :func:`split_pinched_vertices` to make the quad control mesh of a
tiling with triangles manifold); they are part of the boundary layer's public API.

Integer range: products of coordinate differences are squared inside
:func:`~checker_cad.tiling.lattice.sign_z3`, so coordinates must stay below ~10^4 in
magnitude (a loop of several thousand edges), which is far beyond any tiling we solve.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from checker_cad.tiling.lattice import sign_z3, to_xy

__all__ = [
    "cross_z3",
    "orient",
    "compare_x",
    "compare_y",
    "segments_intersect",
    "points_in_polygon",
    "candidate_edge_pairs",
    "loop_self_intersections",
    "loops_intersections",
    "is_lattice_point",
    "split_pinched_vertices",
]


def _i64(x: ArrayLike) -> NDArray[np.int64]:
    return np.asarray(x, dtype=np.int64)


def cross_z3(u: ArrayLike, v: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Exact 2D cross product ``u_x v_y - u_y v_x`` of 4D lattice vectors.

    Parameters
    ----------
    u, v : (..., 4) int
        Vectors ``(A, B, C, D)`` meaning ``(A + B*sqrt3, C + D*sqrt3)``; broadcast together.

    Returns
    -------
    (a, b) : two int64 arrays of the broadcast shape, the cross product is ``a + b*sqrt3``.
    """
    u, v = _i64(u), _i64(v)
    a1, b1, c1, d1 = u[..., 0], u[..., 1], u[..., 2], u[..., 3]
    a2, b2, c2, d2 = v[..., 0], v[..., 1], v[..., 2], v[..., 3]
    a = a1 * c2 + 3 * b1 * d2 - c1 * a2 - 3 * d1 * b2
    b = a1 * d2 + b1 * c2 - c1 * b2 - d1 * a2
    return a, b


def orient(p: ArrayLike, q: ArrayLike, r: ArrayLike) -> NDArray[np.int64]:
    """Exact orientation of the triangles ``(p, q, r)``: +1 CCW, -1 CW, 0 collinear.

    Parameters
    ----------
    p, q, r : (..., 4) int, broadcast together.

    Returns
    -------
    s : int64 array of -1, 0, 1.
    """
    p = _i64(p)
    a, b = cross_z3(_i64(q) - p, _i64(r) - p)
    return sign_z3(a, b)


def compare_x(p: ArrayLike, q: ArrayLike) -> NDArray[np.int64]:
    """Exact sign of ``x(p) - x(q)`` for (..., 4) lattice points."""
    d = _i64(p) - _i64(q)
    return sign_z3(d[..., 0], d[..., 1])


def compare_y(p: ArrayLike, q: ArrayLike) -> NDArray[np.int64]:
    """Exact sign of ``y(p) - y(q)`` for (..., 4) lattice points."""
    d = _i64(p) - _i64(q)
    return sign_z3(d[..., 2], d[..., 3])


def _on_segment(a: NDArray, b: NDArray, p: NDArray) -> NDArray[np.bool_]:
    """For p collinear with segment ab: is p on the closed segment? (exact)."""
    sx = compare_x(p, a) * compare_x(p, b)
    sy = compare_y(p, a) * compare_y(p, b)
    return (sx <= 0) & (sy <= 0)


def segments_intersect(p1: ArrayLike, p2: ArrayLike, q1: ArrayLike, q2: ArrayLike) -> NDArray[np.bool_]:
    """Do the closed segments ``p1p2`` and ``q1q2`` share at least one point? (exact).

    Touching (an endpoint on the other segment) and collinear overlap count as intersecting.

    Parameters
    ----------
    p1, p2, q1, q2 : (..., 4) int
        Segment endpoints, broadcast together.

    Returns
    -------
    hit : bool array of the broadcast shape.
    """
    p1, p2, q1, q2 = _i64(p1), _i64(p2), _i64(q1), _i64(q2)
    d1 = orient(q1, q2, p1)
    d2 = orient(q1, q2, p2)
    d3 = orient(p1, p2, q1)
    d4 = orient(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touch = (
        ((d1 == 0) & _on_segment(q1, q2, p1))
        | ((d2 == 0) & _on_segment(q1, q2, p2))
        | ((d3 == 0) & _on_segment(p1, p2, q1))
        | ((d4 == 0) & _on_segment(p1, p2, q2))
    )
    return proper | touch


def points_in_polygon(points: ArrayLike, polygon: ArrayLike, *, chunk: int = 1 << 20) -> NDArray[np.int8]:
    """Exact location of lattice points with respect to a simple lattice polygon.

    Uses the winding number of a horizontal ray (half-open crossing rule), vectorised over
    points x edges in chunks of about ``chunk`` pairs.

    Parameters
    ----------
    points : (n, 4) int
        Query points.
    polygon : (k, 4) int
        Polygon vertices in order (either orientation), not repeating the first.

    Returns
    -------
    where : (n,) int8
        ``1`` strictly inside, ``0`` on the boundary, ``-1`` strictly outside.
    """
    P = _i64(points).reshape(-1, 4)
    V = _i64(polygon).reshape(-1, 4)
    A, B = V, np.roll(V, -1, axis=0)
    out = np.empty(len(P), dtype=np.int8)
    step = max(1, chunk // max(1, len(V)))
    for s in range(0, len(P), step):
        q = P[s : s + step, None, :]  # (c, 1, 4)
        o = orient(A[None], B[None], q)  # (c, k)
        ya = compare_y(A[None], q)  # sign(y_a - y_q)
        yb = compare_y(B[None], q)
        up = (ya <= 0) & (yb > 0)
        down = (yb <= 0) & (ya > 0)
        wind = (up & (o > 0)).sum(axis=1) - (down & (o < 0)).sum(axis=1)
        on = (o == 0) & _on_segment(A[None], B[None], q)
        res = np.where(wind != 0, 1, -1).astype(np.int8)
        res[on.any(axis=1)] = 0
        out[s : s + step] = res
    return out


def candidate_edge_pairs(
    P1: ArrayLike, P2: ArrayLike, Q1: ArrayLike | None = None, Q2: ArrayLike | None = None
) -> NDArray[np.int64]:
    """Pairs of segments that may intersect (float pre-selection, conservative).

    Two segments can only meet if their midpoints are closer than half the sum of their
    lengths; a k-d tree on midpoints finds those pairs with a radius of the largest length
    plus a margin, so no intersecting pair is ever missed.

    Parameters
    ----------
    P1, P2 : (k, 4) int
        First set of segments.
    Q1, Q2 : (l, 4) int, optional
        Second set; if omitted, pairs ``i < j`` within the first set are returned.

    Returns
    -------
    pairs : (c, 2) int64
        ``(i, j)``: index into the first set, index into the second (or first) set.
    """
    from scipy.spatial import cKDTree

    a1, a2 = to_xy(P1).reshape(-1, 2), to_xy(P2).reshape(-1, 2)
    ma, la = 0.5 * (a1 + a2), np.linalg.norm(a2 - a1, axis=1)
    if Q1 is None:
        if len(ma) < 2:
            return np.zeros((0, 2), dtype=np.int64)
        r = float(la.max()) + 1e-6 * (1.0 + float(np.abs(ma).max()))
        pairs = cKDTree(ma).query_pairs(r, output_type="ndarray")
        return np.sort(pairs.astype(np.int64), axis=1)
    b1, b2 = to_xy(Q1).reshape(-1, 2), to_xy(Q2).reshape(-1, 2)
    mb, lb = 0.5 * (b1 + b2), np.linalg.norm(b2 - b1, axis=1)
    if len(ma) == 0 or len(mb) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    scale = 1.0 + float(max(np.abs(ma).max(), np.abs(mb).max()))
    r = 0.5 * (float(la.max()) + float(lb.max())) + 1e-6 * scale
    hits = cKDTree(ma).query_ball_tree(cKDTree(mb), r)
    i = np.repeat(np.arange(len(hits)), [len(h) for h in hits])
    j = np.fromiter((x for h in hits for x in h), dtype=np.int64, count=len(i))
    return np.stack([i.astype(np.int64), j], axis=1)


def loop_self_intersections(verts: ArrayLike) -> NDArray[np.int64]:
    """Pairs of edges of a closed loop that intersect or touch where they must not.

    Edge ``i`` joins ``verts[i]`` to ``verts[(i + 1) % k]``. Consecutive edges may share their
    common vertex only; any other contact (crossing, touching, a repeated vertex, a reversal
    that doubles back) is reported.

    Parameters
    ----------
    verts : (k, 4) int
        Loop vertices, not repeating the first.

    Returns
    -------
    pairs : (c, 2) int64
        Offending edge index pairs ``i < j`` sorted lexicographically (empty when simple).
    """
    V = _i64(verts).reshape(-1, 4)
    k = len(V)
    W = np.roll(V, -1, axis=0)
    pairs = candidate_edge_pairs(V, W)
    if len(pairs) == 0:
        return pairs
    i, j = pairs[:, 0], pairs[:, 1]
    adjacent = ((j - i) == 1) | ((i == 0) & (j == k - 1))
    bad = np.zeros(len(pairs), dtype=bool)
    na = ~adjacent
    bad[na] = segments_intersect(V[i[na]], W[i[na]], V[j[na]], W[j[na]])
    # adjacent edges share one vertex; they overlap only if collinear and doubling back
    ad = np.flatnonzero(adjacent)
    if len(ad):
        ia, ja = i[ad], j[ad]
        first = np.where((ia == 0) & (ja == k - 1), ja, ia)  # the earlier edge of the pair
        second = np.where((ia == 0) & (ja == k - 1), ia, ja)
        u = W[first] - V[first]
        v = W[second] - V[second]
        a, b = cross_z3(u, v)
        col = sign_z3(a, b) == 0
        dot_a = u[:, 0] * v[:, 0] + 3 * u[:, 1] * v[:, 1] + u[:, 2] * v[:, 2] + 3 * u[:, 3] * v[:, 3]
        dot_b = u[:, 0] * v[:, 1] + u[:, 1] * v[:, 0] + u[:, 2] * v[:, 3] + u[:, 3] * v[:, 2]
        back = col & (sign_z3(dot_a, dot_b) < 0)
        bad[ad] = back
        if k <= 2:
            bad[ad] = True
    out = pairs[bad]
    if len(out):
        out = out[np.lexsort((out[:, 1], out[:, 0]))]
    return out


def loops_intersections(U: ArrayLike, V: ArrayLike) -> NDArray[np.int64]:
    """Pairs ``(i, j)`` where edge ``i`` of closed loop ``U`` meets edge ``j`` of loop ``V``.

    Parameters
    ----------
    U : (k, 4) int, V : (l, 4) int
        Loop vertices, not repeating the first.

    Returns
    -------
    pairs : (c, 2) int64, sorted (empty when the loops are disjoint).
    """
    U, V = _i64(U).reshape(-1, 4), _i64(V).reshape(-1, 4)
    U2, V2 = np.roll(U, -1, axis=0), np.roll(V, -1, axis=0)
    pairs = candidate_edge_pairs(U, U2, V, V2)
    if len(pairs) == 0:
        return pairs
    i, j = pairs[:, 0], pairs[:, 1]
    hit = segments_intersect(U[i], U2[i], V[j], V2[j])
    out = pairs[hit]
    if len(out):
        out = out[np.lexsort((out[:, 1], out[:, 0]))]
    return out


def is_lattice_point(P4: ArrayLike) -> NDArray[np.bool_]:
    """Is the 4D point reachable from the origin by unit half-edges?

    The half-edge vectors generate exactly the sublattice ``A + D`` even, ``B + C`` even.

    Parameters
    ----------
    P4 : (..., 4) int

    Returns
    -------
    ok : (...) bool
    """
    P = _i64(P4)
    return ((P[..., 0] + P[..., 3]) % 2 == 0) & ((P[..., 1] + P[..., 2]) % 2 == 0)


def split_pinched_vertices(V: ArrayLike, F: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Duplicate every vertex once per fan of quads around it; drop unused vertices.

    Removing the triangle tiles from a tiling can leave a vertex where two fans of rhombi
    touch only at a point (a non-manifold vertex, refused by
    :class:`checker_cad.mesh.QuadMesh`). Corners are linked across every shared edge (a
    half-edge and its twin), and each connected set of corners becomes one vertex.

    Parameters
    ----------
    V : (n, d) float64
        Vertex coordinates.
    F : (m, 4) int64
        Consistently oriented quads.

    Returns
    -------
    V2 : (n2, d) float64
        Vertices, one per fan (``n2 >= `` the number of used vertices).
    F2 : (m, 4) int64
        The same quads on the new vertices.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 4)
    m, n = len(F), max(int(F.max()) + 1 if F.size else 0, len(V))
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)  # half-edge a -> b at corner c (vertex a)
    corner = np.arange(4 * m)
    nxt = (corner // 4) * 4 + (corner % 4 + 1) % 4  # corner of b in the same quad
    key = a * n + b
    order = np.argsort(key)
    twin_key = b * n + a
    pos = np.clip(np.searchsorted(key[order], twin_key), 0, max(len(key) - 1, 0))
    has = key[order][pos] == twin_key if len(key) else np.zeros(0, dtype=bool)
    c, t = corner[has], order[pos[has]]  # half-edge c: a -> b, its twin t: b -> a
    rows = np.r_[c, nxt[c]]
    cols = np.r_[nxt[t], t]  # a sits at corner nxt[t] of the twin, b at its corner t
    G = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(4 * m, 4 * m))
    _, lab = connected_components(G, directed=False)
    new_ids, first = np.unique(lab, return_index=True)
    return V[a[first]], np.searchsorted(new_ids, lab).reshape(m, 4).astype(np.int64)

"""Enumeration of every tile placement inside a domain (paper Section 5.1.1, Fig. 12).

Tiles
-----
A *shape* is a tile with a fixed orientation, written as its counter-clockwise edge
directions from its *anchor* corner. Rhombi are spanned by two edge lines ``a < b`` of
``0..5`` (edges ``a, b, a+6, b+6``): ``b - a = 3`` gives the 3 squares, ``b - a in {2, 4}``
the 6 rhombi of 60 degrees and ``b - a in {1, 5}`` the 6 rhombi of 30 degrees. The 4
equilateral triangles have edges ``d, d+4, d+8`` for ``d in 0..3``.

Spaces
------
Placements live in one of two exact integer spaces:

``"p2"``
    The projection P^2 of Eq. 6 (the paper's choice): candidate vertices are the finitely
    many integer points of the projected domain. A P^2 tile also contains lattice points on
    its edges and inside it, so every point's slices are covered by corners, edges or
    interiors (``coverage="full"``). Exact, small, but only the symmetries that commute with
    the projection (90 degree rotations, mirrors at 0/45/90/135 degrees) act on it.
``"4d"``
    The true lattice (A, B, C, D) with the exact Euclidean geometry. Candidate vertices are
    lattice points inside the domain whose images under several order-preserving
    projections ``(A + t B, C + t D)`` lie in the projected outer loop (a tiling maps to a
    tiling under any projection that keeps the cyclic order of the 12 directions, so this
    only removes points that can never be vertices). Each point gets a corner indicator
    (``coverage="corner"``). Every rotation by 30 degrees acts on it exactly.

Points are always stored as *embedded* 4-vectors so that the exact predicates of
:mod:`checker_cad.tiling.geometry2d` apply to both spaces: a P^2 point ``(x, y)`` is stored
as ``(x, 0, y, 0)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ProjectionError, TilingError
from checker_cad.tiling.geometry2d import orient, points_in_polygon
from checker_cad.tiling.lattice import (
    DIRECTIONS_4D,
    DIRECTIONS_P2,
    is_lattice_vector,
    loop_vertices,
    point_keys,
)

__all__ = [
    "SHAPE_DIRS",
    "SHAPE_KIND",
    "KIND_NAMES",
    "N_RHOMBUS_SHAPES",
    "Placements",
    "Space",
    "enumerate_placements",
    "corner_slice_masks",
    "canonical_shapes",
    "find_placements",
    "embed",
]

log = logging.getLogger("checker_cad.tiling.placements")

Space = Literal["p2", "4d"]
KIND_NAMES: tuple[str, ...] = ("square", "rhombus60", "rhombus30", "triangle")


def _shape_table() -> tuple[list[tuple[int, ...]], list[int]]:
    dirs: list[tuple[int, ...]] = []
    kind: list[int] = []
    for a in range(6):
        for b in range(a + 1, 6):
            dirs.append((a, b, a + 6, b + 6))
            kind.append({3: 0, 2: 1, 4: 1, 1: 2, 5: 2}[b - a])
    for d in range(4):
        dirs.append((d, d + 4, d + 8))
        kind.append(3)
    return dirs, kind


_DIRS, _KIND = _shape_table()
#: CCW edge directions of the 19 shapes (15 rhombi, then 4 triangles)
SHAPE_DIRS: tuple[tuple[int, ...], ...] = tuple(_DIRS)
#: (19,) int8 kind of each shape: 0 square, 1 rhombus60, 2 rhombus30, 3 triangle
SHAPE_KIND: NDArray[np.int8] = np.array(_KIND, dtype=np.int8)
N_RHOMBUS_SHAPES = 15
_FULL = (1 << 12) - 1


def _sector_mask(out_dir: int, in_dir: int) -> int:
    """12-bit mask of the slices inside a corner left by ``out_dir`` and entered by ``in_dir``.

    Slice ``j`` is the sector between directions ``j`` and ``j + 1``; the interior of a CCW
    corner runs from the outgoing direction counter-clockwise to the reversed incoming one.
    """
    n = (in_dir + 6 - out_dir) % 12
    m = 0
    for j in range(n):
        m |= 1 << ((out_dir + j) % 12)
    return m


def corner_slice_masks(dirs: "tuple[int, ...] | NDArray[np.int64]") -> NDArray[np.int64]:
    """Slice masks of the corners of a CCW loop of directions.

    Parameters
    ----------
    dirs : (k,) int
        Edge ``i`` leaves corner ``i``.

    Returns
    -------
    masks : (k,) int64
        Bit ``j`` set when slice ``j`` at corner ``i`` lies inside the loop.
    """
    d = [int(x) % 12 for x in dirs]
    return np.array([_sector_mask(d[i], d[i - 1]) for i in range(len(d))], dtype=np.int64)


_CORNER_MASK = [corner_slice_masks(s) for s in SHAPE_DIRS]


def _dirvec(space: Space) -> NDArray[np.int64]:
    if space == "4d":
        return DIRECTIONS_4D
    z = np.zeros(12, dtype=np.int64)
    return np.stack([DIRECTIONS_P2[:, 0], z, DIRECTIONS_P2[:, 1], z], axis=1)


def embed(P4: NDArray[np.int64], space: Space) -> NDArray[np.int64]:
    """4D lattice points -> embedded points of ``space`` (P^2 as ``(x, 0, y, 0)``)."""
    P4 = np.asarray(P4, dtype=np.int64)
    if space == "4d":
        return P4
    out = np.zeros(P4.shape, dtype=np.int64)
    out[..., 0] = P4[..., 0] + 2 * P4[..., 1]
    out[..., 2] = P4[..., 2] + 2 * P4[..., 3]
    return out


def _shape_offsets(space: Space) -> list[NDArray[np.int64]]:
    dv = _dirvec(space)
    out = []
    for s in SHAPE_DIRS:
        steps = dv[list(s)]
        out.append(np.vstack([np.zeros((1, 4), np.int64), np.cumsum(steps, axis=0)[:-1]]))
    return out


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


@dataclass(frozen=True)
class Placements:
    """All tile placements of a domain in one space.

    Attributes
    ----------
    space : {"p2", "4d"}
    points : (N, 4) int64
        Candidate points, embedded (P^2 points as ``(x, 0, y, 0)``).
    points4d : (N, 4) int64 or None
        True 4D coordinates of the points (``"4d"`` space only; P^2 points lift only once
        a tiling is chosen).
    loop_vertex : (N,) bool
        The point is a vertex of the outer loop or of a hole (it must be a tiling vertex).
    allowed : (N,) int64
        12-bit mask of the slices at each point that lie inside the domain.
    shape : (T,) int16
        Shape of each placement (index into :data:`SHAPE_DIRS`).
    corners : (T, 4) int64
        Point ids of the corners, counter-clockwise from the anchor (``-1`` pads triangles).
    cover_rows, cover_cols : (nnz,) int64
        Slice incidence: placement ``cover_cols[i]`` covers slice ``cover_rows[i] % 12`` at
        point ``cover_rows[i] // 12`` (corners; plus edges and interiors for ``"full"``).
    coverage : {"full", "corner"}
    inner_tile, inner_point, inner_edge : (k,) arrays or None
        ``"corner"`` coverage only: candidate point ``inner_point[i]`` lies strictly inside
        placement ``inner_tile[i]`` (or on the interior of one of its edges when
        ``inner_edge[i]``); the model's point rows ``2 X_p + 2 sum(inside) + sum(edge) = 2``
        use them.
    """

    space: str
    points: NDArray[np.int64]
    points4d: NDArray[np.int64] | None
    loop_vertex: NDArray[np.bool_]
    allowed: NDArray[np.int64]
    shape: NDArray[np.int16]
    corners: NDArray[np.int64]
    cover_rows: NDArray[np.int64]
    cover_cols: NDArray[np.int64]
    coverage: str
    key_lo: NDArray[np.int64]
    key_span: NDArray[np.int64]
    point_key_sorted: NDArray[np.int64]
    point_key_order: NDArray[np.int64]
    inner_tile: NDArray[np.int64] | None = None
    inner_point: NDArray[np.int64] | None = None
    inner_edge: NDArray[np.bool_] | None = None

    @property
    def n_placements(self) -> int:
        """Number of placements."""
        return int(len(self.shape))

    @property
    def n_points(self) -> int:
        """Number of candidate points."""
        return int(len(self.points))

    @property
    def kind(self) -> NDArray[np.int8]:
        """(T,) int8 kind index (0 square, 1 rhombus60, 2 rhombus30, 3 triangle)."""
        return SHAPE_KIND[self.shape]

    @property
    def is_triangle(self) -> NDArray[np.bool_]:
        """(T,) bool."""
        return self.shape >= N_RHOMBUS_SHAPES

    def lookup_points(self, P: NDArray[np.int64]) -> NDArray[np.int64]:
        """Ids of embedded points ``P (..., 4)``; ``-1`` where not a candidate."""
        return _lookup(P, self.key_lo, self.key_span, self.point_key_sorted, self.point_key_order)

    def lookup_placements(self, shape: NDArray[np.int64], anchor: NDArray[np.int64]) -> NDArray[np.int64]:
        """Placement ids of ``(shape (t,), anchor point id (t,))`` pairs; ``-1`` if absent."""
        shape = np.asarray(shape, dtype=np.int64)
        anchor = np.asarray(anchor, dtype=np.int64)
        key = self.corners[:, 0] * 32 + self.shape
        order = np.argsort(key, kind="stable")
        ks = key[order]
        q = anchor * 32 + shape
        pos = np.clip(np.searchsorted(ks, q), 0, max(len(ks) - 1, 0))
        hit = (len(ks) > 0) & (anchor >= 0)
        if len(ks):
            hit = hit & (ks[pos] == q)
        return np.where(hit, order[pos] if len(ks) else -1, -1)

    def summary(self) -> dict[str, Any]:
        """Counts per kind, for logs and stats."""
        k = np.bincount(self.kind, minlength=4)
        return {
            "space": self.space,
            "points": self.n_points,
            "placements": self.n_placements,
            **{KIND_NAMES[i]: int(k[i]) for i in range(4)},
        }


def _lookup(P, lo, span, sorted_keys, order) -> NDArray[np.int64]:
    P = np.asarray(P, dtype=np.int64)
    k = point_keys(P, lo, span)
    if len(sorted_keys) == 0:
        return np.full(k.shape, -1, dtype=np.int64)
    pos = np.clip(np.searchsorted(sorted_keys, k), 0, len(sorted_keys) - 1)
    return np.where((k >= 0) & (sorted_keys[pos] == k), order[pos], -1)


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


def canonical_shapes(dirs_seq: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Shape index and anchor corner of tiles given by their CCW edge directions.

    Parameters
    ----------
    dirs_seq : (t, c) int
        Edge directions of each tile starting at its first listed corner (c = 3 or 4).

    Returns
    -------
    shape : (t,) int64, ``-1`` when the directions are not a tile of the set
    rot : (t,) int64, index of the listed corner that is the shape's anchor
    """
    D = np.asarray(dirs_seq, dtype=np.int64) % 12
    t, c = D.shape
    table = {s: i for i, s in enumerate(SHAPE_DIRS)}
    shape = np.full(t, -1, dtype=np.int64)
    rot = np.zeros(t, dtype=np.int64)
    for r in range(c):
        R = np.roll(D, -r, axis=1)
        code = np.zeros(t, dtype=np.int64)
        for j in range(c):
            code = code * 12 + R[:, j]
        for s, i in table.items():
            if len(s) != c:
                continue
            sc = 0
            for j in range(c):
                sc = sc * 12 + s[j] % 12
            hit = code == sc
            shape[hit] = i
            rot[hit] = r
    return shape, rot


def enumerate_placements(
    boundary: Any,
    *,
    space: Space = "p2",
    triangles: bool = False,
    max_points: int = 200_000,
    inner_incidence: bool = False,
) -> Placements:
    """Enumerate all placements of the tile set that lie inside ``boundary``.

    Parameters
    ----------
    boundary : Boundary
        Outer CCW loop ``boundary.dirs`` from the origin and ``boundary.holes``
        (each with ``start`` and ``dirs``), as :class:`checker_cad.tiling.boundary.Boundary`.
    space : {"p2", "4d"}
        See the module docstring.
    triangles : bool
        Add the 4 equilateral triangle orientations.
    max_points : int
        Refuse a 4D model with more candidate points than this.
    inner_incidence : bool
        4D only: also compute which candidate points lie inside / on an edge of each
        placement (for the optional point rows of the model; costly beyond ~10^4 points).

    Returns
    -------
    Placements

    Notes
    -----
    A placement is kept when all its corners are candidate points, each corner at a loop
    vertex lies in the domain's sector there, and no loop edge enters the tile (exact tests:
    proper crossing of a tile edge, a loop vertex or a loop-edge midpoint strictly inside).
    Domain points on a loop edge that are not loop vertices are never tiling vertices, so
    they are not candidates.
    """
    from scipy.spatial import cKDTree

    loops = _loops(boundary)
    loopP = [embed(V, space) for V, _ in loops]
    loop_masks = [corner_slice_masks(d) for _, d in loops]
    if space == "p2":
        inner = _grid_points_p2(loops)
        coverage = "full"
    elif space == "4d":
        inner = _grid_points_4d(boundary, loops, max_points)
        coverage = "corner"
    else:
        raise ValueError(f"space must be 'p2' or '4d', got {space!r}")
    LV = np.vstack(loopP)
    LM = np.concatenate(loop_masks)
    pts = np.vstack([LV, inner])
    allowed = np.concatenate([LM, np.full(len(inner), _FULL, dtype=np.int64)])
    is_loop = np.concatenate([np.ones(len(LV), bool), np.zeros(len(inner), bool)])
    # dedupe (P^2 images of distinct loop vertices cannot coincide for simple P^2 loops)
    lo = pts.min(axis=0) - 8
    span = pts.max(axis=0) - lo + 9
    keys = point_keys(pts, lo, span)
    uk, first = np.unique(keys, return_index=True)
    if len(uk) != len(keys):
        raise ProjectionError(
            "two loop vertices coincide in the P^2 projection; use the 4D space "
            "(space='4d', --space 4d)"
        )
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    pts4d = pts if space == "4d" else None

    offsets = _shape_offsets(space)
    n_shapes = len(SHAPE_DIRS) if triangles else N_RHOMBUS_SHAPES
    all_shape, all_corners = [], []
    for s in range(n_shapes):
        C = pts[:, None, :] + offsets[s][None]  # (N, c, 4)
        ids = _lookup(C, lo, span, sorted_keys, order)
        ok = (ids >= 0).all(axis=1)
        ids = ids[ok]
        cm = _CORNER_MASK[s]
        ok2 = ((allowed[ids] & cm[None]) == cm[None]).all(axis=1)
        ids = ids[ok2]
        if ids.shape[1] == 3:
            ids = np.hstack([ids, np.full((len(ids), 1), -1, np.int64)])
        all_corners.append(ids)
        all_shape.append(np.full(len(ids), s, dtype=np.int16))
    shape = np.concatenate(all_shape)
    corners = np.vstack(all_corners)

    # exact "no loop edge enters the tile" test on tiles near a loop edge
    xy = pts[:, [0, 2]].astype(float) + (
        pts[:, [1, 3]].astype(float) * np.sqrt(3.0) if space == "4d" else 0.0
    )
    cvalid = corners >= 0
    cen = (xy[np.where(cvalid, corners, 0)] * cvalid[..., None]).sum(axis=1) / cvalid.sum(axis=1)[:, None]
    E1 = np.vstack([V for V in loopP])
    E2 = np.vstack([np.roll(V, -1, axis=0) for V in loopP])
    exy1 = E1[:, [0, 2]].astype(float) + (E1[:, [1, 3]] * np.sqrt(3.0) if space == "4d" else 0.0)
    exy2 = E2[:, [0, 2]].astype(float) + (E2[:, [1, 3]] * np.sqrt(3.0) if space == "4d" else 0.0)
    mid = 0.5 * (exy1 + exy2)
    pairs = cKDTree(cen).sparse_distance_matrix(cKDTree(mid), 4.5, output_type="ndarray")
    bad = np.zeros(len(shape), dtype=bool)
    if len(pairs):
        ti = pairs["i"].astype(np.int64)
        ei = pairs["j"].astype(np.int64)
        bad_pairs = _tile_hit(pts, corners[ti], E1[ei], E2[ei])
        bad[ti[bad_pairs]] = True
    shape, corners = shape[~bad], corners[~bad]

    # slice incidence
    rows, cols = [], []
    T = np.arange(len(shape), dtype=np.int64)
    for s in range(n_shapes):
        sel = T[shape == s]
        if len(sel) == 0:
            continue
        cm = _CORNER_MASK[s]
        for c in range(len(cm)):
            for j in range(12):
                if cm[c] >> j & 1:
                    rows.append(corners[sel, c] * 12 + j)
                    cols.append(sel)
        if coverage == "full":
            P_in, m_in = _p2_inner_points(offsets[s], SHAPE_DIRS[s])
            if len(P_in):
                anchor = pts[corners[sel, 0]]
                ids = _lookup(anchor[:, None, :] + P_in[None], lo, span, sorted_keys, order)
                for k in range(len(P_in)):
                    ok = ids[:, k] >= 0
                    for j in range(12):
                        if m_in[k] >> j & 1:
                            rows.append(ids[ok, k] * 12 + j)
                            cols.append(sel[ok])
    cover_rows = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    cover_cols = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    # a slice row outside the allowed mask is a tile poking out of the domain: drop the tile
    pt, sl = cover_rows // 12, cover_rows % 12
    outside = ((allowed[pt] >> sl) & 1) == 0
    if outside.any():
        dead = np.unique(cover_cols[outside])
        keep = np.ones(len(shape), bool)
        keep[dead] = False
        remap = np.cumsum(keep) - 1
        m = keep[cover_cols]
        cover_rows, cover_cols = cover_rows[m], remap[cover_cols[m]]
        shape, corners = shape[keep], corners[keep]
    res = Placements(
        space=space,
        points=pts,
        points4d=pts4d,
        loop_vertex=is_loop,
        allowed=allowed,
        shape=shape,
        corners=corners,
        cover_rows=cover_rows,
        cover_cols=cover_cols,
        coverage=coverage,
        key_lo=lo,
        key_span=span,
        point_key_sorted=sorted_keys,
        point_key_order=order,
    )
    if inner_incidence and coverage == "corner" and len(shape):
        it, ip, ie = _inner_incidence(pts, corners)
        res = replace(res, inner_tile=it, inner_point=ip, inner_edge=ie)
    log.info("placements: %s", res.summary())
    return res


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


def _dir_index(delta: NDArray[np.int64], space: Space) -> NDArray[np.int64]:
    """Direction index of embedded edge vectors ``(..., 4)``; ``-1`` if none."""
    dv = _dirvec(space)
    eq = (np.asarray(delta)[..., None, :] == dv).all(axis=-1)
    return np.where(eq.any(axis=-1), eq.argmax(axis=-1), -1)


def find_placements(pl: Placements, tiles_embedded: NDArray[np.int64]) -> NDArray[np.int64]:
    """Placement ids of tiles given by their CCW corners (embedded points of ``pl.space``).

    Parameters
    ----------
    pl : Placements
    tiles_embedded : (t, c, 4) int64
        Corners of each tile, counter-clockwise (c = 4 rhombi or 3 triangles).

    Returns
    -------
    ids : (t,) int64, ``-1`` where the tile is no placement of ``pl``.
    """
    C = np.asarray(tiles_embedded, dtype=np.int64)
    if len(C) == 0:
        return np.zeros(0, dtype=np.int64)
    D = _dir_index(np.roll(C, -1, axis=1) - C, pl.space)  # type: ignore[arg-type]
    shape, rot = canonical_shapes(np.where(D < 0, 0, D))
    shape = np.where((D < 0).any(axis=1), -1, shape)
    anchor_pt = C[np.arange(len(C)), rot]
    anchor = pl.lookup_points(anchor_pt)
    ids = pl.lookup_placements(np.where(shape < 0, 0, shape), anchor)
    return np.where(shape < 0, -1, ids)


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

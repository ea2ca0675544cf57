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

Layout: the tile set and the embedding live in :mod:`checker_cad.tiling._placements_shapes`,
the candidate points of both spaces and the exact incidence tests in
:mod:`checker_cad.tiling._placements_points`; this module holds :class:`Placements`,
:func:`enumerate_placements` and :func:`find_placements` and re-exports the rest.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ProjectionError

# the tile set and the embedding (_placements_shapes), the candidate points of both spaces and
# the exact incidence tests (_placements_points): every name is re-exported (noqa: F401 for the
# ones no code here uses), so all names of this module before the split stay importable from it
from checker_cad.tiling._placements_points import (  # noqa: F401
    _PROJ,
    _PROJ2,
    _axis_pairs,
    _grid_points_4d,
    _grid_points_p2,
    _inner_incidence,
    _inside_int2d,
    _loops,
    _p2_inner_points,
    _proj,
    _tile_hit,
)
from checker_cad.tiling._placements_shapes import (  # noqa: F401
    _CORNER_MASK,
    _DIRS,
    _FULL,
    _KIND,
    KIND_NAMES,
    N_RHOMBUS_SHAPES,
    SHAPE_DIRS,
    SHAPE_KIND,
    Space,
    _dir_index,
    _dirvec,
    _sector_mask,
    _shape_offsets,
    _shape_table,
    canonical_shapes,
    corner_slice_masks,
    embed,
)
from checker_cad.tiling.lattice import point_keys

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
    corners : (T, 4) int32
        Point ids of the corners, counter-clockwise from the anchor (``-1`` pads triangles).
    cover_rows, cover_cols : (nnz,) int32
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
        key = self.corners[:, 0].astype(np.int64) * 32 + self.shape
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
    loops = _loops(boundary)
    loopP = [embed(V, space) for V, _ in loops]
    cp = _candidate_points(boundary, loops, loopP, space, max_points)
    n_shapes = len(SHAPE_DIRS) if triangles else N_RHOMBUS_SHAPES
    shape, corners = _shape_candidates(cp, space, n_shapes)
    shape, corners = _drop_tiles_entered_by_loops(cp.pts, shape, corners, loopP, space)
    cover_rows, cover_cols = _slice_incidence(cp, space, shape, corners, n_shapes)
    # a slice row outside the allowed mask is a tile poking out of the domain: drop the tile
    pt, sl = cover_rows // 12, cover_rows % 12
    outside = ((cp.allowed[pt] >> sl) & 1) == 0
    if outside.any():
        dead = np.unique(cover_cols[outside])
        keep = np.ones(len(shape), bool)
        keep[dead] = False
        remap = np.cumsum(keep) - 1
        m = keep[cover_cols]
        cover_rows, cover_cols = cover_rows[m], remap[cover_cols[m]]
        shape, corners = shape[keep], corners[keep]
    # compact storage: the incidence and the corners as int32 (half the memory of int64;
    # ids stay far below 2^31), shapes as int16
    res = Placements(
        space=space, points=cp.pts, points4d=cp.pts if space == "4d" else None,
        loop_vertex=cp.is_loop, allowed=cp.allowed, shape=shape,
        corners=corners.astype(np.int32), cover_rows=cover_rows.astype(np.int32),
        cover_cols=cover_cols.astype(np.int32), coverage=cp.coverage, key_lo=cp.lo,
        key_span=cp.span, point_key_sorted=cp.sorted_keys, point_key_order=cp.order,
    )
    if inner_incidence and cp.coverage == "corner" and len(shape):
        it, ip, ie = _inner_incidence(cp.pts, res.corners)
        res = replace(res, inner_tile=it, inner_point=ip, inner_edge=ie)
    log.info("placements: %s", res.summary())
    return res


@dataclass(frozen=True)
class _Candidates:
    """The candidate points of a domain and their key lookup table."""

    pts: NDArray[np.int64]  # (N, 4) loop vertices first, then inner points
    allowed: NDArray[np.int64]  # (N,) 12-bit masks of the slices inside the domain
    is_loop: NDArray[np.bool_]  # (N,)
    coverage: str  # "full" (P^2: every lattice point) or "corner" (4D: corners only)
    lo: NDArray[np.int64]
    span: NDArray[np.int64]
    sorted_keys: NDArray[np.int64]
    order: NDArray[np.int64]


def _candidate_points(boundary: Any, loops: list[Any], loopP: list[NDArray[np.int64]],
                      space: str, max_points: int) -> _Candidates:
    """Loop vertices (with their sector masks) and the inner lattice points, deduplicated."""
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
    pts = np.vstack([LV, inner])
    allowed = np.concatenate([np.concatenate(loop_masks),
                              np.full(len(inner), _FULL, dtype=np.int64)])
    is_loop = np.concatenate([np.ones(len(LV), bool), np.zeros(len(inner), bool)])
    # dedupe (P^2 images of distinct loop vertices cannot coincide for simple P^2 loops)
    lo = pts.min(axis=0) - 8
    span = pts.max(axis=0) - lo + 9
    keys = point_keys(pts, lo, span)
    uk = np.unique(keys)
    if len(uk) != len(keys):
        raise ProjectionError(
            "two loop vertices coincide in the P^2 projection; use the 4D space "
            "(space='4d', --space 4d)"
        )
    order = np.argsort(keys, kind="stable")
    return _Candidates(pts, allowed, is_loop, coverage, lo, span, keys[order], order)


def _shape_candidates(cp: _Candidates, space: str, n_shapes: int
                      ) -> tuple[NDArray[np.int16], NDArray[np.int64]]:
    """Every tile of the first ``n_shapes`` shapes anchored at a candidate point whose corners
    are candidate points inside their sectors: its shape ``(T,)`` and corners ``(T, 4)`` (-1
    for a triangle's fourth)."""
    offsets = _shape_offsets(space)
    all_shape, all_corners = [], []
    for s in range(n_shapes):
        C = cp.pts[:, None, :] + offsets[s][None]  # (N, c, 4)
        ids = _lookup(C, cp.lo, cp.span, cp.sorted_keys, cp.order)
        ids = ids[(ids >= 0).all(axis=1)]
        cm = _CORNER_MASK[s]
        ids = ids[((cp.allowed[ids] & cm[None]) == cm[None]).all(axis=1)]
        if ids.shape[1] == 3:
            ids = np.hstack([ids, np.full((len(ids), 1), -1, np.int64)])
        all_corners.append(ids)
        all_shape.append(np.full(len(ids), s, dtype=np.int16))
    return np.concatenate(all_shape), np.vstack(all_corners)


def _drop_tiles_entered_by_loops(pts: NDArray[np.int64], shape: NDArray[np.int16],
                                 corners: NDArray[np.int64], loopP: list[NDArray[np.int64]],
                                 space: str) -> tuple[NDArray[np.int16], NDArray[np.int64]]:
    """The exact "no loop edge enters the tile" test, on the tiles near a loop edge."""
    from scipy.spatial import cKDTree

    xy = pts[:, [0, 2]].astype(float) + (
        pts[:, [1, 3]].astype(float) * np.sqrt(3.0) if space == "4d" else 0.0
    )
    cvalid = corners >= 0
    cen = (xy[np.where(cvalid, corners, 0)] * cvalid[..., None]).sum(axis=1) / cvalid.sum(axis=1)[:, None]
    E1 = np.vstack(list(loopP))
    E2 = np.vstack([np.roll(V, -1, axis=0) for V in loopP])
    exy1 = E1[:, [0, 2]].astype(float) + (E1[:, [1, 3]] * np.sqrt(3.0) if space == "4d" else 0.0)
    exy2 = E2[:, [0, 2]].astype(float) + (E2[:, [1, 3]] * np.sqrt(3.0) if space == "4d" else 0.0)
    mid = 0.5 * (exy1 + exy2)
    pairs = cKDTree(cen).sparse_distance_matrix(cKDTree(mid), 4.5, output_type="ndarray")
    bad = np.zeros(len(shape), dtype=bool)
    if len(pairs):
        ti = pairs["i"].astype(np.int64)
        ei = pairs["j"].astype(np.int64)
        bad[ti[_tile_hit(pts, corners[ti], E1[ei], E2[ei])]] = True
    return shape[~bad], corners[~bad]


def _slice_incidence(cp: _Candidates, space: str, shape: NDArray[np.int16],
                     corners: NDArray[np.int64], n_shapes: int
                     ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The exact-cover incidence: slice row ``point * 12 + slice`` and tile column of every
    slice a tile covers (its corners' sectors, and in P^2 its inner points too)."""
    offsets = _shape_offsets(space)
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
        if cp.coverage == "full":
            P_in, m_in = _p2_inner_points(offsets[s], SHAPE_DIRS[s])
            if len(P_in):
                anchor = cp.pts[corners[sel, 0]]
                ids = _lookup(anchor[:, None, :] + P_in[None], cp.lo, cp.span, cp.sorted_keys,
                              cp.order)
                for k in range(len(P_in)):
                    ok = ids[:, k] >= 0
                    for j in range(12):
                        if m_in[k] >> j & 1:
                            rows.append(ids[ok, k] * 12 + j)
                            cols.append(sel[ok])
    cover_rows = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    cover_cols = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    return cover_rows, cover_cols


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

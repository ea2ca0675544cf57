"""A first complete tiling of a large or holed domain by divide and conquer (issue 16).

Why
---
The depth-first cover of the whole domain (:mod:`checker_cad.tiling.cover`) finds a first
tiling of a curved outline of a few hundred tiles in well under a second on a lucky seed,
but its local restarts converge too slowly beyond ~600 tiles, and on a domain with holes
its P^2 covers do not lift: P^2 forgets the kernel ``(2, -1, 0, 0)``, ``(0, 0, 2, -1)`` of
the projection, so nothing in the P^2 model fixes where a hole sits in 4D relative to the
outer loop, and a cover may place it ``(2 - sqrt3) k`` off.

The cuts
--------
The domain is cut along **lattice paths** (unit half-edges, exact 4D integers) into simply
connected pieces of about ``target_tiles`` tiles:

* every hole gets two *bridges*, from its leftmost and its rightmost vertex to the nearest
  visible vertex of another loop on that side; the planar graph of the loops and bridges is
  connected (a bridge always ends further out), so its faces are simply connected;
* a face larger than the target is cut in two by a chord across it (at the area median of
  its longer axis, between two of its vertices), recursively.

A path from ``u`` to ``v`` has net counts ``m_l`` of the six edge lines with
``sum m_l e_l = v - u`` in 4D: the solutions are one point plus the kernel
``m + a (1, 0, -1, 0, 1, 0) + b (0, 1, 0, -1, 0, 1)``, so ``(m_0, m_1) = (a, b)`` picks one.
``a`` and ``b`` are chosen in the range where the path has no zero-sum triple of steps
(slope at most 1 of its length), to keep the zone-balance bound of the two pieces at its
least (``k_0 = m_0``, ``k_1 = m_1`` are exactly what a cut adds to one piece and takes
from the other) and the exact area of each piece admissible
(:func:`~checker_cad.tiling.bounds.area_obstruction`); the steps are interleaved evenly, so
the path stays within a few edges of the straight chord in the plane and in P^2. Every piece
is checked exactly as a :class:`~checker_cad.tiling.boundary.Boundary` (closed, simple,
counter-clockwise) and in P^2.

Because every piece is simply connected with an exact 4D boundary, each piece's P^2 tiling
lifts, and so does their union: the hole's 4D position is fixed by the bridges. The union is
an exact cover of the domain's slice rows (each point's slices are split between the pieces
that meet there).

The search
----------
Pieces are tiled one by one by :func:`~checker_cad.tiling.cover.dfs_tiling` (node budgets
and run counts, no clock inside), on their own placements. A piece that fails (its runs
spent, or proven untileable) sends the search back to its parent, which tries its next
chord (another area quantile, the other axis, other end vertices); the first tiling that
covers every piece is returned. LNS and CP-SAT windows later remove the triangles that the
cuts forced.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import BoundaryError
from checker_cad.tiling.lattice import DIRECTIONS_4D, loop_vertices, to_xy
from checker_cad.tiling.placements import Placements

__all__ = ["DivideParams", "DivideStats", "Piece", "lattice_path", "height_path", "mvc_heights",
           "path_length", "divide_domain", "divide_tiling", "repair_triangles"]

log = logging.getLogger("checker_cad.tiling.divide")

#: the six edge lines' 4D vectors e_0 .. e_5 (directions 0..5)
_E = DIRECTIONS_4D[:6]


@dataclass(frozen=True)
class DivideParams:
    """Knobs of :func:`divide_tiling` (defaults measured on the issue-16 outlines).

    Attributes
    ----------
    target_tiles : int
        Pieces are cut until their estimated tile count is at most this.
    min_tiles : int
        A piece this small is never cut further (its failure goes back to the parent).
    chords : int
        Chords a parent tries before it gives up (its failure goes back further up).
    node_budget : int
        Nodes of one depth-first run on a piece.
    max_runs : int
        Depth-first runs (local restarts) on one piece before it counts as failed.
    face_sets : int
        Bridge choices (sets of hole-free faces) tried before the domain counts as failed.
    uncut_tiles : int
        A piece above ``target_tiles`` that no chord splits is tiled whole up to this size.
    """

    target_tiles: int = 120
    min_tiles: int = 30
    chords: int = 4
    node_budget: int = 3000
    max_runs: int = 30
    face_sets: int = 6
    uncut_tiles: int = 250


@dataclass
class DivideStats:
    """Figures of one :func:`divide_tiling` run.

    Attributes
    ----------
    pieces : int
        Pieces of the final tiling.
    attempts : int
        Pieces tiled (successfully or not) over all chords tried.
    failed : int
        Piece tilings that failed.
    runs, nodes : int
        Depth-first runs and nodes over all pieces.
    seconds : float
    triangles : int
    reason : str
        ``""`` on success, else why there is no tiling (``"no cut"``, ``"time limit"``,
        ``"failed"``).
    """

    pieces: int = 0
    attempts: int = 0
    failed: int = 0
    runs: int = 0
    nodes: int = 0
    seconds: float = 0.0
    triangles: int = 0
    reason: str = ""


@dataclass(frozen=True)
class Piece:
    """A simply connected lattice polygon: its first vertex (4D) and CCW directions."""

    start: tuple[int, int, int, int]
    dirs: tuple[int, ...]

    def vertices(self) -> NDArray[np.int64]:
        """(k, 4) int64 vertices from ``start``, no repeat."""
        return loop_vertices(self.dirs, self.start)[:-1]

    def boundary(self):  # -> Boundary
        """The piece as a :class:`~checker_cad.tiling.boundary.Boundary` from the origin
        (raises BoundaryError when the loop is not simple / CCW)."""
        from checker_cad.tiling.boundary import Boundary

        return Boundary(self.dirs)

    def balance(self) -> tuple[int, int]:
        """``(k_0, k_1)`` of the zone-balance bound (:mod:`checker_cad.tiling.bounds`)."""
        c = np.bincount(np.asarray(self.dirs, dtype=np.int64) % 12, minlength=12)
        return int(c[0] - c[6]), int(c[1] - c[7])

    def tiles(self) -> float:
        """Estimated tile count (the area estimate of :func:`bounds.estimate_size`)."""
        from checker_cad.tiling.lattice import twice_area_z3

        p, q = twice_area_z3(self.vertices())
        return (p + q * np.sqrt(3.0)) / 2.0 / 3.0


# ----------------------------------------------------------------------------- paths


def _path_counts(delta: NDArray[np.int64], a: int, b: int) -> NDArray[np.int64]:
    """Net counts ``m (6,)`` of the edge lines of a path with 4D displacement ``delta`` and
    ``(m_0, m_1) = (a, b)`` (module docstring); ``delta`` must be a lattice vector."""
    dA, dB, dC, dD = (int(x) for x in delta)
    return np.array([a, b, (dA + dD) // 2 - a, (dC + dB) // 2 - b, (dD - dA) // 2 + a, b - dB],
                    dtype=np.int64)


def _free_range(p: list[int]) -> tuple[int, int]:
    """The range between the outer breakpoints of ``|c - p_0| + |c - p_1| + |c - p_2|``
    (where its slope is at most 1: no zero-sum triple of steps)."""
    return min(p), max(p)


def lattice_path(delta: NDArray[np.int64], a: int, b: int, phase: float = 0.5
                 ) -> NDArray[np.int64] | None:
    """Directions of a simple lattice path with displacement ``delta`` that follows the
    straight chord, or None.

    The path has the net counts of :func:`_path_counts`; each step is the remaining
    direction that lands nearest (in the plane and in P^2) to the point a share
    ``(step + phase) / L`` along the chord, among those whose edge meets no earlier edge
    (floats: candidates only; the pieces are checked exactly).

    Parameters
    ----------
    delta : (4,) int
        4D displacement (a lattice vector).
    a, b : int
        Net counts of edge lines 0 and 1 (module docstring).
    phase : float
        Where in each step the target point sits (another phase, another path).

    Returns
    -------
    dirs : (L,) int64 or None
        ``DIRECTIONS_4D[dirs].sum(0) == delta``.
    """
    delta = np.asarray(delta, dtype=np.int64)
    m = _path_counts(delta, a, b)
    left = np.abs(m)
    dirs_of = np.where(m >= 0, np.arange(6), np.arange(6) + 6)
    L = int(left.sum())
    W = _planes(DIRECTIONS_4D.astype(np.float64))  # (12, 4): plane and P^2 of each step
    goal = _planes(delta.astype(np.float64))
    pos = np.zeros(4)
    pts = [pos.copy()]
    out = []
    for step in range(L):
        ideal = goal * min(1.0, (step + phase + 0.5) / L)
        cand = np.flatnonzero(left > 0)
        new = pos + W[dirs_of[cand]]
        cost = ((new - ideal) ** 2).sum(axis=1) - 1e-3 * left[cand] / max(L - step, 1)
        if out:  # sharp turns make thin spikes that no tile fills
            turn = np.abs((dirs_of[cand] - out[-1] + 6) % 12 - 6)
            cost = cost + 0.5 * np.maximum(turn - 1, 0) ** 2
        P = np.asarray(pts)
        for c in cand[np.argsort(cost)]:
            q = pos + W[dirs_of[c]]
            if step == L - 1 or not _hits(pos, q, P):
                break
        else:
            return None
        left[c] -= 1
        out.append(int(dirs_of[c]))
        pos = q
        pts.append(pos.copy())
    return np.asarray(out, dtype=np.int64)


def _planes(P4: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 4)`` 4D vectors -> their plane and P^2 coordinates ``(x, y, x', y')``."""
    s = np.sqrt(3.0)
    return np.stack([P4[..., 0] + s * P4[..., 1], P4[..., 2] + s * P4[..., 3],
                     P4[..., 0] + 2 * P4[..., 1], P4[..., 2] + 2 * P4[..., 3]], axis=-1)


def _hits(p: NDArray[np.float64], q: NDArray[np.float64], P: NDArray[np.float64]) -> bool:
    """Whether the edge ``p -> q`` (plane and P^2 coordinates, (4,)) meets, in either
    projection, the polyline ``P (n, 4)`` that ends at ``p`` (other than at ``p`` itself
    with the last edge), or lands on one of its vertices.

    Only the edges with an end within :data:`_REACH` of ``p`` (box, in one projection or
    the other) can meet an edge from ``p``; both projections are tested in one vectorised call."""
    if len(P) < 2:
        return False
    far = np.abs(P - p) > _REACH
    near = ~(far[:, 0] | far[:, 1]) | ~(far[:, 2] | far[:, 3])  # in either projection
    Vq = P[near]
    if ((np.abs(Vq[:, :2] - q[:2]).sum(axis=1) < 1e-9) | (np.abs(Vq[:, 2:] - q[2:]).sum(axis=1) < 1e-9)).any():
        return True
    e = np.flatnonzero(near[:-2] | near[1:-1])  # every edge but the last (which ends at p)
    if len(e):
        a = np.stack([p[:2], p[2:]])[:, None, :]  # (2, 1, 2): both projections
        b = np.stack([q[:2], q[2:]])[:, None, :]
        c = np.stack([P[e, :2], P[e, 2:]])  # (2, m, 2)
        d = np.stack([P[e + 1, :2], P[e + 1, 2:]])
        if _seg_meet(a, b, c, d).any():
            return True
    for k in (0, 2):  # the last edge: collinear and folding back
        u, w = P[-2, k:k + 2] - p[k:k + 2], q[k:k + 2] - p[k:k + 2]
        if abs(u[0] * w[1] - u[1] * w[0]) < 1e-9 and u @ w > 0:
            return True
    return False


#: twice the longest step in the plane or P^2 (+ margin): an edge from ``p`` can only meet an
#: edge with an end this close to ``p`` in both coordinates
_REACH = 2.0 * float(np.abs(_planes(DIRECTIONS_4D.astype(np.float64))).max()) * np.sqrt(2.0) + 1e-6


def _seg_meet(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64],
              d: NDArray[np.float64], eps: float = 1e-9) -> NDArray[np.bool_]:
    """Whether segment ``a b`` meets (crosses or touches) each segment ``c d`` ((n, 2))."""
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    s1, s2 = np.where(np.abs(o1) < eps, 0, np.sign(o1)), np.where(np.abs(o2) < eps, 0, np.sign(o2))
    s3, s4 = np.where(np.abs(o3) < eps, 0, np.sign(o3)), np.where(np.abs(o4) < eps, 0, np.sign(o4))
    cross = (s1 * s2 <= 0) & (s3 * s4 <= 0)
    col = (s1 == 0) & (s2 == 0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    clo, chi = np.minimum(c, d), np.maximum(c, d)
    overlap = ((np.minimum(hi, chi) - np.maximum(lo, clo)) >= -eps).all(axis=-1)
    return np.where(col, overlap, cross)


def mvc_heights(loops: list[NDArray[np.int64]], Z: NDArray[np.float64]) -> NDArray[np.float64]:
    """The kernel heights ``(B, D)`` of the loops (outer CCW, holes CW; each ``(k, 4)``)
    interpolated at the plane points ``Z (n, 2)`` inside them by mean value coordinates
    (smooth, exact at the vertices; they extend to domains with holes).

    ``(A, B, C, D)`` is the plane point ``(A + B sqrt3, C + D sqrt3)`` and its height
    ``(B, D)`` over it; a tiling is a surface of bounded slope over the domain, so a cut
    that follows the boundary's heights smoothly leaves pieces that can be tiled.
    """
    num = np.zeros((len(Z), 2))
    den = np.zeros((len(Z), 1))
    for V in loops:
        xy = to_xy(V)
        H = V[:, [1, 3]].astype(np.float64)
        d = xy[None, :, :] - Z[:, None, :]  # (n, k, 2)
        r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-12)
        dn = np.roll(d, -1, axis=1)
        rn = np.roll(r, -1, axis=1)
        cross = d[..., 0] * dn[..., 1] - d[..., 1] * dn[..., 0]
        dot = (d * dn).sum(-1)
        t = cross / np.maximum(r * rn + dot, 1e-12)  # tan(alpha_i / 2)
        w = (t + np.roll(t, 1, axis=1)) / r
        num += w @ H
        den += w.sum(axis=1, keepdims=True)
    return num / den


def height_path(u4: NDArray[np.int64], v4: NDArray[np.int64], loops: list[NDArray[np.int64]],
                slope: float = 4.0) -> NDArray[np.int64] | None:
    """Directions of a lattice path from the loop vertex ``u4`` to the loop vertex ``v4``
    that follows the straight chord in the plane and the loops' interpolated heights
    (:func:`mvc_heights`) over it, or None.

    Each step is the direction whose end lies nearest to the chord point one edge ahead
    (plane distance squared plus ``slope`` times the height distance squared) among those
    whose edge meets no earlier edge; the last few edges are the shortest path to ``V[j]``
    (:func:`lattice_path`).
    """
    u4, v4 = np.asarray(u4, np.int64), np.asarray(v4, np.int64)
    uE, vE = to_xy(u4), to_xy(v4)
    chord = vE - uE
    n2 = float(chord @ chord)
    length = np.sqrt(n2)
    if length < 6.0:
        return None
    S = np.linspace(0.0, 1.0, int(length) + 2)[1:-1]
    Hs = np.vstack([u4[[1, 3]], mvc_heights(loops, uE + S[:, None] * chord), v4[[1, 3]]])
    Ss = np.concatenate([[0.0], S, [1.0]])
    W = _planes(DIRECTIONS_4D.astype(np.float64))
    pos = u4.copy()
    pts = [_planes(pos.astype(np.float64))]
    out: list[int] = []
    for _ in range(int(3 * length)):
        here = to_xy(pos)
        if np.hypot(*(here - vE)) < 5.0:
            break
        s = min(1.0, float((here - uE) @ chord) / n2 + 2.0 / length)
        zE = uE + s * chord
        h = np.array([np.interp(s, Ss, Hs[:, 0]), np.interp(s, Ss, Hs[:, 1])])
        new = pos[None, :] + DIRECTIONS_4D
        cost = ((to_xy(new) - zE) ** 2).sum(1) + slope * ((new[:, [1, 3]] - h) ** 2).sum(1)
        if out:
            turn = np.abs((np.arange(12) - out[-1] + 6) % 12 - 6)
            cost = cost + 0.5 * np.maximum(turn - 1, 0) ** 2
        P = np.asarray(pts)
        for d in np.argsort(cost):
            if not _hits(pts[-1], pts[-1] + W[d], P):
                break
        else:
            return None
        out.append(int(d))
        pos = pos + DIRECTIONS_4D[d]
        pts.append(_planes(pos.astype(np.float64)))
    else:
        return None
    rest = v4 - pos
    a, b = _path_options(rest, (0, 0), (0, 0))[0]
    tail = lattice_path(rest, a, b)
    if tail is None:
        return None
    return np.concatenate([np.asarray(out, np.int64), tail])


def _path_options(delta: NDArray[np.int64], kA: tuple[int, int], kB: tuple[int, int],
                  slack: int = 2) -> list[tuple[int, int]]:
    """``(a, b)`` choices for a cut, best first: the shortest path (measured: a longer one
    zigzags through wider angles, and its pieces fail more often than the triangles it
    saves), then the fewest forced triangles ``|kA - m| + |kB + m|`` over lines 0 and 1;
    only paths at most ``slack`` edges longer than the shortest."""
    dA, dB, dC, dD = (int(x) for x in delta)
    ra = _free_range([0, (dA + dD) // 2, (dA - dD) // 2])
    rb = _free_range([0, (dC + dB) // 2, dB])
    opts = []
    for a in range(ra[0], ra[1] + 1):
        for b in range(rb[0], rb[1] + 1):
            m = _path_counts(np.asarray(delta), a, b)
            lb = abs(kA[0] - a) + abs(kA[1] - b) + abs(kB[0] + a) + abs(kB[1] + b)
            opts.append((int(np.abs(m).sum()), lb, a, b))
    shortest = min(o[0] for o in opts)
    opts = sorted(o for o in opts if o[0] <= shortest + slack)
    return [(a, b) for _, _, a, b in opts]


def path_length(delta: NDArray[np.int64]) -> NDArray[np.int64]:
    """Edges of the shortest lattice path with 4D displacement ``delta (..., 4)``.

    ``L = f_0(a) + f_1(b)`` is separable and convex (module docstring): each part is the
    sum of three distances, least at the median of its breakpoints.
    """
    d = np.asarray(delta, dtype=np.int64)
    dA, dB, dC, dD = d[..., 0], d[..., 1], d[..., 2], d[..., 3]
    p = np.stack([np.zeros_like(dA), (dA + dD) // 2, (dA - dD) // 2], axis=-1)
    q = np.stack([np.zeros_like(dA), (dC + dB) // 2, dB], axis=-1)
    a, b = np.median(p, axis=-1).astype(np.int64), np.median(q, axis=-1).astype(np.int64)
    return (np.abs(p - a[..., None]).sum(-1) + np.abs(q - b[..., None]).sum(-1))


def _excess(delta: NDArray[np.int64]) -> NDArray[np.float64]:
    """How much longer (in edges) the shortest lattice path is than the straight chord."""
    xy = to_xy(delta)
    return path_length(delta) - 0.5 * np.hypot(xy[..., 0], xy[..., 1])


# ----------------------------------------------------------------------------- checks


def _valid(piece: Piece) -> bool:
    """Closed, simple, CCW in the plane and simple in P^2, with an admissible exact area."""
    from checker_cad.tiling._solve_problem import _p2_ok
    from checker_cad.tiling.bounds import area_obstruction

    try:
        b = piece.boundary()
    except BoundaryError:
        return False
    return _p2_ok(b) and area_obstruction(b) is None and _simple_projections(piece.vertices())


#: order-preserving projections ``(A + t B, C + t D)``, ``t = num / den`` in (1, inf), under
#: which a tileable loop must stay simple (a tiling maps to a tiling under each)
_PROJECTIONS = ((11, 10), (3, 2), (3, 1), (10, 1))


def _simple_projections(V: NDArray[np.int64]) -> bool:
    """Whether the loop ``V (k, 4)`` is simple under every projection of :data:`_PROJECTIONS`
    (exact integers; measured: a cut that folds at large ``t`` leaves a piece whose rows
    some point cannot cover)."""
    from checker_cad.tiling.geometry2d import loop_self_intersections

    E = np.zeros_like(V)
    for num, den in _PROJECTIONS:
        E[:, 0] = den * V[:, 0] + num * V[:, 1]
        E[:, 2] = den * V[:, 2] + num * V[:, 3]
        if len(loop_self_intersections(E)):
            return False
    return True


#: the slopes ``t`` of the projections ``(A + t B, C + t D)`` a piece must stay simple
#: under: the plane (sqrt3), P^2 (2) and :data:`_PROJECTIONS`
_SLOPES = np.array([np.sqrt(3.0), 2.0] + [n / d for n, d in _PROJECTIONS])


def _new_edges_clear(piece: Piece, new: NDArray[np.int64]) -> bool:
    """Float pre-check of :func:`_valid` for a piece made of a simple arc and a new path:
    whether its edges ``new (m,)`` meet no non-adjacent edge and fold back on no neighbour
    under every projection of :data:`_SLOPES` (vectorised over projections x new edges x
    edges). Only rejects: a touch in floats is a touch exactly (the Z[sqrt3] values here
    are far coarser than the tolerance), and :func:`_valid` decides what passes."""
    D = np.asarray(piece.dirs, np.int64)
    k = len(D)
    V = piece.vertices().astype(np.float64)
    if ((D[(new + 1) % k] - D[new]) % 12 == 6).any() or ((D[new] - D[new - 1]) % 12 == 6).any():
        return False
    P = np.stack([V[None, :, 0] + _SLOPES[:, None] * V[None, :, 1],
                  V[None, :, 2] + _SLOPES[:, None] * V[None, :, 3]], axis=-1)  # (s, k, 2)
    Q = np.roll(P, -1, axis=1)
    eps = 1e-9 * (1.0 + float(np.abs(P).max()))
    hit = _seg_meet(P[:, new, None, :], Q[:, new, None, :], P[:, None, :, :], Q[:, None, :, :], eps)
    j = np.arange(k)[None, :]
    near = ((j - new[:, None]) % k <= 1) | ((new[:, None] - j) % k <= 1)  # itself, neighbours
    return not (hit & ~near[None]).any()


#: least mean width ``2 area / perimeter`` (plane units, edges have length 2) of a piece a
#: cut may leave (measured: bands of width 2-3 along a hole or an arc are mostly untileable)
_MIN_WIDTH = 3.5


def _stout(piece: Piece) -> bool:
    """Whether the piece is not a thin band (:data:`_MIN_WIDTH`)."""
    return 2.0 * piece.tiles() * 3.0 / (2.0 * len(piece.dirs)) >= _MIN_WIDTH


def _segments_cross(P: NDArray[np.float64], Q: NDArray[np.float64]) -> bool:
    """Whether polyline ``P (n, 2)`` properly meets any segment ``Q (m, 2, 2)`` (floats, for
    choosing candidates only; the exact checks decide)."""
    if len(P) < 2 or len(Q) == 0:
        return False
    a, b = P[:-1, None, :], P[1:, None, :]
    c, d = Q[None, :, 0, :], Q[None, :, 1, :]

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    eps = 1e-9
    return bool(((o1 * o2 < -eps) & (o3 * o4 < -eps)).any())


# ----------------------------------------------------------------------------- holes


def _faces(loops: list[NDArray[np.int64]], dloops: list[NDArray[np.int64]],
           bridges: list[tuple[NDArray[np.int64], NDArray[np.int64]]]) -> list[Piece]:
    """Faces (left of every half-edge) of the planar graph of the loops (outer CCW, holes
    CW) and the bridges (both ways), as pieces.

    Parameters
    ----------
    loops : list of (k, 4) int64
        Loop vertices.
    dloops : list of (k,) int64
        Their directions.
    bridges : list of (start (4,), dirs (L,))
        Paths between loop vertices.
    """
    out: dict[tuple, dict[int, tuple]] = {}  # vertex -> {direction: head vertex}

    def add(V: NDArray[np.int64], D: NDArray[np.int64]) -> None:
        W = V + DIRECTIONS_4D[D]
        for v, d, w in zip(map(tuple, V.tolist()), D.tolist(), map(tuple, W.tolist())):
            out.setdefault(v, {})[d] = w

    for V, D in zip(loops, dloops):
        add(V, D)
    for s, D in bridges:
        V = loop_vertices(D, s)
        add(V[:-1], D)
        add(V[1:][::-1], (D[::-1] + 6) % 12)
    used: set[tuple] = set()
    pieces = []
    for v0, nb in out.items():
        for d0 in nb:
            if (v0, d0) in used:
                continue
            v, d, dirs = v0, d0, []
            while (v, d) not in used:
                used.add((v, d))
                dirs.append(d)
                w = out[v][d]
                r = (d + 6) % 12
                nxt = out.get(w, {})
                d = next(((r - s) % 12 for s in range(1, 13) if (r - s) % 12 in nxt), r)
                v = w
            pieces.append(Piece(tuple(int(x) for x in v0), tuple(dirs)))
    return pieces


def _bridge(src: NDArray[np.int64], side: int, axis: int, targets: NDArray[np.int64],
            segs: NDArray[np.float64], loops: list[NDArray[np.int64]], skip: int = 0
            ) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """A lattice path from ``src`` to a near target vertex on side ``side`` (-1 below, +1
    above along ``axis``) whose path crosses none of the segments ``segs`` (floats,
    candidates only; ``skip`` passes over the first acceptable ones); it follows the heights
    of ``loops`` (:func:`height_path`)."""
    xy0 = to_xy(src)
    T = to_xy(targets)
    dx = (T[:, axis] - xy0[axis]) * side
    # prefer bridges along the axis and targets a nearly straight lattice path reaches
    dist = (np.hypot(T[:, axis] - xy0[axis], 2.0 * (T[:, 1 - axis] - xy0[1 - axis]))
            + 4.0 * _excess(targets - src))
    for i in np.argsort(np.where(dx > 0, dist, np.inf))[:40]:
        if dx[i] <= 0:
            break
        delta = targets[i] - src
        D = height_path(src, targets[i], loops)
        if D is None:
            a, b = _path_options(delta, (0, 0), (0, 0))[0]
            D = lattice_path(delta, a, b)
        if D is None:
            continue
        P = to_xy(loop_vertices(D, src))
        if not _segments_cross(P, segs):
            if skip == 0:
                return src, D
            skip -= 1
    return None


def _cut_holes(boundary) -> list[Piece] | None:
    """The first face set of :func:`_hole_cuts`, or None when no bridges leave valid faces."""
    return next(_hole_cuts(boundary), None)


def _face_sets(boundary) -> Iterator[list[Piece]]:
    """The domain as one piece, or its hole cuts (:func:`_hole_cuts`), best first."""
    if not boundary.holes:
        yield [Piece((0, 0, 0, 0), tuple(boundary.dirs))]
        return
    yield from _hole_cuts(boundary)


def _hole_cuts(boundary) -> Iterator[list[Piece]]:
    """The faces of the outer loop, the holes and two bridges per hole (module docstring),
    for each bridge choice whose faces are valid (lazily; tried: both axes, the nearest
    three targets). A face may still have no tiling (measured: blob_hole.svg at 40 edges,
    a bridge end leaves a corner no placement of the face covers), so the caller tries the
    next set."""
    loops = [loop_vertices(boundary.dirs)[:-1]] + [h.vertices4d() for h in boundary.holes]
    dloops = [np.asarray(boundary.dirs, np.int64)] + [np.asarray(h.dirs, np.int64) for h in boundary.holes]

    def segs_of(V: NDArray[np.int64]) -> NDArray[np.float64]:
        xy = to_xy(V)
        return np.stack([xy, np.roll(xy, -1, axis=0)], axis=1)

    seen: set[tuple[Piece, ...]] = set()
    for axis, skip in ((0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2)):
        segs = np.concatenate([segs_of(V) for V in loops])
        bridges = []
        for h, H in enumerate(loops[1:], start=1):
            xy = to_xy(H)
            others = np.concatenate([V for g, V in enumerate(loops) if g != h])
            for side, i in ((-1, int(np.argmin(xy[:, axis]))), (1, int(np.argmax(xy[:, axis])))):
                br = _bridge(H[i], side, axis, others, segs, loops, skip)
                if br is None:
                    break
                bridges.append(br)
                P = to_xy(loop_vertices(br[1], br[0]))
                segs = np.concatenate([segs, np.stack([P[:-1], P[1:]], axis=1)])
        if len(bridges) < 2 * (len(loops) - 1):
            continue
        faces = _faces(loops, dloops, bridges)
        key = tuple(sorted(faces, key=lambda f: (f.start, f.dirs)))
        if all(_valid(f) for f in faces) and key not in seen:
            seen.add(key)
            yield faces
        else:
            log.debug("divide: bridges along axis %d (skip %d) leave invalid faces", axis, skip)


# ----------------------------------------------------------------------------- chords


def _clip_area(xy: NDArray[np.float64], s: float, axis: int) -> float:
    """Area of the polygon ``xy (k, 2)`` on the side ``coord < s`` of the line (vectorised
    Sutherland-Hodgman against one half-plane, which keeps the area exact for any simple
    polygon)."""
    x = xy[:, axis] - s
    q = np.roll(xy, -1, axis=0)
    xq = np.roll(x, -1)
    inside = x < 0
    cross = inside != (xq < 0)
    t = np.where(cross, x / np.where(cross, x - xq, 1.0), 0.0)
    cut = xy + t[:, None] * (q - xy)
    pts = np.stack([xy, cut], axis=1).reshape(-1, 2)
    keep = np.stack([inside, cross], axis=1).reshape(-1)
    P = pts[keep]
    if len(P) < 3:
        return 0.0
    return 0.5 * float(np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1]))


def _median_line(xy: NDArray[np.float64], axis: int, frac: float) -> float:
    """The coordinate ``s`` where the area on the side ``< s`` is ``frac`` of the total."""
    lo, hi = float(xy[:, axis].min()), float(xy[:, axis].max())
    total = _clip_area(xy, hi + 1.0, axis)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if _clip_area(xy, mid, axis) < frac * total:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) + 1e-7  # off any lattice coordinate


def _chords(piece: Piece) -> Iterator[tuple[int, int]]:
    """Candidate vertex pairs ``(i, j)`` (i < j) to cut between, best first (lazily): the
    chords of the area-median lines of both axes (longer axis first), then other
    quantiles."""
    V = piece.vertices()
    xy = to_xy(V)
    ext = xy.max(axis=0) - xy.min(axis=0)
    axes = (0, 1) if ext[0] >= ext[1] else (1, 0)
    seen: set[tuple[int, int]] = set()
    k = len(V)
    for frac in (0.5, 0.4, 0.6, 0.3, 0.7):
        for axis in axes:
            s = _median_line(xy, axis, frac)
            x = xy[:, axis] - s
            e = np.flatnonzero((x < 0) != (np.roll(x, -1) < 0))  # edges crossing the line
            if len(e) < 2:
                continue
            nx = np.roll(xy, -1, axis=0)
            t = x[e] / (x[e] - np.roll(x, -1)[e])
            y = xy[e, 1 - axis] + t * (nx[e, 1 - axis] - xy[e, 1 - axis])
            o = np.argsort(y)
            e, y = e[o], y[o]
            # inside intervals of the line: crossing pairs (0, 1), (2, 3), ...; widest first
            pairs = sorted(range(0, len(e) - 1, 2), key=lambda p: y[p] - y[p + 1])
            for p in pairs:
                # end vertices near the two crossings whose lattice path is straightest
                U = (int(e[p]) + np.arange(-2, 4)) % k
                W = (int(e[p + 1]) + np.arange(-2, 4)) % k
                ex = _excess(V[W][None, :, :] - V[U][:, None, :])
                ex = ex + 0.1 * (np.abs(x[U])[:, None] + np.abs(x[W])[None, :])
                r, c = np.unravel_index(int(np.argmin(ex)), ex.shape)
                i, j = sorted((int(U[r]), int(W[c])))
                if j - i >= 2 and k - (j - i) >= 2 and (i, j) not in seen:
                    seen.add((i, j))
                    yield i, j


def _split(piece: Piece, i: int, j: int, tries: int = 12) -> tuple[Piece, Piece] | None:
    """Cut ``piece`` between its vertices ``i < j`` by a lattice path (module docstring):
    the two valid pieces, or None. Paths tried, at most ``tries``: the height-following
    ones (:func:`height_path`, two slope weights), then the evenly interleaved ones of
    :func:`_path_options` (fewest forced triangles first)."""
    V = piece.vertices()
    D = np.asarray(piece.dirs, np.int64)
    arcA, arcB = D[i:j], np.concatenate([D[j:], D[:i]])

    def bal(d: NDArray[np.int64]) -> tuple[int, int]:
        c = np.bincount(d % 12, minlength=12)
        return int(c[0] - c[6]), int(c[1] - c[7])

    delta = V[j] - V[i]
    kA, kB = bal(arcA), bal(arcB)  # A = arc i->j + path back j->i; B = arc j->i + path i->j
    paths = itertools.chain((height_path(V[i], V[j], [V], w) for w in (4.0, 1.0)),
                            (lattice_path(delta, a, b, ph) for a, b in _path_options(delta, kA, kB)
                             for ph in (0.5, 0.0, 0.9)))
    n = 0
    for P in paths:
        if P is None or len(P) == 0:
            continue
        back = (P[::-1] + 6) % 12
        A = Piece(tuple(int(x) for x in V[i]), tuple(int(x) for x in np.concatenate([arcA, back])))
        B = Piece(tuple(int(x) for x in V[j]), tuple(int(x) for x in np.concatenate([arcB, P])))
        nA, nB = np.arange(len(arcA), len(A.dirs)), np.arange(len(arcB), len(B.dirs))
        if (_stout(A) and _stout(B) and _new_edges_clear(A, nA) and _new_edges_clear(B, nB)
                and _valid(A) and _valid(B)):
            return A, B
        n += 1
        if n >= tries:
            return None
    return None


def divide_domain(boundary, params: DivideParams | None = None) -> list[Piece] | None:
    """The pieces of the module docstring without tiling them (first chords only), or
    None when the holes could not be bridged. For inspection and tests."""
    dp = params or DivideParams()
    faces = next(_face_sets(boundary), None)
    if faces is None:
        return None
    out, todo = [], list(faces)
    while todo:
        p = todo.pop()
        if p.tiles() <= dp.target_tiles:
            out.append(p)
            continue
        for i, j in _chords(p):
            s = _split(p, i, j)
            if s is not None:
                todo.extend(s)
                break
        else:
            out.append(p)
    return out


# ----------------------------------------------------------------------------- tiling


@dataclass
class _Tiler:
    """The search of the module docstring over one domain's global placements."""

    pl: Placements
    dp: DivideParams
    deadline: float
    seed: int
    ds: DivideStats
    on_progress: Callable[[str], None] | None = None
    done_tiles: int = 0
    total_tiles: float = 1.0
    cache: dict = field(default_factory=dict)
    splits: dict = field(default_factory=dict)
    dead: set = field(default_factory=set)

    def split(self, piece: Piece, i: int, j: int) -> tuple[Piece, Piece] | None:
        """:func:`_split`, once per piece and chord (a parent retried after a failure
        deeper down meets the same pieces again)."""
        key = (piece, i, j)
        if key not in self.splits:
            self.splits[key] = _split(piece, i, j)
        return self.splits[key]

    def tile_piece(self, piece: Piece) -> NDArray[np.int64] | None:
        """Global placement ids of a tiling of ``piece``, or None."""
        from checker_cad.tiling.cover import dfs_tiling
        from checker_cad.tiling.placements import embed, enumerate_placements, find_placements

        if piece in self.cache:
            return self.cache[piece][0]
        self.ds.attempts += 1
        ppl = enumerate_placements(piece.boundary(), space="p2", triangles=True)
        ids, cs = dfs_tiling(ppl, deadline=self.deadline, seed=self.seed + self.ds.attempts,
                             node_budget=self.dp.node_budget, max_runs=self.dp.max_runs)
        self.ds.runs += cs.runs
        self.ds.nodes += cs.nodes
        out = None
        if ids is not None:
            C = ppl.corners[ids]
            off = embed(np.asarray(piece.start, np.int64), "p2")
            g = np.full(len(ids), -1, np.int64)
            for nc in (3, 4):
                sel = np.flatnonzero((C[:, 3] >= 0) == (nc == 4))
                if len(sel):
                    g[sel] = find_placements(self.pl, ppl.points[C[sel, :nc]] + off)
            out = g if (g >= 0).all() else None
            if out is None:
                log.warning("divide: %d piece tiles are no global placements", int((g < 0).sum()))
        if out is None:
            self.ds.failed += 1
            log.debug("divide: piece of ~%.0f tiles (%d edges) failed: %s after %d runs",
                      piece.tiles(), len(piece.dirs), cs.reason, cs.runs)
        self.cache[piece] = (out, cs.reason)
        return out

    def solve_all(self, faces: list[Piece]) -> list[NDArray[np.int64]] | None:
        """Tilings of the pieces of every face (smallest face first), or None."""
        parts: list[NDArray[np.int64]] = []
        for f in sorted(faces, key=lambda p: p.tiles()):
            r = self.solve(f)
            if r is None:
                return None
            parts += r
        return parts

    def solve(self, piece: Piece, depth: int = 0) -> list[NDArray[np.int64]] | None:
        """Tilings of the pieces of ``piece`` (recursive, with the chords as alternatives)."""
        if time.perf_counter() >= self.deadline:
            self.ds.reason = "time limit"
            return None
        if piece in self.dead:  # every chord of it failed before
            return None
        out = self._solve(piece, depth)
        if out is None and time.perf_counter() < self.deadline:
            self.dead.add(piece)
        return out

    def _tiled(self, ids: NDArray[np.int64]) -> NDArray[np.int64]:
        """Count a tiled piece's ``ids`` and report the progress; returns ``ids``."""
        self.done_tiles += len(ids)
        if self.on_progress is not None:
            self.on_progress(f"divide and conquer: {self.done_tiles} of about "
                             f"{self.total_tiles:.0f} tiles")
        return ids

    def _solve(self, piece: Piece, depth: int) -> list[NDArray[np.int64]] | None:
        """:meth:`solve` past the deadline and known-failure checks."""
        size = piece.tiles()
        if size <= self.dp.target_tiles:
            ids = self.tile_piece(piece)
            if ids is not None:
                return [self._tiled(ids)]
            # a piece proven to have no tiling has none in any subdivision either
            if (size <= self.dp.min_tiles or self.cache[piece][1] == "infeasible"
                    or time.perf_counter() >= self.deadline):
                return None
        tried = 0
        for i, j in _chords(piece):
            if tried >= self.dp.chords or time.perf_counter() >= self.deadline:
                break
            halves = self.split(piece, i, j)
            if halves is None:
                continue
            tried += 1
            done = self.done_tiles
            parts: list[NDArray[np.int64]] = []
            for h in sorted(halves, key=lambda p: p.tiles()):
                r = self.solve(h, depth + 1)
                if r is None:
                    break
                parts += r
            else:
                return parts
            self.done_tiles = done
        if tried == 0 and self.dp.target_tiles < size <= self.dp.uncut_tiles:
            # no chord leaves two valid pieces (measured: letter.svg at 120 edges, pieces of
            # 123-163 tiles): the piece whole, which the depth-first cover still tiles fast
            ids = self.tile_piece(piece)
            if ids is not None:
                return [self._tiled(ids)]
        log.debug("divide: piece of ~%.0f tiles (%d edges, depth %d) failed, %d chords split",
                  size, len(piece.dirs), depth, tried)
        return None


def divide_tiling(
    boundary,
    pl: Placements,
    *,
    deadline: float,
    seed: int = 0,
    params: DivideParams | None = None,
    on_progress: Callable[[str], None] | None = None,
) -> tuple[NDArray[np.int64] | None, DivideStats]:
    """A complete tiling of ``boundary`` as placement ids of ``pl`` (module docstring).

    Parameters
    ----------
    boundary : Boundary
        The domain (outer loop from the origin, holes).
    pl : Placements
        Its P^2 placements with triangles (``coverage="full"``).
    deadline : float
        ``time.perf_counter()`` value after which no new depth-first run starts.
    seed : int
        Seed of the pieces' depth-first orders.
    params : DivideParams, optional
    on_progress : callable(text), optional
        Called after every piece tiled.

    Returns
    -------
    chosen : (t,) int64 or None
        Placement ids of a complete exact cover (checked row by row), or None (``reason``).
    stats : DivideStats
    """
    t0 = time.perf_counter()
    dp = params or DivideParams()
    ds = DivideStats()
    if pl.coverage != "full" or not pl.is_triangle.any():
        ds.reason = "P^2 placements with triangles only"
        return None, ds
    parts = None
    T = _Tiler(pl, dp, deadline, seed, ds, on_progress)
    for n_set, faces in enumerate(_face_sets(boundary)):
        if n_set >= dp.face_sets or (n_set and time.perf_counter() >= deadline):
            break
        if not all(_valid(f) for f in faces):
            continue
        T.done_tiles, T.total_tiles = 0, sum(f.tiles() for f in faces)
        parts = T.solve_all(faces)
        if parts is not None:
            break
        log.info("divide: face set %d has no tiling (%s)", n_set, ds.reason or "failed")
    if parts is None:
        ds.reason = ds.reason or ("failed" if ds.attempts else "no cut")
        ds.seconds = time.perf_counter() - t0
        log.info("divide: no tiling (%s) after %d piece attempts, %.2f s", ds.reason,
                 ds.attempts, ds.seconds)
        return None, ds
    ids = np.concatenate(parts)
    ds.seconds = time.perf_counter() - t0
    if not _exact_cover(pl, ids):
        ds.reason = "not an exact cover"
        log.warning("divide: the pieces' union is not an exact cover")
        return None, ds
    ds.pieces = len(parts)
    ds.triangles = int(pl.is_triangle[ids].sum())
    log.info("first tiling: divide and conquer, %d pieces, %d tiles, %d triangles, %d attempts "
             "(%d failed), %.2f s", ds.pieces, len(ids), ds.triangles, ds.attempts, ds.failed,
             ds.seconds)
    return ids, ds


def _exact_cover(pl: Placements, ids: NDArray[np.int64]) -> bool:
    """Every needed slice row covered exactly once by ``ids``, no other row covered."""
    N = pl.n_points
    need = ((pl.allowed[np.repeat(np.arange(N), 12)] >> np.tile(np.arange(12), N)) & 1) == 1
    x = np.zeros(pl.n_placements, bool)
    x[ids] = True
    hits = np.bincount(pl.cover_rows[x[pl.cover_cols]], minlength=12 * N)
    return bool(len(np.unique(ids)) == len(ids) and (hits[need] == 1).all() and (hits[~need] == 0).all())


def repair_triangles(pl: Placements, ids: NDArray[np.int64], *, deadline: float, seed: int = 0,
                     radii: tuple[float, ...] = (3.0, 4.0, 3.5, 5.0), node_budget: int = 2000,
                     max_windows: int | None = None) -> tuple[NDArray[np.int64], int]:
    """Remove triangles a divided tiling's cuts forced, by depth-first windows of rhombi.

    In passes over the triangles (random order, one radius of ``radii`` per pass, until a
    pass of the last radius removes none), the tiles within the radius (plane units) of a
    triangle and of its partner are freed, and their rows are covered again exactly by
    rhombi only (the compiled depth-first cover of :func:`checker_cad.tiling.front._dfs_window`,
    ``node_budget`` nodes). The partner is the nearest triangle of the opposite zone balance
    (:mod:`checker_cad.tiling.bounds`), and a window whose triangles' balances do not cancel
    is skipped: no rhombus tiling of it exists. Every accepted window keeps
    the tiling a complete exact cover with fewer triangles.

    Returns
    -------
    ids : (t,) int64
        The repaired tiling.
    removed : int
        Triangles removed.
    """
    from checker_cad.tiling.model_lns import _csr

    T, R = pl.n_placements, 12 * pl.n_points
    col_ptr, col_rows = _csr(pl.cover_cols, pl.cover_rows, T)
    row_ptr, row_cols = _csr(pl.cover_rows, pl.cover_cols, R)
    xy = to_xy(np.asarray(pl.points, dtype=np.int64))
    C = np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])
    centre = xy[C].mean(axis=1)
    x = np.zeros(T, bool)
    x[ids] = True
    tri = pl.is_triangle
    rng = np.random.default_rng(seed)
    sl = np.tile(np.arange(12), pl.n_points)
    row_rank = np.empty(R, np.int64)
    row_rank[np.lexsort((sl, np.repeat(xy[:, 0], 12), np.repeat(xy[:, 1], 12)))] = np.arange(R)
    pref = np.empty(T, np.int64)
    pref[np.lexsort((rng.random(T), pl.kind))] = np.arange(T)
    # zone balance of each triangle (bounds.py): +v0, +v1, -v0, -v1 for d = 0..3; a region
    # can be re-tiled by rhombi only if its triangles' balances cancel
    from checker_cad.tiling.placements import SHAPE_DIRS

    d_of = np.array([min(sd) % 4 if len(sd) == 3 else -1 for sd in SHAPE_DIRS])[pl.shape]
    bal = np.zeros((T, 2), np.int64)
    for d, v in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
        bal[d_of == d] = v
    removed = windows = 0
    k = 0
    while time.perf_counter() < deadline and (max_windows is None or windows < max_windows):
        radius = radii[min(k, len(radii) - 1)]
        got, win = _repair_pass(x, rng.permutation(np.flatnonzero(x & tri)), radius, deadline,
                                None if max_windows is None else max_windows - windows,
                                col_ptr, col_rows, row_ptr, row_cols, centre, tri, bal,
                                row_rank, pref, node_budget)
        removed, windows, k = removed + got, windows + win, k + 1
        if got == 0 and k >= len(radii):
            break
    log.info("triangle repair: %d windows, %d triangles removed", windows, removed)
    return np.flatnonzero(x), removed


def _repair_pass(x: NDArray[np.bool_], order: NDArray[np.int64], radius: float, deadline: float,
                 max_windows: int | None, col_ptr, col_rows, row_ptr, row_cols, centre, tri,
                 bal, row_rank, pref, node_budget: int) -> tuple[int, int]:
    """One pass of :func:`repair_triangles` over the triangles ``order``; updates the
    selection ``x (T,)`` in place; returns ``(triangles removed, windows tried)``."""
    from scipy.spatial import cKDTree

    from checker_cad.tiling.front import _dfs_window
    from checker_cad.tiling.model_lns import _gather

    T, R = len(x), len(row_ptr) - 1
    removed = windows = 0
    for t in order.tolist():
        if time.perf_counter() >= deadline or (max_windows is not None and windows >= max_windows):
            break
        if not x[t]:
            continue
        chosen = np.flatnonzero(x)
        others = chosen[tri[chosen] & (bal[chosen] == -bal[t]).all(axis=1)]
        if not len(others):
            continue
        u = others[int(np.argmin(np.hypot(*(centre[others] - centre[t]).T)))]
        mid = 0.5 * (centre[t] + centre[u])
        reach = radius + 0.5 * float(np.hypot(*(centre[u] - centre[t])))
        if reach > 3 * radius:
            continue
        tree = cKDTree(centre[chosen])
        W = chosen[np.asarray(tree.query_ball_point(mid, reach), dtype=np.int64)]
        n_tri = int(tri[W].sum())
        if n_tri < 2 or bal[W].sum(axis=0).any():
            continue
        windows += 1
        _, rows = _gather(col_ptr, col_rows, W)
        row_in = np.zeros(R, bool)
        row_in[rows] = True
        _, near = _gather(row_ptr, row_cols, np.unique(rows))
        near = np.unique(near)
        own, r = _gather(col_ptr, col_rows, near)
        bad = np.bincount(own, weights=~row_in[r], minlength=T)[near] > 0
        cand = near[~bad & ~tri[near]]
        if not len(cand):
            continue
        owner, crow = _gather(col_ptr, col_rows, cand)
        status, sol, _ = _dfs_window(cand, owner, crow, row_in, row_rank, pref, budget=node_budget)
        if sol is None:
            continue
        x[W] = False
        x[cand[sol]] = True
        removed += n_tri
    return removed, windows

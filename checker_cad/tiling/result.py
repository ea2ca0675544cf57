"""Tiling results and the exact cover check.

A :class:`TilingResult` holds one tiling: unique 4D vertices, tiles as counter-clockwise
vertex-id lists with their kind, and :class:`TilingStats`. :func:`check_cover` verifies a
tiling with exact integer arithmetic only:

* every tile is a rhombus of the set or an equilateral triangle (edge vectors are half-edges);
* at every tiling vertex the corner sectors of its tiles are disjoint and their union is
  the full circle (12 slices) inside the domain, or exactly the domain's sector at a loop
  vertex; every loop vertex is a tiling vertex; every other vertex lies strictly inside;
* the tile areas (in Z[sqrt3]) add up to the boundary's area minus the holes'.

The slice condition makes the tiles an immersed surface whose boundary is exactly the
outer loop and the holes, hence a cover of degree one: no gap, no overlap.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.lattice import DIRECTIONS_4D, loop_vertices, to_xy

__all__ = ["TilingStats", "TilingResult", "CoverCheck", "check_cover", "tile_directions"]

_FULL = (1 << 12) - 1
KINDS = ("square", "rhombus60", "rhombus30", "triangle")


def tile_directions(C: NDArray[np.int64]) -> NDArray[np.int64]:
    """Edge directions ``(t, c)`` of CCW tiles ``C (t, c, 4)``; ``-1`` for a non-half-edge."""
    C = np.asarray(C, dtype=np.int64)
    E = np.roll(C, -1, axis=1) - C
    eq = (E[..., None, :] == DIRECTIONS_4D[None, None]).all(axis=-1)  # (t, c, 12)
    return np.where(eq.any(axis=-1), eq.argmax(axis=-1), -1)


def _masks(out_dir: NDArray[np.int64], in_dir: NDArray[np.int64]) -> NDArray[np.int64]:
    n = (in_dir + 6 - out_dir) % 12
    base = (np.left_shift(1, n) - 1).astype(np.int64)
    return ((base << out_dir) | (base >> (12 - out_dir))) & _FULL


def _popcount(x: NDArray[np.int64]) -> NDArray[np.int64]:
    x = np.asarray(x, dtype=np.int64)
    c = np.zeros_like(x)
    for j in range(12):
        c += (x >> j) & 1
    return c


@dataclass(frozen=True)
class CoverCheck:
    """Outcome of :func:`check_cover`.

    Attributes
    ----------
    ok : bool
    area_ok, slices_ok, shapes_ok : bool
    twice_area : (int, int)
        Sum of the tiles' twice areas ``p + q sqrt3``.
    bad_vertices : (k, 4) int64
        4D vertices where the slice test failed.
    message : str
    """

    ok: bool
    area_ok: bool
    slices_ok: bool
    shapes_ok: bool
    twice_area: tuple[int, int]
    bad_vertices: NDArray[np.int64]
    message: str


def check_cover(boundary: Any, quads4d: NDArray[np.int64], tris4d: NDArray[np.int64]) -> CoverCheck:
    """Exact check that tiles cover ``boundary`` once (see the module docstring).

    Parameters
    ----------
    boundary : Boundary
    quads4d : (q, 4, 4) int64
        CCW rhombus corners.
    tris4d : (r, 3, 4) int64
        CCW triangle corners.
    """
    quads4d = np.asarray(quads4d, dtype=np.int64).reshape(-1, 4, 4)
    tris4d = np.asarray(tris4d, dtype=np.int64).reshape(-1, 3, 4)
    corners, masks, area_p, area_q = [], [], 0, 0
    shapes_ok = True
    for C in (quads4d, tris4d):
        if len(C) == 0:
            continue
        D = tile_directions(C)
        if (D < 0).any():
            shapes_ok = False
            D = np.where(D < 0, 0, D)
        turn = (np.roll(D, -1, axis=1) - D) % 12
        if C.shape[1] == 4:
            good = ((turn[:, 0] >= 1) & (turn[:, 0] <= 5) & (turn[:, 0] + turn[:, 1] == 6)
                    & (turn[:, 2] == turn[:, 0]) & (turn[:, 3] == turn[:, 1]))
        else:
            good = (turn == 4).all(axis=1)
        shapes_ok &= bool(good.all())
        masks.append(_masks(D, np.roll(D, 1, axis=1)).ravel())
        corners.append(C.reshape(-1, 4))
        A, B, Cc, Dd = (C[..., i] for i in range(4))
        An, Bn, Cn, Dn = (np.roll(x, -1, axis=1) for x in (A, B, Cc, Dd))
        area_p += int(((A * Cn + 3 * B * Dn) - (An * Cc + 3 * Bn * Dd)).sum())
        area_q += int(((A * Dn + B * Cn) - (An * Dd + Bn * Cc)).sum())
    want = tuple(int(x) for x in boundary.twice_area())
    area_ok = (area_p, area_q) == want
    if not corners:
        return CoverCheck(False, area_ok, False, shapes_ok, (0, 0), np.zeros((0, 4), np.int64), "no tiles")
    P = np.vstack(corners)
    M = np.concatenate(masks)
    uv, inv = np.unique(P, axis=0, return_inverse=True)
    inv = inv.ravel()
    orm = np.zeros(len(uv), dtype=np.int64)
    np.bitwise_or.at(orm, inv, M)
    cnt = np.bincount(inv, weights=_popcount(M), minlength=len(uv)).astype(np.int64)
    # required mask: full inside, the domain's sector at loop vertices
    loops = [(loop_vertices(boundary.dirs)[:-1], np.asarray(boundary.dirs))]
    loops += [(loop_vertices(h.dirs, h.start)[:-1], np.asarray(h.dirs)) for h in boundary.holes]
    need = np.full(len(uv), _FULL, dtype=np.int64)
    is_loop = np.zeros(len(uv), bool)
    missing_loop = 0
    for V, d in loops:
        d = d.astype(np.int64) % 12
        lm = _masks(d, np.roll(d, 1))
        # locate loop vertices among tiling vertices
        idx = _find_rows(uv, V)
        missing_loop += int((idx < 0).sum())
        need[idx[idx >= 0]] = lm[idx >= 0]
        is_loop[idx[idx >= 0]] = True
    bad = (orm != need) | (cnt != _popcount(orm))
    inner = ~is_loop
    if inner.any():
        where = boundary.contains(uv[inner])
        bad_inner = np.zeros(len(uv), bool)
        bad_inner[np.flatnonzero(inner)[where != 1]] = True
        bad |= bad_inner
    slices_ok = not bad.any() and missing_loop == 0
    ok = slices_ok and area_ok and shapes_ok
    msg = "exact cover" if ok else (
        f"not a cover: {int(bad.sum())} bad vertices, {missing_loop} loop vertices uncovered, "
        f"area {'ok' if area_ok else f'{(area_p, area_q)} != {want}'}, shapes {'ok' if shapes_ok else 'bad'}"
    )
    return CoverCheck(ok, area_ok, slices_ok, shapes_ok, (area_p, area_q), uv[bad], msg)


def _find_rows(U: NDArray[np.int64], V: NDArray[np.int64]) -> NDArray[np.int64]:
    """Index of each row of V in the lexicographically sorted unique rows U (-1 if absent)."""
    lo = np.minimum(U.min(axis=0), V.min(axis=0))
    span = np.maximum(U.max(axis=0), V.max(axis=0)) - lo + 1
    def key(X):
        k = np.zeros(len(X), dtype=np.int64)
        for j in range(4):
            k = k * span[j] + (X[:, j] - lo[j])
        return k
    ku, kv = key(U), key(V)
    order = np.argsort(ku)
    pos = np.clip(np.searchsorted(ku[order], kv), 0, len(ku) - 1)
    return np.where(ku[order][pos] == kv, order[pos], -1)


@dataclass(frozen=True)
class TilingStats:
    """Figures of one tiling run.

    Attributes
    ----------
    placements : int
        Number of enumerated tile placements (the model's variables).
    tiles, triangles : int
    status : str
        CP-SAT status name (``OPTIMAL``, ``FEASIBLE``...), or ``OPTIMAL`` for a constructive
        tiling that reaches the objective's lower bound.
    solve_s : float
        Wall time of the whole run (enumeration, model, search), seconds.
    proven : bool
        The objective value is proven optimal.
    method : str
        ``"cp-sat"``, ``"constructive"`` or ``"cp-sat+hint"``.
    objective : float or None
    smooth_pairs : int
        Adjacent tile pairs of the smooth combinations (Fig. 13b).
    space : str
        ``"p2"`` or ``"4d"``.
    message : str
    lower_bound : int or None
        Proven lower bound on the number of triangles (zone balance, parity, CP-SAT's bound,
        local infeasibility); ``None`` when unknown.
    interrupted : bool
        The run was stopped by Ctrl-C; this is the best complete tiling found until then.
    """

    placements: int
    tiles: int
    triangles: int
    status: str
    solve_s: float
    proven: bool = False
    method: str = "cp-sat"
    objective: float | None = None
    smooth_pairs: int = 0
    space: str = "p2"
    message: str = ""
    lower_bound: int | None = None
    interrupted: bool = False

    @property
    def gap(self) -> int | None:
        """``triangles - lower_bound`` (0: the triangle count is proven minimal)."""
        return None if self.lower_bound is None else self.triangles - self.lower_bound

    @property
    def success(self) -> bool:
        """True when a complete tiling was found."""
        return self.status in ("OPTIMAL", "FEASIBLE")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; keys placements, tiles, triangles, status, solve_s first."""
        return {
            "placements": self.placements,
            "tiles": self.tiles,
            "triangles": self.triangles,
            "status": self.status,
            "solve_s": round(float(self.solve_s), 4),
            "proven": self.proven,
            "method": self.method,
            "objective": self.objective,
            "smooth_pairs": self.smooth_pairs,
            "space": self.space,
            "message": self.message,
            "lower_bound": self.lower_bound,
            "gap": self.gap,
            "interrupted": self.interrupted,
        }


@dataclass(frozen=True)
class TilingResult:
    """One rhombic tiling of a boundary.

    Attributes
    ----------
    boundary : Boundary
    vertices4d : (n, 4) int64
        Unique tiling vertices.
    tiles : tuple of (s,) int64 arrays
        Vertex ids of each tile, counter-clockwise (4 for rhombi, 3 for triangles).
    kinds : tuple of str
        ``"square"``, ``"rhombus60"``, ``"rhombus30"`` or ``"triangle"`` per tile.
    stats : TilingStats
    symmetry : tuple of str
        Names of the imposed symmetries.
    """

    boundary: Any
    vertices4d: NDArray[np.int64]
    tiles: tuple[NDArray[np.int64], ...]
    kinds: tuple[str, ...]
    stats: TilingStats
    symmetry: tuple[str, ...] = field(default=())

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n, 2) float64 Euclidean vertex positions (drawing and export only)."""
        return to_xy(self.vertices4d)

    @property
    def quads(self) -> NDArray[np.int64]:
        """(q, 4) int64 rhombus tiles."""
        q = [t for t in self.tiles if len(t) == 4]
        return np.array(q, dtype=np.int64).reshape(-1, 4)

    @property
    def triangles(self) -> NDArray[np.int64]:
        """(r, 3) int64 triangle tiles."""
        q = [t for t in self.tiles if len(t) == 3]
        return np.array(q, dtype=np.int64).reshape(-1, 3)

    @property
    def quad_kinds(self) -> tuple[str, ...]:
        """Kinds of :attr:`quads`, in the same order."""
        return tuple(k for k, t in zip(self.kinds, self.tiles) if len(t) == 4)

    def kind_counts(self) -> dict[str, int]:
        """Number of tiles of each kind."""
        return {k: sum(1 for x in self.kinds if x == k) for k in KINDS}

    def check(self) -> CoverCheck:
        """Exact cover check of this tiling (:func:`check_cover`)."""
        V = self.vertices4d
        return check_cover(self.boundary, V[self.quads], V[self.triangles])

    def control_mesh(self) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        """The tiling as a control mesh.

        Returns
        -------
        V : (n, 3) float64
            Vertex positions (z = 0).
        F : (q, 4) int64
            The rhombi, counter-clockwise (the quad control mesh of the pattern).
        T : (r, 3) int64
            The triangle tiles, kept apart: they are not part of the quad mesh.
        """
        xy = self.vertices
        V = np.zeros((len(xy), 3))
        V[:, :2] = xy
        return V, self.quads, self.triangles

    def quad_mesh(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The rhombi as a valid quad mesh (what ``control.obj`` holds).

        Vertices used by no rhombus (corners of triangles only) are dropped, and a vertex
        where two fans of rhombi touch only at a point (possible once triangles are left
        out) is duplicated once per fan, so :class:`checker_cad.mesh.QuadMesh` accepts it.

        Returns
        -------
        V : (n, 3) float64
        F : (q, 4) int64
        """
        from checker_cad.tiling.geometry2d import split_pinched_vertices

        V, F, _ = self.control_mesh()
        if len(F) == 0:
            return np.zeros((0, 3)), F
        return split_pinched_vertices(V, F)

    def pattern(self, lam: float = 0.5) -> Any:
        """Checkerboard pattern of the rhombi (lead's :func:`checkerboard_pattern`).

        One black rectangle per rhombus (its corners are edge points at ratio ``lam``),
        so a rhombic tiling yields exactly three rectangle kinds. Triangle tiles are not in
        the quad control mesh (:meth:`quad_mesh`): they carry no rectangle and stay uncovered
        in the pattern (draw them from ``control_mesh()[2]``).
        """
        from checker_cad.mesh import QuadMesh, checkerboard_pattern

        V, F = self.quad_mesh()
        return checkerboard_pattern(QuadMesh(V, F), lam)

    def symmetric_under(self, iso: Any) -> bool:
        """Exact test that the tile set maps onto itself under an :class:`Isometry`."""
        V = self.vertices4d
        for T in (self.quads, self.triangles):
            if len(T) == 0:
                continue
            a = _tile_keys(V[T])
            b = _tile_keys(iso.apply4d(V[T]))
            if not np.array_equal(np.unique(a, axis=0), np.unique(b, axis=0)):
                return False
        return True


def _tile_keys(P: NDArray[np.int64]) -> NDArray[np.int64]:
    """(t, c) sorted scalar corner keys of tiles ``P (t, c, 4)`` (order-free identity)."""
    Q = np.asarray(P, dtype=np.int64) + (1 << 14)
    k = ((Q[..., 0] << 15 | Q[..., 1]) << 15 | Q[..., 2]) << 15 | Q[..., 3]
    return np.sort(k, axis=1)

"""Quads of an integer-seamless parametrisation with cones (the extraction of the cone route).

The map of :mod:`checker_cad.mesh.seamless` gives every triangle its own chart of the
``(s, t)`` lattice; across a cut the charts differ by a quarter-turn rotation and an integer
translation, and around a singular vertex (a cone) the charts turn by 450 (valence 5) or 270
(valence 3) degrees. The extraction

1. finds the integer points of every triangle's chart (the lattice vertices; a point on a
   shared edge or vertex once);
2. for every lattice vertex far enough inside the boundary, walks from it along the lattice
   directions of each of its quadrants (4, or the cone's 3 or 5) through the triangles,
   applying the transitions across the cuts, to the cell's three other corners: lattice
   vertices where the walk ends inside, or virtual points (the chart extrapolated) where it
   leaves the patch;
3. hands the cells to the boundary layer of the direct route
   (:func:`~checker_cad.mesh.principal_param.finish_cells`) in the patch's own planar chart
   (its UV domain scaled to about unit cells): the outer corners are moved onto the
   boundary, merged and evened out, ears and slivers removed.

Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from checker_cad.errors import OpenLoopError
from checker_cad.mesh.principal_param import (
    LatticeMesh,
    _Boundary,
    boundary_loop_edges,
    finish_cells,
)
from checker_cad.mesh.regular_layer import finish_whole_cells
from checker_cad.mesh.seamless import SeamlessMap, Topology, transition_matrix

__all__ = ["ConeExtraction", "extract_cone_lattice"]

#: steps of one walk through the triangles (a cell spans a few triangles)
MAX_STEPS = 400
#: virtual (outside) corners closer than this (lattice units) are one point
VIRTUAL_MERGE = 0.35
#: the local cell size of a vertex is kept within this range (times the median)
UNIT_RANGE = (0.4, 2.5)
#: snap distances (lattice units) tried for the boundary layer, in turn; measured on the demo
#: facade (edge 350): 0.5 and 0.6 leave sliver cells (corners of 0.3-0.6 degrees) along its
#: oblique bottom edge, 0.75 gives a sound layer and a planar run 4.9e-4 x bbox off the surface
SNAP_CANDIDATES = (0.75, 0.9, 1.0, 0.6, 0.5)
#: passes of the boundary layer's drop-and-snap loop (:func:`finish_cells`): each pass snaps the
#: vertices the last one exposed, which cascades through oblique layers; measured with
#: ``panelize --planar`` (demo facade, edge 350; loft, edge 100): 1 pass converges on both with
#: every interior white face flat, 2 and 4 passes leave cells with diagonal |cos| 0.95-0.99
#: that stall the optimiser
LAYER_PASSES = 1
#: a boundary layer with a smaller corner angle (degrees, in the chart) is not sound
MIN_CORNER_DEG = 10.0
#: a cell whose diagonals are closer to parallel than this (|cos|) is not sound: the demo
#: facade's layer with a 0.986 cell stalled the planar optimiser at the input
MAX_DIAGONAL_COS = 0.8
#: a half cell whose lone boundary corner is straighter than this (degrees, in the chart) is
#: dropped by :func:`_repair`
HALF_CELL_DEG = 175.0
#: ... and whose inner corner is closer to its base than this times the base
HALF_CELL_HEIGHT = 0.4
_EPS = 1e-9
_ROT = np.array([[0, -1], [1, 0]])


@dataclass(frozen=True)
class ConeExtraction:
    """The extracted lattice and what the walks met.

    Attributes
    ----------
    lattice : LatticeMesh
        Positions given by triangle and barycentric coordinates (of the UV triangulation).
    n_lost_walks : int
        Walks that ended on a point that is no lattice vertex (numerical trouble; 0 normally).
    candidates : list of LatticeMesh
        The manifold boundary layers of every snap distance tried, best (in the chart) first
        (``lattice`` is the first); the caller may rank them on the surface.
    whole_cells : list of LatticeMesh
        The manifold whole-cell layers (:func:`~checker_cad.mesh.regular_layer.finish_whole_cells`:
        no cell re-cut, the patch corners pinned) of the same snap distances, for a caller whose
        re-cut layers do not cover the face (they cut its corners off).
    """

    lattice: LatticeMesh
    n_lost_walks: int
    candidates: list[LatticeMesh]
    whole_cells: list[LatticeMesh] = field(default_factory=list)


class _Charts:
    """Per-triangle charts with barycentric inversion and edge transitions."""

    def __init__(self, smap: SeamlessMap, top: Topology) -> None:
        self.C = smap.C
        self.top = top
        P = smap.C
        self.p0 = P[:, 0]
        A = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)  # (t, 2, 2) columns e1 e2
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        safe = np.where(np.abs(det) > 1e-300, det, 1e-300)
        self.inv = np.stack([np.stack([A[:, 1, 1], -A[:, 0, 1]], 1), np.stack([-A[:, 1, 0], A[:, 0, 0]], 1)], 1) / safe[:, None, None]
        self.M = {r: transition_matrix(r) for r in range(-3, 4)}
        t = len(P)
        self.trans = np.zeros((t, 3, 2))
        self.mat = np.zeros((t, 3), dtype=np.int64)
        tt, tk = top.twin_tri, top.twin_k
        for k in range(3):
            ok = tt[:, k] >= 0
            r = smap.matching[:, k]
            self.mat[:, k] = r
            for rr in np.unique(r[ok]).tolist():
                sel = np.flatnonzero(ok & (r == rr))
                M = self.M[int(rr)]
                nb, nk = tt[sel, k], tk[sel, k]
                # half-edge (t, k) runs corner k -> k+1; its twin (nb, nk) runs k+1 -> k
                a = P[nb, (nk + 1) % 3] - P[sel, k] @ M.T
                b = P[nb, nk] - P[sel, (k + 1) % 3] @ M.T
                self.trans[sel, k] = 0.5 * (a + b)

    def bary(self, t: int, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        lam = self.inv[t] @ (Q - self.p0[t])
        return np.array([1.0 - lam[0] - lam[1], lam[0], lam[1]])

    def cross(self, t: int, k: int, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Q`` in the chart of the triangle across half-edge ``(t, k)``."""
        return self.M[int(self.mat[t, k])] @ Q + self.trans[t, k]

    def walk(self, t: int, P: NDArray[np.float64], Q: NDArray[np.float64]) -> tuple[bool, int, NDArray]:
        """Walk the segment ``P -> Q`` (``P`` in triangle ``t``'s chart and triangle).

        Returns ``(inside, triangle, Q)``: the triangle holding ``Q`` and ``Q`` in its chart, or
        ``(False, last triangle, Q in its chart)`` where the segment leaves the patch.
        """
        tt = self.top.twin_tri
        for _ in range(MAX_STEPS):
            lq = self.bary(t, Q)
            if lq.min() >= -_EPS:
                return True, t, Q
            lp = self.bary(t, P)
            best, tau = -1, np.inf
            for c in range(3):
                if lq[c] < -_EPS:
                    tc = lp[c] / (lp[c] - lq[c])
                    if tc < tau:
                        best, tau = c, tc
            k = (best + 1) % 3  # the half-edge opposite corner ``best``
            nb = int(tt[t, k])
            if nb < 0:
                return False, t, Q
            P = P + max(tau, 0.0) * (Q - P)
            P, Q = self.cross(t, k, P), self.cross(t, k, Q)
            t = nb
        return False, t, Q


def _lattice_points(C: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
    """All ``(triangle, key, barycentric)`` with an integer point of the triangle's chart."""
    lo = np.ceil(C.min(axis=1) - 1e-9).astype(np.int64)
    hi = np.floor(C.max(axis=1) + 1e-9).astype(np.int64)
    span = np.maximum(hi - lo + 1, 0)
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    tris, keys, bars = [], [], []
    for di in range(int(span[:, 0].max(initial=0))):
        for dj in range(int(span[:, 1].max(initial=0))):
            k = np.flatnonzero((span[:, 0] > di) & (span[:, 1] > dj) & (np.abs(det) > 1e-300))
            key = np.stack([lo[k, 0] + di, lo[k, 1] + dj], axis=1)
            q = key - C[k, 0]
            l1 = (q[:, 0] * e2[k, 1] - q[:, 1] * e2[k, 0]) / det[k]
            l2 = (e1[k, 0] * q[:, 1] - e1[k, 1] * q[:, 0]) / det[k]
            ok = (l1 >= -1e-10) & (l2 >= -1e-10) & (l1 + l2 <= 1 + 1e-10)
            tris.append(k[ok])
            keys.append(key[ok])
            bars.append(np.stack([1 - l1[ok] - l2[ok], l1[ok], l2[ok]], axis=1))
    if not tris:
        return np.zeros(0, np.int64), np.zeros((0, 2), np.int64), np.zeros((0, 3))
    return np.concatenate(tris), np.concatenate(keys), np.clip(np.concatenate(bars), 0.0, 1.0)


def _ring(T: NDArray[np.int64], top: Topology, t: int, corner: int) -> list[tuple[int, int]]:
    """Triangles ``(t, corner)`` around the vertex ``T[t, corner]``, counter-clockwise from ``t``."""
    out = [(t, corner)]
    for _ in range(64):
        # ccw next around p = T[t, c]: across the half-edge c+2 -> c (opposite to ... ), i.e. (t, c + 2)
        k = (corner + 2) % 3
        nb, nk = int(top.twin_tri[t, k]), int(top.twin_k[t, k])
        if nb < 0:
            return out
        # in nb the twin runs p -> T[t, c+2]: p is corner nk
        t, corner = nb, nk
        if (t, corner) == out[0]:
            return out
        out.append((t, corner))
    return out


def extract_cone_lattice(smap: SeamlessMap, T: NDArray[np.int64], top: Topology, uv_scaled: NDArray[np.float64],
                         *, corners: NDArray[np.int64] | None = None,
                         snaps: tuple[float, ...] = SNAP_CANDIDATES) -> ConeExtraction:
    """The quad cells of a seamless map up to the patch boundary (see the module docstring).

    The boundary layer depends on how far inside (lattice units) a lattice vertex must be to
    stay where it is; each distance of ``snaps`` is tried in turn and the first layer whose
    cells are all sound (:func:`_layer_quality`) is kept, else the one with the widest
    smallest corner angle.

    Parameters
    ----------
    smap : SeamlessMap
    T : (t, 3) int64
    top : Topology
    uv_scaled : (n, 2) float64
        The triangulation's planar chart (UV scaled to model units), counter-clockwise.
    corners : (c,) int64, optional
        Triangulation vertices at the patch corners.
    snaps : tuple of float
        Candidate snap distances (lattice units).

    Returns
    -------
    ConeExtraction
    """
    ch = _Charts(smap, top)
    C = smap.C
    # chart scale per triangle (lattice units per model unit) and globally
    U = uv_scaled[T]
    du1, du2 = U[:, 1] - U[:, 0], U[:, 2] - U[:, 0]
    a_uv = np.abs(du1[:, 0] * du2[:, 1] - du1[:, 1] * du2[:, 0])
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    a_st = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    loc = np.sqrt(a_st / np.maximum(a_uv, 1e-300))
    g = float(np.median(loc))
    st = uv_scaled * g  # the planar chart in about lattice units
    bnd = _Boundary(st, boundary_loop_edges(T))
    tris, keys, bars = _lattice_points(C)
    P = np.einsum("kj,kjc->kc", bars, st[T[tris]])
    _, vid = np.unique(_merge(P, 1e-7), return_inverse=True)  # one vertex per location
    nv = int(vid.max()) + 1 if len(vid) else 0
    reg = {(int(t), int(k0), int(k1)): int(v) for t, (k0, k1), v in zip(tris.tolist(), keys.tolist(), vid.tolist())}
    first = np.full(nv, -1, dtype=np.int64)
    first[vid[::-1]] = np.arange(len(vid))[::-1]
    vpos = P[first]
    # the local cell size (st units) at each vertex: the chart scale around its triangle,
    # kept within UNIT_RANGE of the median (a sliver triangle near a cone is noise)
    vunit = np.clip(g / _smooth_scale(T, loc, a_st)[tris[first]], *UNIT_RANGE) if nv else np.zeros(0)
    dist = bnd.closest(vpos)[0] / vunit if nv else np.zeros(0)  # to the boundary, in cells
    sing = set(smap.singular.tolist())
    cells_of: dict[int, list[list[tuple]]] = {}
    lost = 0
    for v in np.flatnonzero(dist > min(snaps)).tolist():
        r = first[v]
        cells_of[v], n_lost = _vertex_cells(ch, T, top, v, int(tris[r]), keys[r].astype(np.float64), bars[r],
                                            sing, reg, vpos, st, float(vunit[v]))
        lost += n_lost
    found, whole = [], []
    for snap in snaps:
        inner = dist > snap
        cells = [c for v in np.flatnonzero(inner).tolist() for c in cells_of[v]]
        lat = _repair(_assemble(cells, vpos, vunit, inner, tris[first], bars[first], st, bnd, corners), bnd)
        found.append((_layer_quality(lat), -len(found), lat))
        try:
            lat = _repair(_assemble(cells, vpos, vunit, inner, tris[first], bars[first], st, bnd, corners,
                                    whole=True), bnd)
        except OpenLoopError:  # its cells' boundary does not close into loops: no candidate
            continue
        if _layer_quality(lat)[1]:
            whole.append(lat)
    found.sort(key=lambda x: x[:2], reverse=True)
    return ConeExtraction(found[0][2], lost, [f[2] for f in found if f[0][1]] or [found[0][2]], whole)


def _vertex_cells(ch: _Charts, T: NDArray, top: Topology, v: int, t0: int, key: NDArray, bar: NDArray,
                  sing: set[int], reg: dict, vpos: NDArray, st: NDArray, unit: float
                  ) -> tuple[list[list[tuple]], int]:
    """The cells of every quadrant of lattice vertex ``v`` (in triangle ``t0`` at ``key``):
    corners ``("v", vertex, 0)`` or ``("o", position in st, cell size)``; and the lost walks."""
    c = int(np.argmax(bar))
    cone = bool(bar[c] > 1 - 1e-9 and int(T[t0, c]) in sing)
    if cone:  # a cone: the lattice directions of its ring's sectors
        starts = _cone_quadrants(ch, T, top, t0, c)
    else:
        starts = [(t0, key, np.array(d, float)) for d in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    out, lost = [], 0
    for t, x, d in starts:
        cell: list[tuple] = [("v", v, 0.0)]
        for off in (d, d + _ROT @ d, _ROT @ d):
            tt, xs, u = _cone_start(ch, T, top, t, x, off) if cone else (t, x, off)
            inside, te, Q = ch.walk(tt, xs.copy(), xs + u)
            if not inside:
                cell.append(("o", ch.bary(te, Q) @ st[T[te]], unit))
                continue
            w = reg.get((te, int(np.rint(Q[0])), int(np.rint(Q[1]))))
            if w is None or np.abs(Q - np.rint(Q)).max() > 1e-6:
                lost += 1
                w = _nearest(vpos, ch.bary(te, Q) @ st[T[te]], 0.05)
            if w is None:
                break
            cell.append(("v", w, 0.0))
        if len(cell) == 4:
            out.append(cell)
    return out, lost


def _layer_quality(lat: LatticeMesh) -> tuple[bool, bool, float, float]:
    """``(sound, manifold, -max |cos| of the diagonals, smallest corner angle in degrees)`` of
    a lattice (larger is better): sound when it is manifold (one fan of cells per vertex, no
    flipped cell), no corner is below :data:`MIN_CORNER_DEG` and no cell's diagonals are
    closer to parallel than :data:`MAX_DIAGONAL_COS` (the optimiser cannot open such a cell)."""
    F = lat.F
    if len(F) == 0:
        return False, False, -1.0, 0.0
    from checker_cad.mesh.principal_param import _cell_area

    Q = lat.st[F]
    smallest = float(_corner_angles(Q).min())
    manifold = _manifold(F, len(lat.st)) and bool(np.all(_cell_area(Q) > 0))
    cos = float(_diagonal_cos(Q).max())
    return bool(manifold and smallest >= MIN_CORNER_DEG and cos <= MAX_DIAGONAL_COS), manifold, -cos, smallest


def _diagonal_cos(Q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|cos|`` of the angle between the two diagonals of quads ``Q (m, 4, 2)``."""
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    return np.abs(np.einsum("mc,mc->m", d1, d2)) / np.maximum(
        np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1), 1e-300)


def _corner_angles(Q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Corner angles ``(m, 4)`` in degrees of quads ``Q (m, 4, 2)``."""
    a = np.roll(Q, -1, axis=1) - Q
    b = np.roll(Q, 1, axis=1) - Q
    cosang = np.einsum("mkc,mkc->mk", a, b) / np.maximum(np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2), 1e-300)
    return np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))


def _fans(F: NDArray[np.int64], v: int) -> list[list[int]]:
    """The cells around vertex ``v`` grouped into fans (chained across shared edges)."""
    ks = np.flatnonzero((F == v).any(axis=1)).tolist()
    out_of, in_of = {}, {}
    for k in ks:
        f = F[k].tolist()
        j = f.index(v)
        out_of[k], in_of[k] = f[(j + 1) % 4], f[j - 1]
    parent = {k: k for k in ks}

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    by_in = {}
    for k in ks:
        by_in.setdefault(in_of[k], []).append(k)
    for k in ks:
        for m in by_in.get(out_of[k], []):
            parent[root(k)] = root(m)
    groups: dict[int, list[int]] = {}
    for k in ks:
        groups.setdefault(root(k), []).append(k)
    return sorted(groups.values(), key=len, reverse=True)


def _repair(lat: LatticeMesh, bnd: _Boundary, passes: int = 2) -> LatticeMesh:
    """Drop flipped cells at the boundary, all but the largest fan of cells at a vertex with
    several, and ears (three boundary edges); vertices this leaves on the mesh boundary are moved
    onto the patch boundary. At most ``passes`` rounds (each can expose more cells: dropping
    slivers too was measured to cascade through the oblique layer of the demo facade)."""
    from checker_cad.mesh.principal_param import _cell_area, _quad_boundary_edges, _snap

    F, pos, tri, bary = lat.F.copy(), lat.st.copy(), lat.tri.copy(), lat.bary.copy()
    edge, on_b = lat.edge.copy(), lat.on_boundary.copy()
    for _ in range(passes + 1):
        if len(F) == 0:
            break
        be, nb = _quad_boundary_edges(F)
        exposed = np.setdiff1d(np.unique(be), np.flatnonzero(on_b))
        if exposed.size:  # left on the mesh boundary by the layer's last drops, or by ours
            _snap(exposed, pos, bary, edge, bnd)
            tri[exposed] = -1
            on_b[exposed] = True
        touches = on_b[F].any(axis=1)
        flipped = _cell_area(pos[F]) <= 0
        drop = (nb >= 3) | (touches & flipped)
        # a half cell left by the layer whose lone boundary corner is straight (a boundary
        # vertex in one cell on a straight run): its white face is a collinear sliver (the
        # demo facade's kit refused one, at 179.8 degrees, as a solid of negative volume);
        # dropped, its inner corner is snapped onto the boundary next round
        drop[_straight_half_cells(F, pos, on_b)] = True
        n = len(pos)
        v, out, inn = F.ravel(), np.roll(F, -1, axis=1).ravel(), np.roll(F, 1, axis=1).ravel()
        links = np.bincount(v[np.isin(v * n + out, v * n + inn)], minlength=n)
        for w in np.flatnonzero(np.bincount(v, minlength=n) - links >= 2).tolist():
            for group in _fans(F, w)[1:]:
                drop[group] = True
        if not drop.any() or _ == passes:
            break
        F = F[~drop]
    used, F = np.unique(F, return_inverse=True)
    return LatticeMesh(F.reshape(-1, 4), pos[used], tri[used], bary[used], edge[used], on_b[used],
                       lat.n_dropped + len(lat.F) - len(F.reshape(-1, 4)))


def _straight_half_cells(F: NDArray[np.int64], pos: NDArray[np.float64], on_b: NDArray[np.bool_]
                         ) -> NDArray[np.int64]:
    """Thin half cells (:func:`~checker_cad.mesh.principal_param._half_cells`): the lone
    boundary corner above :data:`HALF_CELL_DEG` in the chart, the inner corner closer than
    :data:`HALF_CELL_HEIGHT` x the base to the base (a cell cut in half along its diagonal has
    0.5). Measured: dropping every half cell cascaded on the 3 x 2 m loft, whose boundary runs
    along lattice diagonals (edge 150: 209 quads instead of 235, and its planar run stopped
    converging)."""
    from checker_cad.mesh.principal_param import _half_cells

    out = []
    for k, j in _half_cells(F, pos, on_b, set()).items():
        f = F[k]
        a, b = pos[f[j - 1]] - pos[f[j]], pos[f[(j + 1) % 4]] - pos[f[j]]
        cosang = a @ b / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-300)
        base = pos[f[(j + 1) % 4]] - pos[f[j - 1]]
        apex = pos[f[(j + 2) % 4]] - pos[f[j - 1]]
        height = abs(base[0] * apex[1] - base[1] * apex[0]) / max(float(base @ base), 1e-300)
        if cosang < np.cos(np.radians(HALF_CELL_DEG)) and height < HALF_CELL_HEIGHT:
            out.append(k)
    return np.array(out, dtype=np.int64)


def _manifold(F: NDArray[np.int64], n: int) -> bool:
    """Every directed edge once, and every vertex with one fan of cells (the cells around it
    chained across their shared edges: cells minus links is 0 inside, 1 on the boundary)."""
    e = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    if len(np.unique(e, axis=0)) != len(e):
        return False
    v, out, inn = F.ravel(), np.roll(F, -1, axis=1).ravel(), np.roll(F, 1, axis=1).ravel()
    key_out, key_in = v * n + out, v * n + inn
    links = np.bincount(v[np.isin(key_out, key_in)], minlength=n)
    cells = np.bincount(v, minlength=n)
    return bool(np.all(cells - links <= 1))


def _smooth_scale(T: NDArray[np.int64], loc: NDArray[np.float64], area: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per triangle, the area-weighted mean chart scale over the triangles sharing a vertex with it."""
    n = int(T.max()) + 1
    num, den = np.zeros(n), np.zeros(n)
    w = np.maximum(area, 0.0)
    for k in range(3):
        np.add.at(num, T[:, k], w * loc)
        np.add.at(den, T[:, k], w)
    vert = num / np.maximum(den, 1e-300)
    return np.where(den[T].min(axis=1) > 0, vert[T].mean(axis=1), loc)


def _cone_quadrants(ch: _Charts, T: NDArray, top: Topology, t0: int, c0: int
                    ) -> list[tuple[int, NDArray, NDArray]]:
    """``(triangle, point, direction)`` of every lattice direction leaving a cone vertex."""
    out = []
    for t, c in _ring(T, top, t0, c0):
        x = ch.C[t, c]
        ea, eb = ch.C[t, (c + 1) % 3] - x, ch.C[t, (c + 2) % 3] - x
        for d in ((1, 0), (0, 1), (-1, 0), (0, -1)):
            dd = np.array(d, float)
            if _in_sector(ea, eb, dd):
                out.append((t, np.rint(x), dd))
    return out


def _in_sector(ea: NDArray, eb: NDArray, d: NDArray) -> bool:
    """``d`` in the half-open ccw sector ``[ea, eb)``."""
    return bool(ea[0] * d[1] - ea[1] * d[0] >= 0 and d[0] * eb[1] - d[1] * eb[0] > 0)


def _cone_start(ch: _Charts, T: NDArray, top: Topology, t: int, x: NDArray, u: NDArray
                ) -> tuple[int, NDArray, NDArray]:
    """The triangle of the cone's ring (counter-clockwise from ``t``) whose sector holds ``u``,
    the cone and ``u`` in its chart."""
    c = int(np.argmin(np.linalg.norm(ch.C[t] - x, axis=1)))
    for tt, cc in _ring(T, top, t, c):
        xx = ch.C[tt, cc]
        if _in_sector(ch.C[tt, (cc + 1) % 3] - xx, ch.C[tt, (cc + 2) % 3] - xx, u):
            return tt, np.rint(xx), u
        k = (cc + 2) % 3
        u = ch.M[int(ch.mat[tt, k])] @ u
    return t, x, u


def _nearest(vpos: NDArray, p: NDArray, radius: float) -> int | None:
    d = np.linalg.norm(vpos - p, axis=1)
    k = int(np.argmin(d)) if len(d) else -1
    return k if k >= 0 and d[k] < radius else None


def _merge(P: NDArray[np.float64], radius: float) -> NDArray[np.int64]:
    """A representative index per point, points closer than ``radius`` sharing one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(P) == 0:
        return np.zeros(0, np.int64)
    pairs = np.array(sorted(cKDTree(P).query_pairs(radius)), dtype=np.int64).reshape(-1, 2)
    A = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(P), len(P)))
    return connected_components(A, directed=False)[1].astype(np.int64)


def _assemble(cells: list[list[tuple]], vpos: NDArray, vunit: NDArray, inner: NDArray, vtri: NDArray,
              vbar: NDArray, st: NDArray, bnd: _Boundary, corners: NDArray | None, *,
              whole: bool = False) -> LatticeMesh:
    """Number the virtual corners, drop duplicate cells, and finish the boundary layer.

    ``vunit (k,)``: the local cell size (in ``st`` units) at each lattice vertex; each virtual
    corner (``("o", position, cell size)``) carries its own. ``whole``: finish with whole
    cells (:func:`~checker_cad.mesh.regular_layer.finish_whole_cells`) instead of re-cut ones.
    """
    nv = len(vpos)
    vp = np.array([p for cell in cells for kind, p, _ in cell if kind == "o"]).reshape(-1, 2)
    vu = np.array([u for cell in cells for kind, _, u in cell if kind == "o"])
    vl = _merge(vp / 1.0, VIRTUAL_MERGE * float(np.median(vu)) if len(vu) else 1.0)
    _, vl = np.unique(vl, return_inverse=True)
    nvirt = int(vl.max()) + 1 if len(vl) else 0
    vsum = np.zeros((nvirt, 2))
    np.add.at(vsum, vl, vp)
    vcnt = np.bincount(vl, minlength=nvirt)
    pos = np.concatenate([vpos, vsum / np.maximum(vcnt, 1)[:, None]])
    usum = np.zeros(nvirt)
    np.add.at(usum, vl, vu)
    unit = np.concatenate([vunit, usum / np.maximum(vcnt, 1)])
    F, seen, k = [], set(), 0
    for cell in cells:
        ids = []
        for kind, p, _ in cell:
            if kind == "v":
                ids.append(int(p))
            else:
                ids.append(nv + int(vl[k]))
                k += 1
        key = frozenset(ids)
        if len(key) == 4 and key not in seen:
            seen.add(key)
            F.append(ids)
    F = np.array(F, dtype=np.int64).reshape(-1, 4)
    is_in = np.concatenate([inner, np.zeros(nvirt, bool)])
    tri = np.concatenate([np.where(inner, vtri, -1), -np.ones(nvirt, np.int64)])
    bary = np.concatenate([vbar, np.zeros((nvirt, 3))])
    # keep only the vertices the cells use (finish_cells expects none unused)
    used, inv = np.unique(F, return_inverse=True)
    F = inv.reshape(-1, 4)
    if whole:
        return finish_whole_cells(F, pos[used], is_in[used], tri[used], bary[used], st, bnd, corners=corners)
    return finish_cells(F, pos[used], is_in[used], tri[used], bary[used], st, bnd, corners=corners, max_passes=LAYER_PASSES,
                        unit=unit[used])

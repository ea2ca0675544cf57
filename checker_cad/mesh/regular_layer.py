"""A boundary layer of the principal lattice that keeps every interior vertex regular (issue 14).

:func:`~checker_cad.mesh.principal_param.extract_lattice` re-cuts the lattice cells that the
face boundary crosses (merged, absorbed and split half cells), which leaves interior vertices
of valence 3 and 5 along the boundary: their white faces are n-gons that cannot be flat.
:func:`extract_regular_lattice` never re-cuts a cell. It keeps whole lattice cells (every cell
with a corner farther than :data:`~checker_cad.mesh.principal_param.SNAP_DISTANCE` inside the
boundary), drops the cells that would have no interior corner or pinch the mesh boundary, and
maps the boundary loop of the kept cells onto the patch boundary, in order along it and with
the patch corners pinned. An interior vertex of a union of lattice cells is in four of them,
so every interior vertex has valence 4; the boundary takes the lattice's turning against it
with boundary vertices in one cell (valence 2) and in three (valence 4) where the boundary
crosses lattice rows (discrete Gauss-Bonnet: ``sum over boundary (3 - valence) = 4`` once the
interior is regular). A boundary vertex in one cell on a straight run makes a zero-area white
triangle, which the kit leaves out (:mod:`checker_cad.fabrication.degenerate`); its black
rectangle reaches the boundary.

Pure numpy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.principal_param import (
    SNAP_DISTANCE,
    LatticeMesh,
    _Boundary,
    _locate,
    boundary_loop_edges,
)

__all__ = ["extract_regular_lattice", "finish_whole_cells", "CORNER_REACH", "RAW_WEIGHT"]

#: a patch corner is pinned to the nearest boundary vertex of the kept cells within this
#: distance (lattice units)
CORNER_REACH = 1.5
#: weight of the closest-point position against even spacing (by count) when the boundary
#: vertices are placed along the boundary between two pinned corners
RAW_WEIGHT = 0.9

_OFF = np.array([(0, 0), (1, 0), (1, 1), (0, 1)])


def extract_regular_lattice(st: NDArray[np.float64], T: NDArray[np.int64], *,
                            corners: NDArray[np.int64] | None = None) -> LatticeMesh:
    """Whole quads of the integer ``(s, t)`` lattice over a triangulated patch, up to its boundary.

    Parameters
    ----------
    st : (n, 2) float64
        Lattice coordinates of the triangulation vertices (orientation-preserving, fold-free).
    T : (t, 3) int64
    corners : (c,) int64, optional
        Triangulation vertices at the patch's corners (boundary vertices).

    Returns
    -------
    LatticeMesh
        Every interior vertex in four cells; boundary vertices on the boundary polyline, in
        the order of the cells' boundary loop, one on each patch corner it reaches.
    """
    found = _locate(st, T)
    bnd = _Boundary(st, boundary_loop_edges(T))
    keys = np.array(sorted(found), dtype=np.int64).reshape(-1, 2)
    dist = bnd.closest(keys.astype(np.float64))[0] if len(keys) else np.zeros(0)
    deep = keys[dist > SNAP_DISTANCE]
    cells = np.unique(np.concatenate([deep - o for o in _OFF]), axis=0) if len(deep) else np.zeros((0, 2), np.int64)
    uniq, inv = np.unique((cells[:, None, :] + _OFF[None]).reshape(-1, 2), axis=0, return_inverse=True)
    inside = np.array([tuple(k) in found for k in uniq.tolist()], dtype=bool)
    tri = np.full(len(uniq), -1, dtype=np.int64)
    bary = np.zeros((len(uniq), 3))
    for v in np.flatnonzero(inside).tolist():
        tri[v], bary[v] = found[tuple(uniq[v].tolist())]
    return finish_whole_cells(inv.reshape(-1, 4), uniq.astype(np.float64), inside, tri, bary, st, bnd,
                              corners=corners)


def finish_whole_cells(F: NDArray[np.int64], pos: NDArray[np.float64], inside: NDArray[np.bool_],
                       tri: NDArray[np.int64], bary: NDArray[np.float64], st: NDArray[np.float64],
                       bnd: _Boundary, *, corners: NDArray[np.int64] | None = None) -> LatticeMesh:
    """Whole cells up to the boundary: cells dropped as :func:`_clean_cells` says, the
    vertices left on the cells' boundary moved onto the patch boundary (:func:`_place_boundary`).

    Parameters
    ----------
    F : (m, 4) int64
        Cells, counter-clockwise in ``pos``, each with a corner deep inside the patch.
    pos : (k, 2) float64
        The vertices in the chart ``st`` is in (about unit cells).
    inside : (k,) bool
        Vertices located in the triangulation (``tri``, ``bary`` valid): the ones that may stay
        interior.
    tri, bary : (k,) int64, (k, 3) float64
    st : (n, 2) float64
        The triangulation vertices in that chart.
    bnd : _Boundary
        Its boundary polyline.
    corners : (c,) int64, optional

    Returns
    -------
    LatticeMesh
    """
    n_cells = len(F)
    F = _clean_cells(F, inside)
    used, F = np.unique(F, return_inverse=True)
    F = F.reshape(-1, 4)
    pos, tri, bary = pos[used].copy(), tri[used].copy(), bary[used].copy()
    on_b = _on_boundary(F, len(pos))
    tri[on_b] = -1
    edge = np.full((len(pos), 2), -1, dtype=np.int64)
    if len(F):
        _place_boundary(F, np.bincount(F.ravel(), minlength=len(pos)), pos, bary, edge, st, bnd, corners)
    return LatticeMesh(F, pos, tri, bary, edge, on_b, n_cells - len(F))


def _on_boundary(F: NDArray[np.int64], n: int) -> NDArray[np.bool_]:
    """``(n,)``: the vertices on a boundary edge of the quads."""
    out = np.zeros(n, dtype=bool)
    if len(F):
        out[_boundary_edges(F).ravel()] = True
    return out


def _clean_cells(F: NDArray[np.int64], inside: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Drop kept cells until every cell has an interior corner (a vertex on no boundary edge;
    on the lattice, one in four cells), no interior vertex lies outside the patch and the
    boundary has no pinch (a vertex with two boundary loops through it).

    Parameters
    ----------
    F : (m, 4) int64
        Lattice cells (counter-clockwise).
    inside : (k,) bool
        Vertices that may be interior (lattice points located inside the patch).
    """
    for _ in range(len(F) + 1):
        if len(F) == 0:
            return F
        be = _boundary_edges(F)
        interior = np.bincount(F.ravel(), minlength=len(inside)) > 0
        interior[be.ravel()] = False
        n_in = interior[F].sum(axis=1)
        drop = n_in == 0
        bad = np.flatnonzero(interior & ~inside)
        out_deg = np.bincount(be[:, 0], minlength=len(inside))
        bad = np.concatenate([bad, np.flatnonzero(out_deg > 1)])
        for v in bad.tolist():  # one cell per offending vertex: the one with fewest interior corners
            k = np.flatnonzero((F == v).any(axis=1))
            drop[k[np.argmin(n_in[k])]] = True
        if not drop.any():
            return F
        F = F[~drop]
    return F


def _boundary_edges(F: NDArray[np.int64]) -> NDArray[np.int64]:
    """Directed boundary edges ``(e, 2)`` of a quad mesh (their cell on the left)."""
    e = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    n = int(F.max()) + 1
    fwd = e[:, 0] * n + e[:, 1]
    return e[~np.isin(fwd, e[:, 1] * n + e[:, 0])]


def _loops(edges: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """The closed vertex loops ``[(k,) ...]`` of directed edges with one successor each.

    Raises
    ------
    OpenLoopError
        A chain of the edges ends at a vertex without a successor (with the chain).
    """
    from checker_cad.errors import OpenLoopError

    nxt = dict(zip(edges[:, 0].tolist(), edges[:, 1].tolist()))
    loops, seen = [], set()
    for s in edges[:, 0].tolist():
        if s in seen:
            continue
        loop, v = [], s
        while v not in seen:
            seen.add(v)
            loop.append(v)
            if v not in nxt:
                raise OpenLoopError(f"the kept cells' boundary does not close: vertex {v} ends an "
                                    f"open chain of {len(loop)} vertices", vertices=loop)
            v = nxt[v]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def _place_boundary(F: NDArray[np.int64], count: NDArray[np.int64], pos: NDArray, bary: NDArray,
                    edge: NDArray, st: NDArray[np.float64], bnd: _Boundary,
                    corners: NDArray[np.int64] | None) -> None:
    """Move the boundary vertices of the kept cells onto the patch boundary (in place), loop by
    loop, in order along it: each goes to its closest boundary point made monotone and blended
    with even spacing between the pinned patch corners (:data:`RAW_WEIGHT`)."""
    face_loops = _loops(bnd.edges)
    where = {(int(a), int(b)): k for k, (a, b) in enumerate(bnd.edges.tolist())}
    loop_of = np.zeros(len(bnd.edges), dtype=np.int64)
    at = np.zeros(len(bnd.edges), dtype=np.int64)
    cum = []
    for li, L in enumerate(face_loops):
        pairs = [(int(a), int(b)) for a, b in zip(L, np.roll(L, -1))]
        if any(p not in where for p in pairs):  # a vertex on two of the face's boundary loops
            from checker_cad.errors import OpenLoopError

            raise OpenLoopError("the face's boundary loops share a vertex: its boundary edges do "
                                "not close into simple loops", vertices=L.tolist())
        idx = np.array([where[p] for p in pairs])
        loop_of[idx], at[idx] = li, np.arange(len(L))
        cum.append(np.concatenate([[0.0], np.cumsum(np.linalg.norm(st[np.roll(L, -1)] - st[L], axis=1))]))
    cset = set() if corners is None else set(np.asarray(corners, dtype=np.int64).tolist())
    src = _ray_sources(F, _on_boundary(F, len(pos)))
    for U in _loops(_boundary_edges(F)):
        _, e, tau = bnd.closest(pos[U])
        e, tau = _ray_hits(pos, src, U, bnd, e, tau)
        li = int(np.bincount(loop_of[e]).argmax())
        L, c = face_loops[li], cum[li]
        sig = c[at[e]] + tau * (c[at[e] + 1] - c[at[e]])
        sig[loop_of[e] != li] = np.nan
        pins = _pin_corners(U, count, pos, st, [(c[k], int(v)) for k, v in enumerate(L.tolist()) if v in cset])
        par = _loop_parameters(sig, pins, c[-1])
        k = np.clip(np.searchsorted(c, par, side="right") - 1, 0, len(L) - 1)
        t = np.clip((par - c[k]) / np.maximum(c[k + 1] - c[k], 1e-300), 0.0, 1.0)
        a, b = L[k], L[(k + 1) % len(L)]
        pos[U] = st[a] + t[:, None] * (st[b] - st[a])
        edge[U] = np.stack([a, b], axis=1)
        bary[U] = np.stack([1.0 - t, t, np.zeros_like(t)], axis=1)


def _pin_corners(U: NDArray[np.int64], count: NDArray[np.int64], pos: NDArray[np.float64],
                 st: NDArray[np.float64], corners: list[tuple[float, int]]) -> list[tuple[int, float]]:
    """``[(position in U, loop parameter)]`` of the patch corners pinned to loop vertices, in
    loop order: each corner takes the nearest vertex within :data:`CORNER_REACH` (one in a
    single cell preferred at a tie of up to 0.3), keeping the cyclic order."""
    pins = []
    for g, c in corners:
        d = np.linalg.norm(pos[U] - st[c], axis=1) - 0.3 * (count[U] == 1)
        i = int(np.argmin(d))
        if d[i] < CORNER_REACH:
            pins.append((i, g))
    pins.sort(key=lambda p: p[1])
    if not pins:
        return pins
    i0 = pins[0][0]
    out, last = [pins[0]], 0
    for i, g in pins[1:]:
        r = (i - i0) % len(U)
        if r > last:
            out.append((i, g))
            last = r
    return out


def _loop_parameters(sig: NDArray[np.float64], pins: list[tuple[int, float]], perimeter: float
                     ) -> NDArray[np.float64]:
    """Boundary parameters ``(N,)`` of a loop's vertices: the closest-point parameters ``sig``
    (nan where unknown) unwrapped along the loop, clamped between the pins, made
    non-decreasing and blended with even spacing, so strictly increasing."""
    N = len(sig)
    s = np.asarray(sig, dtype=np.float64)
    if pins:
        i0, g0 = pins[0]
    else:
        i0 = int(np.flatnonzero(~np.isnan(s))[0]) if (~np.isnan(s)).any() else 0
        g0 = 0.0 if np.isnan(s[i0]) else float(s[i0])
    order = (i0 + np.arange(N)) % N
    r = s[order] - g0
    valid = ~np.isnan(r)
    r = np.where(valid, r, 0.0)[np.maximum.accumulate(np.where(valid, np.arange(N), 0))]  # carry forward
    step = np.diff(np.concatenate([[0.0], r]))
    delta = np.cumsum((step + 0.5 * perimeter) % perimeter - 0.5 * perimeter)
    anchors = [(0, 0.0)] + [((i - i0) % N, (g - g0) % perimeter) for i, g in pins[1:]] + [(N, perimeter)]
    out = np.zeros(N)
    for (ia, ga), (ib, gb) in zip(anchors[:-1], anchors[1:]):
        j = np.arange(ia, ib)
        raw = np.maximum.accumulate(np.clip(delta[j], ga, gb))
        even = ga + (gb - ga) * (j - ia) / max(ib - ia, 1)
        out[j] = RAW_WEIGHT * raw + (1.0 - RAW_WEIGHT) * even
        out[ia] = ga
    res = np.empty(N)
    res[order] = (g0 + out) % perimeter
    return res


def _ray_sources(F: NDArray[np.int64], on_b: NDArray[np.bool_]) -> NDArray[np.int64]:
    """For each vertex, the interior vertex ``(n,)`` whose lattice line through it is followed
    onto the boundary (-1: none, or not interior): a vertex in one cell takes the cell's
    opposite corner, one in three cells the opposite corner of the middle cell (both along a
    diagonal, a principal direction), one in two cells its neighbour along their shared edge
    (the lattice line continued)."""
    n = len(on_b)
    be = _boundary_edges(F)
    bnb: dict[int, set[int]] = {}
    for a, b in be.tolist():
        bnb.setdefault(a, set()).add(b)
        bnb.setdefault(b, set()).add(a)
    cells: dict[int, list[list[int]]] = {}
    for f in F.tolist():
        for j, v in enumerate(f):
            if on_b[v]:
                cells.setdefault(v, []).append(f[j:] + f[:j])  # v first
    src = np.full(n, -1, dtype=np.int64)
    for v, cs in cells.items():
        if len(cs) in (1, 3):
            mid = [c for c in cs if not (set(c[1:]) & bnb.get(v, set()))] if len(cs) == 3 else cs
            o = mid[0][2] if len(mid) == 1 else -1
        elif len(cs) == 2:
            shared = (set(cs[0][1:]) & set(cs[1][1:])) - bnb.get(v, set())
            o = shared.pop() if len(shared) == 1 else -1
        else:
            o = -1
        if o >= 0 and not on_b[o]:
            src[v] = o
    return src


def _ray_hits(pos: NDArray[np.float64], src: NDArray[np.int64], U: NDArray[np.int64], bnd: _Boundary,
              e: NDArray[np.int64], tau: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Boundary edge ``(q,)`` and parameter ``(q,)`` where the ray from each vertex's source
    through it first leaves the patch; ``e, tau`` (the closest points) where it has no source
    or the ray misses within three lattice units."""
    e, tau = e.copy(), tau.copy()
    rows = np.flatnonzero(src[U] >= 0)
    if rows.size == 0:
        return e, tau
    o = pos[src[U[rows]]]
    d = pos[U[rows]] - o
    a, ab = bnd.a, bnd.b - bnd.a
    den = d[:, None, 0] * ab[None, :, 1] - d[:, None, 1] * ab[None, :, 0]
    w = a[None] - o[:, None]
    safe = np.where(np.abs(den) > 1e-12, den, np.inf)
    lam = (w[..., 0] * ab[None, :, 1] - w[..., 1] * ab[None, :, 0]) / safe
    mu = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / safe
    ok = (lam > 1e-9) & (lam < 3.0) & (mu >= 0.0) & (mu <= 1.0)
    lam = np.where(ok, lam, np.inf)
    k = lam.argmin(axis=1)
    hit = np.isfinite(lam[np.arange(len(rows)), k])
    e[rows[hit]] = k[hit]
    tau[rows[hit]] = mu[np.arange(len(rows)), k][hit]
    return e, tau

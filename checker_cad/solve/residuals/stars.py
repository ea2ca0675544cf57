"""Vertex stars of interior valence-4 vertices, from the face corners (vectorised)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checker_cad.mesh.topology import boundary_corners, boundary_edges

__all__ = ["Stars", "regular_stars", "boundary_edges", "boundary_corners"]


@dataclass(frozen=True)
class Stars:
    """The stars of the interior vertices with exactly four quads (4-corner white faces).

    Attributes
    ----------
    center : (k,) int64
        The vertices.
    prev, next, opp : (k, 4) int64
        For the four corners at ``center``: the previous / next / opposite vertex of that
        corner in its quad. ``(prev[:, c], next[:, c])`` are consecutive ring neighbours.
    ring : (k, 4) int64
        The four ring neighbours in cyclic order.
    pairs : (k, 2, 2) int64
        Opposite vertices ``(opp_a, opp_b)`` of the two polylines of the diagonal mesh through
        ``center`` (second differences ``opp_a - 2 v + opp_b``).
    """

    center: np.ndarray
    prev: np.ndarray
    next: np.ndarray
    opp: np.ndarray
    ring: np.ndarray
    pairs: np.ndarray


def regular_stars(F: np.ndarray, n: int) -> Stars:
    """Find the interior valence-4 vertices of a quad mesh and their stars.

    Parameters
    ----------
    F : (m, 4) int64
    n : int
        Number of vertices.
    """
    F = np.asarray(F, dtype=np.int64)
    _, bmask = boundary_edges(F)
    bmask = np.pad(bmask, (0, max(0, n - bmask.shape[0])))[:n]
    v = F.ravel()
    k = np.tile(np.arange(4), F.shape[0])
    f = np.repeat(np.arange(F.shape[0]), 4)
    count = np.bincount(v, minlength=n)
    good = (count == 4) & ~bmask
    sel = good[v]
    order = np.argsort(v[sel], kind="stable")
    cf, ck = f[sel][order], k[sel][order]
    center = v[sel][order].reshape(-1, 4)[:, 0]
    prev = F[cf, (ck - 1) % 4].reshape(-1, 4)
    nxt = F[cf, (ck + 1) % 4].reshape(-1, 4)
    opp = F[cf, (ck + 2) % 4].reshape(-1, 4)
    # cyclic ring order: ring[0]=prev0, ring[1]=next0, then follow prev == current
    kk = center.shape[0]
    rows = np.arange(kk)
    ring = np.zeros((kk, 4), dtype=np.int64)
    ring[:, 0], ring[:, 1] = prev[:, 0], nxt[:, 0]
    for s in (2, 3):
        c = np.argmax(prev == ring[:, s - 1][:, None], axis=1)
        ring[:, s] = nxt[rows, c]
    # opposite corner of corner 0: the one sharing no ring neighbour with it
    share = (
        (prev == prev[:, :1]) | (prev == nxt[:, :1]) | (nxt == prev[:, :1]) | (nxt == nxt[:, :1])
    )
    share[:, 0] = True
    c_op = np.argmax(~share, axis=1)
    others = np.sort(np.where(np.arange(4)[None, :] == c_op[:, None], 9, np.arange(4))[:, 1:],
                     axis=1)[:, :2]
    pairs = np.stack(
        [
            np.stack([opp[:, 0], opp[rows, c_op]], axis=1),
            np.stack([opp[rows, others[:, 0]], opp[rows, others[:, 1]]], axis=1),
        ],
        axis=1,
    )
    return Stars(center, prev, nxt, opp, ring, pairs)


@dataclass(frozen=True)
class WhiteQuads:
    """The white faces with four corners, and the edge vectors that must be coplanar.

    A white face is a homothetic copy (centre ``v_i``) of ``poly``: the ring of an interior
    vertex with four quads, or ``[v_i, x, mid, y]`` for a boundary vertex in two quads (its
    white face is ``[v_i, p(i,x), p(i,mid), p(i,y)]``, which includes ``v_i`` itself).

    Attributes
    ----------
    center : (k,) int64
        Control vertex of each white quad (one normal unknown each).
    poly : (k, 4) int64
        Cyclic polygon whose planarity equals the white face's.
    a, b : (r,) int64
        Rows ``(v_a - v_b) . n_slot`` of E_plan.
    slot : (r,) int64
        White quad of each row.
    """

    center: np.ndarray
    poly: np.ndarray
    a: np.ndarray
    b: np.ndarray
    slot: np.ndarray


def white_quads(
    F: np.ndarray, n: int, stars: Stars | None = None, boundary: bool | str = True,
    ngons: bool = False, exempt: np.ndarray | None = None, keep: np.ndarray | None = None,
) -> WhiteQuads:
    """Collect the white faces of a quad mesh that E_plan constrains, as 4-point polygons.

    Parameters
    ----------
    F : (m, 4) int64
    n : int
    stars : Stars, optional
    boundary : bool or "chord"
        Also the white faces of boundary vertices: in exactly two quads (4 corners), and in
        three or more (overlapping 4-point windows, :func:`_boundary_fan_windows`). ``"chord"``:
        the pattern's chord convention (:func:`checker_cad.mesh.pattern.checkerboard_pattern`),
        where the white face of a boundary vertex outside ``keep`` is the polygon of its edge
        points only: nothing for two quads (a triangle), windows of four consecutive
        neighbours for three or more (:func:`_chord_windows`); the vertices in ``keep`` (the
        boundary's corners) keep the exact faces above.
    ngons : bool
        Also the n-gon white faces of interior vertices in five or more quads (overlapping
        4-point windows of the ring, :func:`_ngon_windows`; three quads give a triangle, which
        is always planar).
    exempt : (k,) int64, optional
        Control vertices whose white faces are left out (white faces found unreachable).
    keep : (n,) bool, optional
        With ``boundary="chord"``: the boundary vertices whose white face keeps the vertex
        (:func:`checker_cad.mesh.topology.chord_keeps_vertex`; default: none).
    """
    F = np.asarray(F, dtype=np.int64)
    stars = regular_stars(F, n) if stars is None else stars
    _, bmask = boundary_edges(F)
    bmask = np.pad(bmask, (0, max(0, n - bmask.shape[0])))[:n]
    v = F.ravel()
    k = np.tile(np.arange(4), F.shape[0])
    f = np.repeat(np.arange(F.shape[0]), 4)
    count = np.bincount(v, minlength=n)
    chord = isinstance(boundary, str) and boundary == "chord"
    exact = bmask.copy()
    if chord:
        exact &= (np.zeros(n, dtype=bool) if keep is None
                  else np.pad(np.asarray(keep, dtype=bool), (0, max(0, n - len(keep))))[:n])
    sel = (exact & (count == 2) & bool(boundary))[v]
    order = np.argsort(v[sel], kind="stable")
    cf, ck = f[sel][order], k[sel][order]
    bc = v[sel][order].reshape(-1, 2)[:, 0]
    prev = F[cf, (ck - 1) % 4].reshape(-1, 2)
    nxt = F[cf, (ck + 1) % 4].reshape(-1, 2)
    # the two corners share the middle edge: next of one is prev of the other (or equal)
    mid = np.where((nxt[:, 0] == prev[:, 1]) | (nxt[:, 0] == nxt[:, 1]), nxt[:, 0], prev[:, 0])
    x = np.where(prev[:, 0] == mid, nxt[:, 0], prev[:, 0])
    y = np.where(prev[:, 1] == mid, nxt[:, 1], prev[:, 1])
    good = (x != y) & (x != mid) & (y != mid)
    bc, x, y, mid = bc[good], x[good], y[good], mid[good]
    polys = np.stack([bc, x, mid, y], axis=1)
    if boundary:  # boundary vertices in three or more quads: overlapping 4-point windows
        polys = np.concatenate([polys, _boundary_fan_windows(F, exact, count)])
    owner = polys[:, 0]  # the control vertex of each window (a boundary one: its first)
    if chord:  # the other boundary vertices: windows of their neighbours (edge points only)
        win, win_owner = _chord_windows(F, bmask & ~exact & (count >= 3))
        polys, owner = np.concatenate([polys, win]), np.concatenate([owner, win_owner])
    if ngons:  # interior vertices in five or more quads: windows of their rings
        win, win_owner = _ngon_windows(F, bmask, count)
        polys, owner = np.concatenate([polys, win]), np.concatenate([owner, win_owner])
    ring_c, ring = stars.center, stars.ring
    if exempt is not None and len(exempt):
        ex = np.zeros(max(n, 1), dtype=bool)
        ex[np.asarray(exempt, dtype=np.int64)] = True
        polys, owner = polys[~ex[owner]], owner[~ex[owner]]
        keep = ~ex[ring_c]
        ring_c, ring = ring_c[keep], ring[keep]
        stars = Stars(ring_c, stars.prev[keep], stars.next[keep], stars.opp[keep], ring,
                      stars.pairs[keep])
    bc, x, mid, y = polys.T
    ki, kb = ring_c.shape[0], bc.shape[0]
    center = np.concatenate([ring_c, owner])
    poly = np.concatenate([ring, polys])
    a = np.concatenate([stars.next.ravel(), np.stack([x, mid, y], axis=1).ravel()])
    b = np.concatenate([stars.prev.ravel(), np.repeat(bc, 3)])
    slot = np.concatenate([np.repeat(np.arange(ki), 4), np.repeat(ki + np.arange(kb), 3)])
    return WhiteQuads(center, poly, a, b, slot.astype(np.int64))


def _vertex_fans(F: np.ndarray, verts: np.ndarray) -> list[tuple[int, list[int], bool]]:
    """``(v, neighbours in fan order, closed)`` for every vertex of ``verts`` whose quads form
    one fan (a cycle round an interior vertex, a chain at a boundary vertex); others are
    skipped (non-manifold vertices stay exempt)."""
    if verts.size == 0:
        return []
    v = F.ravel()
    k = np.tile(np.arange(4), F.shape[0])
    f = np.repeat(np.arange(F.shape[0]), 4)
    sel = np.isin(v, verts)
    order = np.argsort(v[sel], kind="stable")
    vv, ff, kk = v[sel][order], f[sel][order], k[sel][order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(vv)) + 1, [vv.size]])
    out = []
    for lo, hi in zip(starts[:-1].tolist(), starts[1:].tolist()):
        nxt = dict(zip(F[ff[lo:hi], (kk[lo:hi] + 3) % 4].tolist(),
                       F[ff[lo:hi], (kk[lo:hi] + 1) % 4].tolist()))
        if len(nxt) != hi - lo:
            continue
        first = [p for p in nxt if p not in set(nxt.values())]
        closed = not first
        if len(first) > 1:
            continue
        ring = [first[0] if first else next(iter(nxt))]
        while ring[-1] in nxt and len(ring) <= hi - lo:
            ring.append(nxt[ring[-1]])
        if closed:
            if ring[-1] != ring[0] or len(ring) != hi - lo + 1:
                continue
            ring = ring[:-1]
        elif len(ring) != hi - lo + 1:
            continue
        out.append((int(vv[lo]), ring, closed))
    return out


def _ngon_windows(F: np.ndarray, bmask: np.ndarray, count: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(w, 4)`` windows ``[n_j, n_j+1, n_j+2, n_j+3]`` (cyclic) of the rings of interior
    vertices in five or more quads.

    Their white face is a homothetic copy of the ring ``n_1 .. n_k``; it is planar iff every
    window of four consecutive ring points is, since neighbouring windows share three points
    (not collinear on a valid mesh). Each window gets its own normal, like the boundary fans.
    """
    verts = np.flatnonzero(~bmask & (count >= 5))
    out, owner = [], []
    for v, ring, closed in _vertex_fans(F, verts):
        if closed:
            k = len(ring)
            out.extend([ring[(j + i) % k] for i in range(4)] for j in range(k))
            owner.extend([v] * k)
    return (np.array(out, dtype=np.int64).reshape(-1, 4), np.array(owner, dtype=np.int64))


def _chord_windows(F: np.ndarray, verts_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(w, 4)`` windows ``[n_j, .., n_j+3]`` of the neighbour chains of the boundary vertices
    in ``verts_mask`` (three or more quads), and their owners ``(w,)``.

    Under the chord convention such a white face is a homothetic copy of the chain
    ``n_1 .. n_k`` (the vertex itself is no corner), planar iff every window of four
    consecutive points is (neighbouring windows share three points).
    """
    out, owner = [], []
    for v, ring, closed in _vertex_fans(F, np.flatnonzero(verts_mask)):
        if not closed:
            out.extend(ring[j:j + 4] for j in range(len(ring) - 3))
            owner.extend([v] * max(len(ring) - 3, 0))
    return (np.array(out, dtype=np.int64).reshape(-1, 4), np.array(owner, dtype=np.int64))


def _boundary_fan_windows(F: np.ndarray, bmask: np.ndarray, count: np.ndarray) -> np.ndarray:
    """``(w, 4)`` windows ``[v, n_j, n_j+1, n_j+2]`` of the white faces of boundary vertices in
    three or more quads.

    Such a white face is a homothetic copy of ``[v, n_1, ..., n_k]`` (``v`` and its neighbours in
    fan order); it is planar iff every window of four consecutive points starting at ``v`` is,
    since neighbouring windows share the three points ``v, n_j+1, n_j+2`` (not collinear on a
    valid mesh), so each window gets its own normal and the windows' planes coincide.
    """
    verts = np.flatnonzero(bmask & (count >= 3))
    if verts.size == 0:
        return np.zeros((0, 4), dtype=np.int64)
    v = F.ravel()
    k = np.tile(np.arange(4), F.shape[0])
    f = np.repeat(np.arange(F.shape[0]), 4)
    sel = np.isin(v, verts)
    order = np.argsort(v[sel], kind="stable")
    vv, ff, kk = v[sel][order], f[sel][order], k[sel][order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(vv)) + 1, [vv.size]])
    out = []
    for lo, hi in zip(starts[:-1].tolist(), starts[1:].tolist()):
        prev = dict(zip(F[ff[lo:hi], (kk[lo:hi] + 3) % 4].tolist(), F[ff[lo:hi], (kk[lo:hi] + 1) % 4].tolist()))
        first = [p for p in prev if p not in set(prev.values())]
        if len(first) != 1:
            continue  # not a single fan (non-manifold vertex): left exempt
        ring = [first[0]]
        while ring[-1] in prev and len(ring) <= hi - lo:
            ring.append(prev[ring[-1]])
        out.extend([vv[lo], *ring[j:j + 3]] for j in range(len(ring) - 2))
    return np.array(out, dtype=np.int64).reshape(-1, 4)

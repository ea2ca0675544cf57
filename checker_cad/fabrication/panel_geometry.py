"""Vectorised geometry of the panels: insets, fitted wall directions, caps, B-rep faces, gaps.

Private helpers of :mod:`checker_cad.fabrication.panels` (pure numpy).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError

_MITER_LIMIT = 0.1  # 1 + cos(corner turn) below this is clamped (very sharp corners)
_MAX_TILT = np.radians(20.0)  # fitted corner directions tilted more than this use the normal


def _unit(x: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    n = np.linalg.norm(x, axis=axis, keepdims=True)
    return x / np.maximum(n, 1e-300)


def flat_rings(R: NDArray[np.float64], rel_tol: float = 1e-6
               ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which panels have a flat cut outline, and which of those have square walls.

    Parameters
    ----------
    R : (g, 2k, 3) float64
        Bottom rings ``R[:, :k]`` and top rings ``R[:, k:]`` of ``g`` panels with ``k`` corners.
    rel_tol : float
        Tolerance relative to each bottom ring's size.

    Returns
    -------
    flat : (g,) bool
        The bottom ring (the cut outline) lies in a plane within ``rel_tol`` x its size and
        is not degenerate (every triangle qualifies): the panel is cut from flat sheet.
    square : (g,) bool
        ``flat`` and every wall stands square on that plane (a prism); otherwise the walls
        are bevelled (fitted to the neighbours' walls).
    """
    k = R.shape[1] // 2
    B, T = R[:, :k], R[:, k:]
    c = B.mean(axis=1, keepdims=True)
    n = np.cross(B - c, np.roll(B, -1, axis=1) - c).sum(axis=1)
    norm = np.linalg.norm(n, axis=1)
    n = n / np.maximum(norm, 1e-300)[:, None]
    size = np.ptp(B, axis=1).max(axis=1)
    rise = T - B
    slant = rise - np.einsum("gki,gi->gk", rise, n)[..., None] * n[:, None]
    finite = np.isfinite(R).all(axis=(1, 2))
    flat = (finite & (norm > 1e-12 * np.maximum(size, 1e-300) ** 2) & (size > 0)
            & (np.abs(np.einsum("gki,gi->gk", B - c, n)).max(axis=1) <= rel_tol * size))
    square = flat & (np.abs(slant).max(axis=(1, 2)) <= rel_tol * size)
    return flat, square


def _group_build(
    Q: NDArray[np.float64],
    N: NDArray[np.float64],
    ids: NDArray[np.int64],
    *,
    edge_E: NDArray[np.float64] | None = None,
    black: bool,
    thickness: float,
    gap: float,
    extrusion: str,
    planar_tol: float,
    align: str,
) -> dict[str, NDArray]:
    """Build the panels of ``g`` polygons with ``k`` corners each, vectorised.

    Q, N : (g, k, 3) corner points and unit vertex normals.
    ids : (g, k) pattern vertex ids (side walls are split along the diagonal from the smaller
    id's bottom to the larger id's top, so neighbours sharing a wall split it alike).
    edge_E : (g, k, 3), optional
        Extrusion direction of the neighbour across edge ``i -> i + 1`` (white faces): the
        walls of a fitted white panel are made parallel to its black neighbours' walls.
    """
    g, k, _ = Q.shape
    nxt = np.roll(np.arange(k), -1)
    prv = np.roll(np.arange(k), 1)
    c = Q.mean(axis=1)  # (g, 3)
    newell = 0.5 * np.cross(Q, Q[:, nxt]).sum(axis=1)
    n_f = _unit(newell)
    flip = np.einsum("gi,gi->g", n_f, N.sum(axis=1)) < 0.0
    n_f[flip] *= -1.0
    # area of the mid-surface polygon (centroid fan; exact for planar convex polygons)
    area = 0.5 * np.linalg.norm(np.cross(Q - c[:, None], Q[:, nxt] - c[:, None]), axis=-1).sum(axis=1)
    dist = np.einsum("gki,gi->gk", Q - c[:, None], n_f)
    scale = np.linalg.norm(Q[:, nxt] - Q, axis=-1).mean(axis=1)
    planar = np.abs(dist).max(axis=1) <= planar_tol * scale
    if black:
        planar[:] = True  # parallelograms are planar; clear rounding noise
    elif k < 4:
        planar[:] = False  # triangles are fitted to their neighbours' walls
    if extrusion == "vertex":
        planar[:] = False
    Qp = np.where(planar[:, None, None], Q - dist[..., None] * n_f[:, None], Q)
    # orientation: corners counter-clockwise about the extrusion side
    sgn = np.where(flip, -1.0, 1.0)
    t_edge = _unit(Qp[:, nxt] - Qp)  # (g, k, 3)
    m_in = _unit(np.cross(n_f[:, None], t_edge)) * sgn[:, None, None]  # inward edge normals
    m_prev = m_in[:, prv]
    denom = np.maximum(1.0 + np.einsum("gki,gki->gk", m_prev, m_in), _MITER_LIMIT)
    # slivers narrower than twice the gap get a joint of half their shortest edge instead
    shortest = np.linalg.norm(Q[:, nxt] - Q, axis=-1).min(axis=1)
    g_loc = np.minimum(gap, 0.5 * shortest)
    reduced = g_loc < gap
    inset = 0.5 * g_loc[:, None, None] * (m_prev + m_in) / denom[..., None]
    B = Qp + inset
    E = np.where(planar[:, None, None], n_f[:, None], N)
    if edge_E is not None and extrusion == "auto" and not black:
        E_fit, good, m_wall = _fitted_directions(Q, N, edge_E)
        # fitted corners: on both walls offset inwards by gap / 2 and on the tangent plane,
        # so every wall is a planar quad parallel to the neighbour's wall at distance gap
        m_in_w = -m_wall * sgn[:, None, None]
        A = np.stack([m_in_w[:, prv], m_in_w, N], axis=2)  # (g, k, 3, 3) rows
        ok = good & (np.abs(np.linalg.det(A)) > 1e-3)
        A = np.where(ok[..., None, None], A, np.eye(3))
        rhs = 0.5 * g_loc[:, None, None] * np.array([1.0, 1.0, 0.0])
        rhs = np.broadcast_to(rhs, A.shape[:-1])
        y = np.linalg.solve(A, rhs[..., None])[..., 0]
        fit = ~planar[:, None] & ok
        B = np.where(fit[..., None], Q + y, B)
        E = np.where(planar[:, None, None], E, E_fit)
    # an inset wider than the polygon turns its edges around: caught by the caller
    inverted = np.any(np.einsum("gki,gki->gk", B[:, nxt] - B, Qp[:, nxt] - Qp) <= 0.0, axis=1)
    # a sliver narrower than its inset keeps its edge directions but turns its area around
    def _oriented_area(X: NDArray[np.float64]) -> NDArray[np.float64]:
        cX = X.mean(axis=1)[:, None]
        return np.einsum("gki,gi->g", np.cross(X - cX, X[:, nxt] - cX), n_f)
    inverted |= _oriented_area(B) * _oriented_area(Qp) <= 0.0
    shift = {"bottom": 0.0, "center": -0.5, "top": -1.0}[align] * thickness
    B = B + shift * E
    T = B + thickness * E
    # local vertex layout: bottom 0..k-1, top k..2k-1, [bottom centroid 2k, top centroid 2k+1]
    use_centroid = (not black) and k > 4
    if use_centroid:
        Vb = np.concatenate([B, T, B.mean(axis=1)[:, None], T.mean(axis=1)[:, None]], axis=1)
        ring = np.arange(k)
        cap_top = np.stack([np.full(k, 2 * k + 1), k + ring, k + nxt], axis=1)
        cap_bot = np.stack([np.full(k, 2 * k), nxt, ring], axis=1)
    else:
        Vb = np.concatenate([B, T], axis=1)
        j = np.arange(1, k - 1)
        cap_top = np.stack([np.full(k - 2, k), k + j, k + j + 1], axis=1)
        cap_bot = np.stack([np.zeros(k - 2, np.int64), j + 1, j], axis=1)
    ring = np.arange(k)
    side = np.concatenate(
        [np.stack([ring, nxt, k + nxt], axis=1), np.stack([ring, k + nxt, k + ring], axis=1)]
    )
    tris = np.concatenate([cap_bot, cap_top, side]).astype(np.int64)  # (t, 3) same for all g
    tris = np.broadcast_to(tris, (g,) + tris.shape).copy()
    n_caps = len(cap_bot) + len(cap_top)
    other_side = np.concatenate(
        [np.stack([ring, nxt, k + ring], axis=1), np.stack([nxt, k + nxt, k + ring], axis=1)]
    )
    swap = np.tile(ids[:, ring] > ids[:, nxt], (1, 2))  # (g, 2k)
    tris[:, n_caps:] = np.where(swap[..., None], other_side[None], tris[:, n_caps:])
    if k == 4 and not black:  # split non-planar quads along their shorter diagonal
        other = np.array([[1, 3, 2], [1, 0, 3], [k + 1, k + 2, k + 3], [k + 1, k + 3, k]])
        shorter_13 = np.linalg.norm(Q[:, 1] - Q[:, 3], axis=1) < np.linalg.norm(Q[:, 0] - Q[:, 2], axis=1)
        tris[shorter_13, :4] = other
    tris[flip] = tris[flip][:, :, ::-1]
    # caps that fold over (non star-shaped from the fan centre)
    Tg = Vb[np.arange(g)[:, None, None], tris]  # (g, t, 3, 3)
    tri_n = np.cross(Tg[:, :, 1] - Tg[:, :, 0], Tg[:, :, 2] - Tg[:, :, 0])
    n_cap = len(cap_bot) + len(cap_top)
    expected = np.concatenate([-np.ones(len(cap_bot)), np.ones(len(cap_top))])
    dots = np.einsum("gti,gi->gt", tri_n[:, :n_cap], n_f) * expected
    folded = np.any(dots <= 0.0, axis=1)
    return {
        "V": Vb, "tris": tris, "area": area, "planar": planar, "flip": flip, "folded": folded,
        "n_f": n_f, "E": E, "inverted": inverted, "reduced": reduced, "gap": g_loc,
    }


def _brep_faces(Vb: NDArray[np.float64], tris: NDArray[np.int64], k: int) -> tuple[NDArray, ...]:
    """B-rep faces of a non-prism panel: cap triangles, and walls as one quad where planar.

    ``tris`` holds the caps first and then the two triangles of every wall (``k`` first
    triangles, then ``k`` second ones).  A wall whose four corners are within ``1e-9 x`` the
    panel size of their plane (fitted walls are planar by construction) becomes one quad.
    """
    n_caps = len(tris) - 2 * k
    faces: list[NDArray[np.int64]] = [np.asarray(t, dtype=np.int64) for t in tris[:n_caps]]
    size = float(np.ptp(Vb, axis=0).max())
    quads = [_merge_triangles(tris[n_caps + j], tris[n_caps + k + j]) for j in range(k)]
    have = [j for j, q in enumerate(quads) if q is not None]
    planar = np.zeros(k, dtype=bool)
    if have:  # the planarity of every candidate quad at once
        Qw = Vb[np.array([quads[j] for j in have])]  # (m, 4, 3)
        n = (np.cross(Qw[:, 1] - Qw[:, 0], Qw[:, 2] - Qw[:, 0])
             + np.cross(Qw[:, 2] - Qw[:, 0], Qw[:, 3] - Qw[:, 0]))
        norm = np.linalg.norm(n, axis=1)
        dev = np.abs(np.einsum("mki,mi->mk", Qw - Qw.mean(axis=1, keepdims=True),
                               n / np.maximum(norm, 1e-300)[:, None])).max(axis=1)
        planar[have] = (norm > 0) & (dev <= 1e-9 * size)
    for j in range(k):
        if planar[j]:
            faces.append(quads[j])
        else:
            faces.extend([np.asarray(tris[n_caps + j], dtype=np.int64),
                          np.asarray(tris[n_caps + k + j], dtype=np.int64)])
    return tuple(faces)


def brep_faces_batch(items: list[tuple[int, NDArray[np.float64], NDArray[np.int64], int]]
                     ) -> dict[int, tuple[NDArray[np.int64], ...]]:
    """:func:`_brep_faces` of many panels at once: ``{panel id: faces}`` for ``items`` of
    ``(id, V (n, 3), tris (t, 3), k)``, panels of the same shape done as one array each.

    The same faces as one call per panel: the quads are merged and their planarity measured
    with the same formulas, over ``(m, ...)`` stacks instead of one panel at a time.
    """
    groups: dict[tuple, list[int]] = {}
    for j, (_, Vb, tris, k) in enumerate(items):
        groups.setdefault((k, Vb.shape, tris.shape), []).append(j)
    out: dict[int, tuple[NDArray[np.int64], ...]] = {}
    for (k, _, tshape), members in groups.items():
        V = np.stack([items[j][1] for j in members])                      # (m, n, 3)
        T = np.stack([np.asarray(items[j][2], np.int64) for j in members])  # (m, t, 3)
        n_caps = tshape[0] - 2 * k
        quads, ok = _merge_triangles_batch(T[:, n_caps:n_caps + k], T[:, n_caps + k:])
        m = len(members)
        Qw = V[np.arange(m)[:, None, None], quads]                         # (m, k, 4, 3)
        n = (np.cross(Qw[..., 1, :] - Qw[..., 0, :], Qw[..., 2, :] - Qw[..., 0, :])
             + np.cross(Qw[..., 2, :] - Qw[..., 0, :], Qw[..., 3, :] - Qw[..., 0, :]))
        norm = np.linalg.norm(n, axis=-1)
        unit = n / np.maximum(norm, 1e-300)[..., None]
        dev = np.abs(np.einsum("mwki,mwi->mwk", Qw - Qw.mean(axis=2, keepdims=True),
                               unit)).max(axis=2)
        size = np.ptp(V, axis=1).max(axis=1)                               # (m,)
        planar = ok & (norm > 0) & (dev <= 1e-9 * size[:, None])
        for r, j in enumerate(members):
            faces = list(T[r, :n_caps])
            for w in range(k):
                if planar[r, w]:
                    faces.append(quads[r, w])
                else:
                    faces.extend([T[r, n_caps + w], T[r, n_caps + k + w]])
            out[items[j][0]] = tuple(np.array(f, dtype=np.int64) for f in faces)
    return out


def _merge_triangles_batch(t1: NDArray[np.int64], t2: NDArray[np.int64]
                           ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`_merge_triangles` of ``(..., 3)`` triangle pairs: quads ``(..., 4)`` and whether
    each pair merges (the first rotation of ``t1`` that matches, as there)."""
    quads = np.zeros(t1.shape[:-1] + (4,), dtype=np.int64)
    found = np.zeros(t1.shape[:-1], dtype=bool)
    for r in range(3):
        p, q, o = t1[..., r], t1[..., (r + 1) % 3], t1[..., (r + 2) % 3]
        is_q = t2 == q[..., None]
        pos = np.argmax(is_q, axis=-1)
        after = np.take_along_axis(t2, ((pos + 1) % 3)[..., None], axis=-1)[..., 0]
        other = np.take_along_axis(t2, ((pos + 2) % 3)[..., None], axis=-1)[..., 0]
        hit = ~found & is_q.any(axis=-1) & (t2 == p[..., None]).any(axis=-1) & (after == p)
        quads[hit] = np.stack([o, p, other, q], axis=-1)[hit]
        found |= hit
    return quads, found


def _merge_triangles(t1: NDArray[np.int64], t2: NDArray[np.int64]) -> NDArray[np.int64] | None:
    """The quad made of two consistently oriented triangles sharing an edge, or None."""
    a = [int(x) for x in t1]
    b = [int(x) for x in t2]
    for r in range(3):
        p, q, o = a[r], a[(r + 1) % 3], a[(r + 2) % 3]
        if q in b and p in b:
            pos = b.index(q)
            if b[(pos + 1) % 3] == p:
                other = b[(pos + 2) % 3]
                return np.array([o, p, other, q], dtype=np.int64)
    return None


def _fitted_directions(
    Q: NDArray[np.float64], N: NDArray[np.float64], edge_E: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Corner extrusion directions whose walls are parallel to the neighbours' walls.

    The wall over edge ``i -> i + 1`` is the plane spanned by the edge and ``edge_E[:, i]``;
    corner ``i`` moves along the intersection line of its two walls, scaled so that it rises
    by exactly 1 along the vertex normal (``E . N = 1``).  Where the two walls are nearly
    parallel (a straight boundary), the vertex normal projected into the wall is used; where
    the result tilts more than 20 degrees from the normal (sliver corners), the normal itself.

    Q, N, edge_E : (g, k, 3)

    Returns
    -------
    E : (g, k, 3) corner directions (``E . N = 1``)
    good : (g, k) bool, corners where the two walls' intersection was used
    m_wall : (g, k, 3) unit wall normal of edge ``i -> i + 1`` (``edge x edge_E``)
    """
    k = Q.shape[1]
    nxt = np.roll(np.arange(k), -1)
    prv = np.roll(np.arange(k), 1)
    m_wall = _unit(np.cross(_unit(Q[:, nxt] - Q), edge_E))  # wall normal of edge i
    d = np.cross(m_wall[:, prv], m_wall)
    dn = np.linalg.norm(d, axis=-1)
    m_avg = _unit(m_wall[:, prv] + m_wall)
    n_proj = _unit(N - np.einsum("gki,gki->gk", N, m_avg)[..., None] * m_avg)
    d = np.where((dn > 0.05)[..., None], d / np.maximum(dn, 1e-300)[..., None], n_proj)
    dot = np.einsum("gki,gki->gk", d, N)
    d = d * np.where(dot < 0.0, -1.0, 1.0)[..., None]
    # sliver corners (a very short edge next to a long one) can tilt the wall intersection
    # far from the normal: beyond _MAX_TILT the corner follows its vertex normal instead
    steep = np.abs(dot) < np.cos(_MAX_TILT)
    d = np.where(steep[..., None], N, d)
    dot = np.where(steep, 1.0, np.abs(dot))
    good = (dn > 0.05) & ~steep
    return d / dot[..., None], good, m_wall


def _ear_caps(B2: NDArray[np.float64]) -> NDArray[np.int64]:
    """Ear-clipping triangulation of one counter-clockwise 2D polygon ``(k, 2)``."""
    idx = list(range(len(B2)))
    out: list[tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(B2) ** 2:
        guard += 1
        for pos in range(len(idx)):
            a, b, c = idx[pos - 1], idx[pos], idx[(pos + 1) % len(idx)]
            pa, pb, pc = B2[a], B2[b], B2[c]
            cross = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0])
            if cross <= 0:
                continue
            others = [B2[i] for i in idx if i not in (a, b, c)]
            inside = False
            for p in others:
                d1 = (pb[0] - pa[0]) * (p[1] - pa[1]) - (pb[1] - pa[1]) * (p[0] - pa[0])
                d2 = (pc[0] - pb[0]) * (p[1] - pb[1]) - (pc[1] - pb[1]) * (p[0] - pb[0])
                d3 = (pa[0] - pc[0]) * (p[1] - pc[1]) - (pa[1] - pc[1]) * (p[0] - pc[0])
                if d1 >= 0 and d2 >= 0 and d3 >= 0:
                    inside = True
                    break
            if not inside:
                out.append((a, b, c))
                idx.pop(pos)
                break
        else:
            break
    if len(idx) == 3:
        out.append((idx[0], idx[1], idx[2]))
    return np.asarray(out, dtype=np.int64).reshape(-1, 3)


def _ear_panel(Vb: NDArray, k: int, n_f: NDArray, flip: bool) -> tuple[NDArray, NDArray]:
    """Re-triangulate one panel whose centroid fan folds: ear clipping on both caps."""
    B = Vb[:k]
    x = _unit(B[1] - B[0])
    y = np.cross(n_f, x)
    B2 = np.stack([(B - B[0]) @ x, (B - B[0]) @ y], axis=1)
    if flip:
        B2[:, 1] *= -1.0
    ears = _ear_caps(B2)
    if len(ears) != k - 2:
        raise ExportError(
            f"a {k}-corner panel outline folds over itself (self-intersecting or turned around "
            "in its plane) and cannot be capped; the pattern has a collapsed face there"
        )
    ring = np.arange(k)
    nxt = np.roll(ring, -1)
    top = ears + k
    bot = ears[:, ::-1]
    side = np.concatenate([np.stack([ring, nxt, k + nxt], 1), np.stack([ring, k + nxt, k + ring], 1)])
    tris = np.concatenate([bot, top, side])
    if flip:
        tris = tris[:, ::-1]
    return Vb[: 2 * k].copy(), tris


def _corner_gap(built: dict, gap: float) -> float:
    """Joint gap that keeps the corners of panels meeting at one pattern vertex apart.

    Diagonal neighbours (two black or two white panels meeting at a corner) are extruded
    along different directions, so on a curved surface their top corners drift towards each
    other by ``c`` (the relative drift projected on the line between their bottom corners).
    The bottom separation ``s_b`` grows linearly with the gap, so keeping at least a quarter
    of it at the top needs ``gap >= c gap0 / (0.75 s_b)``.  Returns 0 when ``gap`` is 0.
    """
    if gap <= 0 or not built:
        return 0.0
    vid, bot, top = [], [], []
    for pid, (is_black, i, poly, Vb, tris, area, planar, flip, _) in built.items():
        k = len(poly)
        vid.append(poly)
        bot.append(Vb[:k])
        top.append(Vb[k : 2 * k])
    vids = np.concatenate(vid)
    order = np.argsort(vids, kind="stable")
    vids = vids[order]
    B = np.concatenate(bot)[order]
    T = np.concatenate(top)[order]
    worst = 0.0
    counts = np.bincount(vids)
    for off in range(1, int(counts.max()) if len(counts) else 1):
        same = vids[off:] == vids[:-off]
        if not np.any(same):
            break
        i1 = np.flatnonzero(same)
        i2 = i1 + off
        sep = B[i1] - B[i2]
        s_b = np.linalg.norm(sep, axis=1)
        ok = s_b > 1e-12
        drift = (T[i1] - B[i1]) - (T[i2] - B[i2])
        conv = -np.einsum("ij,ij->i", drift[ok], sep[ok]) / s_b[ok]
        if conv.size:
            worst = max(worst, float(np.max(conv * gap / (0.75 * s_b[ok]))))
    return worst


def _needed_gap(built: dict, neighbour_E: Any, thickness: float, extrusion: str) -> float:
    """Smallest joint gap that keeps planar white prisms clear of their black neighbours.

    Fitted white panels have walls parallel to their black neighbours' walls, so the joint
    keeps its width over the thickness.  A planar white face is a prism along its own plane
    normal ``E_w`` instead, so against a black prism (``E_b``) the joint narrows by up to
    ``thickness x |E_w - E_b|`` at the top.
    """
    if extrusion == "vertex" or not built:
        return 0.0
    worst = 0.0
    for is_black, i, poly, Vb, tris, area, planar, flip, _ in built.values():
        if is_black or not planar:
            continue
        k = len(poly)
        E_w = (Vb[k] - Vb[0]) / thickness
        E_b = neighbour_E(poly[None])[0]
        worst = max(worst, float(np.linalg.norm(E_b - E_w, axis=1).max()))
    return thickness * worst


def _faces_volume(V: NDArray[np.float64], faces: tuple[NDArray[np.int64], ...]) -> float:
    """Signed volume enclosed by the polygons ``faces`` of ``V`` (divergence theorem on a fan
    of every polygon; positive when they wind counter-clockwise seen from outside)."""
    return float(faces_volumes([V], [faces])[0])


def faces_volumes(Vs: Sequence[NDArray[np.float64]],
                  faces: Sequence[tuple[NDArray[np.int64], ...]]) -> NDArray[np.float64]:
    """:func:`_faces_volume` of many panels at once ``(n,)``: every fan triangle
    ``(x0, xi, xi+1)`` of every face (corners relative to their panel's centroid) gives
    ``x0 . (xi x xi+1) / 6``, summed per panel, with no numpy call per face or panel."""
    n = len(Vs)
    if n == 0:
        return np.zeros(0)
    nv = np.fromiter((len(V) for V in Vs), dtype=np.int64, count=n)
    X = np.concatenate(Vs).astype(np.float64, copy=False)
    owner_v = np.repeat(np.arange(n), nv)
    centre = np.zeros((n, 3))
    np.add.at(centre, owner_v, X)
    X = X - (centre / np.maximum(nv, 1)[:, None])[owner_v]
    flat = [f for fs in faces for f in fs]
    sizes = np.fromiter((len(f) for f in flat), dtype=np.int64, count=len(flat))
    n_faces = np.fromiter((len(fs) for fs in faces), dtype=np.int64, count=n)
    if not len(flat):
        return np.zeros(n)
    voff = np.cumsum(nv) - nv
    idx = np.concatenate(flat).astype(np.int64) + np.repeat(np.repeat(voff, n_faces), sizes)
    n_tri = np.maximum(sizes - 2, 0)
    start = np.cumsum(sizes) - sizes
    face = np.repeat(np.arange(len(flat)), n_tri)
    t = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    a, b, c = X[idx[start[face]]], X[idx[start[face] + 1 + t]], X[idx[start[face] + 2 + t]]
    cross = np.stack([b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1],
                      b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2],
                      b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]], axis=1)
    owner_t = np.repeat(np.repeat(np.arange(n), n_faces), n_tri)
    return np.bincount(owner_t, weights=np.einsum("ti,ti->t", a, cross), minlength=n) / 6.0


def _outward_faces(V: NDArray[np.float64], faces: tuple[NDArray[np.int64], ...],
                   tris: NDArray[np.int64], volume: float, got: float | None = None
                   ) -> tuple[NDArray[np.int64], ...]:
    """The B-rep faces of a panel wound outwards: reversed when they enclose a negative
    volume, the (checked, outward) triangles when they do not enclose the panel's ``volume``
    (an inconsistent polygon list). The STEP solids are made of these (issue 15: no
    inside-out solid). ``got``: their enclosed volume when already known
    (:func:`faces_volumes`)."""
    got = _faces_volume(V, faces) if got is None else float(got)
    if got < 0:
        faces = tuple(np.ascontiguousarray(f[::-1]) for f in faces)
        got = -got
    if abs(got - volume) <= 1e-6 * max(abs(volume), 1e-300) + 1e-12 * float(np.ptp(V, axis=0).max()) ** 3:
        return faces
    return tuple(np.asarray(t, dtype=np.int64) for t in tris)

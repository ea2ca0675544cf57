"""Approximate an arbitrary closed outline by an admissible boundary (exact closure).

Method
------
1. **Read** the outline as a closed polyline: an ``(k, 2)`` array, an SVG path string or
   ``.svg`` file (the largest sub-path / ``<polygon>`` / ``<rect>`` / ``<circle>``...; SVG's
   y axis points down, so y is flipped; transforms are not applied), a ``.dxf`` file (the
   closed LWPOLYLINE/POLYLINE of largest area, bulges flattened by ezdxf), or a planar
   build123d ``Face``/``Wire`` (sampled, projected onto its plane). It is made
   counter-clockwise, keeping its first point first.
2. **Scale** it so that its perimeter is ``2 * size`` (about ``size`` half-edges of length 2)
   or so that one lattice edge is ``edge_length`` outline units, and translate it so that its
   first point is the lattice origin.
3. **Chunk** it: split at corners (turning > ``corner_deg``), then cut every piece into
   chunks of about one edge length; ``q_0 = 0, q_1, ..., q_{M-1}`` are the chunk ends. Each
   chunk may use the four directions nearest its chord's angle (the two bracketing it and one
   on each side).
4. **Exact-closure shortest path.** Lattice points are dense in the plane, but the points
   whose Euclidean position is near the outline *and* whose Galois-conjugate position
   ``(A - B sqrt3, C - D sqrt3)`` is near a reference track are finitely many (a few dozen per
   chunk end). Closure is four integer equations, i.e. closure in the plane and in its
   conjugate. The reference track is the conjugate of a real-valued walk along the chords
   that closes in all four coordinates: a linear programme (scipy HiGHS) puts the necessary
   corrections where they zigzag least (``spread=True``: a least-squares solution spreads
   them along the loop). A dynamic programme over layers ``j`` (states: those
   4D points near ``q_j``; transitions: 0..3 candidate steps) minimises the squared distances
   of chunk ends to ``q_j`` and of intermediate vertices to the chords, plus a small cost per
   half-edge (no zigzags). The last layer holds only the origin, so the optimal walk closes
   *exactly*; it is optimal within the corridor (up to a beam of the cheapest states per
   layer), deterministic and vectorised per layer. If the corridor is too narrow, it is
   widened (twice) and the search repeated.
   With ``balanced=True`` the states are the net direction counts
   ``nu in Z^6`` (``nu_k = #k - #(k+6)``) instead of 4D points, with the two extra
   coordinates along the kernel of ``nu -> Z^4`` followed the same way; returning to
   ``nu = 0`` uses every direction as often as its opposite, which any rhombus tiling of the
   domain requires (each strip of rhombi joins a boundary edge to an opposite one). It is
   necessary, not sufficient (the zigzags that balance a free-form outline often still block
   a rhombus tiling), so the default is the most faithful, merely closing loop, and free-form
   outlines are usually tiled with triangles allowed.
5. **Clean and validate**: steps immediately undone by the next one are cancelled, then the
   loop is validated exactly (closure, simplicity, orientation). A loop that touches itself
   (features thinner than about two edges) raises a :class:`BoundaryError` asking for a
   larger size. Holes (inner DXF polylines, inner wires of a CAD face, or given outlines)
   are approximated the same way as clockwise loops from a lattice vertex near their first
   point, then checked exactly against the outer loop.
6. **Report** the symmetric Hausdorff distance between the outline and the boundary (dense
   samples, exact point-to-segment distances), in outline units and in edge lengths.

A polygon that is already drawn with lattice directions (its vertices given as floats, at
``edge_length=2``) has a zero-deviation solution, which the programme recovers exactly
(with the default ``balanced=False``, or when the polygon is balanced itself).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import BoundaryError
from checker_cad.io.pattern2d import parse_svg_path, parse_svg_subpaths, read_outline, read_outline_holes
from checker_cad.tiling.boundary import Boundary, Hole, validate_loop
from checker_cad.tiling.lattice import DIRECTIONS_4D, SQRT3, loop_vertices, to_xy

__all__ = [
    "outline_boundary",
    "fit_outline",
    "estimate_outline",
    "OutlineResult",
    "read_outline",
    "read_outline_holes",
    "parse_svg_path",
    "parse_svg_subpaths",
]

log = logging.getLogger("checker_cad.tiling.outline")

_E_XY = to_xy(DIRECTIONS_4D)  # (12, 2)


@dataclass(frozen=True)
class OutlineResult:
    """Result of :func:`fit_outline`.

    Attributes
    ----------
    boundary : Boundary
        The admissible approximation (first vertex at the lattice origin).
    scale : float
        Lattice units per outline unit (a lattice edge is ``2 / scale`` outline units).
    origin : (2,) float64
        Outline coordinates of the lattice origin (the outline's first point).
    hausdorff : float
        Symmetric Hausdorff distance between outline and boundary, in outline units.
    hausdorff_edges : float
        The same in edge lengths.
    mean_deviation_edges : float
        Mean distance from outline samples to the boundary, in edge lengths.
    n_edges : int
        Half-edges of the boundary.
    solve_s : float
        Wall time of the search(es).
    success : bool
    message : str
    balanced : bool
        Whether every direction is used as often as its opposite (needed without triangles).
    """

    boundary: Boundary
    scale: float
    origin: NDArray[np.float64]
    hausdorff: float
    hausdorff_edges: float
    mean_deviation_edges: float
    n_edges: int
    solve_s: float
    success: bool
    message: str
    balanced: bool = False

    def vertices_outline(self) -> NDArray[np.float64]:
        """(k, 2) boundary vertices in the outline's coordinates."""
        return self.origin + self.boundary.vertices_xy() / self.scale


# ------------------------------------------------------------------------ fitting
def _signed_area(P: NDArray) -> float:
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _chunk_points(Q: NDArray, corner_deg: float, chunk_len: float) -> NDArray:
    """Chunk ends along the closed polyline Q (Q[0] first), (M, 2); the loop returns to Q[0]."""
    k = len(Q)
    e_in = Q - np.roll(Q, 1, axis=0)
    e_out = np.roll(Q, -1, axis=0) - Q
    ang = np.degrees(np.abs(np.arctan2(
        e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0], np.sum(e_in * e_out, axis=1))))
    corners = np.flatnonzero(ang > corner_deg)
    corners = np.unique(np.r_[0, corners])
    seg = np.linalg.norm(e_out, axis=1)
    cum = np.r_[0.0, np.cumsum(seg)]  # arc length at Q[i], cum[k] = perimeter
    Qc = np.vstack([Q, Q[:1]])
    stops = np.r_[corners, k]
    out = []
    for a, b in zip(stops[:-1], stops[1:]):
        s0, s1 = cum[a], cum[b]
        n = max(1, int(round((s1 - s0) / chunk_len)))
        s = s0 + (s1 - s0) * np.arange(n) / n
        x = np.interp(s, cum, Qc[:, 0])
        y = np.interp(s, cum, Qc[:, 1])
        out.append(np.stack([x, y], axis=1))
    return np.concatenate(out, axis=0)


def _candidates(w: NDArray, narrow: bool = True) -> NDArray[np.int64]:
    """(M, 4) candidate directions per chord (slot 1 is the direction just below its angle).

    ``narrow``: only the two directions bracketing the chord's angle (the exact direction
    and its two neighbours when the chord is aligned with one), so that every half-edge
    runs within 30 degrees of the outline's tangent; otherwise one more on each side.
    """
    phi = np.degrees(np.arctan2(w[:, 1], w[:, 0])) % 360.0
    base = phi / 30.0
    k0 = np.floor(base + 1e-7).astype(np.int64)
    if not narrow:
        return (k0[:, None] + np.array([-1, 0, 1, 2])[None, :]) % 12
    aligned = np.abs(base - np.round(base)) < 1e-7
    off = np.where(aligned[:, None], np.array([-1, 0, 1, 0])[None, :], np.array([0, 0, 1, 1])[None, :])
    return (k0[:, None] + off) % 12


# State spaces of the walk. "exact": 4D lattice points, the loop must return to 0 in Z^4.
# "balanced": net direction counts nu in Z^6 (nu_k = #k - #(k+6)); returning to nu = 0 means
# every direction is used as often as its opposite, which a rhombus tiling needs (each strip
# of rhombi joins a boundary edge to an opposite one). Both are linear images: the Euclidean
# position is S @ _MXY and the "hidden" coordinates (the Galois conjugate, plus for nu the
# two coordinates along the kernel of nu -> Z^4) are S @ _MH; together they are injective.
_STEP4 = DIRECTIONS_4D
_MXY4 = np.array([[1.0, 0.0], [SQRT3, 0.0], [0.0, 1.0], [0.0, SQRT3]])
_MH4 = np.array([[1.0, 0.0], [-SQRT3, 0.0], [0.0, 1.0], [0.0, -SQRT3]])
_STEP6 = np.vstack([np.eye(6, dtype=np.int64), -np.eye(6, dtype=np.int64)])
_MXY6 = _E_XY[:6]
_MH6 = np.hstack([DIRECTIONS_4D[:6] @ _MH4,
                  np.array([[1, 0, -1, 0, 1, 0], [0, 1, 0, -1, 0, 1]], dtype=float).T / 3.0])
_SPACES = {"exact": (_STEP4, _MXY4, _MH4), "balanced": (_STEP6, _MXY6, _MH6)}


def _reference_track(w: NDArray, cand: NDArray, MH_step: NDArray, spread: bool = False) -> NDArray[np.float64]:
    """(M + 1, h) hidden-coordinate track of a real-valued closed walk, by linear programme.

    Each chord ``w_j`` is written as ``sum_i u_{j,i} E_{d_i}`` with ``u >= 0`` over the chunk's
    four candidate directions; the hidden images of those steps (``MH_step``, (12, h)) must
    sum to zero over the loop, so the real walk closes in every coordinate the integer walk
    has to close in; the cost ``sum u_{j,i} |sin(angle between E_{d_i} and w_j)|`` (the
    lateral zigzag it implies) is minimised (scipy HiGHS). The track puts the unavoidable
    corrections where they are cheapest, and :func:`_dp_walk` follows it. If the programme
    fails, the two-direction walk is used with its closing error spread linearly.

    ``spread=True`` solves a weighted least-squares problem instead (closest to the natural
    two-direction mix, same equality constraints, closed form by the KKT system), which
    spreads the corrections along the whole loop rather than concentrating them.
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    M = len(w)
    h = MH_step.shape[1]
    Exy = _E_XY[cand]  # (M, 4, 2)
    Eh = MH_step[cand]  # (M, 4, h)
    L = np.maximum(np.linalg.norm(w, axis=1), 1e-12)
    sin = np.abs(Exy[..., 0] * w[:, None, 1] - Exy[..., 1] * w[:, None, 0]) / (2.0 * L[:, None])
    cost = (sin + 1e-3).reshape(-1)
    rows = [np.repeat(2 * np.arange(M), 4), np.repeat(2 * np.arange(M) + 1, 4)]
    rows += [np.full(4 * M, 2 * M + c) for c in range(h)]
    cols = np.tile(np.arange(4 * M), 2 + h)
    vals = [Exy[..., 0].reshape(-1), Exy[..., 1].reshape(-1)] + [Eh[..., c].reshape(-1) for c in range(h)]
    A = coo_matrix((np.concatenate(vals), (np.concatenate(rows), cols)), shape=(2 * M + h, 4 * M)).tocsr()
    rhs = np.r_[w.reshape(-1), np.zeros(h)]
    if spread:
        from scipy.sparse import diags
        from scipy.sparse.linalg import spsolve

        k = cand[:, 1]
        E1, E2 = _E_XY[k], _E_XY[(k + 1) % 12]
        det = E1[:, 0] * E2[:, 1] - E1[:, 1] * E2[:, 0]
        a = (w[:, 0] * E2[:, 1] - w[:, 1] * E2[:, 0]) / det
        bb = (E1[:, 0] * w[:, 1] - E1[:, 1] * w[:, 0]) / det
        u0 = np.zeros((M, 4))
        for i in range(4):
            u0[:, i] += np.where(cand[:, i] == k, a, 0.0) + np.where(cand[:, i] == (k + 1) % 12, bb, 0.0)
        cnt = np.zeros((M, 4))
        for i in range(4):
            cnt[:, i] = (cand == cand[:, i:i + 1]).sum(axis=1)
        u0 = u0 / cnt
        Winv = diags(1.0 / (1.0 + 4.0 * sin.reshape(-1)))
        r = rhs - A @ u0.reshape(-1)
        K = (A @ Winv @ A.T).tocsc()
        lam = spsolve(K + 1e-10 * diags(np.ones(K.shape[0])), r)
        u = u0.reshape(-1) + Winv @ (A.T @ lam)
        inc = np.einsum("mi,mic->mc", u.reshape(M, 4), Eh)
        return np.vstack([np.zeros(h), np.cumsum(inc, axis=0)])
    res = linprog(cost, A_eq=A, b_eq=rhs, bounds=(0, None), method="highs")
    if res.status == 0:
        inc = np.einsum("mi,mic->mc", res.x.reshape(M, 4), Eh)
        return np.vstack([np.zeros(h), np.cumsum(inc, axis=0)])
    log.info("hidden track LP failed (%s); spreading the closing error linearly", res.message)
    k = cand[:, 1]
    E1, E2 = _E_XY[k], _E_XY[(k + 1) % 12]
    det = E1[:, 0] * E2[:, 1] - E1[:, 1] * E2[:, 0]
    a = (w[:, 0] * E2[:, 1] - w[:, 1] * E2[:, 0]) / det
    b = (E1[:, 0] * w[:, 1] - E1[:, 1] * w[:, 0]) / det
    inc = a[:, None] * MH_step[k] + b[:, None] * MH_step[(k + 1) % 12]
    track = np.vstack([np.zeros(h), np.cumsum(inc, axis=0)])
    return track - np.linspace(0.0, 1.0, M + 1)[:, None] * track[-1][None, :]


def _sequences(max_len: int) -> list[NDArray[np.int64]]:
    """All sequences over 4 candidate slots of length 0..max_len, grouped by length."""
    out = [np.zeros((1, 0), dtype=np.int64)]
    for n in range(1, max_len + 1):
        out.append(np.array(np.meshgrid(*[np.arange(4)] * n, indexing="ij")).reshape(n, -1).T)
    return out


def _dp_walk(q: NDArray, cand: NDArray, *, r_e: float, r_c: float, step_cost: float,
             space: str = "exact", r_k: float = 1.5, max_len: int = 3,
             beam: int = 1500, spread: bool = False) -> list[int] | None:
    """Least-cost lattice walk through the chunk ends that returns exactly to the origin.

    States of layer j are lattice states (4D points, or 6D net direction counts for
    ``space="balanced"``) whose Euclidean position is within ``r_e`` of ``q_j`` and whose
    hidden coordinates are within ``r_c`` (conjugate) and ``r_k`` (kernel coordinates of
    ``nu``) of the reference track; these sets are finite and small. A transition appends 0..max_len steps of the chunk's candidate directions. Cost:
    squared distance of the chunk end to ``q_{j+1}``, squared distance of intermediate
    points to the chord, and ``step_cost`` per half-edge. The last layer keeps only the
    origin, so the optimal walk closes exactly. At most ``beam`` cheapest states are kept per
    layer. Returns None when no walk exists.
    """
    STEP, MXY, MH = _SPACES[space]
    dim = STEP.shape[1]
    M = len(q)
    w = np.roll(q, -1, axis=0) - q
    ref = _reference_track(w, cand, STEP @ MH, spread)
    seqs = _sequences(max_len)
    S = np.zeros((1, dim), dtype=np.int64)
    C = np.zeros(1)
    parents: list[tuple[NDArray, NDArray, NDArray]] = []  # (parent state, seq len, seq index)
    for j in range(M):
        q0, q1 = q[j], q[(j + 1) % M]
        chord = q1 - q0
        L2 = max(float(chord @ chord), 1e-12)
        pos0 = S @ MXY  # (n, 2)
        new_S, new_C, par, slen, sidx = [], [], [], [], []
        for n, sq in enumerate(seqs):
            steps = STEP[cand[j][sq]]  # (t, n, dim)
            cum = np.cumsum(steps, axis=1) if n else np.zeros((1, 0, dim), dtype=np.int64)
            off = cum[:, -1] if n else np.zeros((1, dim), dtype=np.int64)
            end = S[:, None, :] + off[None]  # (ns, t, dim)
            end_xy = pos0[:, None, :] + (off @ MXY)[None]
            c = C[:, None] + step_cost * n + np.sum((end_xy - q1) ** 2, axis=-1)
            if n > 1:  # intermediate points: squared distance to the chord segment
                rel = pos0[:, None, None, :] + (cum[:, :-1] @ MXY)[None] - q0  # (ns, t, n-1, 2)
                tt = np.clip((rel @ chord) / L2, 0.0, 1.0)
                c = c + np.sum((rel - tt[..., None] * chord) ** 2, axis=-1).sum(axis=-1)
            ns, nt = c.shape
            new_S.append(end.reshape(-1, dim))
            new_C.append(c.reshape(-1))
            par.append(np.repeat(np.arange(ns), nt))
            slen.append(np.full(ns * nt, n))
            sidx.append(np.tile(np.arange(nt), ns))
        S2, C2 = np.concatenate(new_S), np.concatenate(new_C)
        P2, L2n, I2 = np.concatenate(par), np.concatenate(slen), np.concatenate(sidx)
        if j == M - 1:
            ok = np.all(S2 == 0, axis=1)
        else:
            hid = S2 @ MH - ref[j + 1]
            ok = (np.linalg.norm(S2 @ MXY - q1, axis=1) <= r_e) & (
                np.linalg.norm(hid[:, :2], axis=1) <= r_c)
            if hid.shape[1] > 2:  # kernel coordinates of nu: a tighter window
                ok &= np.linalg.norm(hid[:, 2:], axis=1) <= r_k
        if not ok.any():
            return None
        S2, C2, P2, L2n, I2 = S2[ok], C2[ok], P2[ok], L2n[ok], I2[ok]
        order = np.lexsort((C2,) + tuple(S2[:, c] for c in range(dim - 1, -1, -1)))
        S2, C2, P2, L2n, I2 = S2[order], C2[order], P2[order], L2n[order], I2[order]
        first = np.r_[True, np.any(np.diff(S2, axis=0) != 0, axis=1)]  # cheapest per state
        S, C = S2[first], C2[first]
        P2, L2n, I2 = P2[first], L2n[first], I2[first]
        if len(C) > beam:
            keep = np.sort(np.argpartition(C, beam)[:beam])
            S, C, P2, L2n, I2 = S[keep], C[keep], P2[keep], L2n[keep], I2[keep]
        parents.append((P2, L2n, I2))
    idx = 0  # backtrack from the single final state (the origin)
    chunks: list[list[int]] = []
    for j in range(M - 1, -1, -1):
        P, Ln, I = parents[j]
        chunks.append([int(d) for d in cand[j][seqs[int(Ln[idx])][int(I[idx])]]])
        idx = int(P[idx])
    return [d for ch in reversed(chunks) for d in ch]


def _cancel_backtracks(d: list[int]) -> list[int]:
    """Remove pairs of consecutive opposite steps (cyclically); closure is unchanged."""
    st: list[int] = []
    for v in d:
        if st and (st[-1] - v) % 12 == 6:
            st.pop()
        else:
            st.append(v)
    while len(st) >= 2 and (st[0] - st[-1]) % 12 == 6:
        st = st[1:-1]
    return st


def _hausdorff(A: NDArray, B: NDArray, step: float) -> tuple[float, float]:
    """Symmetric Hausdorff distance and mean A->B distance of two closed polylines.

    Both are sampled every ``step`` (and at their vertices); each sample's distance to the
    other polyline is then measured exactly against the segment of its nearest sample and
    the two neighbouring segments.
    """
    from scipy.spatial import cKDTree

    def dense(P: NDArray) -> tuple[NDArray, NDArray]:
        Pn = np.roll(P, -1, axis=0)
        L = np.linalg.norm(Pn - P, axis=1)
        n = np.maximum(1, np.ceil(L / step).astype(int))
        idx = np.repeat(np.arange(len(P)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
        return P[idx] + t[:, None] * (Pn[idx] - P[idx]), idx

    def dist(X: NDArray, P: NDArray, Y: NDArray, seg_of_Y: NDArray) -> NDArray:
        _, j = cKDTree(Y).query(X)
        k = len(P)
        best = np.full(len(X), np.inf)
        for off in (-1, 0, 1):
            s = (seg_of_Y[j] + off) % k
            p0, p1 = P[s], P[(s + 1) % k]
            d = p1 - p0
            t = np.clip(np.einsum("ij,ij->i", X - p0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0, 1)
            best = np.minimum(best, np.linalg.norm(X - (p0 + t[:, None] * d), axis=1))
        return best

    (a, ia), (b, ib) = dense(A), dense(B)
    da = dist(a, B, b, ib)
    db = dist(b, A, a, ia)
    return float(max(da.max(), db.max())), float(da.mean())


def fit_outline(
    source: Any,
    *,
    size: int | None = None,
    edge_length: float | None = None,
    corner_deg: float = 25.0,
    balanced: bool = False,
    holes: Any = "auto",
    spread: bool = False,
    tileable: bool = True,
) -> OutlineResult:
    """Approximate a closed outline by an admissible boundary; see the module docstring.

    Parameters
    ----------
    source : (k, 2) array_like, str, os.PathLike or build123d Face/Wire
        The outline (see :func:`read_outline`).
    size : int, optional
        Target number of boundary half-edges (the perimeter becomes ``2 * size``).
        Default 64 when ``edge_length`` is not given either.
    edge_length : float, optional
        Length of one lattice edge in outline units (e.g. the panel module of a facade).
    corner_deg : float
        Polyline vertices that turn by more than this are kept as chunk ends (corners).
    balanced : bool
        Use every direction as often as its opposite (default False). A rhombus tiling needs this
        (each strip of rhombi joins a boundary edge to an opposite one); without it the loop
        only closes, and tiling it may need triangles. Balanced walks first use only the two
        directions bracketing the local tangent (so strips of rhombi run across the domain),
        then wider ones; an outline without opposite sides (a triangle) falls back to an
        unbalanced loop, with a warning (``result.balanced`` is False).
    holes : "auto", None or sequence of outlines
        Hole outlines (points, SVG paths, files), approximated the same way as clockwise
        :class:`~checker_cad.tiling.boundary.Hole` loops starting at a lattice vertex near
        their first point. ``"auto"`` (default): the closed shapes of a ``.dxf``/``.svg``
        source (or sub-paths of an SVG path string) that lie inside its largest one (window
        openings), or the inner wires of a CAD face; nothing for point arrays.
    spread : bool
        Spread the corrections that make the loop close (and balance) evenly along it
        (least squares) instead of placing them where they cost least (linear programme).
        With ``balanced=True`` this is often rhombus-tileable where the default is not, at
        up to about twice the deviation.
    tileable : bool
        Screen the fit with the exact area (``q < 2 * bound`` proves there is no tiling, see
        :mod:`checker_cad.tiling.bounds`; a fit without slack for any 60 degree tile off the
        0/90 degree lines is refused too) and refit up to three edges larger or smaller
        (default True). The result keeps the first fit that passes.

    Returns
    -------
    OutlineResult

    Raises
    ------
    BoundaryError
        Unreadable outline, both ``size`` and ``edge_length`` given, no exactly closing walk
        in the search corridor, or an approximation that touches itself (give a larger size).
    """
    P, perim, scale = _read_scaled(source, size, edge_length)
    origin = P[0].copy()
    t0 = time.perf_counter()
    n_edges = perim * scale / 2.0
    (b, H, mean, bal), scale, why = _fit_screened(P, origin, scale, n_edges, source, corner_deg,
                                                    balanced, holes, spread, tileable)
    if why is not None:
        log.warning("outline: no nearby size gives a tileable area (%s); the tiler will refuse it", why)
    msg = (f"{b.n_edges} half-edges{f' and {len(b.holes)} holes' if b.holes else ''}, "
           f"Hausdorff distance {H / 2:.3f} edges ({H / scale:.4g} outline units)")
    if balanced and not bal:
        msg += ("; no balanced approximation (the outline has no opposite sides, like a "
                "triangle): a tiling will need triangles")
        log.warning("outline: %s", msg)
    log.info("outline: %s", msg)
    return OutlineResult(b, scale, origin, H / scale, H / 2.0, mean / 2.0, b.n_edges,
                         time.perf_counter() - t0, True, msg, b.is_balanced())


def estimate_outline(source: Any, *, size: int | None = None, edge_length: float | None = None,
                     triangles: bool = True) -> Any:
    """What tiling the fit of ``source`` will cost, before fitting it (a size guard).

    Reads and scales the outline as :func:`fit_outline` does and estimates from its area
    (holes taken off) and perimeter with
    :func:`~checker_cad.tiling.bounds.estimate_from_area`: about a lower estimate (the
    projected area is 1.00-1.17 times the Euclidean one; the fit's area differs from the
    drawn one by a few per cent either way, +3 % on letter.svg at 120 edges). Fitting a
    3,000-edge outline takes 20-40 s; this takes well under a second.

    Returns
    -------
    SizeEstimate

    Raises
    ------
    BoundaryError
        As :func:`_read_scaled` (unreadable outline, bad size, more than 10000 edges).
    """
    from checker_cad.tiling.bounds import estimate_from_area

    P, perim, scale = _read_scaled(source, size, edge_length)
    area = abs(_signed_area(P))
    for h in read_outline_holes(source):
        area -= abs(_signed_area(np.asarray(h, dtype=np.float64)[:, :2]))
    return estimate_from_area(area * scale**2, int(perim * scale / 2.0), triangles=triangles)


def _read_scaled(source: Any, size: int | None,
                 edge_length: float | None) -> tuple[NDArray[np.float64], float, float]:
    """Read the outline counter-clockwise and choose the scale from ``size`` or ``edge_length``.

    Parameters
    ----------
    source : array_like, path or CAD face/wire
        As in :func:`fit_outline`.
    size : int, optional
        Target number of half-edges (64 when neither is given).
    edge_length : float, optional
        One lattice edge in outline units.

    Returns
    -------
    P : (k, 2) float64
        The outline, counter-clockwise.
    perim : float
        Its perimeter.
    scale : float
        Outline units to half lattice edges.

    Raises
    ------
    BoundaryError
        Both ``size`` and ``edge_length``, a non-positive ``edge_length``, ``size < 3``, a
        zero-area outline, or more than 10000 edges.
    """
    if size is not None and edge_length is not None:
        raise BoundaryError("give either size (number of edges) or edge_length, not both")
    P = read_outline(source)
    if _signed_area(P) < 0:
        P = np.vstack([P[:1], P[1:][::-1]])
    if abs(_signed_area(P)) <= 1e-12 * float(np.ptp(P, axis=0).max()) ** 2:
        raise BoundaryError("outline has zero area")
    perim = float(np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).sum())
    if edge_length is not None:
        if not edge_length > 0:
            raise BoundaryError(f"edge_length must be > 0, got {edge_length}")
        scale = 2.0 / float(edge_length)
    else:
        n = 64 if size is None else int(size)
        if n < 3:
            raise BoundaryError(f"size must be at least 3 edges, got {size}")
        scale = 2.0 * n / perim
    if perim * scale > 20000:
        raise BoundaryError(f"outline would need about {perim * scale / 2:.0f} edges; use a smaller size")
    return P, perim, scale


#: refits of :func:`fit_outline` when the exact area rules a tiling out: (edges added to the
#: perimeter, spread corrections, holes start at a rational vertex B = D = 0). The last one
#: walks along the 0/90 degree lines only: a union of 2x2 squares, tileable by construction
_REFITS = ((0.0, False, False), (0.0, False, True), (0.0, True, True), (1.0, False, True),
           (-1.0, False, True), (0.0, False, "square"))


#: share of an outline's length (outer loop and holes) along the 0/90 degree lines from which
#: :func:`fit_outline` tries the walk along those lines first (letters, facades with windows):
#: their general fits close with a few irrational correction edges, and on letter.svg at 120
#: edges those form a notch (directions 7, 5 beside a 60 degree corner) that no tiling covers
#: (every divide-and-conquer piece holding it proven untileable) although the exact area
#: admits one; the walk along the 0/90 lines is a union of 2x2 squares, tiled without a triangle
AXIS_SHARE = 0.9


def _axis_share(P: NDArray, source: Any, holes: Any) -> float:
    """The share of the length of ``P (k, 2)`` and of its hole outlines (as in
    :func:`fit_outline`) whose segments run within 1 degree of the 0/90 degree lines."""
    loops = [P]
    if isinstance(holes, str) and holes == "auto":
        loops += [read_outline(h) if not isinstance(h, np.ndarray) else np.asarray(h, float)[:, :2]
                  for h in read_outline_holes(source)]
    elif holes:
        loops += [read_outline(h) if not isinstance(h, np.ndarray) else np.asarray(h, float)[:, :2]
                  for h in holes]
    total = along = 0.0
    for L in loops:
        w = np.roll(L, -1, axis=0) - L
        ln = np.hypot(w[:, 0], w[:, 1])
        ang = np.degrees(np.arctan2(w[:, 1], w[:, 0])) % 90.0
        along += float(ln[np.minimum(ang, 90.0 - ang) <= 1.0].sum())
        total += float(ln.sum())
    return along / max(total, 1e-300)


def _fit_screened(P: NDArray, origin: NDArray, scale: float, n_edges: float, source: Any,
                  corner_deg: float, balanced: bool, holes: Any, spread: bool, tileable: bool
                  ) -> tuple[tuple[Boundary, float, float, bool], float, str | None]:
    """The fits of :data:`_REFITS` until one passes :func:`_untileable` (else the first):
    ``((boundary, Hausdorff, mean deviation, balanced), scale, why rejected or None)``."""
    first = chosen = None
    last_err: BoundaryError | None = None
    # exact-area screening (bounds.area_obstruction): a fit whose area no tile counts can
    # produce is refitted: holes from rational vertices, corrections spread, +-1 edge, staircase
    refits = _REFITS if tileable else _REFITS[:1]
    # along the 0/90 lines: the squares right after the first fit, which is kept only when
    # it is exact (the outline is a lattice polygon itself)
    axis = tileable and _axis_share(P, source, holes) >= AXIS_SHARE
    if axis:
        refits = refits[:1] + refits[-1:] + refits[1:-1]
    for k, (grow, spr, rational) in enumerate(refits):
        sc = scale * (1.0 + grow / max(n_edges, 1.0))
        try:
            fit = _fit_at(P, origin, sc, source, corner_deg, balanced, holes, spread or spr,
                          rational)
        except BoundaryError as err:
            last_err = err
            continue
        why = _untileable(fit[0]) if tileable else None
        first = first or (fit, sc, why)
        if axis and k == 0 and why is None and fit[1] > 1e-6:
            why = "not exact, and the outline runs along the 0/90 degree lines: squares first"
        if why is None:
            chosen = (fit, sc, why)
            if k:
                log.info("outline: refitted %d times (exact area), %d half-edges", k, fit[0].n_edges)
            break
        log.info("outline: fit of %d half-edges rejected: %s", fit[0].n_edges, why)
    chosen = chosen or first
    if chosen is None:
        assert last_err is not None
        raise last_err
    return chosen


def _untileable(b: Boundary) -> str | None:
    """Why ``b`` cannot be tiled (exact area), or None. A domain whose area leaves no room
    for a 60 degree rhombus or a triangle beyond the bound is also refused unless it runs
    along the 0/90 degree lines only, its holes starting at even rational vertices (then 2x2
    squares tile it)."""
    from checker_cad.tiling.bounds import area_obstruction, triangle_lower_bound

    why = area_obstruction(b)
    if why is not None:
        return why
    _, q = b.twice_area()
    d = np.concatenate([np.asarray(b.dirs)] + [np.asarray(h.dirs) for h in b.holes])
    squares = not (d % 3).any() and all(
        h.start[1] == h.start[3] == 0 and h.start[0] % 2 == h.start[2] % 2 == 0 for h in b.holes)
    if q < 2 * triangle_lower_bound(b).value + 4 and not squares:
        return f"the exact area's irrational part q = {q} leaves no slack for 60 degree tiles"
    return None


def _fit_at(P: NDArray, origin: NDArray, scale: float, source: Any, corner_deg: float,
            balanced: bool, holes: Any, spread: bool, rational: bool = False
            ) -> tuple[Boundary, float, float, bool]:
    """One fit of :func:`fit_outline` at ``scale``: ``(boundary, Hausdorff, mean deviation,
    balanced)`` in lattice units; ``rational``: holes start at a vertex with B = D = 0, or
    ``"square"``: every loop runs along the 0/90 degree lines from such a vertex with even
    A and C (the domain is a union of 2x2 squares)."""
    Q = (P - origin) * scale
    square = rational == "square"
    dirs, bal = _approximate_loop(Q, corner_deg, balanced, what="the outline", spread=spread,
                                  square=square)
    b = Boundary(tuple(dirs))
    H, mean = _hausdorff(Q, b.vertices_xy(), 0.05)
    hole_src = read_outline_holes(source) if isinstance(holes, str) and holes == "auto" else list(holes or [])
    hole_objs = []
    for i, hs in enumerate(hole_src):
        Ph = read_outline(hs) if not isinstance(hs, np.ndarray) else np.asarray(hs, dtype=float)[:, :2]
        if _signed_area(Ph) > 0:  # holes run clockwise
            Ph = np.vstack([Ph[:1], Ph[1:][::-1]])
        Qh = (Ph - origin) * scale
        start = _nearest_lattice_point(Qh[0], bool(rational), None if rational else
                                       _outer_height(b, Qh[0]))
        if square:
            start = 2 * np.round(to_xy(start) / 2.0).astype(np.int64)[[0, 0, 1, 1]] * [1, 0, 1, 0]
        hd, hbal = _approximate_loop(Qh - to_xy(start), corner_deg, balanced, what=f"hole {i}",
                                     spread=spread, square=square)
        if not rational:  # the whole hole loop at the surrounding surface's height
            start, hd = _hole_at_height(b, Qh, start, hd, corner_deg, balanced, i, spread)
        bal = bal and hbal
        hole = Hole(tuple(int(c) for c in start), tuple(hd))
        hole_objs.append(hole)
        Hh, _ = _hausdorff(Qh, to_xy(hole.vertices4d()), 0.05)
        H = max(H, Hh)
    if hole_objs:
        b = Boundary(b.dirs, tuple(hole_objs))  # checks the holes against the loop, exactly
    return b, H, mean, bal


def _hole_at_height(b: Boundary, Qh: NDArray, start: NDArray[np.int64], hd: list[int],
                    corner_deg: float, balanced: bool, i: int, spread: bool
                    ) -> tuple[NDArray[np.int64], list[int]]:
    """Move a fitted hole's start so that the hole loop sits at the outer loop's height.

    A tiling of the domain is a surface over the plane whose kernel coordinates ``(B, D)``
    are its height (:func:`_nearest_lattice_point`); the hole loop is a closed curve on that
    surface. Its start alone says little: the loop's own heights ``V[:, [1, 3]]`` wander
    along it, so the height that matters is their mean offset from the outer loop's
    interpolated height :func:`_outer_height` over all the hole's vertices. The start is
    moved by that offset (rounded, the plane point kept within about one edge) and the hole
    refitted from there. Measured on ``blob_hole.svg`` at 40 edges: the start-only height
    put the hole at ``(B, D) = (-2, 0)``, proven untileable; the P^2 cover found lifts with
    the hole at ``(-4, -2)``; the loop's mean offset gives ``(-4.1, -0.7)``.

    Returns
    -------
    start : (4,) int64
    hd : list of int
        The hole's directions from the new start.
    """
    from checker_cad.tiling.divide import mvc_heights

    for _ in range(2):
        V = loop_vertices(hd, start)[:-1]
        off = (mvc_heights([b.vertices4d()], to_xy(V)) - V[:, [1, 3]]).mean(axis=0)
        if np.abs(off).max() < 0.75:
            break
        start = _nearest_lattice_point(to_xy(start), height=start[[1, 3]] + off, height_weight=1.0)
        hd, _ = _approximate_loop(Qh - to_xy(start), corner_deg, balanced, what=f"hole {i}",
                                  spread=spread)
    return start, hd


def _outer_height(b: Boundary, t: NDArray) -> NDArray[np.float64]:
    """The outer loop's kernel height ``(B, D)`` interpolated at the plane point ``t``
    (:func:`checker_cad.tiling.divide.mvc_heights`)."""
    from checker_cad.tiling.divide import mvc_heights

    return mvc_heights([b.vertices4d()], np.asarray(t, dtype=np.float64).reshape(1, 2))[0]


def _nearest_lattice_point(t: NDArray, rational: bool = False, height: NDArray | None = None,
                           height_weight: float = 0.25) -> NDArray[np.int64]:
    """A lattice vertex (A + D, B + C even) near the point ``t``, preferring B and D near
    ``height`` (default 0; ``rational``: B = D = 0, so that a loop along the 0/90 degree
    lines needs no irrational correction edges).

    A hole's start takes the outer loop's interpolated height there: a tiling is a surface
    of bounded slope in 4D over the plane (its kernel coordinates B, D are its height), so
    a hole placed at a height far from its surroundings (measured on ``blob_hole.svg``: B
    off by 4-10 at 40-120 edges) leaves a domain that no tiling or only a steep one covers,
    and P^2 covers, which forget the height, lift with the hole moved.
    """
    r = np.arange(0, 1) if rational else np.arange(-3, 4)
    B, D = np.meshgrid(r, r, indexing="ij")
    B, D = B.reshape(-1), D.reshape(-1)
    if height is not None:
        B = B + int(np.round(height[0]))
        D = D + int(np.round(height[1]))
    A = 2 * np.round((t[0] - SQRT3 * B - D) / 2.0).astype(np.int64) + D  # A = D (mod 2)
    C = 2 * np.round((t[1] - SQRT3 * D - B) / 2.0).astype(np.int64) + B  # C = B (mod 2)
    P = np.stack([A, B, C, D], axis=1)
    # prefer "rational" vertices (B = D = 0) unless an irrational one is much closer
    h = np.zeros(2) if height is None else np.asarray(height, dtype=np.float64)
    err = np.linalg.norm(to_xy(P) - t, axis=1) + height_weight * (np.abs(B - h[0]) + np.abs(D - h[1]))
    return P[int(np.argmin(err))]


def _approximate_loop(Q: NDArray, corner_deg: float, balanced: bool, *, what: str,
                      spread: bool = False, square: bool = False) -> tuple[list[int], bool]:
    """Directions of a closed lattice walk from the origin following the closed polyline Q
    (``square``: along the 0/90 degree lines only).

    Returns ``(dirs, balanced_used)``; raises BoundaryError when every attempt fails.
    """
    q = _chunk_points(Q, corner_deg, 2.0)
    w = np.roll(q, -1, axis=0) - q
    if square:
        phi = np.degrees(np.arctan2(w[:, 1], w[:, 0])) % 360.0
        k = np.floor(phi / 90.0 + 1e-7).astype(np.int64)
        cand = (3 * np.stack([k, k, k + 1, k + 1], axis=1)) % 12
        for r_e, r_c in ((2.5, 6.0), (3.5, 12.0)):
            dirs = _dp_walk(q, cand, r_e=r_e, r_c=r_c, step_cost=0.2, space="exact")
            if dirs is None:
                continue
            dirs = _cancel_backtracks(dirs)
            try:
                validate_loop(dirs, orientation="ccw" if _signed_area(Q) > 0 else "cw", what=what)
            except BoundaryError:
                continue
            return dirs, False
        raise BoundaryError(f"could not approximate {what} along the 0/90 degree lines")
    last = "no exactly closing walk inside the search corridor"
    orientation = "ccw" if _signed_area(Q) > 0 else "cw"
    # (balanced, narrow candidates, corridor r_e, conjugate window r_c)
    exact = [(False, False, 2.5, 6.0), (False, False, 3.0, 10.0), (False, False, 4.0, 16.0)]
    tries = ([(True, True, 2.5, 6.0), (True, True, 3.5, 12.0), (True, False, 2.5, 6.0),
              (True, False, 3.5, 12.0)] + exact) if balanced else exact
    for bal, narrow, r_e, r_c in tries:
        dirs = _dp_walk(q, _candidates(w, narrow=narrow), r_e=r_e, r_c=r_c, step_cost=0.2,
                        space="balanced" if bal else "exact", spread=spread)
        if dirs is None:
            continue
        dirs = _cancel_backtracks(dirs)
        try:
            validate_loop(dirs, orientation=orientation, what=what)
        except BoundaryError as err:
            last = str(err)
            log.info("%s: walk (corridor %.1f / %.1f) rejected: %s", what, r_e, r_c, err)
            continue
        return dirs, bal
    L = float(np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).sum())
    raise BoundaryError(
        f"could not approximate {what} at {L / 2:.0f} edges: {last}; try a larger size (or a "
        "smaller edge_length) so that its thinnest parts span several edges",
    )


def outline_boundary(
    source: Any, *, size: int | None = None, edge_length: float | None = None, balanced: bool = False
) -> Boundary:
    """Admissible boundary approximating a closed outline (see :func:`fit_outline`).

    Parameters
    ----------
    source : (k, 2) array_like, SVG path string, .svg / .dxf path, or build123d Face/Wire
    size : int, optional
        Target number of half-edges (default 64 when ``edge_length`` is not given).
    edge_length : float, optional
        Lattice edge length in outline units.
    balanced : bool
        Each direction as often as its opposite (needed for a tiling without triangles;
        default False: the most faithful loop, which usually needs triangles).

    Returns
    -------
    Boundary
        Exactly closed, simple and counter-clockwise; the Hausdorff deviation is logged
        (``fit_outline`` returns it).
    """
    return fit_outline(source, size=size, edge_length=edge_length, balanced=balanced).boundary

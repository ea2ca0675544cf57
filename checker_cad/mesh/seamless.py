"""A principal cross field with cones and its seamless parametrisation (issue 14, the cone route).

Around an umbilic the principal line field turns (index +-1/2), so no single lattice of
the principal parametrisation (:mod:`checker_cad.mesh.principal_param`) can follow it. This
module makes the irregular vertices instead:

1. :func:`cross_field`: a 4-RoSy field per triangle, the power field ``z = exp(4 i theta)``
   relative to a smooth tangent frame, fitted to the principal directions (weighted by the
   anisotropy ``|k1 - k2|``) and smooth across edges with the connection angle between the
   neighbouring frames. Its singularities (:func:`field_singularities`, the connection in the
   winding too) are vertices of index ``k / 4``: each -1/2 umbilic gives two -1/4 ones.
2. :func:`cut_to_disk`: one shortest edge path from every singularity to the boundary (the
   patch stays a disk), the field combed across all other edges.
3. :func:`seamless_parametrisation`: lattice coordinates ``(s, t)`` per corner wedge whose
   quads have their diagonals along the field (``s, t = (a +- b) / (sqrt 2 L)`` with
   ``grad a``, ``grad b`` along the field's two directions), with rotation-by-90-degrees
   transitions across the cuts, the singularities rounded greedily to integer points (so
   every transition translation is an integer vector: a simplified mixed-integer
   quadrangulation).

The quads are extracted by :mod:`checker_cad.mesh.cone_extract`. Pure numpy/scipy.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from checker_cad.mesh.principal_param import boundary_loop_edges, triangle_gradients

__all__ = ["Topology", "CrossField", "Cuts", "SeamlessMap", "topology", "cross_field",
           "field_singularities", "cut_to_disk", "seamless_parametrisation", "transition_matrix"]

#: weight of the principal data term per triangle (times the normalised anisotropy squared),
#: against 1 per edge for the smoothness
DATA_WEIGHT = 4.0
#: anisotropy (fraction of its maximum) from which the principal data is fully trusted
ANISOTROPY_FULL = 0.5
#: weight of the gradient-magnitude term against the direction term
MAGNITUDE_WEIGHT = 0.05
#: the gradient magnitudes the re-solves may take (times the target): the spacing may follow
#: curvature lines that fan out, but not collapse. With the chart held at one cell per L^2
#: (``gain`` in :func:`seamless_parametrisation`), (0.8, 1.25) kept the 12 m demo facade at
#: edge 350 manifold with diagonal ratios <= 2.1, where (0.6, 1.6) gave a non-manifold layer;
#: the wider range is the caller's second try where the narrow one folds the map
MAGNITUDE_RANGE = (0.8, 1.25)


def _wrap(a: NDArray[np.float64], period: float = 2 * np.pi) -> NDArray[np.float64]:
    """``a`` wrapped into ``[-period / 2, period / 2)``."""
    return (a + 0.5 * period) % period - 0.5 * period


@dataclass(frozen=True)
class Topology:
    """Half-edge adjacency of a triangulation.

    Attributes
    ----------
    twin_tri, twin_k : (t, 3) int64
        For half-edge ``(t, k)`` (corner ``k`` to corner ``k + 1``), the triangle and half-edge
        index on the other side (-1 on the boundary).
    edges : (e, 4) int64
        Interior edges ``(t_i, k_i, t_j, k_j)`` with ``t_i < t_j``.
    boundary : (n,) bool
        Boundary vertices.
    """

    twin_tri: NDArray[np.int64]
    twin_k: NDArray[np.int64]
    edges: NDArray[np.int64]
    boundary: NDArray[np.bool_]


def topology(T: NDArray[np.int64], n: int) -> Topology:
    """The :class:`Topology` of triangles ``T (t, 3)`` over ``n`` vertices."""
    t = len(T)
    a, b = T.ravel(), np.roll(T, -1, axis=1).ravel()
    he = np.arange(3 * t)
    key = a * n + b
    order = np.argsort(key)
    rev = b * n + a
    pos = np.searchsorted(key[order], rev)
    pos = np.minimum(pos, len(order) - 1)
    found = key[order][pos] == rev
    twin = np.where(found, order[pos], -1)
    tt = np.where(twin >= 0, twin // 3, -1).reshape(t, 3)
    tk = np.where(twin >= 0, twin % 3, -1).reshape(t, 3)
    inner = (twin >= 0) & (he < twin)
    edges = np.stack([he[inner] // 3, he[inner] % 3, twin[inner] // 3, twin[inner] % 3], axis=1)
    bnd = np.zeros(n, dtype=bool)
    bnd[np.unique(boundary_loop_edges(T))] = True
    return Topology(tt, tk, edges.astype(np.int64), bnd)


@dataclass(frozen=True)
class CrossField:
    """A cross field per triangle.

    Attributes
    ----------
    E1, E2, N : (t, 3) float64
        The reference tangent frame and normal of each triangle.
    theta : (t,) float64
        Angle of one arm of the cross in the frame (modulo pi / 2).
    kappa : (e,) float64
        Connection angle per interior edge: a tangent vector at angle ``phi`` in ``t_i``'s frame
        has angle ``phi + kappa`` in ``t_j``'s.
    data_weight : (t,) float64
        Trust in the principal data (0 near umbilics).
    """

    E1: NDArray[np.float64]
    E2: NDArray[np.float64]
    N: NDArray[np.float64]
    theta: NDArray[np.float64]
    kappa: NDArray[np.float64]
    data_weight: NDArray[np.float64]

    def frames(self, theta: NDArray[np.float64] | None = None) -> tuple[NDArray, NDArray]:
        """Unit field directions ``f1, f2 = N x f1 (t, 3)`` at ``theta`` (default the field's)."""
        th = self.theta if theta is None else theta
        f1 = np.cos(th)[:, None] * self.E1 + np.sin(th)[:, None] * self.E2
        return f1, np.cross(self.N, f1)


def _frames(X: NDArray, T: NDArray, ref: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Triangle normals and a tangent frame from the mean of the vertex vectors ``ref``."""
    N = np.cross(X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]])
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    r = ref / np.maximum(np.linalg.norm(ref, axis=1, keepdims=True), 1e-300)
    E1 = r[T].sum(axis=1)
    E1 -= np.einsum("ij,ij->i", E1, N)[:, None] * N
    E1 /= np.maximum(np.linalg.norm(E1, axis=1, keepdims=True), 1e-300)
    return E1, np.cross(N, E1), N


def _connection(X: NDArray, T: NDArray, top: Topology, E1: NDArray, E2: NDArray) -> NDArray[np.float64]:
    """Connection angle per interior edge (the shared edge's angle in ``t_j`` minus in ``t_i``)."""
    ti, ki, tj = top.edges[:, 0], top.edges[:, 1], top.edges[:, 2]
    e = X[T[ti, (ki + 1) % 3]] - X[T[ti, ki]]
    ai = np.arctan2(np.einsum("ij,ij->i", e, E2[ti]), np.einsum("ij,ij->i", e, E1[ti]))
    aj = np.arctan2(np.einsum("ij,ij->i", e, E2[tj]), np.einsum("ij,ij->i", e, E1[tj]))
    return _wrap(aj - ai)


def cross_field(X: NDArray[np.float64], T: NDArray[np.int64], top: Topology, ref: NDArray[np.float64],
                d_max: NDArray[np.float64], gap: NDArray[np.float64], *,
                data_weight: float = DATA_WEIGHT, full: float = ANISOTROPY_FULL) -> CrossField:
    """The smooth principal cross field of a triangulated patch.

    Minimises ``sum_edges |z_j - exp(4 i kappa) z_i|^2 + sum_t w_t |z_t - p_t|^2`` over the
    power field ``z (t,)`` complex, where ``p_t`` is the principal cross of triangle ``t``
    (its vertices' maximal directions averaged as 4-RoSy) and ``w_t = data_weight *
    clip(g_t / (full * max g), 0, 1)^2`` with ``g_t`` the averaged anisotropy.

    Parameters
    ----------
    X : (n, 3) float64
    T : (t, 3) int64
    top : Topology
    ref : (n, 3) float64
        A smooth nowhere-vanishing tangent vector field (e.g. ``dS/du``): the frames.
    d_max : (n, 3) float64
        Maximal principal directions (zero rows where undefined).
    gap : (n,) float64
        ``|k1 - k2|``.

    Returns
    -------
    CrossField
    """
    E1, E2, N = _frames(X, T, ref)
    kappa = _connection(X, T, top, E1, E2)
    d = d_max[T]  # (t, 3, 3)
    phi = np.arctan2(np.einsum("tkc,tc->tk", d, E2), np.einsum("tkc,tc->tk", d, E1))
    ok = np.linalg.norm(d, axis=2) > 0.5
    z = (np.where(ok, gap[T], 0.0) * np.exp(4j * phi)).sum(axis=1) / 3.0
    g = np.abs(z)
    p = np.where(g > 0, z / np.maximum(g, 1e-300), 0.0)
    w = data_weight * np.clip(g / max(full * float(g.max(initial=0.0)), 1e-300), 0.0, 1.0) ** 2
    ti, tj = top.edges[:, 0], top.edges[:, 2]
    m, t = len(ti), len(T)
    rows = np.concatenate([np.arange(m), np.arange(m)])
    D = sp.csr_matrix((np.concatenate([np.ones(m), -np.exp(4j * kappa)]), (rows, np.concatenate([tj, ti]))),
                      shape=(m, t))
    H = (D.conj().T @ D + sp.diags(w + 1e-9)).tocsc()
    zs = spla.spsolve(H, w * p)
    return CrossField(E1, E2, N, np.angle(zs) / 4.0, kappa, w)


def field_singularities(T: NDArray[np.int64], top: Topology, field: CrossField) -> NDArray[np.int64]:
    """Index of the cross field at every vertex, in quarters (0 regular, -1 a valence-5 cone).

    The jump across each interior edge is ``wrap(4 theta_j - 4 theta_i - 4 kappa)``; summed
    ccw around an interior vertex it is ``2 pi`` times the index in quarters (boundary
    vertices get 0).

    Returns
    -------
    (n,) int64
    """
    ti, ki, tj = top.edges[:, 0], top.edges[:, 1], top.edges[:, 2]
    jump = _wrap(4.0 * (field.theta[tj] - field.theta[ti] - field.kappa))
    p, q = T[ti, ki], T[ti, (ki + 1) % 3]
    n = int(T.max()) + 1
    total = np.zeros(n)
    np.add.at(total, q, jump)  # ccw around q: t_i -> t_j
    np.add.at(total, p, -jump)  # ccw around p: t_j -> t_i
    idx = np.rint(total / (2 * np.pi)).astype(np.int64)
    idx[top.boundary] = 0
    return idx


@dataclass(frozen=True)
class Cuts:
    """Cut paths (singularity -> boundary) and the combed field.

    Attributes
    ----------
    paths : list of (k,) int64
        Vertex paths, each from a singular vertex to a boundary vertex.
    theta : (t,) float64
        The field combed: the matching is 0 across every edge not on a cut.
    is_cut : (e,) bool
        Per interior edge of the topology.
    matching : (e,) int64
        Rotation (quarter turns) from ``t_i``'s to ``t_j``'s combed frame.
    """

    paths: list[NDArray[np.int64]]
    theta: NDArray[np.float64]
    is_cut: NDArray[np.bool_]
    matching: NDArray[np.int64]


def cut_to_disk(X: NDArray[np.float64], T: NDArray[np.int64], top: Topology, field: CrossField,
                singular: NDArray[np.int64]) -> Cuts:
    """Cut from each singular vertex to the boundary (vertex-disjoint shortest paths) and comb.

    Raises
    ------
    ValueError
        When a singularity cannot reach the boundary, or the combed field keeps a non-zero
        matching off the cuts (a singularity the cuts missed).
    """
    from scipy.sparse.csgraph import dijkstra

    n = len(X)
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    length = np.linalg.norm(X[e[:, 0]] - X[e[:, 1]], axis=1)
    used = np.zeros(n, dtype=bool)
    used[singular] = True
    paths = []
    for s in singular.tolist():
        blocked = used.copy()
        blocked[s] = False
        keep = ~blocked[e[:, 0]] & ~blocked[e[:, 1]]
        G = sp.coo_matrix((length[keep], (e[keep, 0], e[keep, 1])), shape=(n, n)).tocsr()
        dist, pred = dijkstra(G, directed=False, indices=s, return_predecessors=True)
        cand = np.flatnonzero(top.boundary & ~used & np.isfinite(dist))
        if cand.size == 0:
            raise ValueError("a singularity of the cross field cannot be cut to the boundary")
        v = int(cand[np.argmin(dist[cand])])
        path = [v]
        while v != s:
            v = int(pred[v])
            path.append(v)
        path = np.array(path[::-1], dtype=np.int64)
        used[path] = True
        paths.append(path)
    on_cut = set()
    for path in paths:
        on_cut.update(zip(np.minimum(path[:-1], path[1:]).tolist(), np.maximum(path[:-1], path[1:]).tolist()))
    ti, ki, tj = top.edges[:, 0], top.edges[:, 1], top.edges[:, 2]
    p, q = T[ti, ki], T[ti, (ki + 1) % 3]
    is_cut = np.array([(min(a, b), max(a, b)) in on_cut for a, b in zip(p.tolist(), q.tolist())], dtype=bool)
    theta = _comb(len(T), top, field, is_cut)
    matching = np.rint((theta[tj] - theta[ti] - field.kappa) / (0.5 * np.pi)).astype(np.int64)
    if np.any(matching[~is_cut] != 0):
        raise ValueError(f"the combed cross field keeps {int(np.count_nonzero(matching[~is_cut]))} "
                         "non-zero matchings off the cuts")
    return Cuts(paths, theta, is_cut, matching)


def _comb(t: int, top: Topology, field: CrossField, is_cut: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Breadth-first combing of ``theta`` across the non-cut interior edges."""
    ti, tj = top.edges[:, 0], top.edges[:, 2]
    ok = ~is_cut
    nb: list[list[tuple[int, float, int]]] = [[] for _ in range(t)]
    for a, b, k in zip(ti[ok].tolist(), tj[ok].tolist(), field.kappa[ok].tolist()):
        nb[a].append((b, k, 1))
        nb[b].append((a, k, -1))
    theta = field.theta.copy()
    seen = np.zeros(t, dtype=bool)
    for start in np.argsort(-field.data_weight).tolist():
        if seen[start]:
            continue
        seen[start] = True
        queue = deque([start])
        while queue:
            i = queue.popleft()
            for j, k, sgn in nb[i]:
                if seen[j]:
                    continue
                want = theta[i] + sgn * k
                theta[j] = want + _wrap(theta[j] - want, 0.5 * np.pi)
                seen[j] = True
                queue.append(j)
    return theta


#: ``(s, t) = P (a, b)``: the 45-degree lattice of the parametrisation ``(a, b)``
_P = np.array([[1.0, 1.0], [-1.0, 1.0]])


def transition_matrix(r: int) -> NDArray[np.int64]:
    """``(2, 2)`` integer map of ``(s, t)`` across an edge whose frames differ by ``r`` quarter turns."""
    c, s = np.cos(0.5 * np.pi * r), np.sin(0.5 * np.pi * r)
    Q = np.array([[c, s], [-s, c]])
    return np.rint(_P @ Q @ np.linalg.inv(_P)).astype(np.int64)


@dataclass(frozen=True)
class SeamlessMap:
    """Lattice coordinates per triangle corner.

    Attributes
    ----------
    C : (t, 3, 2) float64
        ``(s, t)`` of each triangle's corners in that triangle's chart.
    wedge : (t, 3) int64
        Wedge (corner class) of each corner.
    singular : (k,) int64
        The singular vertices (each at an integer point).
    index : (k,) int64
        Their indices in quarters.
    matching : (t, 3) int64
        Quarter turns from triangle ``t``'s chart to its neighbour's across half-edge ``k``.
    folds : int
        Triangles with non-positive chart area.
    """

    C: NDArray[np.float64]
    wedge: NDArray[np.int64]
    singular: NDArray[np.int64]
    index: NDArray[np.int64]
    matching: NDArray[np.int64]
    folds: int


def _wedges(T: NDArray[np.int64], top: Topology, is_cut: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Corner classes: corners of one vertex joined across the non-cut interior edges."""
    from scipy.sparse.csgraph import connected_components

    ti, ki, tj, kj = (top.edges[:, c] for c in range(4))
    ok = ~is_cut
    # half-edge (ti, ki) runs p -> q; its twin (tj, kj) runs q -> p
    a = np.concatenate([3 * ti[ok] + ki[ok], 3 * ti[ok] + (ki[ok] + 1) % 3])
    b = np.concatenate([3 * tj[ok] + (kj[ok] + 1) % 3, 3 * tj[ok] + kj[ok]])
    m = 3 * len(T)
    A = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
    _, lab = connected_components(A, directed=False)
    return lab.reshape(-1, 3).astype(np.int64)


def seamless_parametrisation(X: NDArray[np.float64], T: NDArray[np.int64], top: Topology, field: CrossField,
                             cuts: Cuts, index: NDArray[np.int64], edge_length: float, *,
                             magnitude_weight: float = MAGNITUDE_WEIGHT, rounds: int = 2,
                             magnitude_range: tuple[float, float] = MAGNITUDE_RANGE) -> SeamlessMap:
    """Integer-seamless lattice coordinates of the cut patch (see the module docstring).

    Parameters
    ----------
    X : (n, 3) float64
    T : (t, 3) int64
    top : Topology
    field : CrossField
    cuts : Cuts
    index : (n,) int64
        Per vertex, the field's index in quarters (:func:`field_singularities`).
    edge_length : float
        Target quad edge length.
    magnitude_weight : float
    rounds : int
        Re-solves per rounding step with the gradient magnitudes taken from the last solve.
    magnitude_range : (2,) float
        The range (times the target) those magnitudes are clipped to.

    Returns
    -------
    SeamlessMap
    """
    wedge = _wedges(T, top, cuts.is_cut)
    nw = int(wedge.max()) + 1
    f1, f2 = field.frames(cuts.theta)
    E, x0, sing_w = _elimination(T, top, cuts, wedge, nw)
    Xw = np.zeros((nw, 3))
    Xw[wedge.ravel()] = X[T.ravel()]
    G, area, _ = triangle_gradients(Xw, wedge)
    t = len(T)
    rows = np.repeat(np.arange(t), 3)

    def along(d: NDArray) -> sp.csr_matrix:
        return (sp.csr_matrix((d.ravel(), (rows, np.arange(3 * t))), shape=(t, 3 * t)) @ G).tocsr()

    G1, G2 = along(f1), along(f2)
    sa = np.sqrt(area)
    dw, mw = sp.diags(sa), sp.diags(sa * np.sqrt(magnitude_weight))
    A = sp.vstack([sp.hstack([dw @ G2, -dw @ G2]), sp.hstack([dw @ G1, dw @ G1]),
                   sp.hstack([mw @ G1, -mw @ G1]), sp.hstack([mw @ G2, mw @ G2])]).tocsr()
    AE = (A @ E).tocsc()
    target = np.sqrt(2.0) / edge_length
    ma = mb = np.full(t, target)
    # the direction rows cannot all vanish around cones, and shrinking the map shrinks their
    # residual: the least squares alone made the chart 0.36-0.77 of area / L^2 cells (a Gaussian
    # bump, a sine bump, a loft), so every solve's magnitudes are scaled by ``gain``, re-fitted
    # after each solve to the chart area wanted (one cell per L^2 of surface)
    gain = 1.0
    fixed: dict[int, NDArray[np.float64]] = {}
    order = list(range(len(sing_w)))
    x = x0
    for step in range(len(order) + 1):
        for _ in range(max(int(rounds), 1) + (1 if step == 0 else 0)):
            b = np.concatenate([np.zeros(2 * t), gain * sa * np.sqrt(magnitude_weight) * ma,
                                gain * sa * np.sqrt(magnitude_weight) * mb])
            x = _solve_fixed(AE, E, x0, b, fixed, sing_w, nw)
            rho = _chart_scale(x, wedge, nw, area, edge_length)
            gain /= rho
            s, tt = x[:nw], x[nw:]
            lo, hi = magnitude_range[0] * target, magnitude_range[1] * target
            ma = np.clip((G1 @ s - G1 @ tt) / rho, lo, hi)
            mb = np.clip((G2 @ s + G2 @ tt) / rho, lo, hi)
        free = [k for k in order if k not in fixed]
        if not free:
            break
        s, tt = x[:nw], x[nw:]
        pts = np.stack([s[sing_w], tt[sing_w]], axis=1)
        if not fixed:  # the first one fixes the translation: put it on the lattice as it is
            fixed[free[0]] = np.rint(pts[free[0]])
            continue
        k = min(free, key=lambda q: float(np.abs(pts[q] - np.rint(pts[q])).max()))
        b = np.concatenate([np.zeros(2 * t), gain * sa * np.sqrt(magnitude_weight) * ma,
                            gain * sa * np.sqrt(magnitude_weight) * mb])
        best = None
        # the four lattice points around it, then (while every one folds the map) the twelve
        # around those: fewest folds, least energy. Measured on the loft through 3 splines at
        # edge 100: all four nearest fold 2 triangles at a cone (25 flipped quads)
        for ring in (1, 2):
            for cand in _candidates(pts[k], ring):
                xc = _solve_fixed(AE, E, x0, b, {**fixed, k: cand}, sing_w, nw)
                score = (_folds(xc, wedge, nw), float(np.sum((A @ xc - b) ** 2)))
                if best is None or score < best[0]:
                    best = (score, cand)
            if best[0][0] == 0:
                break
        fixed[k] = best[1]
    folds = _folds(x, wedge, nw)
    C = np.stack([x[:nw][wedge], x[nw:][wedge]], axis=2)
    match = np.zeros((t, 3), dtype=np.int64)
    ti, ki, tj, kj = (top.edges[:, c] for c in range(4))
    match[ti, ki] = cuts.matching
    match[tj, kj] = -cuts.matching
    sv = np.array([int(T.ravel()[np.flatnonzero(wedge.ravel() == w)[0]]) for w in sing_w.tolist()], dtype=np.int64)
    return SeamlessMap(C, wedge, sv, index[sv], match, folds)


def _chart_scale(x: NDArray[np.float64], wedge: NDArray[np.int64], nw: int, area: NDArray[np.float64],
                 edge_length: float) -> float:
    """``sqrt(chart area / wanted)``: the lattice's linear scale against one cell per
    ``edge_length ** 2`` of surface (``area (t,)`` the triangles' 3D areas); 1 when it is right."""
    C = np.stack([x[:nw][wedge], x[nw:][wedge]], axis=2)
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    a_st = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    want = float(np.sum(area)) / edge_length**2
    return float(np.sqrt(a_st / want)) if a_st > 0 and want > 0 else 1.0


def _candidates(p: NDArray[np.float64], ring: int = 1) -> list[NDArray[np.float64]]:
    """The integer points around ``p (2,)``, nearest first: ring 1 the four of its unit square,
    ring 2 the twelve around that square."""
    f = np.floor(p)
    c = [f + (i, j) for i in range(1 - ring, 1 + ring) for j in range(1 - ring, 1 + ring)
         if ring == 1 or not (0 <= i <= 1 and 0 <= j <= 1)]
    return sorted(c, key=lambda q: float(np.linalg.norm(q - p)))


def _folds(x: NDArray[np.float64], wedge: NDArray[np.int64], nw: int) -> int:
    """Triangles with non-positive chart area."""
    C = np.stack([x[:nw][wedge], x[nw:][wedge]], axis=2)
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    return int(np.count_nonzero(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] <= 0))


def _solve_fixed(AE: sp.csc_matrix, E: sp.csr_matrix, x0: NDArray, b: NDArray, fixed: dict[int, NDArray],
                 sing_w: NDArray[np.int64], nw: int) -> NDArray[np.float64]:
    """Least squares over the free reduced variables with the fixed singular wedges as constants."""
    m = E.shape[1]
    nf = m // 2
    col_of = _reduced_columns(E, sing_w, nw, nf)
    fix_cols, fix_vals = [], []
    for k, val in fixed.items():
        fix_cols += [col_of[k], col_of[k] + nf]
        fix_vals += [val[0], val[1]]
    fix_cols_a = np.array(fix_cols, dtype=np.int64)
    keep = np.setdiff1d(np.arange(m), fix_cols_a)
    y = np.zeros(m)
    y[fix_cols_a] = fix_vals
    rhs = b - AE @ y
    K = AE[:, keep]
    KtK = (K.T @ K).tocsc()
    # a whisper of regularisation; more while nothing is fixed (the translation is free then)
    reg = (1e-6 if not fixed else 1e-10) * float(KtK.diagonal().mean() or 1.0)
    y[keep] = spla.spsolve(KtK + reg * sp.eye(len(keep), format="csc"), K.T @ rhs)
    return E @ y + x0


def _reduced_columns(E: sp.csr_matrix, sing_w: NDArray[np.int64], nw: int, nf: int) -> list[int]:
    """Reduced (s) column of each singular wedge (its own free variable)."""
    Ec = E.tocsr()
    out = []
    for w in sing_w.tolist():
        row = Ec.getrow(w)
        out.append(int(row.indices[np.argmax(row.data)]))
    return out


def _elimination(T: NDArray[np.int64], top: Topology, cuts: Cuts, wedge: NDArray[np.int64], nw: int
                 ) -> tuple[sp.csr_matrix, NDArray[np.float64], NDArray[np.int64]]:
    """``x = E y + x0``: every right-hand wedge of a cut expressed by its left-hand twin and the
    path's singular wedge, ``x_R = M x_L + (I - M) x_p``.

    Returns
    -------
    E : (2 nw, 2 nf) sparse
    x0 : (2 nw,) float64
    sing_w : (k,) int64
        The singular wedge of each path.
    """
    he_tri = {}
    for t, tri in enumerate(T.tolist()):
        for k in range(3):
            he_tri[(tri[k], tri[(k + 1) % 3])] = (t, k)
    dependent: dict[int, tuple[int, int, NDArray]] = {}
    sing_w = []
    for path in cuts.paths:
        wp = None
        M = None
        for a, b in zip(path[:-1].tolist(), path[1:].tolist()):
            tl, kl = he_tri[(a, b)]
            tr, kr = he_tri[(b, a)]
            r = _edge_matching(top, cuts, tl, kl)
            Mr = transition_matrix(r)
            if M is None:
                M = Mr
                wp = int(wedge[tl, kl])
            elif not np.array_equal(M, Mr):
                raise ValueError("the matching changes along a cut")
            for v, cl, cr in ((a, kl, (kr + 1) % 3), (b, (kl + 1) % 3, kr)):
                wl, wr = int(wedge[tl, cl]), int(wedge[tr, cr])
                if wl != wr:
                    dependent[wr] = (wl, wp, M)
        sing_w.append(wp)
    free = np.array([w for w in range(nw) if w not in dependent], dtype=np.int64)
    nf = len(free)
    col = -np.ones(nw, dtype=np.int64)
    col[free] = np.arange(nf)
    rows, cols, vals = [], [], []
    for w in free.tolist():
        rows += [w, nw + w]
        cols += [col[w], nf + col[w]]
        vals += [1.0, 1.0]
    eye = np.eye(2)
    for wr, (wl, wp, M) in dependent.items():
        IM = eye - M
        for i in range(2):
            for j in range(2):
                for c, coef in ((col[wl], M[i, j]), (col[wp], IM[i, j])):
                    if coef != 0:
                        rows.append(i * nw + wr)
                        cols.append(j * nf + c)
                        vals.append(float(coef))
    E = sp.csr_matrix((vals, (rows, cols)), shape=(2 * nw, 2 * nf))
    E.sum_duplicates()
    return E, np.zeros(2 * nw), np.array(sing_w, dtype=np.int64)


def _edge_matching(top: Topology, cuts: Cuts, t: int, k: int) -> int:
    """Quarter turns from triangle ``t``'s combed frame to the one across half-edge ``(t, k)``."""
    ti, ki = top.edges[:, 0], top.edges[:, 1]
    hit = np.flatnonzero((ti == t) & (ki == k))
    if hit.size:
        return int(cuts.matching[hit[0]])
    tj, kj = top.edges[:, 2], top.edges[:, 3]
    hit = np.flatnonzero((tj == t) & (kj == k))
    return -int(cuts.matching[hit[0]])

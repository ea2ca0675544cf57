"""Problem set-up and result assembly of :func:`checker_cad.tiling.solve.tile`.

* :func:`_prepare`: the symmetry on the exact lattice, the quick rhombi-only refusals, the
  choice of the placement space (``"auto"``: P^2 unless a symmetry or the projected loops
  need 4D), the placements, the symmetry images and the local control as placement ids;
* :func:`_lift_p2`: the exact 4D lift of a P^2 solution;
* :func:`_result`: the :class:`~checker_cad.tiling.result.TilingResult` of a chosen set of
  placements, verified by the exact cover check.

Every name here is re-exported by :mod:`checker_cad.tiling.solve`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import TilingError, TilingInfeasibleError
from checker_cad.tiling.constraints import (
    Constraint,
    ConstraintInput,
    LnsFixings,
    TilingSpec,
    constraints_for,
)
from checker_cad.tiling.lattice import DIRECTIONS_4D
from checker_cad.tiling.placements import (
    KIND_NAMES,
    SHAPE_DIRS,
    SHAPE_KIND,
    Placements,
    embed,
    enumerate_placements,
    find_placements,
)
from checker_cad.tiling.result import TilingResult, TilingStats
from checker_cad.tiling.style import parse_style, smooth_pairs
from checker_cad.tiling.symmetry import group_closure, placement_images, resolve_symmetry


def _p2_ok(boundary: Any) -> bool:
    """The projected loops are simple and disjoint (else P^2 cannot host the model)."""
    from checker_cad.tiling.geometry2d import loop_self_intersections, loops_intersections
    from checker_cad.tiling.lattice import loop_vertices

    loops = [loop_vertices(boundary.dirs)[:-1]] + [
        loop_vertices(h.dirs, h.start)[:-1] for h in boundary.holes
    ]
    E = [embed(V, "p2") for V in loops]
    for i, V in enumerate(E):
        if len(loop_self_intersections(V)):
            return False
        for W in E[i + 1 :]:
            if len(loops_intersections(V, W)):
                return False
    return True


@dataclass
class _Problem:
    """A prepared tiling problem: the placements, and the request as placement ids."""

    boundary: Any
    isos: tuple
    pl: Placements
    sym_pairs: tuple | None
    style: str | None
    style_weight: int
    enforce: NDArray[np.int64]
    forbid: NDArray[np.int64]
    weights: tuple | None
    pairs: tuple | None
    triangles: bool

    @property
    def sym_images(self) -> tuple[NDArray[np.int64], ...]:
        """The placement images under each symmetry generator (``-1``: none)."""
        if self.sym_pairs is None:
            return ()
        n = self.pl.n_placements
        return tuple(self.sym_pairs[1][k * n:(k + 1) * n] for k in range(len(self.isos)))

    def constraints(self, bans: Sequence[NDArray[np.int64]] = (),
                    twice_area: tuple[int, int] | None = None) -> list[Constraint]:
        """The registered constraints of this problem (and of the bans and area rows)."""
        return constraints_for(ConstraintInput(
            self.pl, sym_images=self.sym_images, enforce=self.enforce, forbid=self.forbid,
            bans=tuple(np.asarray(S, dtype=np.int64) for S in bans), twice_area=twice_area))

    def lns_fixings(self) -> LnsFixings:
        """What every LNS step keeps: the merged fixings of the constraints."""
        return LnsFixings.merge([c.lns_fixings() for c in self.constraints()])


def _tile_ids(pl: Placements, tiles4d: Sequence[Any], what: str) -> NDArray[np.int64]:
    if not tiles4d:
        return np.zeros(0, dtype=np.int64)
    out = []
    for t in tiles4d:
        C = np.asarray(t, dtype=np.int64).reshape(1, -1, 4)
        i = find_placements(pl, embed(C, pl.space))[0]
        if i < 0:
            raise TilingError(
                f"{what} tile {C[0].tolist()} is not a placement inside the domain: give its "
                "3 or 4 corners as 4D points (A,B,C,D), counter-clockwise"
            )
        out.append(int(i))
    return np.array(out, dtype=np.int64)


def _necessary_conditions(boundary: Any, isos: tuple) -> None:
    """Exact quick refusals of rhombi-only tilings (zone / de Bruijn ribbon arguments).

    * Every zone of edge line ``l`` joins a boundary edge of direction ``l`` to one of
      ``l + 6`` (or closes around a hole), so over all loops each direction must occur as
      often as its opposite.
    * In a zonogon every two zones of different lines cross exactly once. Under a 180 degree
      rotation a line with an odd edge count has a self-symmetric zone; two self-symmetric
      zones can only cross at the centre, and only one tile contains the centre, so at most
      two lines may have odd counts.
    """
    from checker_cad.tiling.warmstart import zonogon_runs

    d = np.concatenate([np.asarray(boundary.dirs)] + [np.asarray(h.dirs) for h in boundary.holes]) % 12
    cnt = np.bincount(d, minlength=12)
    bad = np.flatnonzero(cnt[:6] != cnt[6:])
    if len(bad):
        k = int(bad[0])
        raise TilingInfeasibleError(
            f"the domain cannot be tiled with the three rhombi: direction {k} occurs {cnt[k]} times "
            f"but its opposite {k + 6} occurs {cnt[k + 6]} times (each rhombus zone joins opposite "
            "edges); try --triangles (triangles=True), or balance the boundary"
        )
    group = group_closure(isos) if isos else []
    info = zonogon_runs(boundary.dirs) if not boundary.holes else None
    if info is not None and (6, False) in group:
        odd = int((info[2] % 2 == 1).sum())
        if odd >= 3:
            raise TilingInfeasibleError(
                f"the domain cannot be tiled with the three rhombi under a 180 degree rotation: "
                f"{odd} edge directions have odd counts, so {odd} self-symmetric zones would all "
                "have to cross at the centre; try --triangles (triangles=True), or drop the symmetry"
            )


def _prepare(boundary: Any, spec: TilingSpec) -> _Problem:
    """The placements and the request of ``spec`` as placement ids (see the module
    docstring)."""
    triangles, style, weights, space = spec.triangles, spec.style, spec.weights, spec.space
    isos = resolve_symmetry(boundary, spec.symmetry)
    if not triangles:
        _necessary_conditions(boundary, isos)
    from checker_cad.tiling.bounds import area_obstruction

    why = area_obstruction(boundary)
    if why is not None:
        raise TilingInfeasibleError(f"the domain cannot be tiled at all: {why}; change the boundary "
                                    "(for an outline, another --outline-size)")
    if space == "auto":
        space = "p2" if all(i.acts_on_p2 for i in isos) and _p2_ok(boundary) else "4d"
    check_size(boundary, triangles=triangles, space=space)
    pl = enumerate_placements(boundary, space=space, triangles=triangles)
    if pl.n_placements == 0:
        raise TilingInfeasibleError(
            "no tile fits inside the boundary" + ("" if triangles else "; try --triangles")
        )
    sym_pairs = None
    if isos:
        a = [np.arange(pl.n_placements)]
        b = []
        for iso in isos:
            b.append(placement_images(pl, iso))
        sym_pairs = (np.concatenate(a * len(isos)), np.concatenate(b))
    st = parse_style(style)
    w = None
    if weights:
        tiles = [t for t, _ in weights]
        vals = np.array([int(round(float(v))) for _, v in weights], dtype=np.int64)
        w = (_tile_ids(pl, tiles, "weighted"), vals)
    pairs = smooth_pairs(pl.shape.astype(np.int64), pl.corners) if st else None
    return _Problem(
        boundary, isos, pl, sym_pairs, st, int(spec.style_weight),
        _tile_ids(pl, list(spec.enforce), "enforced"), _tile_ids(pl, list(spec.forbid), "forbidden"),
        w, pairs, bool(triangles),
    )


def check_size(boundary: Any, *, triangles: bool, space: str = "p2",
               memory: int | None = None, estimate: Any = None) -> None:
    """Refuse a domain whose model would not fit in memory, before enumerating anything
    (``estimate``: a :class:`~checker_cad.tiling.bounds.SizeEstimate` to judge instead of
    ``boundary``'s, e.g. an outline's before it is fitted).

    Raises
    ------
    TilingSizeError
        With the estimate (points, placements, tiles, memory), the memory available and the
        largest linear scale of the domain that fits.
    """
    from checker_cad.errors import TilingSizeError
    from checker_cad.tiling.bounds import estimate_size, memory_budget

    est = estimate if estimate is not None else estimate_size(boundary, triangles=triangles)
    factor = 3 if space == "4d" else 1  # 4D models carry more points and rows
    need = est.bytes * factor
    avail = int(memory if memory is not None else memory_budget())
    if need <= avail:
        return
    from checker_cad.tiling.bounds import BASE_BYTES

    scale = float(np.sqrt(max(avail - BASE_BYTES, 0) / max(need - BASE_BYTES, 1)))
    fits = " (scale the domain, e.g. --outline-size, by that factor)"
    raise TilingSizeError(
        f"the domain is too big for this machine: about {est.tiles:,} tiles, {est.points:,} "
        f"candidate points and {est.placements:,} placements, an estimated {need / 2**30:.1f} GiB "
        f"of memory against {avail / 2**30:.1f} GiB available to the tiler (the smaller of the free memory and CHECKER_CAD_TILING_MEMORY_GB, default 4); the largest domain that fits is "
        f"about {scale:.3g} times this one in each direction{fits}",
        estimate=est, available=avail, scale=scale)


_SD = np.array([list(s) + [0] * (4 - len(s)) for s in SHAPE_DIRS], dtype=np.int64)


def _lift_p2(pl: Placements, chosen: NDArray[np.int64], boundary: Any) -> NDArray[np.int64] | None:
    """4D coordinates of the points used by a P^2 solution (``None``: inconsistent lift).

    The 4D position of a point is the sum of the 4D half-edges along a spanning tree of the
    chosen tiles' edges from the origin (pointer jumping, vectorised); the lift is accepted
    when every tile edge and every loop vertex (outer and holes) agrees exactly.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    from checker_cad.tiling.lattice import loop_vertices

    shp = pl.shape[chosen].astype(np.int64)
    C = pl.corners[chosen]
    nc = np.where(C[:, 3] >= 0, 4, 3)
    us, vs, ds = [], [], []
    for c in range(4):
        sel = np.flatnonzero(nc > c)
        nxt = np.where(c + 1 < nc[sel], c + 1, 0)
        us.append(C[sel, c])
        vs.append(C[sel, nxt])
        ds.append(_SD[shp[sel], c])
    u, v, d = np.concatenate(us), np.concatenate(vs), np.concatenate(ds)
    N = pl.n_points
    src = np.concatenate([u, v])
    dst = np.concatenate([v, u])
    dd = np.concatenate([d, (d + 6) % 12])
    _, first = np.unique(src * N + dst, return_index=True)
    src, dst, dd = src[first], dst[first], dd[first]
    G = coo_matrix((np.arange(1, len(src) + 1), (src, dst)), shape=(N, N)).tocsr()
    order, pred = breadth_first_order(G, 0, directed=True, return_predecessors=True)
    reached = np.zeros(N, bool)
    reached[order] = True
    if not reached[u].all():
        return None
    node = order[1:]
    par = pred[node]
    e = np.asarray(G[par, node]).ravel().astype(np.int64) - 1
    acc = np.zeros((N, 4), dtype=np.int64)
    up = np.zeros(N, dtype=np.int64)
    acc[node] = DIRECTIONS_4D[dd[e]]
    up[node] = par
    for _ in range(int(np.ceil(np.log2(max(N, 2)))) + 2):
        acc = acc + acc[up]
        up = up[up]
    pos = acc
    if not (pos[v] - pos[u] == DIRECTIONS_4D[d]).all():
        return None
    L = np.vstack([loop_vertices(boundary.dirs)[:-1]] + [loop_vertices(h.dirs, h.start)[:-1] for h in boundary.holes])
    if not (pos[: len(L)] == L).all():
        return None
    return pos


def _result(prob: _Problem, chosen, pos4d, *, status, t0, proven, method, objective, message,
            lower_bound: int | None = None, interrupted: bool = False) -> TilingResult:
    pl = prob.pl
    C = pl.corners[chosen]
    shp = pl.shape[chosen].astype(np.int64)
    P4 = pl.points4d if pl.points4d is not None else pos4d
    used = np.unique(C[C >= 0])
    remap = np.full(pl.n_points, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    V = P4[used]
    tiles = tuple(remap[c[c >= 0]] for c in C)
    kinds = tuple(KIND_NAMES[int(SHAPE_KIND[s])] for s in shp)
    sL, sR = smooth_pairs(shp, C)
    ntri = int((SHAPE_KIND[shp] == 3).sum())
    stats = TilingStats(
        placements=pl.n_placements, tiles=len(chosen), triangles=ntri, status=status,
        solve_s=time.perf_counter() - t0, proven=proven, method=method, objective=objective,
        smooth_pairs=int(len(sL)), space=pl.space, message=message,
        lower_bound=(ntri if proven and prob.style is None and prob.weights is None else
                     lower_bound) if prob.triangles else 0,
        interrupted=interrupted,
    )
    res = TilingResult(prob.boundary, V, tiles, kinds, stats, tuple(i.name for i in prob.isos))
    chk = res.check()
    if not chk.ok:
        raise TilingError(f"internal error: the tiling failed the exact cover check ({chk.message})")
    return res

"""The public rhombic tiler: :func:`tile` and :func:`tile_solutions`.

Pipeline (paper Section 5, Fig. 11): resolve the symmetry on the exact lattice, enumerate
placements (P^2, or 4D when a 60/120/30 degree symmetry needs it), build the CP-SAT model
of Eq. 11, solve, lift a P^2 solution to 4D and verify it exactly (:func:`check_cover`).

Search strategy
---------------
1. *Warm start*: when the boundary is a zonogon (12-gons, hexagons, circles, ellipses...)
   a de Bruijn tiling (symmetric if asked) is built in closed form. With the triangle
   objective only it is returned at once: 0 triangles is the lower bound, so it is proven
   optimal (``stats.method == "constructive"``).
2. *Triangles without a warm start*: the rhombi-only model first (a solution is optimal;
   INFEASIBLE proves triangles are needed), then a first tiling with triangles as warm start.
3. *Global CP-SAT* with the full objective and the complete hint (fixed bottom-up or
   outside-in search without a hint), for the whole time limit when no warm start exists,
   else for part of it.
4. *LNS* (:mod:`~checker_cad.tiling.model_lns`) on the rest of the time when an objective
   (style, weights, triangles) is left unproven, and directly for models above
   ``TilingParams.lns_threshold`` placements.

The returned tiling is always complete and exactly verified; ``stats.proven`` tells whether
its objective is proven optimal.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ProjectionError, TilingError, TilingInfeasibleError, TilingTimeoutError
from checker_cad.tiling.lattice import DIRECTIONS_4D
from checker_cad.tiling.model import TilingParams, build_model, solve_model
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

__all__ = ["tile", "tile_solutions", "as_boundary", "TilingParams"]

log = logging.getLogger("checker_cad.tiling.solve")


def as_boundary(boundary: Any) -> Any:
    """A :class:`~checker_cad.tiling.boundary.Boundary` from a Boundary, DIRS text or list."""
    from checker_cad.tiling.boundary import Boundary

    if isinstance(boundary, Boundary):
        return boundary
    if hasattr(boundary, "dirs") and hasattr(boundary, "holes"):
        return boundary
    return Boundary(boundary)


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


def _prepare(
    boundary, *, triangles, symmetry, style, style_weight, enforce, forbid, weights, space
) -> _Problem:
    isos = resolve_symmetry(boundary, symmetry)
    if not triangles:
        _necessary_conditions(boundary, isos)
    if space == "auto":
        space = "p2" if all(i.acts_on_p2 for i in isos) and _p2_ok(boundary) else "4d"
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
        boundary, isos, pl, sym_pairs, st, int(style_weight),
        _tile_ids(pl, list(enforce), "enforced"), _tile_ids(pl, list(forbid), "forbidden"),
        w, pairs, bool(triangles),
    )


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


def _result(prob: _Problem, chosen, pos4d, *, status, t0, proven, method, objective, message) -> TilingResult:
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
    )
    res = TilingResult(prob.boundary, V, tiles, kinds, stats, tuple(i.name for i in prob.isos))
    chk = res.check()
    if not chk.ok:
        raise TilingError(f"internal error: the tiling failed the exact cover check ({chk.message})")
    return res


def _hint_ids(prob: _Problem, seed: int) -> NDArray[np.int64] | None:
    from checker_cad.tiling.warmstart import zonogon_tiling

    group = group_closure(prob.isos) if prob.isos else None
    z = zonogon_tiling(prob.boundary, group=group, seed=seed)
    if z is None:
        return None
    ids = find_placements(prob.pl, embed(z[0], prob.pl.space))
    if (ids < 0).any():
        log.warning("warm start: %d constructive tiles are not placements", int((ids < 0).sum()))
        return None
    return ids


def _satisfies(ids, prob: _Problem, bans) -> bool:
    s = set(ids.tolist())
    if any(int(i) not in s for i in prob.enforce) or any(int(i) in s for i in prob.forbid):
        return False
    if prob.sym_pairs is not None:
        a, b = prob.sym_pairs
        x = np.zeros(prob.pl.n_placements, bool)
        x[ids] = True
        if ((b < 0) & x[a]).any() or (x[a[b >= 0]] != x[b[b >= 0]]).any():
            return False
    return all(not set(np.asarray(B).tolist()) <= s for B in bans)


def _lns_objective(prob: _Problem):
    from checker_cad.tiling.model_lns import LnsObjective

    pl = prob.pl
    n_pairs = len(prob.pairs[0]) if prob.pairs is not None else 0
    wsum = int(np.abs(prob.weights[1]).sum()) if prob.weights is not None else 0
    W_t = 1 + n_pairs * abs(prob.style_weight) + wsum
    unary = np.where(pl.is_triangle, W_t, 0).astype(np.int64)
    if prob.weights is not None:
        np.add.at(unary, prob.weights[0], -prob.weights[1])
    if prob.style is not None and prob.pairs is not None:
        cost = -prob.style_weight if prob.style == "smooth" else prob.style_weight
        return LnsObjective(unary, prob.pairs[0], prob.pairs[1], int(cost))
    z = np.zeros(0, np.int64)
    return LnsObjective(unary, z, z, 0)


def _global_solve(prob, params, bans, seed, t0, hint, fixed, on_solution, *, first_only, with_style):
    """Global CP-SAT solve; returns (ModelSolution, lifted positions)."""
    extra_bans = list(bans)
    for attempt in range(6):
        tm = build_model(
            prob.pl, sym_pairs=prob.sym_pairs, style=prob.style if with_style else None,
            style_weight=prob.style_weight, enforce=prob.enforce, forbid=prob.forbid,
            weights=prob.weights, bans=extra_bans, hint=hint, fixed_search=fixed,
            style_pairs=prob.pairs if with_style else None,
            twice_area=prob.boundary.twice_area() if params.area_rows and prob.triangles else None,
        )
        left = max(1.0, params.time_limit - (time.perf_counter() - t0))
        sol = solve_model(tm, time_limit=left, seed=seed, workers=params.workers,
                          fixed_search=fixed, log_search=params.log_search,
                          on_solution=on_solution, first_only=first_only)
        if sol.status == "INFEASIBLE":
            raise TilingInfeasibleError(
                f"the domain ({len(prob.boundary.dirs)} boundary edges, {len(prob.boundary.holes)} holes) "
                f"cannot be tiled with {'rhombi and triangles' if prob.triangles else 'the three rhombi'}"
                f"{' under ' + ', '.join(i.name for i in prob.isos) if prob.isos else ''}"
                f"{'' if prob.triangles else '; try --triangles (triangles=True)'}"
                f"{'; or drop the symmetry' if prob.isos else ''}"
            )
        if sol.status == "MODEL_INVALID":
            raise TilingError("CP-SAT rejected the model as invalid (internal error)")
        if sol.chosen is None or prob.pl.space == "4d":
            return sol, None
        pos = _lift_p2(prob.pl, sol.chosen, prob.boundary)
        if pos is not None:
            return sol, pos
        log.info("P^2 solution does not lift to the domain (holes): banning it")
        extra_bans.append(sol.chosen)
    raise ProjectionError(
        "the P^2 solutions keep lifting with a hole misplaced; use the 4D space "
        "(space='4d', --space 4d)"
    )


def _solve_once(prob: _Problem, params: TilingParams, bans, seed: int, t0: float,
                on_solution=None) -> tuple[TilingResult, NDArray[np.int64]]:
    pl = prob.pl
    hint = _hint_ids(prob, seed) if params.warm_start else None
    only_tri = prob.style is None and prob.weights is None
    hint_ok = hint is not None and _satisfies(hint, prob, bans)
    src = "constructive"
    if hint_ok and only_tri:
        return _result(prob, hint, None if pl.space == "4d" else _lift_p2(pl, hint, prob.boundary),
                       status="OPTIMAL", t0=t0, proven=True, method="constructive",
                       objective=0.0, message="constructive zonogon tiling: 0 triangles is optimal"), hint
    fixed = params.search == "fixed" or (params.search == "auto" and not hint_ok)
    has_terms = prob.style is not None or prob.weights is not None or prob.triangles
    big = pl.n_placements > params.lns_threshold
    if prob.triangles and not hint_ok and pl.is_triangle.any():
        # phase 1: the rhombi-only model (triangles fixed to 0) is much easier; a solution has
        # the objective's lower bound 0 triangles, INFEASIBLE proves that triangles are needed
        rh = replace(prob, forbid=np.concatenate([prob.forbid, np.flatnonzero(pl.is_triangle)]),
                     style=None, pairs=None, weights=None, triangles=False)
        phase = replace(params, time_limit=params.time_limit / 3)
        try:
            sol, pos = _global_solve(rh, phase, bans, seed, t0, None, True, on_solution,
                                     first_only=True, with_style=False)
        except TilingInfeasibleError:
            sol = None
            log.info("rhombi only: infeasible, triangles are needed")
        if sol is None or sol.chosen is None:
            # phase 1b: a first tiling with triangles (no area rows: they slow the first
            # solution down), used as the warm start of the optimisation below
            tri_first = replace(params, time_limit=params.time_limit / 2, area_rows=False)
            sol1, _ = _global_solve(prob, tri_first, bans, seed, t0, None, True, on_solution,
                                    first_only=True, with_style=False)
            if sol1.chosen is not None:
                hint, hint_ok, src = sol1.chosen, True, "cp-sat"
                fixed = params.search == "fixed"
            sol = None
        if sol is not None and sol.chosen is not None:
            if only_tri:
                return _result(prob, sol.chosen, pos, status="OPTIMAL", t0=t0, proven=True,
                               method="cp-sat", objective=0.0,
                               message="rhombi-only solution: 0 triangles is optimal"), sol.chosen
            hint, hint_ok, src = sol.chosen, True, "cp-sat"
            fixed = params.search == "fixed"
    if not big:
        # with a warm start, part of the time goes to LNS afterwards; without one the global
        # search keeps all of it (restarting CP-SAT would lose its progress)
        frac = 1.0 if not has_terms or not hint_ok else (
            (0.75 if src == "cp-sat" else 0.5) if only_tri else 0.4)
        sol, pos = _global_solve(prob, replace(params, time_limit=params.time_limit * frac), bans, seed,
                                 t0, hint if hint_ok else None, fixed, on_solution,
                                 first_only=False, with_style=True)
        if sol.chosen is not None and (sol.status == "OPTIMAL" or not has_terms):
            proven = sol.status == "OPTIMAL"
            msg = "proven optimal" if proven else "time limit reached: best solution found, not proven optimal"
            return _result(prob, sol.chosen, pos, status=sol.status, t0=t0, proven=proven,
                           method=("cp-sat+hint" if src == "constructive" else "cp-sat") if hint_ok else "cp-sat",
                           objective=sol.objective, message=msg), sol.chosen
        if sol.chosen is not None:
            start = sol.chosen
            method = (("cp-sat+hint" if src == "constructive" else "cp-sat") if hint_ok else "cp-sat") + "+lns"
        elif hint_ok:
            start, method = hint, src + "+lns"
        else:
            # nothing yet: keep searching (objective kept) for the rest of the time, then LNS
            sol, pos = _global_solve(prob, params, bans, seed, t0, None, fixed, on_solution,
                                     first_only=False, with_style=True)
            if sol.chosen is None:
                raise TilingTimeoutError(
                    f"no complete tiling found within {params.time_limit:g} s ({sol.status}); raise "
                    "--time-limit, add --triangles, or try another --seed"
                )
            if sol.status == "OPTIMAL":
                return _result(prob, sol.chosen, pos, status="OPTIMAL", t0=t0, proven=True,
                               method="cp-sat", objective=sol.objective, message="proven optimal"), sol.chosen
            start, method = sol.chosen, "cp-sat+lns"
    # big model: first solution, then LNS on the objective
    elif hint_ok:
        start, method = hint, src + "+lns"
    else:
        sol, _ = _global_solve(prob, params, bans, seed, t0, None, fixed, on_solution,
                               first_only=True, with_style=False)
        if sol.chosen is None:
            raise TilingTimeoutError(
                f"no complete tiling found within {params.time_limit:g} s ({sol.status}); raise "
                "--time-limit, add --triangles, or try another --seed"
            )
        start, method = sol.chosen, "cp-sat+lns"
    from checker_cad.tiling.model_lns import lns_improve, objective_value

    obj = _lns_objective(prob)
    x = np.zeros(pl.n_placements, bool)
    x[start] = True
    first_val = objective_value(obj, x)
    chosen, val = start, first_val
    if has_terms:
        images = None
        if prob.sym_pairs is not None:
            n = pl.n_placements
            images = [prob.sym_pairs[1][k * n:(k + 1) * n] for k in range(len(prob.isos))]
        chosen, val, acc = lns_improve(
            pl, start, obj, deadline=t0 + params.time_limit, seed=seed, window_tiles=params.lns_window,
            step_time=params.lns_step, sym_images=images, fixed_on=prob.enforce, fixed_off=prob.forbid,
            workers=1, on_solution=on_solution, t0=t0,
        )
        if any(set(np.asarray(B).tolist()) <= set(chosen.tolist()) for B in bans):
            chosen, val = start, first_val  # LNS walked onto a banned tiling: keep the start
    if not has_terms:
        method = method.replace("+lns", "")
    pos = None
    if pl.space == "p2":
        pos = _lift_p2(pl, chosen, prob.boundary)
        if pos is None:
            chosen, val = start, first_val
            pos = _lift_p2(pl, chosen, prob.boundary)
    ntri = int(pl.is_triangle[chosen].sum())
    proven = only_tri and ntri == 0
    return _result(prob, chosen, pos, status="OPTIMAL" if proven else "FEASIBLE", t0=t0, proven=proven,
                   method=method, objective=float(val),
                   message=f"first solution objective {first_val}, after LNS {val}"), chosen


def tile_solutions(
    boundary: Any,
    k: int = 1,
    *,
    triangles: bool = False,
    symmetry: "str | Sequence[str] | None" = None,
    style: str | None = None,
    style_weight: int = 1,
    enforce: Sequence[Any] = (),
    forbid: Sequence[Any] = (),
    weights: Sequence[tuple[Any, float]] | None = None,
    params: TilingParams | None = None,
    space: str = "auto",
    on_solution: Callable[[float, float], None] | None = None,
) -> list[TilingResult]:
    """Up to ``k`` distinct tilings, each solve banning all previous solutions.

    Parameters are those of :func:`tile`. Fewer than ``k`` results are returned when the
    domain has fewer tilings (the next solve is INFEASIBLE).
    """
    params = params or TilingParams()
    b = as_boundary(boundary)
    kw = dict(triangles=triangles, symmetry=symmetry, style=style, style_weight=style_weight,
              enforce=enforce, forbid=forbid, weights=weights, params=params,
              on_solution=on_solution)
    try:
        return _tile_solutions(b, k, space=space, **kw)
    except ProjectionError as err:
        if space != "auto":
            raise
        # P^2 cannot represent this domain (e.g. a hole lifts to the wrong place): 4D can
        log.warning("%s; switching to the 4D placement space", err)
        return _tile_solutions(b, k, space="4d", **kw)


def _tile_solutions(b, k, *, triangles, symmetry, style, style_weight, enforce, forbid, weights,
                    params, space, on_solution) -> list[TilingResult]:
    t0 = time.perf_counter()
    prob = _prepare(b, triangles=triangles, symmetry=symmetry, style=style, style_weight=style_weight,
                    enforce=enforce, forbid=forbid, weights=weights, space=space)
    out: list[TilingResult] = []
    bans: list[NDArray[np.int64]] = []
    for i in range(int(k)):
        ti = time.perf_counter() if i else t0
        try:
            res, ids = _solve_once(prob, params, bans, params.seed + i, ti, on_solution)
        except TilingInfeasibleError:
            if i == 0:
                raise
            break
        out.append(res)
        bans.append(ids)
    return out


def tile(
    boundary: Any,
    *,
    triangles: bool = False,
    symmetry: "str | Sequence[str] | None" = None,
    style: str | None = None,
    style_weight: int = 1,
    enforce: Sequence[Any] = (),
    forbid: Sequence[Any] = (),
    weights: Sequence[tuple[Any, float]] | None = None,
    params: TilingParams | None = None,
    space: str = "auto",
    on_solution: Callable[[float, float], None] | None = None,
) -> TilingResult:
    """Tile a boundary with the three rhombi (and optionally triangles), paper Eq. 11.

    Parameters
    ----------
    boundary : Boundary or str or sequence of int
        The domain (a :class:`~checker_cad.tiling.boundary.Boundary` with holes, or its
        DIRS text such as ``"0x4,1x4,..."``).
    triangles : bool
        Allow equilateral triangles; their number is minimised first (Eq. 8).
    symmetry : str or sequence of str
        ``rot2|rot3|rot4|rot6|rot12|mirror-x|mirror-y|mirror-d|mirror-a|mirror@DEG``,
        comma-separated to combine (see :mod:`~checker_cad.tiling.symmetry`).
    style : {"smooth", "fractured"} or None
        Global style term (Eq. 10), weighted by ``style_weight``.
    enforce, forbid : sequence of (c, 4) int
        Tiles (their 3 or 4 corners as 4D points, CCW) that must / must not appear.
    weights : sequence of (tile, weight)
        Soft local control: positive integer weights reward a tile, negative ones penalise it.
    params : TilingParams
        Time limit, seed, workers, search strategy, warm start.
    space : {"auto", "p2", "4d"}
        Placement space (auto: P^2 unless the symmetry needs 4D).
    on_solution : callable(objective, seconds), optional
        Called on every improving CP-SAT solution.

    Returns
    -------
    TilingResult
        ``stats.status`` is ``OPTIMAL`` or ``FEASIBLE`` (time limit hit: best solution,
        ``stats.proven`` False). The tiling always passes the exact cover check.

    Raises
    ------
    TilingInfeasibleError
        No tiling exists (the message suggests ``--triangles``).
    TilingTimeoutError
        The time limit ran out before any complete tiling was found.
    SymmetryError, BoundaryError
        Unknown symmetry, or a boundary without it; inadmissible boundary.

    Examples
    --------
    >>> from checker_cad.tiling.shapes import shape_boundary
    >>> r = tile(shape_boundary("12gon:2"))              # doctest: +SKIP
    >>> r.stats.tiles, r.stats.triangles
    (60, 0)
    """
    return tile_solutions(
        boundary, 1, triangles=triangles, symmetry=symmetry, style=style, style_weight=style_weight,
        enforce=enforce, forbid=forbid, weights=weights, params=params, space=space,
        on_solution=on_solution,
    )[0]

"""The CP-SAT model of the rhombic tiling (paper Eq. 7-11).

:func:`build_model` turns :class:`~checker_cad.tiling.placements.Placements` into a
``CpModel`` with one Boolean ``T_i`` per placement (proto indices ``0 .. T-1``) and

* the slice exact cover (Eq. 7): for every point and every slice inside the domain,
  exactly one placement covers it. In P^2 (``coverage="full"``) tiles cover the slices of
  the lattice points on their edges (6 slices) and inside them (12); in 4D
  (``coverage="corner"``) every non-loop point ``p`` has a corner indicator ``X_p`` and the
  row reads ``exactly_one(tiles at p covering the slice, not X_p)``;
* triangle minimisation (Eq. 8) with a weight that dominates every other term;
* symmetry as equalities ``T_x = T_R(x)`` (placements without an image are fixed to 0);
* the smooth / fractured style pairs (Eq. 10, one-sided as each direction needs);
* hard local control (enforced / forbidden placements) and soft weights;
* bans of earlier solutions (``sum_{i in S} T_i <= |S| - 1``);
* an optional complete solution hint and a fixed bottom-to-top search strategy.

OR-Tools is imported inside the functions only. Constraints are appended to the model's
proto directly (vectorised index lists), which keeps models of 10^5 placements quick to build.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import TilingInfeasibleError
from checker_cad.tiling.placements import Placements

__all__ = ["TilingParams", "TilingModel", "ModelSolution", "build_model", "solve_model"]

log = logging.getLogger("checker_cad.tiling.model")


@dataclass(frozen=True)
class TilingParams:
    """Solver parameters (never hard-coded in the model).

    Attributes
    ----------
    time_limit : float
        Seconds for each CP-SAT solve.
    seed : int
        CP-SAT ``random_seed`` and the seed of the constructive warm start.
    workers : int
        CP-SAT ``num_workers``.
    search : {"auto", "fixed", "portfolio"}
        ``"fixed"``: bottom-to-top decision strategy (``FIXED_SEARCH``); ``"portfolio"``:
        CP-SAT's default; ``"auto"``: portfolio when a warm start hint exists, else fixed.
    warm_start : bool
        Use the constructive zonogon tiling (hint, and direct answer when it is optimal).
    log_search : bool
        Let CP-SAT log its search to stdout.
    area_rows : bool
        With triangles, add the exact area rows (see :func:`build_model` ``twice_area``);
        measured: the facade outline with 2 holes, 7 triangles proven optimal in 12 s instead
        of unproven after 30 s. (Rhombi-only feasibility is slower with them - 12-gon of side 3:
        2 s -> time-out - so they are not used there.)
    lns_threshold : int
        Models with more placements are solved by a first solution (warm start or CP-SAT
        stopped at its first solution) followed by large-neighbourhood search
        (:mod:`checker_cad.tiling.model_lns`) for the objective.
    lns_window : int
        Tiles freed per LNS step.
    lns_step : float
        Seconds per LNS sub-solve.
    """

    time_limit: float = 60.0
    seed: int = 0
    workers: int = 2
    search: str = "auto"
    warm_start: bool = True
    log_search: bool = False
    area_rows: bool = True
    lns_threshold: int = 20000
    lns_window: int = 25
    lns_step: float = 0.3


@dataclass
class TilingModel:
    """A built CP-SAT model and the meaning of its variables.

    Attributes
    ----------
    model : ortools CpModel
    placements : Placements
    n_t : int
        Placement variables are proto indices ``0 .. n_t - 1``.
    x_index : (N,) int64
        Proto index of the corner indicator of each point (``-1``: none / fixed).
    pair_left, pair_right : (k,) int64
        Style pairs; their variables are ``pair_start .. pair_start + k - 1``.
    pair_start : int
    objective_terms : dict
        Names of the objective's parts and their weights.
    """

    model: Any
    placements: Placements
    n_t: int
    x_index: NDArray[np.int64]
    pair_left: NDArray[np.int64]
    pair_right: NDArray[np.int64]
    pair_start: int
    has_objective: bool
    objective_terms: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class ModelSolution:
    """Raw outcome of :func:`solve_model`."""

    status: str
    chosen: NDArray[np.int64] | None
    objective: float | None
    bound: float | None
    wall_s: float
    first_solution_s: float | None


def _add_vars(proto: Any, n: int, lo: int = 0, hi: int = 1) -> None:
    for _ in range(n):
        proto.variables.add().domain.extend([lo, hi])


def build_model(
    pl: Placements,
    *,
    sym_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    style: str | None = None,
    style_weight: int = 1,
    enforce: Sequence[int] = (),
    forbid: Sequence[int] = (),
    weights: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    bans: Sequence[NDArray[np.int64]] = (),
    hint: NDArray[np.int64] | None = None,
    fixed_search: bool = False,
    style_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    edge_matching: bool = False,
    point_rows: bool = False,
    search_order: str = "auto",
    twice_area: "tuple[int, int] | None" = None,
) -> TilingModel:
    """Build the CP-SAT model of Eq. 11 (see the module docstring).

    Parameters
    ----------
    pl : Placements
    sym_pairs : ((s,) int64, (s,) int64) or None
        ``T_a = T_b``; ``b = -1`` fixes ``T_a = 0``.
    style : {"smooth", "fractured"} or None
    style_weight : int
        Weight ``W_s`` of the style sum.
    enforce, forbid : sequence of int
        Placement ids fixed to 1 / 0.
    weights : ((w,) int64 ids, (w,) int64 weights) or None
        Soft local control: a positive weight rewards the placement, a negative one
        penalises it (objective ``-sum w_i T_i``).
    bans : sequence of (s,) int64
        Placement sets of earlier solutions; each is forbidden as a whole.
    hint : (h,) int64 or None
        Placement ids of a complete tiling, given as a full CP-SAT hint.
    fixed_search : bool
        Add a fixed decision strategy: placements bottom-to-top (anchor y, then x), or
        outside-in (decreasing distance from the centre) for symmetric models.
    search_order : {"auto", "bottom", "radial"}
    twice_area : (int, int) or None
        Exact twice area ``p + q sqrt3`` of the domain: adds the area rows
        ``8 n_square + 4 n_30 = p`` and ``4 n_60 + 2 n_triangle = q`` (tile twice areas), which
        give CP-SAT e.g. the parity of the number of triangles.
    style_pairs : optional precomputed smooth pairs ``(left, right)``.
    edge_matching : bool
        Add the redundant edge-matching rows: for every potential interior edge, the tiles
        using it on its left and on its right are equally many (0 or 1).
    point_rows : bool
        4D (corner) model: add ``2 X_p + 2 sum(tiles containing p) + sum(tiles with p on an
        edge) = 2`` per candidate point (exact: a point of the domain is a vertex, inside one
        tile, or on the common edge of two).

    Raises
    ------
    TilingInfeasibleError
        A slice inside the domain has no placement at all (the message gives the point).
    """
    from ortools.sat.python import cp_model

    model = cp_model.CpModel()
    proto = model.proto
    nT = pl.n_placements
    _add_vars(proto, nT)
    N = pl.n_points
    rows, cols = pl.cover_rows, pl.cover_cols
    order = np.argsort(rows, kind="stable")
    rows, cols = rows[order], cols[order]
    counts = np.bincount(rows, minlength=12 * N)
    start = np.concatenate([[0], np.cumsum(counts)])
    pts = np.repeat(np.arange(N), 12)
    sl = np.tile(np.arange(12), N)
    need = ((pl.allowed[pts] >> sl) & 1).astype(bool)
    corner = pl.coverage == "corner"
    x_index = np.full(N, -1, dtype=np.int64)
    if corner:
        inner = np.flatnonzero(~pl.loop_vertex)
        x_index[inner] = nT + np.arange(len(inner))
        _add_vars(proto, len(inner))
    empty = need & (counts == 0)
    if corner:
        empty &= pl.loop_vertex[pts]
    if empty.any():
        r = int(np.flatnonzero(empty)[0])
        p = pl.points[r // 12]
        raise TilingInfeasibleError(
            f"slice {r % 12} at the {'loop vertex' if pl.loop_vertex[r // 12] else 'point'} "
            f"{p.tolist()} ({pl.space}) cannot be covered by any tile of the set: the domain "
            "cannot be tiled; try --triangles, or change the boundary"
        )
    for r in np.flatnonzero(need):
        c = proto.constraints.add()
        lits = cols[start[r] : start[r + 1]].tolist()
        if corner and x_index[r // 12] >= 0:
            lits.append(-int(x_index[r // 12]) - 1)
        c.exactly_one.literals.extend(lits)
    if corner and pl.inner_tile is not None and point_rows:
        # every candidate point is a vertex, inside one tile or on the edge of two
        it, ip, ie = pl.inner_tile, pl.inner_point, pl.inner_edge
        o = np.argsort(ip, kind="stable")
        it, ip, ie = it[o], ip[o], ie[o]
        cuts = np.searchsorted(ip, np.arange(N + 1))
        for p in np.flatnonzero(~pl.loop_vertex).tolist():
            a, b = int(cuts[p]), int(cuts[p + 1])
            c = proto.constraints.add()
            c.linear.vars.extend([int(x_index[p])] + it[a:b].tolist())
            c.linear.coeffs.extend([2] + np.where(ie[a:b], 1, 2).tolist())
            c.linear.domain.extend([2, 2])
    if edge_matching:
        _add_edge_matching(proto, pl)
    if twice_area is not None:
        kind = pl.kind
        for coef, target in (((8, 0, 4, 0), int(twice_area[0])), ((0, 4, 0, 2), int(twice_area[1]))):
            cf = np.asarray(coef, dtype=np.int64)[kind]
            nz = np.flatnonzero(cf)
            c = proto.constraints.add()
            c.linear.vars.extend(nz.tolist())
            c.linear.coeffs.extend(cf[nz].tolist())
            c.linear.domain.extend([target, target])
    # symmetry
    if sym_pairs is not None:
        a, b = sym_pairs
        for i in np.flatnonzero(b < 0):
            c = proto.constraints.add()
            c.bool_and.literals.append(-int(a[i]) - 1)
        for ai, bi in zip(a[b >= 0].tolist(), b[b >= 0].tolist()):
            if ai == bi:
                continue
            c = proto.constraints.add()
            c.linear.vars.extend([ai, bi])
            c.linear.coeffs.extend([1, -1])
            c.linear.domain.extend([0, 0])
    for i in enforce:
        proto.constraints.add().bool_and.literals.append(int(i))
    for i in forbid:
        proto.constraints.add().bool_and.literals.append(-int(i) - 1)
    for S in bans:
        proto.constraints.add().bool_or.literals.extend((-np.asarray(S, dtype=np.int64) - 1).tolist())
    # style pairs
    pair_start = len(proto.variables)
    pL = np.zeros(0, np.int64)
    pR = np.zeros(0, np.int64)
    if style is not None:
        if style_pairs is None:
            from checker_cad.tiling.style import smooth_pairs

            pL, pR = smooth_pairs(pl.shape.astype(np.int64), pl.corners)
        else:
            pL, pR = style_pairs
        _add_vars(proto, len(pL))
        for k, (p, q) in enumerate(zip(pL.tolist(), pR.tolist())):
            v = pair_start + k
            if style == "smooth":
                c = proto.constraints.add()
                c.enforcement_literal.append(v)
                c.bool_and.literals.extend([p, q])
            else:
                proto.constraints.add().bool_or.literals.extend([-p - 1, -q - 1, v])
    # objective
    obj_vars: list[int] = []
    obj_coef: list[int] = []
    terms: dict[str, int] = {}
    w_ids = np.zeros(0, np.int64)
    w_val = np.zeros(0, np.int64)
    if weights is not None:
        w_ids = np.asarray(weights[0], dtype=np.int64)
        w_val = np.asarray(weights[1], dtype=np.int64)
    tri = np.flatnonzero(pl.is_triangle)
    W_t = 1 + (len(pL) * abs(int(style_weight)) if style else 0) + int(np.abs(w_val).sum())
    if len(tri):
        obj_vars += tri.tolist()
        obj_coef += [W_t] * len(tri)
        terms["triangles"] = W_t
    if style is not None and len(pL):
        sgn = -1 if style == "smooth" else 1
        obj_vars += list(range(pair_start, pair_start + len(pL)))
        obj_coef += [sgn * int(style_weight)] * len(pL)
        terms[style] = sgn * int(style_weight)
    if len(w_ids):
        obj_vars += w_ids.tolist()
        obj_coef += (-w_val).tolist()
        terms["local"] = 1
    has_obj = bool(obj_vars)
    if has_obj:
        proto.objective.vars.extend(obj_vars)
        proto.objective.coeffs.extend(obj_coef)
    if hint is not None:
        _add_hint(proto, pl, np.asarray(hint, dtype=np.int64), x_index, pL, pR, pair_start, nT)
    if fixed_search:
        P = pl.points[pl.corners[:, 0]]
        y = P[:, 2] * 2.0 + P[:, 3] * 3.4641016151377544
        x = P[:, 0] * 1.0 + P[:, 1] * 1.7320508075688772
        if sym_pairs is not None and search_order != "bottom":
            # symmetric models: outside-in (boundary first, all symmetric copies together)
            cx, cy = x.mean(), y.mean()
            r = np.round(np.hypot(x - cx, y - cy), 6)
            ordr = np.lexsort((pl.shape, np.arctan2(y - cy, x - cx), -r))
        else:
            ordr = np.lexsort((pl.shape, x, y))
        ds = proto.search_strategy.add()
        ds.variables.extend(ordr.tolist())
        ds.variable_selection_strategy = cp_model.CHOOSE_FIRST
        ds.domain_reduction_strategy = cp_model.SELECT_MAX_VALUE
    log.info(
        "model: %d placements, %d constraints, %d style pairs, objective %s",
        nT, len(proto.constraints), len(pL), terms,
    )
    return TilingModel(model, pl, nT, x_index, pL, pR, pair_start, has_obj, terms)


def _add_edge_matching(proto: Any, pl: Placements) -> None:
    """Redundant rows sum(left tiles of e) == sum(right tiles of e) for interior edges e."""
    from checker_cad.tiling.style import _DIRS

    shape = pl.shape.astype(np.int64)
    C = pl.corners
    nc = np.where(C[:, 3] >= 0, 4, 3)
    tid, key, left = [], [], []
    for c in range(4):
        has = np.flatnonzero(nc > c)
        nxt = np.where(c + 1 < nc[has], c + 1, 0)
        d = _DIRS[shape[has], c]
        a, b = C[has, c], C[has, nxt]
        lf = d < 6
        tid.append(has)
        key.append(np.where(lf, a * 6 + d % 6, b * 6 + (d - 6) % 6))
        left.append(lf)
    tid, key, left = np.concatenate(tid), np.concatenate(key), np.concatenate(left)
    order = np.lexsort((tid, key))
    tid, key, left = tid[order], key[order], left[order]
    uk, start, cnt = np.unique(key, return_index=True, return_counts=True)
    nl = np.add.reduceat(left.astype(np.int64), start)
    nr = cnt - nl
    for i in np.flatnonzero((nl > 0) & (nr > 0)).tolist():
        s0, s1 = int(start[i]), int(start[i] + cnt[i])
        ids = tid[s0:s1].tolist()
        lf = left[s0:s1]
        c = proto.constraints.add()
        c.linear.vars.extend(ids)
        c.linear.coeffs.extend(np.where(lf, 1, -1).tolist())
        c.linear.domain.extend([0, 0])


def _add_hint(proto, pl, hint, x_index, pL, pR, pair_start, nT) -> None:
    val = np.zeros(len(proto.variables), dtype=np.int64)
    val[hint] = 1
    if (x_index >= 0).any():
        used = np.unique(pl.corners[hint][pl.corners[hint] >= 0])
        xi = x_index[used]
        val[xi[xi >= 0]] = 1
    if len(pL):
        val[pair_start : pair_start + len(pL)] = val[pL] & val[pR]
    proto.solution_hint.vars.extend(range(len(val)))
    proto.solution_hint.values.extend(val.tolist())


def solve_model(
    tm: TilingModel,
    *,
    time_limit: float,
    seed: int = 0,
    workers: int = 2,
    fixed_search: bool = False,
    log_search: bool = False,
    on_solution: Callable[[float, float], None] | None = None,
    first_only: bool = False,
) -> ModelSolution:
    """Solve a :class:`TilingModel` with CP-SAT; statuses are compared by name.

    Returns
    -------
    ModelSolution
        ``chosen`` holds the selected placement ids when a solution exists (never a partial
        cover: CP-SAT only reports complete assignments), else ``None``.
    """
    from ortools.sat.python import cp_model

    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.max_time_in_seconds = float(time_limit)
    prm.num_workers = int(workers)
    prm.random_seed = int(seed)
    prm.log_search_progress = bool(log_search)
    if fixed_search:
        prm.search_branching = cp_model.FIXED_SEARCH
    if first_only:
        prm.stop_after_first_solution = True

    t0 = time.perf_counter()
    first: list[float] = []

    class _Progress(cp_model.CpSolverSolutionCallback):
        def on_solution_callback(self) -> None:
            now = time.perf_counter() - t0
            if not first:
                first.append(now)
            if on_solution is not None:
                on_solution(self.objective_value if tm.has_objective else 0.0, now)

    status = solver.solve(tm.model, _Progress())
    wall = time.perf_counter() - t0
    name = solver.status_name(status)
    chosen = None
    obj = bound = None
    if name in ("OPTIMAL", "FEASIBLE"):
        sol = np.asarray(solver.response_proto.solution, dtype=np.int64)
        chosen = np.flatnonzero(sol[: tm.n_t])
        if tm.has_objective:
            obj = float(solver.objective_value)
            bound = float(solver.best_objective_bound)
    log.info("CP-SAT %s in %.2fs (objective %s, bound %s)", name, wall, obj, bound)
    return ModelSolution(name, chosen, obj, bound, wall, first[0] if first else None)

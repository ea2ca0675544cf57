"""Search strategy of :func:`checker_cad.tiling.solve.tile`: warm start, CP-SAT, LNS.

:func:`_solve_once` runs the steps listed in the :mod:`checker_cad.tiling.solve` module
docstring (constructive warm start, rhombi-only phase, global CP-SAT, LNS) for one
prepared problem; :func:`_global_solve` builds and solves the CP-SAT model, banning P^2
solutions that do not lift.

Every name here is re-exported by :mod:`checker_cad.tiling.solve`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import (
    ProjectionError,
    TilingError,
    TilingInfeasibleError,
    TilingTimeoutError,
)
from checker_cad.tiling._solve_problem import _lift_p2, _Problem, _result
from checker_cad.tiling.constraints import satisfied
from checker_cad.tiling.model import ModelSolution, TilingParams, build_model, solve_model
from checker_cad.tiling.placements import embed, find_placements
from checker_cad.tiling.result import TilingResult
from checker_cad.tiling.symmetry import group_closure

# the tiler's logger (same name as before the split, so log filters keep working)
log = logging.getLogger("checker_cad.tiling.solve")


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
    """Whether the tiling ``ids`` meets every constraint of the problem and the bans."""
    return satisfied(prob.constraints(bans), ids, prob.pl.n_placements)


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
        area = prob.boundary.twice_area() if params.area_rows and prob.triangles else None
        tm = build_model(
            prob.pl, prob.constraints(extra_bans, area), style=prob.style if with_style else None,
            style_weight=prob.style_weight, weights=prob.weights, hint=hint, fixed_search=fixed,
            style_pairs=prob.pairs if with_style else None,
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
                raise _no_tiling(params, sol)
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
            raise _no_tiling(params, sol)
        start, method = sol.chosen, "cp-sat+lns"
    from checker_cad.tiling.model_lns import lns_improve, objective_value

    obj = _lns_objective(prob)
    x = np.zeros(pl.n_placements, bool)
    x[start] = True
    first_val = objective_value(obj, x)
    chosen, val = start, first_val
    if has_terms:
        chosen, val, acc = lns_improve(
            pl, start, obj, deadline=t0 + params.time_limit, seed=seed, window_tiles=params.lns_window,
            step_time=params.lns_step, fixings=prob.lns_fixings(), workers=1,
            on_solution=on_solution, t0=t0,
        )
        if not _satisfies(chosen, prob, bans):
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


def _no_tiling(params: TilingParams, sol: ModelSolution) -> TilingTimeoutError:
    """The error for a search that found no complete tiling in its time."""
    return TilingTimeoutError(
        f"no complete tiling found within {params.time_limit:g} s ({sol.status}); raise "
        "--time-limit, add --triangles, or try another --seed"
    )

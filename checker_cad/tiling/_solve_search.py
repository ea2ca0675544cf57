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
        left = max(0.1, params.time_limit - (time.perf_counter() - t0))
        sol = solve_model(tm, time_limit=left, seed=seed, workers=params.workers,
                          fixed_search=fixed, log_search=params.log_search,
                          on_solution=on_solution, first_only=first_only,
                          deterministic_time=params.deterministic_time)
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


class _Run:
    """One search: the deadline, the best complete tiling so far, the lower bound, the
    phases tried (for the time-out message) and the progress callback."""

    def __init__(self, prob: _Problem, params: TilingParams, t0: float, on_progress,
                 label: float | None = None) -> None:
        from checker_cad.tiling.bounds import triangle_lower_bound

        self.prob, self.params, self.t0 = prob, params, t0
        self.label = params.time_limit if label is None else label  # the user's time limit
        self.deadline = t0 + params.time_limit
        self.best: NDArray[np.int64] | None = None
        self.best_pos = None
        self.first_method = "front"  # which first tiling: "front" (cover.py / front.py) or "divide"
        self.tried: list[str] = []
        self.on_progress = on_progress
        zb = triangle_lower_bound(prob.boundary)
        self.lower_bound = zb.value if prob.triangles else 0

    def left(self) -> float:
        return self.deadline - time.perf_counter()

    def room(self) -> bool:
        """Enough time left to build the global model and search a little (measured: about
        1 s per 12,000 placements to build)."""
        return self.left() > self.prob.pl.n_placements / 12000.0 + 0.5

    def report(self, phase: str, triangles: int | None = None, detail: str | None = None) -> None:
        if self.on_progress is not None:
            fig = {"placements": self.prob.pl.n_placements, "triangles": triangles,
                   "lower_bound": self.lower_bound, "elapsed": time.perf_counter() - self.t0}
            if detail:
                fig["detail"] = detail
            self.on_progress(phase, fig)

    def offer(self, ids: NDArray[np.int64] | None, pos=None) -> bool:
        """Keep ``ids`` as the incumbent when it is a complete tiling that lifts; True if kept."""
        if ids is None:
            return False
        pl = self.prob.pl
        if pl.space == "p2" and pos is None:
            pos = _lift_p2(pl, ids, self.prob.boundary)
            if pos is None:
                return False
        ntri = int(pl.is_triangle[ids].sum())
        if self.best is None or ntri <= int(pl.is_triangle[self.best].sum()):
            self.best, self.best_pos = np.asarray(ids, dtype=np.int64), pos
        return True

    def raise_bound(self, sol: ModelSolution, only_tri: bool) -> None:
        """Use CP-SAT's objective bound (triangles only: the objective counts triangles)."""
        if only_tri and self.prob.triangles and sol.bound is not None:
            self.lower_bound = max(self.lower_bound, int(np.ceil(sol.bound - 1e-6)))

    def finish(self, chosen, pos, *, status, proven, method, objective, message,
               interrupted=False) -> tuple[TilingResult, NDArray[np.int64]]:
        prob = self.prob
        ntri = int(prob.pl.is_triangle[chosen].sum())
        only_tri = prob.style is None and prob.weights is None
        if prob.triangles and only_tri and ntri <= self.lower_bound:
            proven, status = True, "OPTIMAL"
            message = (f"{ntri} triangles = the lower bound: proven optimal" if ntri else
                       "no triangles: proven optimal")
        return _result(prob, chosen, pos, status=status, t0=self.t0, proven=proven, method=method,
                       objective=objective, message=message, lower_bound=self.lower_bound,
                       interrupted=interrupted), chosen


def _solve_once(prob: _Problem, params: TilingParams, bans, seed: int, t0: float,
                on_solution=None, on_progress=None, label: float | None = None
                ) -> tuple[TilingResult, NDArray[np.int64]]:
    """One tiling (module docstring of :mod:`checker_cad.tiling.solve`); Ctrl-C returns the
    best complete tiling so far (``stats.interrupted``), or re-raises without one."""
    run = _Run(prob, params, t0, on_progress, label)
    try:
        return _search(run, bans, seed, on_solution)
    except KeyboardInterrupt as err:
        best = getattr(err, "chosen", None)
        if best is not None:
            run.offer(best)
        if run.best is None:
            raise
        log.warning("interrupted: keeping the best complete tiling found so far")
        return run.finish(run.best, run.best_pos, status="FEASIBLE", proven=False,
                          method="interrupted", objective=None, interrupted=True,
                          message="interrupted (Ctrl-C): the best complete tiling found so far")


def _first_tiling(run: _Run, bans, seed: int) -> NDArray[np.int64] | None:
    """The quick first complete tiling of :mod:`checker_cad.tiling.front` (P^2, triangles,
    no symmetry, no enforced tiles), or None."""
    prob = run.prob
    pl = prob.pl
    if not (prob.triangles and pl.coverage == "full" and not prob.isos and not len(prob.enforce)
            and pl.is_triangle.any()):
        return None
    from checker_cad.tiling.front import front_tiling

    run.report("first tiling")
    run.tried.append("the first tiling (depth-first cover, greedy cover, window sweep)")
    budget = run.deadline - 0.15 * run.params.time_limit  # keep time for the improvement
    refused: list[int] = []

    def lifts(ids: NDArray[np.int64]) -> bool:
        # a P^2 cover of a domain with holes may lift with a hole moved by (2 - sqrt3) k
        ok = not prob.boundary.holes or _lift_p2(pl, ids, prob.boundary) is not None
        if not ok:
            refused.append(len(ids))
        return ok

    ids = _divided_first(run, seed, budget)
    if ids is not None and _satisfies(ids, prob, bans):
        return ids
    ids, fs = front_tiling(pl, deadline=budget, off=prob.forbid, seed=seed, accept=lifts,
                           on_progress=lambda text: run.report("first tiling", detail=text))
    if fs.reason == "infeasible":
        raise TilingInfeasibleError(
            f"the domain ({len(prob.boundary.dirs)} boundary edges, {len(prob.boundary.holes)} "
            "holes) cannot be tiled with rhombi and triangles: the whole domain was solved "
            "exactly and has no tiling; change the boundary")
    if ids is not None and not run.offer(ids):
        refused.append(len(ids))
    if refused:
        run.tried.append(f"{len(refused)} complete P^2 covers refused: they lift with a hole "
                         "moved (P^2 does not fix a hole's 4D position)")
    if ids is None or not _satisfies(ids, prob, bans) or run.best is None:
        return None
    run.report("first tiling", int(pl.is_triangle[ids].sum()))
    return ids


#: estimated tiles above which the first tiling divides the domain: the size of one piece
#: (measured: blob 40 / 48, 162 / 219 tiles, in 2 pieces in 0.8 / 0.4 s against 5-21 s for
#: the depth-first cover of the whole domain at load 5; its local restarts converge too
#: slowly beyond ~600 tiles)
DIVIDE_ABOVE_TILES = 120


#: share of the time left the depth-first triangle repair may take after a divided first
#: tiling (the triangle-pair windows of :mod:`~.triangle_lns` get the rest)
REPAIR_SHARE = 0.2


def _divided_first(run: _Run, seed: int, budget: float) -> NDArray[np.int64] | None:
    """The divide-and-conquer first tiling (:mod:`checker_cad.tiling.divide`) of a large
    domain or one with holes, in at most 90 % of the first tiling's time (the chain after it
    covers neither: measured, no first tiling beyond ~600 tiles or with a hole in 30 s);
    None when it does not apply or found nothing (the depth-first / greedy / sweep chain
    then runs in the time left)."""
    from checker_cad.tiling.bounds import estimate_size
    from checker_cad.tiling.divide import divide_tiling

    prob = run.prob
    if len(prob.forbid) or not (prob.boundary.holes or estimate_size(
            prob.boundary, triangles=True).tiles > DIVIDE_ABOVE_TILES):
        return None
    run.tried.append("the divide-and-conquer first tiling (lattice-path cuts)")
    now = time.perf_counter()
    ids, ds = divide_tiling(prob.boundary, prob.pl, deadline=now + 0.9 * (budget - now), seed=seed,
                            on_progress=lambda text: run.report("first tiling", detail=text))
    if ids is None or not run.offer(ids):
        log.info("first tiling: divide and conquer gave none (%s)", ds.reason or "no lift")
        return None
    run.report("first tiling", ds.triangles)
    run.first_method = "divide"
    if ds.triangles > run.lower_bound:  # the cuts' triangles, by rhombus windows (measured:
        # -23 % on blob 80 in 1.6 s, -30 % on blob 120 in 7 s; the CP-SAT LNS windows mostly
        # return nothing within their second at this size), REPAIR_SHARE of the time left
        # (blob 120: 32 triangles removed in ~6 s, then no more; the pair windows follow)
        from checker_cad.tiling.divide import repair_triangles

        run.report("triangle repair", ds.triangles)
        now = time.perf_counter()
        fixed, removed = repair_triangles(prob.pl, ids,
                                          deadline=now + REPAIR_SHARE * (run.deadline - now),
                                          seed=seed)
        if removed and run.offer(fixed):
            ids = fixed
            run.report("triangle repair", int(prob.pl.is_triangle[ids].sum()))
    return ids


def _search(run: _Run, bans, seed: int, on_solution) -> tuple[TilingResult, NDArray[np.int64]]:
    prob, params = run.prob, run.params
    pl = prob.pl
    hint = _hint_ids(prob, seed) if params.warm_start else None
    only_tri = prob.style is None and prob.weights is None
    hint_ok = hint is not None and _satisfies(hint, prob, bans)
    src = "constructive"
    if hint_ok:
        run.offer(hint)
        run.tried.append("the constructive zonogon tiling")
    if hint_ok and only_tri:
        return run.finish(hint, run.best_pos, status="OPTIMAL", proven=True, method="constructive",
                          objective=0.0, message="constructive zonogon tiling: 0 triangles is optimal")
    if not hint_ok:
        first = _first_tiling(run, bans, seed)
        if first is not None:
            hint, hint_ok, src = first, True, run.first_method
            if only_tri and int(pl.is_triangle[first].sum()) <= run.lower_bound:
                return run.finish(first, run.best_pos, status="OPTIMAL", proven=True,
                                  method=src, objective=None, message="")
    fixed = params.search == "fixed" or (params.search == "auto" and not hint_ok)
    has_terms = prob.style is not None or prob.weights is not None or prob.triangles
    big = pl.n_placements > params.lns_threshold
    if prob.triangles and not hint_ok and pl.is_triangle.any():
        out = _rhombi_phase(run, bans, seed, on_solution, only_tri)
        if isinstance(out, tuple):
            return out
        if out is not None:
            hint, hint_ok, src = out, True, "cp-sat"
            fixed = params.search == "fixed"
    start, method = None, ""
    if not big and run.room():
        frac = 1.0 if not has_terms or not hint_ok else (
            (0.75 if src != "constructive" else 0.5) if only_tri else 0.4)
        run.report("global CP-SAT", None if run.best is None else int(pl.is_triangle[run.best].sum()))
        run.tried.append("the global CP-SAT model")
        sol, pos = _global_solve(prob, replace(params, time_limit=run.left() * frac), bans, seed,
                                 time.perf_counter(), hint if hint_ok else None, fixed, on_solution,
                                 first_only=False, with_style=True)
        run.raise_bound(sol, only_tri)
        tag = ("cp-sat+hint" if src == "constructive" else f"{src}+cp-sat") if hint_ok else "cp-sat"
        if sol.chosen is not None:
            run.offer(sol.chosen, pos)
            if sol.status == "OPTIMAL" or not has_terms:
                proven = sol.status == "OPTIMAL"
                msg = "proven optimal" if proven else "time limit reached: best solution found, not proven optimal"
                return run.finish(sol.chosen, pos, status=sol.status, proven=proven, method=tag,
                                  objective=sol.objective, message=msg)
            start, method = sol.chosen, tag + "+lns"
        elif hint_ok:
            start, method = hint, src + "+lns"
    elif hint_ok:
        start, method = hint, src + "+lns"
    if start is None:
        start, method = _last_chance(run, bans, seed, on_solution, fixed)
    return _improve(run, start, method, bans, seed, on_solution, has_terms, only_tri)


def _rhombi_phase(run: _Run, bans, seed, on_solution, only_tri):
    """The rhombi-only model (triangles fixed to 0) for a third of the time left: a solution
    is optimal; INFEASIBLE proves triangles are needed (the bound rises by 2, parity). Then a
    first tiling with triangles. Returns a finished result, a start tiling or None."""
    prob, params = run.prob, run.params
    pl = prob.pl
    rh = replace(prob, forbid=np.concatenate([prob.forbid, np.flatnonzero(pl.is_triangle)]),
                 style=None, pairs=None, weights=None, triangles=False)
    if not run.room():
        return None
    run.report("rhombi only")
    run.tried.append("the rhombi-only model")
    try:
        sol, pos = _global_solve(rh, replace(params, time_limit=max(0.2, run.left() / 3)), bans,
                                 seed, time.perf_counter(), None, True, on_solution,
                                 first_only=True, with_style=False)
    except TilingInfeasibleError:
        sol = None
        run.lower_bound = max(run.lower_bound, 2)
        log.info("rhombi only: infeasible, triangles are needed")
    if sol is not None and sol.chosen is not None:
        run.offer(sol.chosen, pos)
        if only_tri:
            return run.finish(sol.chosen, pos, status="OPTIMAL", proven=True, method="cp-sat",
                              objective=0.0, message="rhombi-only solution: 0 triangles is optimal")
        return sol.chosen
    if not run.room():
        return None
    run.report("first tiling (CP-SAT)")
    run.tried.append("a first CP-SAT tiling with triangles")
    sol1, pos1 = _global_solve(prob, replace(params, time_limit=run.left() / 2, area_rows=False),
                               bans, seed, time.perf_counter(), None, True, on_solution,
                               first_only=True, with_style=False)
    if sol1.chosen is not None and run.offer(sol1.chosen, pos1):
        return sol1.chosen
    return None


def _last_chance(run: _Run, bans, seed, on_solution, fixed):
    """Nothing yet: the global search with the objective for the rest of the time."""
    prob, params = run.prob, run.params
    if run.room():
        run.tried.append("the global CP-SAT model (rest of the time)")
        sol, pos = _global_solve(prob, replace(params, time_limit=run.left()), bans, seed,
                                 time.perf_counter(), None, fixed, on_solution,
                                 first_only=prob.pl.n_placements > params.lns_threshold,
                                 with_style=True)
        if sol.chosen is not None and run.offer(sol.chosen, pos):
            return sol.chosen, "cp-sat+lns"
    if run.best is not None:
        return run.best, "best+lns"
    raise _no_tiling(run)


def _improve(run: _Run, start, method, bans, seed, on_solution, has_terms, only_tri):
    """LNS on the objective until the deadline, from the complete tiling ``start``."""
    from checker_cad.tiling.model_lns import lns_improve, objective_value

    prob, params = run.prob, run.params
    pl = prob.pl
    obj = _lns_objective(prob)
    x = np.zeros(pl.n_placements, bool)
    x[start] = True
    first_val = objective_value(obj, x)
    chosen, val = start, first_val
    if has_terms and run.left() > 0.1:
        chosen = _triangle_windows(run, chosen, seed, only_tri)
        x[:] = False
        x[chosen] = True
        val = objective_value(obj, x)
        run.report("LNS", int(pl.is_triangle[chosen].sum()))

        def lns_progress(v: float, t: float) -> None:
            if on_solution is not None:
                on_solution(v, t)
            run.report("LNS", None)

        chosen, val, _ = lns_improve(
            pl, chosen, obj, deadline=run.deadline, seed=seed, window_tiles=params.lns_window,
            step_time=params.lns_step, fixings=prob.lns_fixings(), workers=1,
            on_solution=lns_progress, t0=run.t0,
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
    proven = only_tri and ntri <= (run.lower_bound if prob.triangles else 0)
    return run.finish(chosen, pos, status="OPTIMAL" if proven else "FEASIBLE", proven=proven,
                      method=method, objective=float(val),
                      message=f"first solution objective {first_val}, after LNS {val}")


#: share of the improvement time the triangle-pair windows get before the random-disc LNS
TRIANGLE_LNS_SHARE = 0.95


def _triangle_windows(run: _Run, chosen: NDArray[np.int64], seed: int, only_tri: bool
                      ) -> NDArray[np.int64]:
    """Triangles above the lower bound removed in pairs (:mod:`~.triangle_lns`), for
    :data:`TRIANGLE_LNS_SHARE` of the time left; ``chosen`` unchanged when it does not apply
    (other objective terms, a symmetry, 4D placements, no triangle above the bound)."""
    prob = run.prob
    pl = prob.pl
    fix = prob.lns_fixings()
    ntri = int(pl.is_triangle[chosen].sum())
    if not (only_tri and prob.triangles and pl.coverage == "full" and not fix.images
            and ntri > run.lower_bound):
        return chosen
    from checker_cad.tiling.triangle_lns import triangle_lns

    run.report("triangle pairs", ntri)
    run.tried.append("triangle-pair windows")
    now = time.perf_counter()
    out, _ = triangle_lns(pl, chosen, deadline=now + TRIANGLE_LNS_SHARE * (run.deadline - now),
                          target=run.lower_bound, seed=seed, fixings=fix,
                          on_progress=lambda n: run.report("triangle pairs", n))
    if not run.offer(out):
        return chosen
    return out


def _no_tiling(run: _Run) -> TilingTimeoutError:
    """The error for a search that found no complete tiling in its time: what was tried,
    and only suggestions that are not already in use."""
    prob, params = run.prob, run.params
    hints = [f"raise --time-limit (now {run.label:g} s)"]
    if not prob.triangles:
        hints.append("add --triangles")
    if prob.isos:
        hints.append("drop --symmetry")
    hints.append(f"try another --seed (now {params.seed})")
    tried = ", ".join(run.tried) if run.tried else "nothing (the time ran out while preparing)"
    return TilingTimeoutError(
        f"no complete tiling found within {run.label:g} s "
        f"({prob.pl.n_placements} placements); tried {tried}; " + ", or ".join(hints))

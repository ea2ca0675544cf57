"""Large-neighbourhood search (LNS) on the slice exact cover, for big objectives.

Start from a complete tiling ``S`` (a constructive warm start or a first CP-SAT solution).
Each step frees the tiles ``W`` of ``S`` in a random disc and re-solves exactly the part of
the domain they cover: the rows (point slices) ``R_W`` covered by ``W`` are covered once by
``W`` and by no other tile of ``S``, so any set of placements that covers ``R_W`` exactly and
covers no other row can replace ``W`` and the result is again a complete tiling. The
sub-model is the global one (:mod:`checker_cad.tiling.model`) restricted to those
placements, with the same objective (triangles, style pairs - pairs with a fixed
neighbour become unary terms - and soft weights) and symmetry (windows are closed under the
symmetry group): the constraints' :meth:`~checker_cad.tiling.constraints.Constraint.lns_fixings`
(:class:`~checker_cad.tiling.constraints.LnsFixings`). A step is accepted only when it strictly lowers the objective, so the run
improves monotonically and always holds a complete, exactly verified tiling.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.constraints import AREA_COEFFS, LnsFixings
from checker_cad.tiling.placements import Placements

__all__ = ["LnsObjective", "objective_value", "lns_improve"]

log = logging.getLogger("checker_cad.tiling.model_lns")


@dataclass(frozen=True)
class LnsObjective:
    """Linear objective on placements plus pair terms (minimised).

    Attributes
    ----------
    unary : (T,) int64
        Cost of each placement (triangle weight, minus soft local weights).
    pair_left, pair_right : (k,) int64
        Style pairs.
    pair_cost : int
        Cost of a selected pair (negative for the smooth style).
    """

    unary: NDArray[np.int64]
    pair_left: NDArray[np.int64]
    pair_right: NDArray[np.int64]
    pair_cost: int


def objective_value(obj: LnsObjective, x: NDArray[np.bool_]) -> int:
    """Objective of the selection ``x (T,) bool``."""
    v = int(obj.unary[x].sum())
    if len(obj.pair_left) and obj.pair_cost:
        v += obj.pair_cost * int((x[obj.pair_left] & x[obj.pair_right]).sum())
    return v


def _csr(keys: NDArray[np.int64], vals: NDArray[np.int64], n: int) -> tuple[NDArray, NDArray]:
    order = np.argsort(keys, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=n))])
    return ptr, vals[order]


def _gather(ptr: NDArray, val: NDArray, ids: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """(owner, value) of the CSR entries of ``ids``."""
    cnt = ptr[ids + 1] - ptr[ids]
    owner = np.repeat(ids, cnt)
    off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    return owner, val[np.repeat(ptr[ids], cnt) + off]


def lns_improve(
    pl: Placements,
    chosen: NDArray[np.int64],
    obj: LnsObjective,
    *,
    deadline: float,
    seed: int = 0,
    window_tiles: int = 90,
    step_time: float = 1.0,
    fixings: LnsFixings | None = None,
    sym_images: "list[NDArray[np.int64]] | None" = None,
    fixed_on: NDArray[np.int64] | None = None,
    fixed_off: NDArray[np.int64] | None = None,
    workers: int = 1,
    on_solution: Callable[[float, float], None] | None = None,
    t0: float | None = None,
) -> tuple[NDArray[np.int64], int, int]:
    """Improve a complete tiling by LNS until ``deadline`` (``time.perf_counter()``).

    Parameters
    ----------
    pl : Placements
    chosen : (t,) int64
        Placement ids of a complete tiling.
    obj : LnsObjective
    deadline : float
    window_tiles : int
        Approximate number of tiles freed per step.
    fixings : LnsFixings, optional
        What every step keeps (the constraints' ``lns_fixings``): placements that stay
        selected / unselected, and symmetry images (windows are closed under them and the
        sub-model keeps ``T_x = T_image(x)``).
    sym_images, fixed_on, fixed_off
        The same as separate keywords (added to ``fixings``).

    Returns
    -------
    (chosen, objective, steps_accepted)
    """
    parts = [fixings] if fixings is not None else []
    parts.append(LnsFixings(
        on=np.asarray(fixed_on if fixed_on is not None else [], dtype=np.int64),
        off=np.asarray(fixed_off if fixed_off is not None else [], dtype=np.int64),
        images=tuple(sym_images or ())))
    run = _Lns(pl, chosen, obj, LnsFixings.merge(parts), seed=seed, window_tiles=window_tiles,
               step_time=step_time, workers=workers)
    t0 = time.perf_counter() if t0 is None else t0
    try:
        while time.perf_counter() < deadline - 0.05:
            run.steps += 1
            if not run.step(deadline):
                break
            if run.improved and on_solution is not None:
                on_solution(float(run.cur), time.perf_counter() - t0)
    except KeyboardInterrupt as err:
        err.chosen = np.flatnonzero(run.x)  # type: ignore[attr-defined] - the caller saves it
        raise
    log.info("LNS: %d steps, %d accepted, objective %d", run.steps, run.accepted, run.cur)
    return np.flatnonzero(run.x), run.cur, run.accepted


class _Lns:
    """The state of an LNS run: the selection, the lookup structures and the window size."""

    def __init__(self, pl: Placements, chosen: NDArray[np.int64], obj: LnsObjective,
                 fix: LnsFixings, *, seed: int, window_tiles: int, step_time: float,
                 workers: int) -> None:
        from scipy.spatial import cKDTree

        self.pl, self.obj, self.seed, self.step_time, self.workers = (pl, obj, seed, step_time,
                                                                      workers)
        self.rng = np.random.default_rng(seed)
        T = self.T = pl.n_placements
        self.x = np.zeros(T, dtype=bool)
        self.x[chosen] = True
        self.chosen = chosen
        self.cur = objective_value(obj, self.x)
        self.col_ptr, self.col_rows = _csr(pl.cover_cols, pl.cover_rows, T)
        self.row_ptr, self.row_cols = _csr(pl.cover_rows, pl.cover_cols, 12 * pl.n_points)
        P = pl.points
        xy = np.stack([P[:, 0] + P[:, 1] * 1.7320508075688772,
                       P[:, 2] + P[:, 3] * 1.7320508075688772], axis=1)
        self.anchor_xy = xy[pl.corners[:, 0]]
        self.tree = cKDTree(self.anchor_xy)
        n_tiles = int(self.x.sum())
        span = self.anchor_xy[chosen].max(axis=0) - self.anchor_xy[chosen].min(axis=0)
        self.radius0 = float(np.sqrt(max(window_tiles, 4) / max(n_tiles, 1) * span[0] * span[1]
                                     / np.pi)) + 1.0
        self.radius = self.radius0
        self.stall = self.steps = self.accepted = 0
        self.improved = False
        self.pair_ptr = self.pair_other = None
        if len(obj.pair_left) and obj.pair_cost:
            ends = np.concatenate([obj.pair_left, obj.pair_right])
            others = np.concatenate([obj.pair_right, obj.pair_left])
            self.pair_ptr, self.pair_other = _csr(ends, others, T)
        self.on = np.zeros(T, bool)
        self.off = np.zeros(T, bool)
        self.on[fix.on] = True
        self.off[fix.off] = True
        self.images = list(fix.images)

    def window(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The tiles ``W`` freed this step (a random disc, closed under the symmetry) and the
        placements anchored near it."""
        if self.stall >= 12:  # adaptive neighbourhood: grow the window when steps stop paying off
            self.radius = min(self.radius * 1.25, self.radius0 * 3.0)
            self.stall = 0
        axy, chosen, radius = self.anchor_xy, self.chosen, self.radius
        c = axy[chosen[self.rng.integers(len(chosen))]] if len(chosen) else axy[0]
        near = np.asarray(self.tree.query_ball_point(c, radius + 4.0), dtype=np.int64)
        cand = near[np.linalg.norm(axy[near] - c, axis=1) <= radius]
        W = cand[self.x[cand]]
        if self.images:
            for _ in range(24):
                imgs = [im[W] for im in self.images]
                W2 = np.unique(np.concatenate([W] + [i[i >= 0] for i in imgs]))
                if len(W2) == len(W):
                    break
                W = W2
            lists = self.tree.query_ball_point(axy[W], 4.5)
            near = np.unique(np.concatenate([near] + [np.asarray(q, dtype=np.int64)
                                                      for q in lists]))
        return W, near

    def candidates(self, W: NDArray[np.int64], near: NDArray[np.int64]
                   ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``(sub, rows)``: the placements anchored near the window whose rows all lie in
        ``R_W`` (and that are not fixed off), with ``W``; the rows covered by ``W``."""
        _, rows = _gather(self.col_ptr, self.col_rows, W)
        row_in = np.zeros(12 * self.pl.n_points, dtype=bool)
        row_in[rows] = True
        own, r = _gather(self.col_ptr, self.col_rows, near)
        bad = np.bincount(own, weights=~row_in[r], minlength=self.T)[near] > 0
        sub = near[~bad & ~self.off[near]]
        return np.union1d(sub, W), rows

    def step(self, deadline: float) -> bool:
        """One LNS step; False when there is no objective left to improve (stop)."""
        self.improved = False
        W, near = self.window()
        if len(W) < 2:
            return True
        sub, rows = self.candidates(W, near)
        built = _SubModel(self, sub, rows)
        if built.empty_objective:
            return False
        st_time = self.step_time * (self.radius / self.radius0) ** 2  # bigger windows: more time
        limit = float(max(0.05, min(st_time, deadline - time.perf_counter())))
        new_val, sol = built.solve(limit, seed=self.seed + self.steps, workers=self.workers)
        log.debug("LNS step %d: %d free tiles, %d placements, %d rows, %s", self.steps, len(W),
                  len(sub), len(built.rr), "solved" if sol is not None else "no solution")
        if sol is None:
            return True
        self.stall += 1
        if new_val < built.old_val - 0.5:
            self.x[sub] = sol
            self.chosen = np.flatnonzero(self.x)
            self.cur = objective_value(self.obj, self.x)
            self.accepted += 1
            self.stall = 0
            self.radius = max(self.radius0, self.radius / 1.25)
            self.improved = True
        return True


class _SubModel:
    """The CP-SAT model of one LNS step: exactly cover the rows ``R_W`` with the placements
    ``sub``, keep the window's area, the fixings and the symmetry, with the objective
    restricted to ``sub`` (pairs with a fixed neighbour become unary terms)."""

    def __init__(self, run: _Lns, sub: NDArray[np.int64], rows: NDArray[np.int64]) -> None:
        from ortools.sat.python import cp_model

        self.run, self.sub = run, sub
        self.idx = np.full(run.T, -1, dtype=np.int64)
        self.idx[sub] = np.arange(len(sub))
        self.m = cp_model.CpModel()
        self.lits = [self.m.new_bool_var("") for _ in range(len(sub))]
        self.rr = np.unique(rows)
        self._cover_rows()
        self._area_rows()
        for i in np.flatnonzero(run.on[sub]).tolist():
            self.m.add_bool_and([self.lits[i]])
        self._symmetry()
        self._objective()

    def _cover_rows(self) -> None:
        run, idx = self.run, self.idx
        o2, cols = _gather(run.row_ptr, run.row_cols, self.rr)
        keep = idx[cols] >= 0
        o2, cols = o2[keep], idx[cols[keep]]
        starts = np.searchsorted(o2, self.rr)
        ends_ = np.searchsorted(o2, self.rr, side="right")
        lits = self.lits
        for a, b in zip(starts.tolist(), ends_.tolist()):
            self.m.add_exactly_one([lits[j] for j in cols[a:b].tolist()])

    def _area_rows(self) -> None:
        # local exact area rows: the new tiles have the freed tiles' area (8, 4 / 4 sqrt3, 2 sqrt3)
        kind = self.run.pl.kind[self.sub]
        xs0 = self.run.x[self.sub]
        for coef in AREA_COEFFS:
            cf = np.asarray(coef, dtype=np.int64)[kind]
            nzc = np.flatnonzero(cf)
            _linear_eq(self.m, nzc.tolist(), cf[nzc].tolist(), int(cf[xs0].sum()))

    def _symmetry(self) -> None:
        for im in self.run.images:
            img = im[self.sub]
            ok = img >= 0
            j = np.where(ok, self.idx[np.where(ok, img, 0)], -1)
            for a_ in np.flatnonzero(j < 0).tolist():
                self.m.add_bool_and([~self.lits[a_]])
            for a_, b_ in zip(np.flatnonzero(j >= 0).tolist(), j[j >= 0].tolist()):
                if a_ != b_:
                    _linear_eq(self.m, [a_, b_], [1, -1], 0)

    def _objective(self) -> None:
        run, sub, idx, obj = self.run, self.sub, self.idx, self.run.obj
        x = run.x
        unary = obj.unary[sub].astype(np.int64).copy()
        ovars: list[int] = []
        ocoef: list[int] = []
        old_pairs_val = 0
        if run.pair_ptr is not None:
            po, pt = _gather(run.pair_ptr, run.pair_other, sub)
            fixed_nb = x[pt] & (idx[pt] < 0)
            np.add.at(unary, idx[po[fixed_nb]], obj.pair_cost)
            inner = (idx[pt] >= 0) & (po < pt)
            pa, pb = idx[po[inner]], idx[pt[inner]]
            base = len(sub)
            for k, (a_, b_) in enumerate(zip(pa.tolist(), pb.tolist())):
                v = self.m.new_bool_var("")
                la, lb = self.lits[a_], self.lits[b_]
                if obj.pair_cost < 0:
                    self.m.add_bool_and([la, lb]).only_enforce_if(v)
                else:
                    self.m.add_bool_or([~la, ~lb, v])
                ovars.append(base + k)
                ocoef.append(obj.pair_cost)
            xs = x[sub]
            old_pairs_val = obj.pair_cost * int((xs[pa] & xs[pb]).sum())
        nz = np.flatnonzero(unary)
        ovars = nz.tolist() + ovars
        ocoef = unary[nz].tolist() + ocoef
        self.old_val = int(unary[x[sub]].sum()) + old_pairs_val
        self.empty_objective = not ovars
        if ovars:
            proto = self.m.proto
            proto.objective.vars.extend(ovars)
            proto.objective.coeffs.extend(ocoef)
            proto.solution_hint.vars.extend(range(len(sub)))
            proto.solution_hint.values.extend(x[sub].astype(np.int64).tolist())

    def solve(self, limit: float, *, seed: int, workers: int, det_time: float | None = None
              ) -> tuple[float, NDArray[np.bool_] | None]:
        """``(objective, selection of sub)``; selection None without a solution.
        ``det_time``: also a deterministic time limit (work, reproducible for a seed)."""
        from ortools.sat.python import cp_model

        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = limit
        if det_time is not None:
            solver.parameters.max_deterministic_time = float(det_time)
        solver.parameters.num_workers = int(workers)
        solver.parameters.random_seed = int(seed)
        from checker_cad.tiling.model import run_solver

        st = run_solver(solver, self.m)
        if st not in ("OPTIMAL", "FEASIBLE"):
            return math.inf, None
        sol = np.asarray(solver.response_proto.solution, dtype=np.int64)[: len(self.sub)]
        return float(solver.objective_value), sol.astype(bool)


def _linear_eq(m: Any, ids: list[int], coeffs: list[int], target: int) -> None:
    """``sum coeffs_i T_i == target`` on the proto, in the order given (see
    :func:`checker_cad.tiling.constraints._linear_eq`)."""
    c = m.proto.constraints.add()
    c.linear.vars.extend(ids)
    c.linear.coeffs.extend(coeffs)
    c.linear.domain.extend([target, target])

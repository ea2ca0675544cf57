"""Large-neighbourhood search (LNS) on the slice exact cover, for big objectives.

Start from a complete tiling ``S`` (a constructive warm start or a first CP-SAT solution).
Each step frees the tiles ``W`` of ``S`` in a random disc and re-solves exactly the part of
the domain they cover: the rows (point slices) ``R_W`` covered by ``W`` are covered once by
``W`` and by no other tile of ``S``, so any set of placements that covers ``R_W`` exactly and
covers no other row can replace ``W`` and the result is again a complete tiling. The
sub-model is the global one (:mod:`checker_cad.tiling.model`) restricted to those
placements, with the same objective (triangles, style pairs - pairs with a fixed
neighbour become unary terms - and soft weights) and symmetry (windows are closed under the
symmetry group). A step is accepted only when it strictly lowers the objective, so the run
improves monotonically and always holds a complete, exactly verified tiling.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import NDArray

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
    sym_images : list of (T,) int64
        Placement images under each symmetry generator (``-1``: none); windows are closed
        under them and the sub-model keeps ``T_x = T_image(x)``.
    fixed_on, fixed_off : placement ids that must stay selected / unselected.

    Returns
    -------
    (chosen, objective, steps_accepted)
    """
    from ortools.sat.python import cp_model
    from scipy.spatial import cKDTree

    t0 = time.perf_counter() if t0 is None else t0
    rng = np.random.default_rng(seed)
    T = pl.n_placements
    x = np.zeros(T, dtype=bool)
    x[chosen] = True
    cur = objective_value(obj, x)
    col_ptr, col_rows = _csr(pl.cover_cols, pl.cover_rows, T)
    row_ptr, row_cols = _csr(pl.cover_rows, pl.cover_cols, 12 * pl.n_points)
    P = pl.points
    xy = np.stack([P[:, 0] + P[:, 1] * 1.7320508075688772, P[:, 2] + P[:, 3] * 1.7320508075688772], axis=1)
    anchor_xy = xy[pl.corners[:, 0]]
    tree = cKDTree(anchor_xy)
    n_tiles = int(x.sum())
    span = anchor_xy[chosen].max(axis=0) - anchor_xy[chosen].min(axis=0)
    radius0 = float(np.sqrt(max(window_tiles, 4) / max(n_tiles, 1) * span[0] * span[1] / np.pi)) + 1.0
    radius = radius0
    stall = 0
    pair_ptr = pair_other = None
    if len(obj.pair_left) and obj.pair_cost:
        ends = np.concatenate([obj.pair_left, obj.pair_right])
        others = np.concatenate([obj.pair_right, obj.pair_left])
        pair_ptr, pair_other = _csr(ends, others, T)
    on = np.zeros(T, bool)
    off = np.zeros(T, bool)
    if fixed_on is not None:
        on[np.asarray(fixed_on, dtype=np.int64)] = True
    if fixed_off is not None:
        off[np.asarray(fixed_off, dtype=np.int64)] = True
    steps = accepted = 0
    while time.perf_counter() < deadline - 0.05:
        steps += 1
        if stall >= 12:  # adaptive neighbourhood: grow the window when steps stop paying off
            radius = min(radius * 1.25, radius0 * 3.0)
            stall = 0
        c = anchor_xy[chosen[rng.integers(len(chosen))]] if len(chosen) else anchor_xy[0]
        near = np.asarray(tree.query_ball_point(c, radius + 4.0), dtype=np.int64)
        cand = near[np.linalg.norm(anchor_xy[near] - c, axis=1) <= radius]
        W = cand[x[cand]]
        if sym_images:
            for _ in range(24):
                imgs = [im[W] for im in sym_images]
                W2 = np.unique(np.concatenate([W] + [i[i >= 0] for i in imgs]))
                if len(W2) == len(W):
                    break
                W = W2
            lists = tree.query_ball_point(anchor_xy[W], 4.5)
            near = np.unique(np.concatenate([near] + [np.asarray(q, dtype=np.int64) for q in lists]))
        if len(W) < 2:
            continue
        _, rows = _gather(col_ptr, col_rows, W)
        row_in = np.zeros(12 * pl.n_points, dtype=bool)
        row_in[rows] = True
        # candidate placements: anchored near the window, all their rows inside R_W
        own, r = _gather(col_ptr, col_rows, near)
        bad = np.bincount(own, weights=~row_in[r], minlength=T)[near] > 0
        sub = near[~bad & ~off[near]]
        sub = np.union1d(sub, W)
        idx = np.full(T, -1, dtype=np.int64)
        idx[sub] = np.arange(len(sub))
        m = cp_model.CpModel()
        proto = m.proto
        for _ in range(len(sub)):
            proto.variables.add().domain.extend([0, 1])
        rr = np.unique(rows)
        o2, cols = _gather(row_ptr, row_cols, rr)
        keep = idx[cols] >= 0
        o2, cols = o2[keep], idx[cols[keep]]
        starts = np.searchsorted(o2, rr)
        ends_ = np.searchsorted(o2, rr, side="right")
        for a, b in zip(starts.tolist(), ends_.tolist()):
            proto.constraints.add().exactly_one.literals.extend(cols[a:b].tolist())
        # local exact area rows: the new tiles have the freed tiles' area (8, 4 / 4 sqrt3, 2 sqrt3)
        kind = pl.kind[sub]
        xs0 = x[sub]
        for coef in ((8, 0, 4, 0), (0, 4, 0, 2)):
            cf = np.asarray(coef, dtype=np.int64)[kind]
            nzc = np.flatnonzero(cf)
            tgt = int(cf[xs0].sum())
            cc = proto.constraints.add()
            cc.linear.vars.extend(nzc.tolist())
            cc.linear.coeffs.extend(cf[nzc].tolist())
            cc.linear.domain.extend([tgt, tgt])
        for i in np.flatnonzero(on[sub]).tolist():
            proto.constraints.add().bool_and.literals.append(i)
        if sym_images:
            for im in sym_images:
                img = im[sub]
                ok = img >= 0
                j = np.where(ok, idx[np.where(ok, img, 0)], -1)
                for a_ in np.flatnonzero(j < 0).tolist():
                    proto.constraints.add().bool_and.literals.append(-a_ - 1)
                for a_, b_ in zip(np.flatnonzero(j >= 0).tolist(), j[j >= 0].tolist()):
                    if a_ != b_:
                        cc = proto.constraints.add()
                        cc.linear.vars.extend([a_, b_])
                        cc.linear.coeffs.extend([1, -1])
                        cc.linear.domain.extend([0, 0])
        unary = obj.unary[sub].astype(np.int64).copy()
        ovars: list[int] = []
        ocoef: list[int] = []
        old_pairs_val = 0
        if pair_ptr is not None:
            po, pt = _gather(pair_ptr, pair_other, sub)
            fixed_nb = x[pt] & (idx[pt] < 0)
            np.add.at(unary, idx[po[fixed_nb]], obj.pair_cost)
            inner = (idx[pt] >= 0) & (po < pt)
            pa, pb = idx[po[inner]], idx[pt[inner]]
            base = len(sub)
            for k, (a_, b_) in enumerate(zip(pa.tolist(), pb.tolist())):
                proto.variables.add().domain.extend([0, 1])
                v = base + k
                if obj.pair_cost < 0:
                    cc = proto.constraints.add()
                    cc.enforcement_literal.append(v)
                    cc.bool_and.literals.extend([a_, b_])
                else:
                    proto.constraints.add().bool_or.literals.extend([-a_ - 1, -b_ - 1, v])
                ovars.append(v)
                ocoef.append(obj.pair_cost)
            xs = x[sub]
            old_pairs_val = obj.pair_cost * int((xs[pa] & xs[pb]).sum())
        nz = np.flatnonzero(unary)
        ovars = nz.tolist() + ovars
        ocoef = unary[nz].tolist() + ocoef
        old_val = int(unary[x[sub]].sum()) + old_pairs_val
        if not ovars:
            break
        proto.objective.vars.extend(ovars)
        proto.objective.coeffs.extend(ocoef)
        hv = x[sub].astype(np.int64)
        proto.solution_hint.vars.extend(range(len(sub)))
        proto.solution_hint.values.extend(hv.tolist())
        solver = cp_model.CpSolver()
        st_time = step_time * (radius / radius0) ** 2  # bigger windows get more time
        solver.parameters.max_time_in_seconds = float(max(0.05, min(st_time, deadline - time.perf_counter())))
        solver.parameters.num_workers = int(workers)
        solver.parameters.random_seed = int(seed + steps)
        st = solver.status_name(solver.solve(m))
        log.debug("LNS step %d: %d free tiles, %d placements, %d rows, %s in %.3fs", steps, len(W),
                  len(sub), len(rr), st, solver.wall_time)
        if st not in ("OPTIMAL", "FEASIBLE"):
            continue
        new_val = float(solver.objective_value)
        stall += 1
        if new_val < old_val - 0.5:
            sol = np.asarray(solver.response_proto.solution, dtype=np.int64)[: len(sub)].astype(bool)
            x[sub] = sol
            chosen = np.flatnonzero(x)
            cur = objective_value(obj, x)
            accepted += 1
            stall = 0
            radius = max(radius0, radius / 1.25)
            if on_solution is not None:
                on_solution(float(cur), time.perf_counter() - t0)
    log.info("LNS: %d steps, %d accepted, objective %d", steps, accepted, cur)
    return np.flatnonzero(x), cur, accepted

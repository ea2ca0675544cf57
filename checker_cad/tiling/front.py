"""A first complete tiling of any domain, quickly: a greedy exact-cover search, then repair.

The global model of Eq. 8 is hard to satisfy at once beyond a few hundred tiles (CP-SAT
searches the whole domain before it has any complete tiling). This module builds one
tiling directly, in two steps:

1. **Greedy depth-first exact cover** (:class:`_Search`, Knuth's Algorithm X with the
   fewest-candidates heuristic, vectorised): the open slice row (a point and one of its
   12 slices, as in the model) with the fewest live placements is covered next, ties
   broken bottom-up (an advancing front), rhombi tried before triangles. A row left with
   no candidate undoes the last choice. The search runs on a node budget: it covers almost
   all of the domain at once, and the deepest partial cover is kept.
2. **Repair** (:func:`_repair`): the tiles near the rows still open are freed and that
   region is re-solved exactly by CP-SAT (every row of the region covered once, the rest
   untouched, triangles minimised for a short time); an infeasible region is grown until it
   is the whole domain, so the result is a complete exact cover whenever one exists.

Triangles are allowed, so both steps rarely get stuck; the first tiling is then improved by
the global CP-SAT search (as a complete hint) and by LNS (:mod:`checker_cad.tiling.model_lns`),
which only ever accept better complete tilings.

Only the P^2 (``coverage="full"``) model is handled: in 4D a point's corner indicator
``X_p`` ties the rows of one point together; 4D problems keep the global search.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.model_lns import _csr, _gather
from checker_cad.tiling.placements import Placements

__all__ = ["FrontStats", "front_tiling"]

log = logging.getLogger("checker_cad.tiling.front")


@dataclass
class FrontStats:
    """Figures of one :func:`front_tiling` run."""

    greedy_tiles: int = 0
    greedy_repairs: int = 0
    open_rows: int = 0
    repairs: int = 0
    seconds: float = 0.0
    triangles: int = 0
    reason: str = ""


class _Search:
    """Greedy exact cover with local repair (module docstring, step 1), vectorised.

    State: the selected placements, the covered rows, the live placements (none of their
    rows covered, not forbidden) and the number of live candidates of every row.
    """

    def __init__(self, pl: Placements, off: NDArray[np.int64], seed: int) -> None:
        self.pl = pl
        T, N = pl.n_placements, pl.n_points
        self.R = R = 12 * N
        self.col_ptr, self.col_rows = _csr(pl.cover_cols, pl.cover_rows, T)
        self.row_ptr, self.row_cols = _csr(pl.cover_rows, pl.cover_cols, R)
        pts = np.repeat(np.arange(N), 12)
        sl = np.tile(np.arange(12), N)
        self.need = ((pl.allowed[pts] >> sl) & 1).astype(bool)
        # ties between equally constrained rows: lowest first (an advancing front)
        y = np.repeat(pl.points[:, 2].astype(np.int64), 12)
        x = np.repeat(pl.points[:, 0].astype(np.int64), 12)
        self.rank = np.empty(R, np.int64)
        self.rank[np.lexsort((x, y))] = np.arange(R)
        self.off = np.zeros(T, bool)
        self.off[np.asarray(off, dtype=np.int64)] = True
        self.rng = np.random.default_rng(seed)
        # choice order at a row: squares, then 60 and 30 degree rhombi, then triangles (a
        # lattice-aligned fill closes most domains), random among equals
        self.pref = np.lexsort((self.rng.random(T), pl.kind))
        self.pos = np.empty(T, np.int64)
        self.pos[self.pref] = np.arange(T)
        cy = pl.points[:, 2].astype(np.int64)[np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])]
        self.t_y = cy.min(axis=1)
        xy = pl.points[:, [0, 2]].astype(float)
        Cn = np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])
        self.t_xy = xy[Cn].mean(axis=1)
        self.row_xy = np.repeat(xy, 12, axis=0)
        self.selected = np.zeros(T, bool)
        self.covered = np.zeros(R, bool)
        self.alive = ~self.off
        self.cnt = np.bincount(pl.cover_rows, weights=self.alive[pl.cover_cols], minlength=R
                               ).astype(np.int64)

    def rows_of(self, ids: NDArray[np.int64]) -> NDArray[np.int64]:
        return _gather(self.col_ptr, self.col_rows, np.asarray(ids, dtype=np.int64))[1]

    def select(self, t: int) -> NDArray[np.int64]:
        """Select placement ``t``; returns the rows whose candidate counts dropped."""
        rows = self.col_rows[self.col_ptr[t]: self.col_ptr[t + 1]]
        self.selected[t] = True
        self.covered[rows] = True
        _, k = _gather(self.row_ptr, self.row_cols, rows)
        k = np.unique(k)
        k = k[self.alive[k]]
        self.alive[k] = False
        kr = self.rows_of(k)
        self.cnt -= np.bincount(kr, minlength=self.R)
        return kr

    def remove(self, ids: NDArray[np.int64]) -> None:
        """Unselect placements ``ids``; placements whose rows are all free again revive."""
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        rows = self.rows_of(ids)
        self.selected[ids] = False
        self.covered[rows] = False
        _, c = _gather(self.row_ptr, self.row_cols, np.unique(rows))
        c = np.unique(c)
        c = c[~self.alive[c] & ~self.off[c]]
        own, cr = _gather(self.col_ptr, self.col_rows, c)
        blocked = np.bincount(np.searchsorted(c, own), weights=self.covered[cr], minlength=len(c)) > 0
        c = c[~blocked]
        self.alive[c] = True
        self.cnt += np.bincount(self.rows_of(c), minlength=self.R)

    def pick_row(self) -> int:
        """The open row with the fewest live candidates (-1: all covered)."""
        open_ = self.need & ~self.covered
        key = np.where(open_, self.cnt * self.R + self.rank, np.iinfo(np.int64).max)
        r = int(key.argmin())
        return r if open_[r] else -1

    def try_row(self, r: int) -> tuple[bool, NDArray[np.int64]]:
        """Cover row ``r`` by the first candidate (in preference order) that leaves every
        open row it touches a candidate. Returns ``(done, conflict rows)``: the rows that
        the rejected candidates would have left without any candidate."""
        c = self.row_cols[self.row_ptr[r]: self.row_ptr[r + 1]]
        c = c[self.alive[c]]
        conflicts = [np.array([r])]
        for t in c[np.argsort(self.pos[c])].tolist():
            kr = self.select(t)
            dead = kr[self.need[kr] & ~self.covered[kr] & (self.cnt[kr] == 0)]
            if len(dead) == 0:
                return True, conflicts[0]
            conflicts.append(dead)
            self.remove(np.array([t]))
        return False, np.unique(np.concatenate(conflicts))

    def free_near(self, rows: NDArray[np.int64], radius: float) -> int:
        """Unselect the tiles within ``radius`` of the points of ``rows``; returns how many."""
        from scipy.spatial import cKDTree

        sel = np.flatnonzero(self.selected)
        if len(sel) == 0:
            return 0
        d = cKDTree(self.row_xy[np.unique(rows // 12) * 12]).query(self.t_xy[sel])[0]
        ids = sel[d <= radius]
        self.remove(ids)
        return int(len(ids))

    def reshuffle(self) -> None:
        """New random choice order among rhombi (and among triangles)."""
        self.pref = np.lexsort((self.rng.random(len(self.pos)), self.pl.is_triangle))
        self.pos[self.pref] = np.arange(len(self.pos))

    def run(self, deadline: float, max_repairs: int) -> tuple[bool, NDArray[np.int64]]:
        """``(complete, tiles)``: greedy steps, and at a dead end the tiles around it freed
        (a wider disc each time the same place fails again); stops after ``max_repairs``
        repairs or at the deadline with the selection so far."""
        fails: dict[tuple[int, int], int] = {}
        steps = repairs = 0
        while True:
            r = self.pick_row()
            if r < 0:
                self.repairs = repairs
                return True, np.flatnonzero(self.selected)
            steps += 1
            if steps % 8 == 0 and time.perf_counter() > deadline:
                break
            done, conflict = self.try_row(r) if self.cnt[r] > 0 else (False, np.array([r]))
            if done:
                continue
            repairs += 1
            if repairs > max_repairs:
                break
            cell = (int(self.row_xy[r, 0] // 8), int(self.row_xy[r, 1] // 8))
            n = fails[cell] = fails.get(cell, 0) + 1
            if n > 2:
                self.reshuffle()
            self.free_near(conflict, 4.0 * 1.3 ** min(n - 1, 14) + 2.0 * self.rng.random())
        self.repairs = repairs
        return False, np.flatnonzero(self.selected)


def _repair(S: _Search, partial: NDArray[np.int64], deadline: float, seed: int,
            fs: FrontStats) -> NDArray[np.int64] | None:
    """Complete a partial cover: free the tiles near the open rows and re-solve that region
    exactly, growing it while it is infeasible (module docstring, step 2)."""
    from scipy.spatial import cKDTree

    pl = S.pl
    covered = np.zeros(S.R, bool)
    _, rows = _gather(S.col_ptr, S.col_rows, partial)
    covered[rows] = True
    open_rows = np.flatnonzero(S.need & ~covered)
    fs.open_rows = int(len(open_rows))
    if len(open_rows) == 0:
        return partial
    xy = pl.points[:, [0, 2]].astype(float)
    P = pl.corners
    cen = np.stack([xy[np.where(P >= 0, P, P[:, :1])][..., k].mean(axis=1) for k in (0, 1)], 1)
    tree = cKDTree(xy[open_rows // 12])
    d_tile = tree.query(cen[partial])[0]
    radius = 6.0
    while time.perf_counter() < deadline - 0.05:
        fs.repairs += 1
        freed = partial[d_tile <= radius]
        keep = partial[d_tile > radius]
        region = np.zeros(S.R, bool)
        region[open_rows] = True
        _, fr = _gather(S.col_ptr, S.col_rows, freed)
        region[fr] = True
        bad = np.bincount(pl.cover_cols, weights=~region[pl.cover_rows],
                          minlength=pl.n_placements) > 0
        cand = np.flatnonzero(~bad & ~S.off)
        if deadline - time.perf_counter() < len(cand) / 15000.0 + 0.2:
            break  # no time to build and solve this region
        status, sol = _solve_region(S, cand, np.flatnonzero(region), deadline, seed + fs.repairs)
        log.debug("repair %d: radius %.0f, %d freed tiles, %d candidates: %s", fs.repairs,
                  radius, len(freed), len(cand), status)
        if sol is not None:
            return np.sort(np.concatenate([keep, cand[sol]]))
        if len(keep) == 0 and status == "INFEASIBLE":
            fs.reason = "infeasible"
            return None
        radius *= 1.7
    fs.reason = fs.reason or "time limit"
    return None


def _solve_region(S: _Search, cand: NDArray[np.int64], rows: NDArray[np.int64], deadline: float,
                  seed: int) -> tuple[str, NDArray[np.int64] | None]:
    """Exactly cover ``rows`` with placements ``cand`` (all their rows lie in ``rows``)."""
    from ortools.sat.python import cp_model

    from checker_cad.tiling.model import run_solver

    owner, r = _gather(S.col_ptr, S.col_rows, cand)
    local = np.searchsorted(cand, owner)
    o = np.lexsort((local, r))
    r, local = r[o], local[o]
    ur, start = np.unique(r, return_index=True)
    if len(ur) < len(rows):
        return "INFEASIBLE", None  # a row of the region has no candidate
    m = cp_model.CpModel()
    proto = m.proto
    for _ in range(len(cand)):
        proto.variables.add().domain.extend([0, 1])
    lists = local.tolist()
    for a, b in zip(start.tolist(), np.append(start[1:], len(r)).tolist()):
        proto.constraints.add().exactly_one.literals.extend(lists[a:b])
    # decisions bottom-up, rhombi before triangles at the same height: a depth-first fill
    # with CP-SAT's propagation and clause learning, stopped at its first cover
    pl = S.pl
    order = np.lexsort((S.pos[cand], S.t_y[cand]))
    ds = proto.search_strategy.add()
    ds.variables.extend(order.tolist())
    ds.variable_selection_strategy = cp_model.CHOOSE_FIRST
    ds.domain_reduction_strategy = cp_model.SELECT_MAX_VALUE
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.max_time_in_seconds = float(max(0.05, min(2.0 + len(cand) / 4000, deadline - time.perf_counter())))
    prm.num_workers = 1
    prm.random_seed = int(seed)
    # lean: presolve costs seconds on these exact covers and gains nothing, nor does the LP
    prm.cp_model_presolve = False
    prm.linearization_level = 0
    prm.symmetry_level = 0
    prm.search_branching = cp_model.FIXED_SEARCH
    prm.stop_after_first_solution = True
    del pl
    name = run_solver(solver, m)
    if name not in ("OPTIMAL", "FEASIBLE"):
        return name, None
    sol = np.asarray(solver.response_proto.solution, dtype=np.int64)
    return name, np.flatnonzero(sol[: len(cand)])


def front_tiling(
    pl: Placements,
    *,
    deadline: float,
    off: NDArray[np.int64] | None = None,
    seed: int = 0,
    max_nodes: int | None = None,
) -> tuple[NDArray[np.int64] | None, FrontStats]:
    """A complete tiling of ``pl``'s domain (module docstring).

    Parameters
    ----------
    pl : Placements
        P^2 placements (``coverage="full"``), triangles included for robustness.
    deadline : float
        ``time.perf_counter()`` value at which to give up.
    off : (k,) int64, optional
        Placements that must not be used.
    max_nodes : int, optional
        Node budget of the greedy search (default: twice the number of points, plus 500).

    Returns
    -------
    chosen : (t,) int64 or None
        Placement ids of a complete tiling; None when the deadline came first or the domain
        has no tiling with these placements.
    stats : FrontStats
    """
    t0 = time.perf_counter()
    fs = FrontStats()
    if pl.coverage != "full":
        fs.reason = "4D placements"
        return None, fs
    S = _Search(pl, off if off is not None else np.zeros(0, np.int64), seed)
    budget = max_nodes if max_nodes is not None else pl.n_points // 40 + 20
    complete, tiles = S.run(deadline, budget)
    fs.greedy_repairs = S.repairs
    fs.greedy_tiles = int(len(tiles))
    chosen = tiles if complete else _repair(S, tiles, deadline, seed, fs)
    fs.seconds = time.perf_counter() - t0
    if chosen is not None:
        fs.triangles = int(pl.is_triangle[chosen].sum())
        log.info("first tiling: %d tiles (%d greedy, %d open rows repaired in %d steps), "
                 "%d triangles, %.2f s", len(chosen), fs.greedy_tiles, fs.open_rows, fs.repairs,
                 fs.triangles, fs.seconds)
    return chosen, fs

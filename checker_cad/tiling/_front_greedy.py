"""The greedy pass of :func:`checker_cad.tiling.front.front_tiling`: exact cover, no look-ahead.

Knuth's Algorithm X with the fewest-candidates heuristic, vectorised: the open slice row (a
point and one of its 12 slices, as in the model) with the fewest live placements is covered
next, ties broken bottom-up, squares before the other rhombi before triangles. A row left with
no candidate frees the tiles around it (a wider disc each time the same place fails) and the
search goes on, for a small budget of such repairs. On lattice-aligned domains (facades, the
letters of a 0/90 degree alphabet) it fills everything at once, squares first: 846 tiles in
7 s, 3,384 in 29 s. On curved outlines it dies after 20-150 tiles; then the sweep of
:mod:`checker_cad.tiling.front` starts afresh.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.model_lns import _csr, _gather
from checker_cad.tiling.placements import Placements

__all__ = ["GreedyCover"]


class GreedyCover:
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

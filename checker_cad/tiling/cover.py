"""A first complete tiling by depth-first exact cover with local restarts.

Why the earlier first tilings failed on curved outlines
-------------------------------------------------------
Measured on ``blob_hole.svg`` at 80 edges (1,895 points, 30,689 placements): the domain is
tileable (the exact cover of every bottom-up prefix up to mid-height is found from scratch
in 0.2-7 s), and the exact-area test holds for the remaining region after every window of
the sweep (``p >= 0``, ``q >= 2 * zone bound``), yet the sweep of
:mod:`checker_cad.tiling.front` keeps meeting INFEASIBLE windows (y = -13, -6, -1, 10 of
-27..27, with and without the hole): its committed front, a ragged line of 30 degree
spikes, has no local completion 1-4 rows higher, and every re-solve of a grown window is a
CP-SAT search of 1-20 s. The greedy cover dies for the same reason after 20-150 tiles.
Dead ends are local; what the two lacked is a search that can afford to undo and retry
thousands of times.

The search
----------
:func:`checker_cad.tiling._cover_dfs.dfs_cover`, a compiled Algorithm X: the open slice row
with the fewest live placements is covered next (ties bottom-up, left to right), rhombi
before triangles, with forward checking (a placement that leaves any open row without a
candidate is undone at once), chronological backtracking and a node budget. A run that
spends its budget returns its deepest partial tiling and the row it could not cover; the
next run keeps that partial tiling except the tiles within a radius of the stuck row, and
searches again with a new random order among equal placements. The radius grows where
the search gets stuck again, so a dead front is eventually dismantled as far as needed;
a run without fixed tiles that exhausts its tree proves the domain has no tiling.

Every run is deterministic for a seed (node budgets, no clock inside the search); the
deadline only stops the loop between runs.

Beyond ~120 tiles and on domains with holes the first tiling now comes from
:mod:`checker_cad.tiling.divide`, which cuts the domain into pieces of ~120 tiles along
exact lattice paths and runs this search on each piece (where it is fast).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.placements import Placements

__all__ = ["CoverStats", "dfs_tiling", "warm_up"]

log = logging.getLogger("checker_cad.tiling.cover")


@dataclass
class CoverStats:
    """Figures of one :func:`dfs_tiling` run.

    Attributes
    ----------
    runs : int
        Depth-first searches (the first, then one per local restart).
    nodes : int
        Placements tried over all runs.
    seconds : float
    triangles : int
        Triangles of the complete tiling (0 when there is none).
    reason : str
        ``""`` on success, ``"infeasible"`` (proven) or ``"budget"`` (deadline or
        ``max_runs`` first).
    """

    runs: int = 0
    nodes: int = 0
    seconds: float = 0.0
    triangles: int = 0
    reason: str = ""


def warm_up() -> None:
    """Compile the depth-first kernel in the background (:func:`._cover_dfs.warm_up`)."""
    from checker_cad.tiling._cover_dfs import warm_up as start

    start()


class _Incidence:
    """The slice incidence of a P^2 placement set as CSR, the needed rows in scan order and
    the placements' centroids (for the local restarts)."""

    def __init__(self, pl: Placements) -> None:
        from checker_cad.tiling.model_lns import _csr

        T, N = pl.n_placements, pl.n_points
        cols = pl.cover_cols.astype(np.int64)
        rows = pl.cover_rows.astype(np.int64)
        self.col_ptr, self.col_rows = _csr(cols, rows, T)
        self.row_ptr, self.row_cols = _csr(rows, cols, 12 * N)
        pts = np.repeat(np.arange(N), 12)
        sl = np.tile(np.arange(12), N)
        self.need = ((pl.allowed[pts] >> sl) & 1).astype(bool)
        xy = pl.points[:, [0, 2]].astype(np.float64)
        r = np.flatnonzero(self.need)
        self.scan = r[np.lexsort((sl[r], xy[pts[r], 0], xy[pts[r], 1]))]
        C = np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])
        self.centre = xy[C].mean(axis=1)
        self.size = np.diff(self.col_ptr)  # rows a placement covers
        self.n_need = int(self.need.sum())
        self.point_xy = xy


class _Restarts:
    """The local restarts of :func:`dfs_tiling`: the largest partial cover met, where it got
    stuck, how often, and each run's placement order."""

    def __init__(self, inc: _Incidence, kind: NDArray[np.int8], seed: int, radius: float,
                 shuffle: float) -> None:
        self.inc, self.radius, self.shuffle = inc, radius, shuffle
        self.kind = kind.astype(np.int64)
        self.rng = np.random.default_rng(seed)
        self.fixed = np.zeros(len(kind), bool)
        self.best, self.best_n, self.where = self.fixed.copy(), -1, np.zeros(2)
        self.fails: dict[tuple[int, int], int] = {}

    def order(self, first: bool) -> NDArray[np.int64]:
        """Placement preferences: squares, 60 and 30 degree rhombi, triangles, random among
        equals; after the first run ``shuffle`` of the placements get a random kind rank."""
        T = len(self.kind)
        k = self.kind.copy()
        if not first:
            flip = self.rng.random(T) < self.shuffle
            k[flip] = self.rng.integers(0, 4, int(flip.sum()))
        pref = np.empty(T, np.int64)
        pref[np.lexsort((self.rng.random(T), k))] = np.arange(T)
        return pref

    def restart(self, partial: NDArray[np.bool_] | None, stuck: int) -> None:
        """Keep the larger of ``partial`` (None: the fixed tiles were dead) and the best
        partial cover; fix it except a disc around where it got stuck, wider each time."""
        inc = self.inc
        n_now = int(inc.size[partial].sum()) if partial is not None else -1  # rows covered
        if n_now > self.best_n and stuck >= 0:
            self.best, self.best_n, self.where = partial, n_now, inc.point_xy[stuck // 12]
        cell = (int(self.where[0] // 6), int(self.where[1] // 6))
        n = self.fails[cell] = self.fails.get(cell, 0) + 1
        r = self.radius * 1.15 ** min(n - 1, 12)
        self.fixed = self.best & (np.hypot(*(inc.centre - self.where).T) > r)
        log.debug("restart: partial %d rows (best %d), stuck at %s, radius %.1f, keep %d",
                  n_now, self.best_n, self.where, r, int(self.fixed.sum()))

    @property
    def share(self) -> float:
        """Per cent of the needed rows the best partial cover covers."""
        return 100.0 * max(self.best_n, 0) / max(self.inc.n_need, 1)


def dfs_tiling(
    pl: Placements,
    *,
    deadline: float,
    off: NDArray[np.int64] | None = None,
    seed: int = 0,
    node_budget: int = 4000,
    radius: float = 5.0,
    max_runs: int | None = None,
    shuffle: float = 0.1,
    on_progress: Callable[[str], None] | None = None,
) -> tuple[NDArray[np.int64] | None, CoverStats]:
    """A complete tiling of ``pl``'s domain (module docstring), or None.

    Parameters
    ----------
    pl : Placements
        P^2 placements (``coverage="full"``); with triangles the search rarely needs to undo.
    deadline : float
        ``time.perf_counter()`` value after which no new run starts (a run is never cut:
        its node budget is fixed, so the result depends on the seed, not on the load).
    off : (k,) int64, optional
        Placements that must not be used.
    seed : int
        Seed of the random order among equally preferred placements.
    node_budget : int
        Placements one run tries before it restarts locally.
    radius : float
        First radius (P^2 units, about one per half edge) of the tiles freed around the
        stuck row; x1.4 each time the search gets stuck in the same place.
    max_runs : int, optional
        Bound on the runs (a deterministic budget for tests).
    shuffle : float
        Share of the placements whose kind rank is drawn at random in each run after the
        first (which keeps squares, 60 and 30 degree rhombi, triangles in this order).
    on_progress : callable(text), optional
        Called after every run with the share of the domain covered so far.

    Returns
    -------
    chosen : (t,) int64 or None
        Placement ids of a complete tiling.
    stats : CoverStats
    """
    from checker_cad.tiling._cover_dfs import BUDGET, DONE, dfs_cover

    t0 = time.perf_counter()
    cs = CoverStats()
    if pl.coverage != "full":
        cs.reason = "4D placements"
        return None, cs
    inc = _Incidence(pl)
    off_mask = np.zeros(pl.n_placements, bool)
    if off is not None:
        off_mask[np.asarray(off, dtype=np.int64)] = True
    st = _Restarts(inc, pl.kind, seed, radius, shuffle)
    while max_runs is None or cs.runs < max_runs:
        if cs.runs and time.perf_counter() >= deadline:
            break
        # every run gets the same node budget (no clock inside: the runs' results depend on
        # the seed only; the deadline can only stop the loop between runs)
        code, chosen, nodes, stuck = dfs_cover(inc.col_ptr, inc.col_rows, inc.row_ptr,
                                               inc.row_cols, inc.need, inc.scan,
                                               st.order(first=cs.runs == 0), off_mask,
                                               node_budget, fixed=st.fixed)
        cs.runs += 1
        cs.nodes += nodes
        if code == DONE:
            ids = np.flatnonzero(chosen)
            cs.triangles = int(pl.is_triangle[ids].sum())
            cs.seconds = time.perf_counter() - t0
            log.info("first tiling: depth-first cover, %d tiles, %d triangles, %d runs, "
                     "%d nodes, %.2f s", len(ids), cs.triangles, cs.runs, cs.nodes, cs.seconds)
            return ids, cs
        if not st.fixed.any() and code != BUDGET:
            cs.reason = "infeasible"
            break
        st.restart(chosen if code == BUDGET else None, stuck)
        if on_progress is not None:
            on_progress(f"depth-first run {cs.runs}, {st.share:.0f} % covered at best")
    cs.seconds = time.perf_counter() - t0
    cs.reason = cs.reason or "budget"
    log.info("first tiling: depth-first cover stopped (%s) after %d runs, %.2f s", cs.reason,
             cs.runs, cs.seconds)
    return None, cs

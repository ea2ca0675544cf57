"""A first complete tiling of any domain, quickly: a bottom-up sweep of exact CP-SAT windows.

Why not one model, why not a greedy front
-----------------------------------------
The global model of Eq. 8 is hard to satisfy at once beyond a few hundred tiles: CP-SAT
searches the whole domain before it has any complete tiling. A greedy exact cover (the
fewest-candidates row first, Knuth's Algorithm X) has the opposite problem: it commits
tiles without looking ahead, its front turns ragged and it dies in a dead end after 20-150
tiles on curved outlines (measured on the letter / blob / facade outlines at 80 edges),
and repairing a big ragged hole costs as much as the global model.

The sweep
---------
The domain is swept bottom-up (P^2 y) in **windows**. A window holds the lowest open slice
rows (about ``window_points`` points of them, the *target*) plus a *look-ahead* band of
height ``lookahead`` above it. One small CP-SAT model covers the target and look-ahead rows
exactly once (rows higher up at most once) with the live placements (none of their rows
covered yet, not forbidden) that start below the look-ahead's top, minimising triangles
for a short deterministic time. Only the chosen tiles whose centroid lies in the target are
committed; the look-ahead rows merely prove that what is left above can still be covered
locally, which is what keeps the front from walking into a dead end.

A window that is infeasible (or not solved within its limit) **backtracks**: the committed
tiles within ``back`` of the window's bottom are freed, and the window and ``back`` grow
(x1.6 each time the sweep fails again, shrinking back after successes). A window that has
grown to the whole domain with nothing committed is the global model: its INFEASIBLE is a
proof that the domain has no tiling with these placements. So the sweep always ends with
a complete exact cover when one exists, the time allowing; on the outlines above it needs
no backtracking at all in most windows.

Before the sweep, the compiled depth-first cover of the whole domain with local restarts
(:func:`checker_cad.tiling.cover.dfs_tiling`, fewest-candidates row first, squares first)
gets ``SweepParams.first_dfs`` of the time (curved outlines of a few hundred tiles in
0.1-5 s), then a greedy exact cover (:mod:`checker_cad.tiling._front_greedy`) a small
budget: on lattice-aligned domains it fills everything in seconds, squares first; on curved
outlines it stalls early and the sweep starts afresh. The sweep's windows are solved by the
same depth-first search first (node budget ``dfs_per_placement`` per candidate, capped by
the time left), CP-SAT only when that budget runs out. A stage's cover that the caller
refuses (``accept``: a P^2 cover of a domain with holes that does not lift) hands over to
the next stage.

Triangles are allowed, so windows rarely fail; the first tiling is then improved by the
global CP-SAT search (as a complete hint) and by LNS (:mod:`checker_cad.tiling.model_lns`),
which only ever accept better complete tilings. Every window runs on one worker with a
deterministic time limit (``det_per_placement``), so for a given seed the sweep is
repeatable on any machine load.

Domains with holes or more than ~120 tiles get the divide-and-conquer first tiling of
:mod:`checker_cad.tiling.divide` before this chain (called by the solver, not from here).

Only the P^2 (``coverage="full"``) model is handled: in 4D a point's corner indicator
``X_p`` ties the rows of one point together; 4D problems keep the global search.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.model_lns import _csr, _gather
from checker_cad.tiling.placements import Placements

__all__ = ["FrontStats", "SweepParams", "front_tiling"]

log = logging.getLogger("checker_cad.tiling.front")

#: depth-first nodes per second before any is measured (5,300 at 30k placements on the 2
#: shared cores at load 8): caps a window's node budget by the time left, since the compiled
#: search has no clock; later windows use the rate measured on the previous one
_NODES_PER_SECOND = 5_000


@dataclass
class FrontStats:
    """Figures of one :func:`front_tiling` run.

    Attributes
    ----------
    greedy_tiles : int
        Tiles of the greedy pass (all of them when it completed the cover).
    windows : int
        CP-SAT window solves of the sweep (successful and failed).
    backtracks : int
        Windows that failed and freed committed tiles.
    max_window : int
        Largest number of candidate placements in one window.
    seconds : float
    triangles : int
        Triangles of the complete tiling (0 when there is none).
    reason : str
        ``""`` on success, ``"infeasible"`` (proven: the whole domain has no tiling) or
        ``"time limit"``.
    dfs_runs : int
        Runs of the depth-first cover of the whole domain (first stage).
    dfs_windows : int
        Windows the depth-first solver settled (the rest went to CP-SAT).
    stage : str
        Which stage found the tiling: ``"depth-first"``, ``"greedy"`` or ``"sweep"``.
    """

    greedy_tiles: int = 0
    windows: int = 0
    backtracks: int = 0
    max_window: int = 0
    seconds: float = 0.0
    triangles: int = 0
    reason: str = ""
    dfs_runs: int = 0
    dfs_windows: int = 0
    stage: str = ""


@dataclass(frozen=True)
class SweepParams:
    """Knobs of the sweep (module docstring); the defaults are measured on the test outlines.

    Attributes
    ----------
    window_points : int
        Open points in a window's target band.
    lookahead : float
        Height (P^2 units, about one per half edge) of the band above the target that must
        stay coverable.
    back : float
        Height below a failed window whose committed tiles are freed (first failure).
    det_per_placement : float
        CP-SAT deterministic time per candidate placement of a window (plus 0.2).
    dfs_per_placement : float
        Node budget of the depth-first window solver per candidate placement (times the
        attempt); CP-SAT gets the window when the budget is spent.
    first_dfs : float
        Share of the time given first to the depth-first cover of the whole domain with
        local restarts (:func:`checker_cad.tiling.cover.dfs_tiling`), 0 to skip.
    greedy : bool
        First try the greedy cover of :mod:`checker_cad.tiling._front_greedy` (seconds on
        lattice-aligned domains, where the sweep needs more); the sweep runs when it stalls.
    """

    window_points: int = 40
    lookahead: float = 4.0
    back: float = 4.0
    det_per_placement: float = 2e-4
    greedy: bool = True
    dfs_per_placement: float = 3.0
    first_dfs: float = 0.2


class _Sweep:
    """The state of the sweep: committed tiles, covered rows, live placements."""

    def __init__(self, pl: Placements, off: NDArray[np.int64], seed: int, sp: SweepParams) -> None:
        self.pl, self.seed, self.sp = pl, seed, sp
        T, N = pl.n_placements, pl.n_points
        self.R = 12 * N
        self.col_ptr, self.col_rows = _csr(pl.cover_cols, pl.cover_rows, T)
        pts = np.repeat(np.arange(N), 12)
        self.need = ((pl.allowed[pts] >> np.tile(np.arange(12), N)) & 1).astype(bool)
        self.row_y = np.repeat(pl.points[:, 2].astype(np.float64), 12)
        y_of = self.row_y[pl.cover_rows]
        self.t_min = np.full(T, np.inf)
        np.minimum.at(self.t_min, pl.cover_cols, y_of)
        C = np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])
        # decision key of a placement: its lowest row, then the leftmost point there
        x_of = np.repeat(pl.points[:, 0].astype(np.float64), 12)[pl.cover_rows]
        lowest = y_of <= self.t_min[pl.cover_cols]
        t_x = np.full(T, np.inf)
        np.minimum.at(t_x, pl.cover_cols[lowest], x_of[lowest])
        self.t_key = np.stack([self.t_min, t_x, pl.kind.astype(np.float64)], axis=1)
        self.t_cy = pl.points[:, 2].astype(np.float64)[C].mean(axis=1)
        self.off = np.zeros(T, bool)
        self.off[np.asarray(off, dtype=np.int64)] = True
        self.committed = np.zeros(T, bool)
        self.covered = np.zeros(self.R, bool)
        self.alive = ~self.off
        # the depth-first window solver: rows in scan order, squares first (random among equals)
        sl = np.tile(np.arange(12), N)
        self.row_rank = np.empty(self.R, np.int64)
        self.row_rank[np.lexsort((sl, np.repeat(pl.points[:, 0], 12), self.row_y))] = np.arange(self.R)
        self.pref = np.empty(T, np.int64)
        self.pref[np.lexsort((np.random.default_rng(seed).random(T), pl.kind))] = np.arange(T)
        self.dfs_solved = 0
        self.rate = float(_NODES_PER_SECOND)

    def refresh(self) -> None:
        """Covered rows and live placements from the committed tiles."""
        pl = self.pl
        sel = self.committed[pl.cover_cols]
        self.covered[:] = False
        self.covered[pl.cover_rows[sel]] = True
        hit = np.bincount(pl.cover_cols, weights=self.covered[pl.cover_rows],
                          minlength=pl.n_placements) > 0
        self.alive = ~self.off & ~hit & ~self.committed

    def window(self, scale: float) -> tuple[float, float, float] | None:
        """``(bottom, target top, look-ahead top)`` of the next window (None: all covered)."""
        open_ = self.need & ~self.covered
        if not open_.any():
            return None
        ys = np.sort(self.row_y[open_])
        # the target holds about window_points open points (up to 12 open rows each)
        k = min(len(ys) - 1, int(self.sp.window_points * 12 * scale))
        y_lo = float(ys[0])
        y_hi = float(max(ys[k], y_lo + 2.0)) + 1e-9
        return y_lo, y_hi, y_hi + self.sp.lookahead * scale

    def solve(self, y_hi: float, y_look: float, deadline: float, attempt: int
              ) -> tuple[str, NDArray[np.int64] | None, int]:
        """Solve one window: ``(status, chosen placement ids, candidates)``."""
        pl = self.pl
        cand = np.flatnonzero(self.alive & (self.t_min < y_look))
        owner, rows = _gather(self.col_ptr, self.col_rows, cand)
        open_ = self.need & ~self.covered
        must = open_ & (self.row_y < y_look)
        hit = np.zeros(self.R, bool)
        hit[rows] = True
        if (must & ~hit).any():
            return "INFEASIBLE", None, len(cand)  # an open row no live placement covers
        left = deadline - time.perf_counter()
        if left <= 0.02:
            return "UNKNOWN", None, len(cand)
        t_dfs = time.perf_counter()
        status, sol, nodes = _dfs_window(
            cand, owner, rows, must, self.row_rank, self.pref,
            budget=int(min(self.sp.dfs_per_placement * len(cand) * (1 + attempt), left * self.rate)))
        # the search has no clock: the next budgets follow the speed measured here
        self.rate = 0.8 * max(nodes, 1) / max(time.perf_counter() - t_dfs, 1e-3)
        if status != "UNKNOWN":
            self.dfs_solved += 1
            return status, None if sol is None else cand[sol], len(cand)
        left = deadline - time.perf_counter()
        if left <= 0.02:
            return "UNKNOWN", None, len(cand)
        status, sol = _solve_window(cand, owner, rows, must, pl.is_triangle[cand], self.t_key[cand],
                                    det=0.2 + self.sp.det_per_placement * len(cand) * (1 + attempt),
                                    seconds=left, seed=self.seed + attempt)
        return status, None if sol is None else cand[sol], len(cand)

    def commit(self, chosen: NDArray[np.int64], y_hi: float, complete: bool) -> int:
        """Commit the chosen tiles inside the target band (all when ``complete``)."""
        keep = chosen if complete else chosen[self.t_cy[chosen] < y_hi]
        if len(keep) == 0:  # a target band thinner than a tile: commit its lowest tiles
            keep = chosen[self.t_min[chosen] <= self.t_min[chosen].min()]
        self.committed[keep] = True
        self.refresh()
        return len(keep)

    def free_above(self, y: float) -> int:
        """Free the committed tiles whose centroid lies above ``y``; returns how many."""
        ids = np.flatnonzero(self.committed & (self.t_cy >= y))
        self.committed[ids] = False
        self.refresh()
        return len(ids)


def _dfs_window(cand: NDArray[np.int64], owner: NDArray[np.int64], rows: NDArray[np.int64],
                must: NDArray[np.bool_], row_rank: NDArray[np.int64], pref: NDArray[np.int64], *,
                budget: int) -> tuple[str, NDArray[np.int64] | None, int]:
    """The window of :func:`_solve_window` by the compiled depth-first exact cover
    (:mod:`checker_cad.tiling._cover_dfs`): fewest candidates first, squares first.

    Returns
    -------
    status : {"FEASIBLE", "INFEASIBLE", "UNKNOWN"}
        INFEASIBLE is a proof (the whole tree was searched); UNKNOWN: ``budget`` spent.
    chosen : (t,) int64 or None
        Indices into ``cand``.
    nodes : int
        Placements tried.
    """
    from checker_cad.tiling._cover_dfs import DONE, EXHAUSTED, dfs_cover

    local = np.searchsorted(cand, owner)
    ur, rl = np.unique(rows, return_inverse=True)
    cp, cr = _csr(local, rl, len(cand))
    rp, rc = _csr(rl, local, len(ur))
    need = must[ur]
    nr = np.flatnonzero(need)
    scan = nr[np.argsort(row_rank[ur[nr]])]
    code, chosen, nodes, _ = dfs_cover(cp, cr, rp, rc, need, scan, pref[cand],
                                       np.zeros(len(cand), bool), max(200, budget))
    if code == DONE:
        return "FEASIBLE", np.flatnonzero(chosen), nodes
    return ("INFEASIBLE", None, nodes) if code == EXHAUSTED else ("UNKNOWN", None, nodes)


def _solve_window(cand: NDArray[np.int64], owner: NDArray[np.int64], rows: NDArray[np.int64],
                  must: NDArray[np.bool_], tri: NDArray[np.bool_], key: NDArray[np.float64], *, det: float, seconds: float,
                  seed: int) -> tuple[str, NDArray[np.int64] | None]:
    """Exact cover of the ``must`` rows (at most once elsewhere) by the candidates.

    Parameters
    ----------
    cand : (c,) int64
        Candidate placement ids.
    owner, rows : (m,) int64
        The (placement, row) incidences of the candidates.
    must : (R,) bool
        Rows to cover exactly once.
    tri : (c,) bool
        Which candidates are triangles (tried last).
    key : (c, 3) float64
        Decision key of each candidate: its lowest row's y, the leftmost x there, its kind.
    det, seconds : float
        CP-SAT deterministic and wall-clock limits.

    Returns
    -------
    status : str
    chosen : (t,) int64 or None
        Indices into ``cand``.
    """
    from ortools.sat.python import cp_model

    from checker_cad.tiling.model import run_solver

    local = np.searchsorted(cand, owner)
    o = np.lexsort((local, rows))
    r, local = rows[o], local[o]
    ur, start = np.unique(r, return_index=True)
    ends = np.append(start[1:], len(r))
    m = cp_model.CpModel()
    proto = m.proto
    for _ in range(len(cand)):
        proto.variables.add().domain.extend([0, 1])
    lists = local.tolist()
    exact = must[ur].tolist()
    for a, b, ex in zip(start.tolist(), ends.tolist(), exact):
        if ex:
            proto.constraints.add().exactly_one.literals.extend(lists[a:b])
        elif b - a > 1:
            proto.constraints.add().at_most_one.literals.extend(lists[a:b])
    # decisions bottom-up, then left to right, rhombi before triangles at the same corner: a
    # depth-first fill with CP-SAT's propagation and clause learning, stopped at its first
    # cover (measured: squares first, as in the greedy pass, costs 5x more conflicts on
    # curved outlines; an integer "which candidate" per row with the fewest-candidates rule
    # is 10x slower still; CP-SAT's other branchings and presolve change little: the cost
    # grows like candidates^1.5, 0.12 deterministic s at 850 candidates, 0.48 at 2,300)
    order = np.lexsort((tri, key[:, 1], key[:, 0]))
    ds = proto.search_strategy.add()
    ds.variables.extend(order.tolist())
    ds.variable_selection_strategy = cp_model.CHOOSE_FIRST
    ds.domain_reduction_strategy = cp_model.SELECT_MAX_VALUE
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.num_workers = 1
    prm.random_seed = int(seed)
    prm.max_deterministic_time = float(det)
    prm.max_time_in_seconds = float(max(0.02, seconds))
    prm.stop_after_first_solution = True
    prm.search_branching = cp_model.FIXED_SEARCH
    # lean: presolve costs more than it gains on these small exact covers, as does the LP
    prm.cp_model_presolve = False
    prm.linearization_level = 0
    prm.symmetry_level = 0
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
    params: SweepParams | None = None,
    max_windows: int | None = None,
    accept: Callable[[NDArray[np.int64]], bool] | None = None,
    on_progress: Callable[[str], None] | None = None,
) -> tuple[NDArray[np.int64] | None, FrontStats]:
    """A complete tiling of ``pl``'s domain by the sweep of the module docstring.

    Parameters
    ----------
    pl : Placements
        P^2 placements (``coverage="full"``), triangles included for robustness.
    deadline : float
        ``time.perf_counter()`` value at which to give up.
    off : (k,) int64, optional
        Placements that must not be used.
    seed : int
        CP-SAT seed of the windows.
    params : SweepParams, optional
    max_windows : int, optional
        Bound on the window solves (a deterministic budget for tests); default unbounded.
    accept : callable, optional
        ``accept(ids)`` tells whether a complete cover is usable (e.g. whether a P^2 cover
        of a domain with holes lifts); a stage whose cover is refused hands over to the next.

    Returns
    -------
    chosen : (t,) int64 or None
        Placement ids of a complete tiling; None when the deadline (or ``max_windows``)
        came first or the domain has no tiling with these placements (``reason``).
    stats : FrontStats
    """
    t0 = time.perf_counter()
    fs = FrontStats()
    if pl.coverage != "full":
        fs.reason = "4D placements"
        return None, fs
    sp = params or SweepParams()
    off = off if off is not None else np.zeros(0, np.int64)
    if sp.first_dfs > 0:
        ids = _dfs_first(pl, off, seed, t0, deadline, sp, max_windows, accept, on_progress, fs)
        if ids is not None or fs.reason == "infeasible":
            return ids, fs
    if sp.greedy:
        ids = _greedy_first(pl, off, seed, t0, deadline, fs)
        if ids is not None and _usable(ids, accept, "greedy"):
            return ids, fs
    S = _Sweep(pl, off, seed, sp)
    scale, fails, hold = 1.0, 0, -np.inf
    y_top = float(S.row_y[S.need].max()) if S.need.any() else 0.0
    while True:
        win = S.window(scale)
        if win is None:
            break
        if time.perf_counter() >= deadline or (max_windows is not None and fs.windows >= max_windows):
            fs.reason = "time limit"
            break
        y_lo, y_hi, y_look = win
        if y_lo < hold:  # after a backtrack: one window through the whole failed band
            y_hi = max(y_hi, hold)
            y_look = max(y_look, hold + sp.lookahead)
        fs.windows += 1
        if on_progress is not None:
            on_progress(f"sweep at height {y_lo:.0f} of {y_top:.0f}, window {fs.windows}, "
                        f"{int(S.committed.sum())} tiles")
        status, chosen, n_cand = S.solve(y_hi, y_look, deadline, fails)
        fs.max_window = max(fs.max_window, n_cand)
        if chosen is not None:
            S.commit(chosen, y_hi, complete=y_look > y_top)
            if y_hi >= hold:
                fails, scale = max(0, fails - 1), max(1.0, scale / 1.6)
            continue
        if y_look > y_top and not S.committed.any() and status == "INFEASIBLE":
            fs.reason = "infeasible"  # the whole domain in one model: a proof
            break
        fails += 1
        fs.backtracks += 1
        scale *= 1.6
        hold = max(hold, y_look)
        freed = S.free_above(y_lo - sp.back * 1.6 ** (fails - 1))
        log.debug("window at y %.0f: %s (%d candidates), freed %d tiles, scale %.2f",
                  y_lo, status, n_cand, freed, scale)
    return _swept(pl, S, fs, t0)


def _dfs_first(pl: Placements, off: NDArray[np.int64], seed: int, t0: float, deadline: float,
               sp: SweepParams, max_runs: int | None,
               accept: Callable[[NDArray[np.int64]], bool] | None,
               on_progress: Callable[[str], None] | None, fs: FrontStats) -> NDArray[np.int64] | None:
    """The depth-first cover of the whole domain (:func:`checker_cad.tiling.cover.dfs_tiling`)
    for ``sp.first_dfs`` of the time; its tiling when usable, else None (``fs.reason`` is
    ``"infeasible"`` when it proved that there is none)."""
    from checker_cad.tiling.cover import dfs_tiling

    ids, cs = dfs_tiling(pl, deadline=t0 + sp.first_dfs * (deadline - t0), off=off, seed=seed,
                         max_runs=max_runs, on_progress=on_progress)
    fs.dfs_runs = cs.runs
    if cs.reason == "infeasible" or (ids is not None and _usable(ids, accept, "depth-first")):
        fs.stage, fs.reason = "depth-first", cs.reason
        fs.seconds, fs.triangles = time.perf_counter() - t0, cs.triangles
        return ids
    return None


def _usable(ids: NDArray[np.int64], accept: Callable[[NDArray[np.int64]], bool] | None,
            stage: str) -> bool:
    """Whether a stage's complete cover passes ``accept`` (logged when it does not)."""
    if accept is None or accept(ids):
        return True
    log.info("first tiling: the %s cover was refused (it does not lift); next stage", stage)
    return False


def _greedy_first(pl: Placements, off: NDArray[np.int64], seed: int, t0: float, deadline: float,
                  fs: FrontStats) -> NDArray[np.int64] | None:
    """Try the greedy cover first, in at most a quarter of the time left.

    Parameters
    ----------
    pl : Placements
        P^2 placements.
    off : (k,) int64
        Placements that must not be used.
    seed : int
        The cover's seed.
    t0, deadline : float
        ``time.perf_counter()`` at the start and at the deadline.
    fs : FrontStats
        Updated: ``greedy_tiles``, and ``seconds`` / ``triangles`` on success.

    Returns
    -------
    (t,) int64 or None
        A complete tiling's placement ids, None when the cover stalled (sweep then).
    """
    from checker_cad.tiling._front_greedy import GreedyCover

    G = GreedyCover(pl, off, seed)
    # a quarter of the time at most: on curved outlines the sweep needs the rest
    done, ids = G.run(t0 + 0.25 * (deadline - t0), pl.n_points // 40 + 20)
    fs.greedy_tiles = len(ids)
    if done:
        fs.stage = "greedy"
        fs.seconds = time.perf_counter() - t0
        fs.triangles = int(pl.is_triangle[ids].sum())
        log.info("first tiling: greedy, %d tiles, %d triangles, %.2f s", len(ids), fs.triangles,
                 fs.seconds)
        return ids
    log.info("first tiling: the greedy cover stalled after %d tiles; sweeping", len(ids))
    return None


def _swept(pl: Placements, S: _Sweep, fs: FrontStats,
           t0: float) -> tuple[NDArray[np.int64] | None, FrontStats]:
    """The sweep's outcome: its committed tiles, or None with ``fs.reason``.

    Parameters
    ----------
    pl : Placements
        The placements swept.
    S : _Sweep
        The finished sweep.
    fs : FrontStats
        Its statistics; ``seconds`` and ``triangles`` are set here.
    t0 : float
        ``time.perf_counter()`` at the start of :func:`front_tiling`.

    Returns
    -------
    chosen : (t,) int64 or None
    stats : FrontStats
    """
    fs.seconds = time.perf_counter() - t0
    fs.dfs_windows = S.dfs_solved
    if fs.reason:
        log.info("first tiling: none (%s) after %d windows, %.2f s", fs.reason, fs.windows, fs.seconds)
        return None, fs
    chosen = np.flatnonzero(S.committed)
    fs.stage = "sweep"
    fs.triangles = int(pl.is_triangle[chosen].sum())
    log.info("first tiling: %d tiles, %d triangles, %d windows (%d backtracks), %.2f s",
             len(chosen), fs.triangles, fs.windows, fs.backtracks, fs.seconds)
    return chosen, fs

"""Triangle reduction by windows on triangle pairs: annihilate near pairs, move far ones.

Why
---
The cuts of :mod:`checker_cad.tiling.divide` leave triangles along the cut lines, and the
random-disc LNS of :mod:`checker_cad.tiling.model_lns` rarely meets two of them in one
window; its windows of thousands of placements also rarely solve in their second on a
loaded machine (measured: 76 triangles against a bound of 2 at 1,355 tiles after 30 s).

Zone balance (:mod:`checker_cad.tiling.bounds`): a triangle has the balance ``+v0``,
``+v1``, ``-v0`` or ``-v1``, and a region can lose triangles only in sets whose balances
cancel. So triangles go in *pairs of opposite balance*:

* **annihilate**: a pair closer than ``2 * radius`` gets one window, the disc around both;
  CP-SAT re-covers the window's rows exactly with the fewest triangles (the window's exact
  area rows kept, the current tiles as hint);
* **move**: a farther triangle gets a disc of ``radius`` around it, re-covered with the
  same number of triangles or fewer, and among those the ones of its balance as near its
  partner as possible (a distance potential under a weight that keeps the triangle count
  first). The pair walks together and then annihilates.

A step is accepted only when it lowers ``(triangles, potential)`` lexicographically, so
every state is a complete exact cover. Each CP-SAT call is bounded by a deterministic time
(work, not clock) besides a wall-clock cap, with one worker and a fixed seed, so a run is
reproducible for a seed while the cap is not reached; the deadline stops it between steps.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.placements import SHAPE_DIRS, Placements

__all__ = ["TriangleLnsStats", "triangle_balance", "triangle_lns"]

log = logging.getLogger("checker_cad.tiling.triangle_lns")


def triangle_balance(pl: Placements) -> NDArray[np.int64]:
    """``(T, 2)`` zone balance ``(k0, k1)`` of every placement (:mod:`~.bounds`): ``+v0,
    +v1, -v0, -v1`` for the triangles of directions ``d = 0..3`` (mod 4), 0 for rhombi."""
    d_of = np.array([min(sd) % 4 if len(sd) == 3 else -1 for sd in SHAPE_DIRS])[pl.shape]
    bal = np.zeros((pl.n_placements, 2), np.int64)
    for d, v in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1))):
        bal[d_of == d] = v
    return bal


@dataclass
class TriangleLnsStats:
    """Figures of one :func:`triangle_lns` run.

    Attributes
    ----------
    steps, annihilations, moves : int
        Windows solved; accepted windows that removed triangles; accepted moves.
    start, end : int
        Triangles before and after.
    seconds : float
    """

    steps: int = 0
    annihilations: int = 0
    moves: int = 0
    start: int = 0
    end: int = 0
    seconds: float = 0.0


#: weight of one triangle against the distance potential (plane units x 10, at most
#: ~10 ** 4 over a window of tens of triangle placements)
_W_TRI = 10 ** 6


#: a move window's radius over an annihilation window's (measured on blob 80: moves in
#: discs of radius 3.5, ~12 tiles, mostly find no other place for the triangle)
_MOVE = 1.4


def triangle_lns(
    pl: Placements,
    chosen: NDArray[np.int64],
    *,
    deadline: float,
    target: int = 0,
    seed: int = 0,
    radius: float = 3.5,
    det_time: float = 0.15,
    max_steps: int | None = None,
    fixings=None,
    on_progress: Callable[[int], None] | None = None,
) -> tuple[NDArray[np.int64], TriangleLnsStats]:
    """Fewer triangles in the complete tiling ``chosen`` (module docstring).

    Parameters
    ----------
    pl : Placements
        P^2 placements with triangles (``coverage="full"``).
    chosen : (t,) int64
        Placement ids of a complete exact cover.
    deadline : float
        ``time.perf_counter()`` value after which no step starts.
    target : int
        Stop at this many triangles (the lower bound).
    seed : int
        Seed of CP-SAT and of the depth-first windows' order among equal placements.
    radius : float
        Plane radius (edges have length 2) of a move window; an annihilation window has
        this radius around the pair's midpoint plus half their distance.
    det_time : float
        CP-SAT deterministic time of one window (its wall-clock cap is 4x this).
    max_steps : int, optional
        Bound on the windows (a deterministic budget for tests).
    fixings : LnsFixings, optional
        Placements kept on / off (the constraints' ``lns_fixings``; no symmetry images).
    on_progress : callable(triangles), optional
        Called after every accepted annihilation.

    Returns
    -------
    chosen : (t,) int64
        A complete exact cover with at most as many triangles.
    stats : TriangleLnsStats
    """
    from checker_cad.tiling.model_lns import LnsObjective, _Lns
    from checker_cad.tiling.constraints import LnsFixings

    t0 = time.perf_counter()
    tri = pl.is_triangle
    z = np.zeros(0, np.int64)
    base = LnsObjective(np.where(tri, 1, 0).astype(np.int64), z, z, 0)
    fix = fixings if fixings is not None else LnsFixings.merge([])
    if fix.images:
        raise ValueError("triangle_lns: windows are not closed under a symmetry")
    run = _Lns(pl, np.asarray(chosen, np.int64), base, fix, seed=seed,
               window_tiles=25, step_time=4.0 * det_time, workers=1)
    C = np.where(pl.corners >= 0, pl.corners, pl.corners[:, :1])
    P = pl.points
    xy = np.stack([P[:, 0] + P[:, 1] * np.sqrt(3.0), P[:, 2] + P[:, 3] * np.sqrt(3.0)], axis=1)
    centre = xy[C].mean(axis=1)
    bal = triangle_balance(pl)
    run.row_rank = run.pref = None  # the depth-first windows' row order (on first use)
    st = TriangleLnsStats(start=int(tri[run.x].sum()))
    try:
        _loop(run, st, centre, bal, radius, det_time, deadline, target, seed, max_steps,
              on_progress)
    except KeyboardInterrupt as err:
        err.chosen = np.flatnonzero(run.x)  # type: ignore[attr-defined] - the caller saves it
        raise
    st.end = int(tri[run.x].sum())
    st.seconds = time.perf_counter() - t0
    log.info("triangle LNS: %d -> %d triangles, %d windows (%d annihilations, %d moves), "
             "%.2f s", st.start, st.end, st.steps, st.annihilations, st.moves, st.seconds)
    return np.flatnonzero(run.x), st


def _loop(run, st: TriangleLnsStats, centre: NDArray[np.float64], bal: NDArray[np.int64],
          radius: float, det_time: float, deadline: float, target: int, seed: int,
          max_steps: int | None, on_progress: Callable[[int], None] | None) -> None:
    """The passes of :func:`triangle_lns` over the pairs, until the target, the deadline,
    ``max_steps`` or a pass without progress at the widest radius."""
    tri = run.pl.is_triangle
    failed: dict[tuple[int, int], int] = {}  # (triangle, partner) -> windows without progress
    while time.perf_counter() < deadline and (max_steps is None or st.steps < max_steps):
        T_ids = np.flatnonzero(run.x & tri)
        if len(T_ids) <= target:
            break
        pairs = _pairs(T_ids, centre, bal, failed)
        if len(pairs) == 0 and not failed:
            break
        progress = False
        for t, u in pairs.tolist():  # nearest pairs first (measured on blob 120, 40 s: 108 ->
            # 38 triangles, against 40 in a random order)
            if time.perf_counter() >= deadline or (max_steps is not None and st.steps >= max_steps):
                break
            if not (run.x[t] and run.x[u]):
                continue
            st.steps += 1
            nf = failed.get((min(t, u), max(t, u)), 0)
            if nf % 2:  # the other end walks this time
                t, u = u, t
            got = _pair_step(run, t, u, centre, bal, radius, det_time, seed + st.steps,
                             deadline, corridor=nf > 0)
            if got == "annihilated":
                st.annihilations += 1
                progress = True
                if on_progress is not None:
                    on_progress(int(tri[run.x].sum()))
            elif got == "moved":
                st.moves += 1
                progress = True
            else:
                key = (min(t, u), max(t, u))
                failed[key] = failed.get(key, 0) + 1
        if not progress:
            radius *= 1.2  # every pair stuck: wider windows
            failed.clear()
            if radius > 12.0:
                break


def _pairs(T_ids: NDArray[np.int64], centre: NDArray[np.float64], bal: NDArray[np.int64],
           failed: dict[tuple[int, int], int]) -> NDArray[np.int64]:
    """``(k, 2)`` pairs ``(t, u)`` of triangles of opposite balance, greedily nearest first
    (each triangle in one pair; pairs that failed twice are left out)."""
    c = centre[T_ids]
    D = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    opp = (bal[T_ids][:, None, :] == -bal[T_ids][None, :, :]).all(axis=2)
    D = np.where(opp, D, np.inf)
    order = np.dstack(np.unravel_index(np.argsort(D, axis=None), D.shape))[0]
    used = np.zeros(len(T_ids), bool)
    out = []
    for i, j in order.tolist():
        if not np.isfinite(D[i, j]):
            break
        if used[i] or used[j] or i >= j:
            continue
        t, u = int(T_ids[i]), int(T_ids[j])
        if failed.get((min(t, u), max(t, u)), 0) >= 2:
            continue
        used[i] = used[j] = True
        out.append((t, u))
    return np.asarray(out, np.int64).reshape(-1, 2)


def _rhombi_only(run, W: NDArray[np.int64], sub: NDArray[np.int64], rows: NDArray[np.int64],
                 budget: int = 2000) -> bool:
    """Re-cover the window's rows by rhombi only with the compiled depth-first search
    (:func:`checker_cad.tiling.front._dfs_window`, ``budget`` nodes; milliseconds where a
    CP-SAT window takes 0.2-0.5 s); on success the selection is updated, True."""
    from checker_cad.tiling.front import _dfs_window
    from checker_cad.tiling.model_lns import _gather

    cand = sub[~run.pl.is_triangle[sub]]
    if not len(cand):
        return False
    row_in = np.zeros(12 * run.pl.n_points, bool)
    row_in[rows] = True
    owner, crow = _gather(run.col_ptr, run.col_rows, cand)
    if run.row_rank is None:
        n = run.pl.n_points
        P = run.pl.points
        pxy = np.stack([P[:, 0] + P[:, 1] * np.sqrt(3.0), P[:, 2] + P[:, 3] * np.sqrt(3.0)], axis=1)
        sl = np.tile(np.arange(12), n)
        run.row_rank = np.empty(12 * n, np.int64)
        run.row_rank[np.lexsort((sl, np.repeat(pxy[:, 0], 12), np.repeat(pxy[:, 1], 12)))] = \
            np.arange(12 * n)
        run.pref = np.empty(run.T, np.int64)
        run.pref[np.lexsort((run.rng.random(run.T), run.pl.kind))] = np.arange(run.T)
    status, sol, _ = _dfs_window(cand, owner, crow, row_in, run.row_rank, run.pref, budget=budget)
    if sol is None:
        return False
    run.x[W] = False
    run.x[cand[sol]] = True
    run.chosen = np.flatnonzero(run.x)
    return True


def _pair_step(run, t: int, u: int, centre: NDArray[np.float64], bal: NDArray[np.int64],
               radius: float, det_time: float, seed: int, deadline: float = np.inf,
               corridor: bool = False) -> str:
    """One window on the pair ``(t, u)``: ``"annihilated"``, ``"moved"`` or ``""``; its
    CP-SAT call ends by the deadline at the latest (``corridor``: a far pair first gets
    the corridor window, see :data:`CORRIDOR`)."""
    ct, cu = centre[t], centre[u]
    d = float(np.hypot(*(cu - ct)))
    close = d <= 1.5 * radius
    if corridor and not close and d <= CORRIDOR * radius:  # the corridor between the pair
        got = _window_step(run, ct, cu, _CORRIDOR_W * radius, t, u, centre, bal, True,
                           CORRIDOR_DET * det_time, seed, deadline)
        if got:
            return got
    if close:
        mid, r = 0.5 * (ct + cu), radius + 0.5 * d
    else:  # a wider disc around t, shifted a little towards u
        r = _MOVE * radius
        mid = ct + (cu - ct) * (0.3 * r / d)
    return _window_step(run, mid, mid, r, t, u, centre, bal, close, det_time, seed, deadline)


#: far pairs up to this many move radii apart first get a corridor window: every tile within
#: ``_CORRIDOR_W`` radii of the segment between them, re-covered with the fewest triangles
#: (a strip of rhombi re-routed between the two removes both at once, where a move window
#: only pulls one triangle a little toward the other), with ``CORRIDOR_DET`` times the
#: deterministic time of a disc window. Measured at load ~6: the LNS alone for 25 s from the
#: same divided tiling (no repair), Fourier blob at 120 edges, 1,386 tiles: 108 -> 50
#: triangles against 64 without; at 80 edges: 44 -> 12 against 14. In the full run (repair
#: first) corridor-first windows gave 12-14 against 8 at 80 edges, so they come only on a
#: pair's retry: 8 / 58 / 56 at 80 / 100 / 120 edges against 8 / 48 / 56, no measured gain
CORRIDOR = 6.0
_CORRIDOR_W = 0.8
CORRIDOR_DET = 2.0


def _seg_dist(X: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
              ) -> NDArray[np.float64]:
    """(n,) plane distance of the points ``X (n, 2)`` to the segment ``a b`` (a point when
    ``a == b``)."""
    ab = b - a
    L2 = float(ab @ ab)
    s = np.clip((X - a) @ ab / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(X))
    return np.hypot(*(X - (a + s[:, None] * ab)).T)


def _window_step(run, a: NDArray[np.float64], b: NDArray[np.float64], r: float, t: int, u: int,
                 centre: NDArray[np.float64], bal: NDArray[np.int64], close: bool,
                 det_time: float, seed: int, deadline: float) -> str:
    """Re-cover the window of the tiles within ``r`` of the segment ``a b`` (a disc when
    ``a == b``): ``close``: with the fewest triangles (rhombi-only depth-first first when
    the window's balance cancels), else as a move of ``t`` toward ``u``."""
    from checker_cad.tiling.model_lns import LnsObjective, _SubModel

    tri = run.pl.is_triangle
    axy = run.anchor_xy
    mid = 0.5 * (a + b)
    near = np.asarray(run.tree.query_ball_point(mid, r + 4.0 + 0.5 * float(np.hypot(*(b - a)))),
                      dtype=np.int64)
    W = near[run.x[near] & (_seg_dist(centre[near], a, b) <= r)]
    if len(W) < 2 or (not close and t not in W):
        return ""
    sub, rows = run.candidates(W, near[_seg_dist(axy[near], a, b) <= r + 4.0])
    n_before = int(tri[W].sum())
    cu = centre[u]
    if close and not bal[W].sum(axis=0).any() and _rhombi_only(run, W, sub, rows):
        return "annihilated"
    pot = np.zeros(run.T, np.int64)
    if not close:
        same = tri & (bal == bal[t]).all(axis=1)
        pot[sub[same[sub]]] = np.round(10.0 * np.hypot(*(centre[sub[same[sub]]] - cu).T))
    unary = np.where(tri, _W_TRI, 0).astype(np.int64) + pot
    run.obj = LnsObjective(unary, run.obj.pair_left, run.obj.pair_right, 0)
    built = _SubModel(run, sub, rows)
    t_s = time.perf_counter()
    cap = min(4.0 * det_time, max(0.05, deadline - time.perf_counter()))
    val, sol = built.solve(cap, seed=seed, workers=1, det_time=det_time)
    log.debug("pair window (%s, length %.1f, r %.1f): %d tiles, %d triangles, %d placements, "
              "%.2f s, %s", "close" if close else "move", float(np.hypot(*(b - a))), r, len(W),
              n_before, len(sub),
              time.perf_counter() - t_s, "none" if sol is None else f"{val:g} vs {built.old_val}")
    if sol is None or val >= built.old_val - 0.5:
        return ""
    run.x[sub] = sol
    run.chosen = np.flatnonzero(run.x)
    return "annihilated" if int(tri[sub[sol]].sum()) < n_before else "moved"

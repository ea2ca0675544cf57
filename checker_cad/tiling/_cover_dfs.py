"""Compiled exact-cover depth-first search (Knuth's Algorithm X, counters instead of links).

The kernel of :mod:`checker_cad.tiling.cover` and of the sweep's windows
(:mod:`checker_cad.tiling.front`): the open slice row with the fewest live placements is
covered next (ties: first in a fixed scan order, bottom-up then left to right; a min
segment tree over ``count * n + scan position`` keeps that row at its root), by each of
its live placements in preference order. A placement that leaves some open row without
any live candidate is undone at once (forward checking), and an exhausted row backtracks
chronologically. ``max_nodes`` bounds the work (a deterministic budget), so a run ends
with a complete cover, with a proof that none exists (the whole tree was searched) or
with the budget spent and its deepest partial cover.

Cost: about 50-200 us per node on P^2 placements (a square covers up to 48 slice rows,
each shared by 20-60 placements). numba compiles the kernel on first use (about 15 s,
then cached on disk); without numba the same code runs as plain Python, far slower.
"""

from __future__ import annotations

import numpy as np

try:  # pragma: no cover - exercised when numba is installed
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

__all__ = ["dfs_cover", "warm_up"]

#: outcome codes of :func:`dfs_cover`
DONE, EXHAUSTED, BUDGET = 0, 1, 2


INF = np.int64(1) << 62


@njit(cache=True, nogil=True)
def _tset(tree, S, pos, val):
    """Set leaf ``pos`` of the min segment tree and repair its ancestors (stops early)."""
    i = S + pos
    tree[i] = val
    i >>= 1
    while i >= 1:
        m = min(tree[2 * i], tree[2 * i + 1])
        if tree[i] == m:
            break
        tree[i] = m
        i >>= 1


@njit(cache=True, nogil=True)
def _select(t, col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, need, tree, S, posr):
    """Select placement ``t``; returns True when some open needed row lost its last candidate.
    The tree holds ``cnt * n + scan position`` of every open needed row (the next row)."""
    dead = False
    n = S
    for i in range(col_ptr[t], col_ptr[t + 1]):
        r = col_rows[i]
        covered[r] = 1
        if posr[r] >= 0:
            _tset(tree, S, posr[r], INF)
    for i in range(col_ptr[t], col_ptr[t + 1]):
        r = col_rows[i]
        for j in range(row_ptr[r], row_ptr[r + 1]):
            c = row_cols[j]
            block[c] += 1
            if block[c] == 1:
                for k in range(col_ptr[c], col_ptr[c + 1]):
                    r2 = col_rows[k]
                    cnt[r2] -= 1
                    if covered[r2] == 0 and posr[r2] >= 0:
                        _tset(tree, S, posr[r2], cnt[r2] * n + posr[r2])
                        if cnt[r2] == 0:
                            dead = True
    return dead


@njit(cache=True, nogil=True)
def _unselect(t, col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, tree, S, posr):
    n = S
    for i in range(col_ptr[t], col_ptr[t + 1]):
        r = col_rows[i]
        for j in range(row_ptr[r], row_ptr[r + 1]):
            c = row_cols[j]
            block[c] -= 1
            if block[c] == 0:
                for k in range(col_ptr[c], col_ptr[c + 1]):
                    r2 = col_rows[k]
                    cnt[r2] += 1
                    if covered[r2] == 0 and posr[r2] >= 0:
                        _tset(tree, S, posr[r2], cnt[r2] * n + posr[r2])
    for i in range(col_ptr[t], col_ptr[t + 1]):
        r = col_rows[i]
        covered[r] = 0
    for i in range(col_ptr[t], col_ptr[t + 1]):
        r = col_rows[i]
        if posr[r] >= 0:
            _tset(tree, S, posr[r], cnt[r] * n + posr[r])


@njit(cache=True, nogil=True)
def _start(col_ptr, col_rows, row_ptr, row_cols, need, scan, block, fixed):
    """The search state before the first decision: live-candidate counts, the segment tree
    over the scan, and the ``fixed`` placements selected. Returns ``(ok, covered, cnt,
    chosen, tree, S, posr)``; ``ok`` is False when the fixed placements overlap or leave a
    needed row without candidates."""
    T = len(col_ptr) - 1
    R = len(row_ptr) - 1
    covered = np.zeros(R, np.uint8)
    cnt = np.zeros(R, np.int64)
    for c in range(T):
        if block[c] == 0:
            for k in range(col_ptr[c], col_ptr[c + 1]):
                cnt[col_rows[k]] += 1
    chosen = np.zeros(T, np.uint8)
    n_scan = len(scan)
    S = 1
    while S < max(n_scan, 1):
        S *= 2
    posr = np.full(R, -1, np.int64)
    for q in range(n_scan):
        posr[scan[q]] = q
    tree = np.full(2 * S, INF, np.int64)
    for q in range(n_scan):
        tree[S + q] = cnt[scan[q]] * S + q
    for i in range(S - 1, 0, -1):
        tree[i] = min(tree[2 * i], tree[2 * i + 1])
    ok = True
    for c in range(T):
        if fixed[c]:
            if block[c] != 0:
                ok = False
                break
            chosen[c] = 1
            _select(c, col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, need, tree, S, posr)
    for r in range(R):
        if need[r] and covered[r] == 0 and cnt[r] == 0:
            ok = False
    return ok, covered, cnt, chosen, tree, S, posr


@njit(cache=True, nogil=True)
def _dfs(col_ptr, col_rows, row_ptr, row_cols, need, scan, pref, block, max_nodes, mrv, fixed):
    """The search of :func:`dfs_cover` (same arguments, CSR incidences); returns
    ``(code, chosen mask, nodes, depth, stuck row)``."""
    ok, covered, cnt, chosen, tree, S, posr = _start(col_ptr, col_rows, row_ptr, row_cols, need,
                                                     scan, block, fixed)
    if not ok:
        return EXHAUSTED, chosen, 0, 0, -1
    n_scan = len(scan)
    depth_cap = n_scan + 1
    lvl_p = np.zeros(depth_cap, np.int64)
    lvl_start = np.zeros(depth_cap, np.int64)
    lvl_len = np.zeros(depth_cap, np.int64)
    lvl_idx = np.zeros(depth_cap, np.int64)
    lvl_t = np.full(depth_cap, -1, np.int64)
    buf = np.zeros(len(row_cols) + 16, np.int64)
    top = 0
    level = 0
    p = 0
    nodes = 0
    deep = 0
    deep_row = -1
    r = -1
    snap = chosen.copy()
    descend = True
    while True:
        if descend:
            while p < n_scan and covered[scan[p]] == 1:
                p += 1
            if p == n_scan:
                for lv in range(level):
                    chosen[lvl_t[lv]] = 1
                deep_row = -1
                return DONE, chosen, nodes, deep, deep_row
            r = scan[p]
            if mrv > 0:  # the open row with the fewest candidates, first in the scan
                r = scan[tree[1] % S]
            if level == deep:
                deep_row = r
            start = top
            for j in range(row_ptr[r], row_ptr[r + 1]):
                c = row_cols[j]
                if block[c] == 0:
                    # insertion by preference (short lists)
                    q = top
                    while q > start and pref[buf[q - 1]] > pref[c]:
                        buf[q] = buf[q - 1]
                        q -= 1
                    buf[q] = c
                    top += 1
            lvl_p[level] = p
            lvl_start[level] = start
            lvl_len[level] = top - start
            lvl_idx[level] = 0
        # try the candidates of this level from lvl_idx on
        placed = False
        while lvl_idx[level] < lvl_len[level]:
            t = buf[lvl_start[level] + lvl_idx[level]]
            nodes += 1
            dead = _select(t, col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, need,
                           tree, S, posr)
            if not dead:
                lvl_t[level] = t
                placed = True
                break
            _unselect(t, col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, tree, S, posr)
            lvl_idx[level] += 1
        if nodes >= max_nodes and not placed:
            return BUDGET, snap, nodes, deep, deep_row
        if placed:
            if level + 1 > deep:
                deep = level + 1
                snap[:] = chosen
                for lv in range(level + 1):
                    snap[lvl_t[lv]] = 1
            level += 1
            descend = True
            continue
        # exhausted: back to the previous level, next candidate there
        top = lvl_start[level]
        level -= 1
        if level < 0:
            return EXHAUSTED, chosen, nodes, deep, deep_row
        _unselect(lvl_t[level], col_ptr, col_rows, row_ptr, row_cols, covered, cnt, block, tree, S,
                  posr)
        lvl_idx[level] += 1
        p = lvl_p[level]
        descend = False
        if nodes >= max_nodes:
            return BUDGET, snap, nodes, deep, deep_row


def dfs_cover(col_ptr: np.ndarray, col_rows: np.ndarray, row_ptr: np.ndarray,
              row_cols: np.ndarray, need: np.ndarray, scan: np.ndarray, pref: np.ndarray,
              off: np.ndarray, max_nodes: int, *, fixed: np.ndarray | None = None,
              mrv: bool = True) -> tuple[int, np.ndarray, int, int]:
    """Exact cover of the ``need`` rows by placements, depth first (module docstring).

    Parameters
    ----------
    col_ptr, col_rows : (T + 1,), (nnz,) int64
        CSR of the rows each placement covers.
    row_ptr, row_cols : (R + 1,), (nnz,) int64
        CSR of the placements covering each row.
    need : (R,) bool
        Rows to cover exactly once (the others at most once).
    scan : (n,) int64
        The needed rows in scan order (ties of the fewest-candidates rule go to the first).
    pref : (T,) int64
        Preference of each placement (smaller first).
    off : (T,) bool
        Placements that must not be used.
    max_nodes : int
        Placements tried at most (a deterministic budget).
    fixed : (T,) bool, optional
        Placements selected before the search (a partial tiling to complete).
    mrv : bool
        The next row is the open row with the fewest live placements, first in the scan
        (kept in a min segment tree); False: the first open row of the scan.

    Returns
    -------
    code : int
        ``DONE`` (0): ``chosen`` is a cover; ``EXHAUSTED`` (1): proven none (with ``fixed``);
        ``BUDGET`` (2): ``chosen`` is the deepest partial cover met.
    chosen : (T,) bool
        Includes ``fixed``.
    nodes : int
        Placements tried.
    stuck : int
        The row the deepest partial cover could not cover (``-1`` when done).
    """
    T = len(col_ptr) - 1
    block = np.asarray(off, dtype=np.int64).copy()
    fx = np.zeros(T, np.bool_) if fixed is None else np.asarray(fixed, dtype=np.bool_)
    code, chosen, nodes, _, stuck = _dfs(
        col_ptr.astype(np.int64), col_rows.astype(np.int64), row_ptr.astype(np.int64),
        row_cols.astype(np.int64), need.astype(np.bool_), scan.astype(np.int64),
        pref.astype(np.int64), block, np.int64(max_nodes), np.int64(1 if mrv else 0), fx)
    return int(code), chosen.astype(bool), int(nodes), int(stuck)


_WARM: list = []


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the kernel in a background thread, once per
    process, so that the compilation overlaps with outline fitting and enumeration (measured:
    a cold compile takes 10-16 s at load 2-3, loading the cache ~1 s; a fresh clone or an
    edited kernel compiles on its first tiling). The first real call waits for it."""
    import threading

    if _WARM:
        return

    def work() -> None:
        z = np.zeros(2, np.int64)
        e = np.zeros(0, np.int64)
        dfs_cover(z, e, np.zeros(1, np.int64), e, np.zeros(0, bool), e, np.zeros(1, np.int64),
                  np.zeros(1, bool), 1)

    th = threading.Thread(target=work, name="dfs-compile", daemon=True)
    _WARM.append(th)
    th.start()

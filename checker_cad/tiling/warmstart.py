"""Constructive rhombic tilings of zonogons (de Bruijn multigrids), used as warm starts.

A convex, centrally symmetric admissible boundary (a *zonogon*: the regular 12-gons and
hexagons, the circles and ellipses of :mod:`~checker_cad.tiling.shapes`, rectangles) with
``n_f`` edges in each of its 6 half-turn directions ``d0 + f`` is tiled without triangles by
the dual of a line arrangement: family ``f`` has ``n_f`` lines ``<x, u_f> = gamma`` with
normal ``u_f`` along direction ``d0 + f``. A face ``F`` of the arrangement becomes the vertex
``base + sum_f K_f(F) E_{d0+f}`` (``K_f`` = number of lines of family ``f`` below ``F``) and
the crossing of two lines of families ``f < g`` becomes the rhombus spanned by
``E_{d0+f}, E_{d0+g}``. Every pair of non-parallel lines crosses exactly once, so the tiling
has ``sum_{f<g} n_f n_g`` rhombi (15 n^2 for the 12-gon of side n) - it exists for every
zonogon, which also *proves* that the minimum number of triangles is 0.

Symmetry: a lattice isometry with linear part ``Q`` maps family ``f`` to family ``f'`` with
``Q u_f = s u_f'``; if the offsets satisfy ``Gamma_f' = s Gamma_f`` for the whole group, the
arrangement is ``Q``-invariant about the origin and the dual tiling is invariant under the
domain's symmetry (its translation part is forced by the boundary). Offsets are random
(generic: no three lines concurrent); a family mapped onto itself with ``s = -1`` gets a
symmetric offset set, which needs an even count or a line through the centre (impossible
when three families need one: e.g. rot2 on a 12-gon of odd side has no rhombic tiling).
Every result is verified exactly before use; ``None`` is returned when no tiling was built.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.lattice import DIRECTIONS_4D, loop_vertices

__all__ = ["zonogon_runs", "zonogon_tiling"]

log = logging.getLogger("checker_cad.tiling.warmstart")


def zonogon_runs(dirs: "tuple[int, ...] | list[int]") -> tuple[int, int, NDArray[np.int64]] | None:
    """Recognise a convex centrally symmetric loop.

    Parameters
    ----------
    dirs : (k,) int
        CCW loop of directions.

    Returns
    -------
    (start, d0, counts) or None
        ``start``: index of the loop vertex where the half-boundary ``d0 .. d0 + 5`` starts;
        ``counts (6,)``: edges per family ``f`` (direction ``d0 + f``).
    """
    D = np.asarray(dirs, dtype=np.int64) % 12
    k = len(D)
    if k < 4 or k % 2:
        return None
    N = k // 2
    if not np.array_equal(np.roll(D, -N), (D + 6) % 12):
        return None
    turn = (np.roll(D, -1) - D) % 12
    if (turn > 5).any():
        return None
    starts = np.flatnonzero(D != np.roll(D, 1))
    if len(starts) == 0:
        return None
    s = int(starts[0])
    d0 = int(D[s])
    half = (np.roll(D, -s)[:N] - d0) % 12
    if (half > 5).any() or (np.diff(half) < 0).any():
        return None
    counts = np.bincount(half, minlength=6)[:6].astype(np.int64)
    return s, d0, counts


def _family_map(rot: int, mirror: bool, d0: int, f: int) -> tuple[int, int]:
    d = d0 + f
    img = (rot + (-d if mirror else d)) % 12
    g = (img - d0) % 12
    return (g, 1) if g < 6 else (g - 6, -1)


def _offsets(counts: NDArray[np.int64], d0: int, group: list[tuple[int, bool]], rng) -> list | None:
    gam: list[NDArray[np.float64] | None] = [None] * 6
    for f in range(6):
        if gam[f] is not None or counts[f] == 0:
            continue
        sym = any(_family_map(r, m, d0, f) == (f, -1) for r, m in group)
        n = int(counts[f])
        if sym:
            half = rng.uniform(0.05, 1.0, size=n // 2) * n
            vals = np.concatenate([half, -half, [0.0] if n % 2 else []])
        else:
            vals = rng.uniform(-1.0, 1.0, size=n) * n
        for r, m in group:
            g, s = _family_map(r, m, d0, f)
            if counts[g] != n:
                return None
            img = np.sort(s * vals)
            if gam[g] is None:
                gam[g] = img
        gam[f] = np.sort(vals)
    return [np.sort(g) if g is not None else np.zeros(0) for g in gam]


def zonogon_tiling(
    boundary: Any,
    *,
    group: "list[tuple[int, bool]] | None" = None,
    seed: int = 0,
    attempts: int = 8,
) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """A triangle-free rhombic tiling of a zonogon boundary, optionally symmetric.

    Parameters
    ----------
    boundary : Boundary
        Outer loop ``boundary.dirs``; must have no holes.
    group : list of (rotation, mirror)
        Linear parts of the symmetry group to respect (see
        :func:`~checker_cad.tiling.symmetry.group_closure`); ``None`` for no symmetry.
    seed : int
        Seed of the random generic offsets.
    attempts : int
        Re-draws when a draw is degenerate (checked exactly).

    Returns
    -------
    (corners4d, dirs) or None
        ``corners4d (t, 4, 4) int64``: CCW rhombus corners; ``dirs (t, 2) int64``: the two
        spanning directions. ``None`` if the boundary is no zonogon or no tiling was found.
    """
    if getattr(boundary, "holes", ()):
        return None
    info = zonogon_runs(boundary.dirs)
    if info is None:
        return None
    s, d0, counts = info
    base = loop_vertices(boundary.dirs)[s]
    group = group or [(0, False)]
    rng = np.random.default_rng(seed)
    from checker_cad.tiling.result import check_cover

    for _ in range(attempts):
        gam = _offsets(counts, d0, group, rng)
        if gam is None:
            return None
        theta = np.deg2rad(30.0 * (d0 + np.arange(6)))
        U = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        fam = np.concatenate([np.full(len(g), f) for f, g in enumerate(gam)]).astype(np.int64)
        idx = np.concatenate([np.arange(len(g)) for g in gam]).astype(np.int64)
        val = np.concatenate(gam)
        i, j = np.triu_indices(len(val), 1)
        keep = fam[i] != fam[j]
        i, j = i[keep], j[keep]
        swap = fam[i] > fam[j]
        i, j = np.where(swap, j, i), np.where(swap, i, j)
        fi, fj = fam[i], fam[j]
        # intersection x: U[fi].x = val[i], U[fj].x = val[j]
        a, b = U[fi], U[fj]
        det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        x = np.stack(
            [(val[i] * b[:, 1] - val[j] * a[:, 1]) / det, (a[:, 0] * val[j] - b[:, 0] * val[i]) / det],
            axis=1,
        )
        K, margin = _cell_counts(x, U, gam, fi, fj)
        rows = np.arange(len(i))
        K[rows, fi] = idx[i]
        K[rows, fj] = idx[j]
        E = DIRECTIONS_4D[(d0 + np.arange(6)) % 12]
        V0 = base + K @ E
        ef, eg = E[fi], E[fj]
        C = np.stack([V0, V0 + ef, V0 + ef + eg, V0 + eg], axis=1)
        dirs = np.stack([(d0 + fi) % 12, (d0 + fj) % 12], axis=1)
        if margin < 1e-7:
            continue
        if check_cover(boundary, C, np.zeros((0, 3, 4), np.int64)).ok:
            return C, dirs
    log.info("zonogon tiling: no valid draw in %d attempts", attempts)
    return None


def _cell_counts(x: NDArray[np.float64], U: NDArray[np.float64], gam: list[NDArray[np.float64]],
                 fi: NDArray[np.int64], fj: NDArray[np.int64]) -> tuple[NDArray[np.int64], float]:
    """Per crossing, how many lines of each family lie below it, and the draw's margin.

    Parameters
    ----------
    x : (c, 2) float64
        The crossings of two lines of families ``fi`` and ``fj``.
    U : (6, 2) float64
        Unit normal of each family's lines.
    gam : list of 6 sorted float64 arrays
        Each family's line offsets.
    fi, fj : (c,) int64
        The two families through each crossing.

    Returns
    -------
    K : (c, 6) int64
        ``K[c, f]``: lines of family ``f`` below crossing ``c`` (the caller overwrites the
        columns ``fi`` and ``fj``).
    margin : float
        Smallest distance of a crossing to a line of a third family (``inf`` when none): a
        draw with a tiny margin is degenerate.
    """
    K = np.zeros((len(x), 6), dtype=np.int64)
    margin = np.inf
    for f, g in enumerate(gam):
        if len(g) == 0:
            continue
        proj = x @ U[f]
        K[:, f] = np.searchsorted(g, proj)
        other = (fi != f) & (fj != f)
        if other.any():
            d = np.abs(proj[other, None] - g[None, :]).min(axis=1)
            margin = min(margin, float(d.min()))
    return K, margin

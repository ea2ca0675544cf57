"""Global pattern styles: smooth and fractured (paper Eq. 10, Fig. 13b).

Two tiles that share an edge form a *smooth* combination when they are

1. two squares,
2. a square and a 60 degree rhombus, or
3. two 60 degree or two 30 degree rhombi that are translates of each other across the
   shared edge (an obtuse corner meets an acute corner: the black rectangles continue).

The smooth style maximises the number of such pairs, the fractured style minimises it.
A pair variable ``C_pq`` is tied to its two placements by ``C <= T_p, C <= T_q`` (smooth:
only the upper bounds matter when maximising) or ``C >= T_p + T_q - 1`` (fractured),
the two halves of Eq. 10.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import TilingError
from checker_cad.tiling.placements import SHAPE_DIRS, SHAPE_KIND, N_RHOMBUS_SHAPES

__all__ = ["Style", "STYLES", "parse_style", "adjacent_pairs", "smooth_mask", "smooth_pairs"]

Style = Literal["smooth", "fractured"]
STYLES: tuple[str, ...] = ("smooth", "fractured")

_MAXC = 4
#: (19, 4) edge directions per shape, -1 padded
_DIRS = np.array([list(s) + [-1] * (_MAXC - len(s)) for s in SHAPE_DIRS], dtype=np.int64)


def parse_style(style: "str | None") -> "Style | None":
    """Validate a style name (``None``/``"none"`` for no style term)."""
    if style is None or str(style).lower() in ("", "none"):
        return None
    s = str(style).lower()
    if s not in STYLES:
        raise TilingError(f"unknown style {style!r}: use one of {', '.join(STYLES)}")
    return s  # type: ignore[return-value]


def adjacent_pairs(shape: NDArray[np.int64], corners: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """All pairs of tiles that share an edge with opposite orientations.

    Parameters
    ----------
    shape : (t,) int
        Shape index per tile (:data:`~checker_cad.tiling.placements.SHAPE_DIRS`).
    corners : (t, 4) int64
        Corner point ids, CCW from the anchor, ``-1`` padded for triangles.

    Returns
    -------
    left, right : (k,) int64
        Tile ``left[i]`` lies left of a shared edge of direction ``0..5``, ``right[i]`` right.
    """
    shape = np.asarray(shape, dtype=np.int64)
    corners = np.asarray(corners, dtype=np.int64)
    t = len(shape)
    nc = np.where(shape >= N_RHOMBUS_SHAPES, 3, 4)
    tile_ids, keys, side = [], [], []
    for c in range(_MAXC):
        has = nc > c
        nxt = np.where(c + 1 < nc, c + 1, 0)
        d = _DIRS[shape, c]
        a = corners[np.arange(t), c]
        b = corners[np.arange(t), nxt]
        left = d < 6
        key = np.where(left, a * 6 + d % 6, b * 6 + (d - 6) % 6)
        tile_ids.append(np.flatnonzero(has))
        keys.append(key[has])
        side.append(left[has])
    tid = np.concatenate(tile_ids)
    key = np.concatenate(keys)
    sd = np.concatenate(side)
    L, KL = tid[sd], key[sd]
    R, KR = tid[~sd], key[~sd]
    oL, oR = np.argsort(KL, kind="stable"), np.argsort(KR, kind="stable")
    L, KL, R, KR = L[oL], KL[oL], R[oR], KR[oR]
    uk, sl, cl = np.unique(KL, return_index=True, return_counts=True)
    ur, sr, cr = np.unique(KR, return_index=True, return_counts=True)
    common, il, ir = np.intersect1d(uk, ur, assume_unique=True, return_indices=True)
    sl, cl, sr, cr = sl[il], cl[il], sr[ir], cr[ir]
    tot = cl * cr
    if tot.sum() == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    grp = np.repeat(np.arange(len(common)), tot)
    off = np.arange(tot.sum()) - np.repeat(np.cumsum(tot) - tot, tot)
    li = sl[grp] + off // cr[grp]
    ri = sr[grp] + off % cr[grp]
    return L[li], R[ri]


def smooth_mask(shape_l: NDArray[np.int64], shape_r: NDArray[np.int64]) -> NDArray[np.bool_]:
    """True where an edge-sharing pair of shapes is a smooth combination (module docstring)."""
    kl, kr = SHAPE_KIND[shape_l], SHAPE_KIND[shape_r]
    sq_sq = (kl == 0) & (kr == 0)
    sq_60 = ((kl == 0) & (kr == 1)) | ((kl == 1) & (kr == 0))
    same = (kl == kr) & ((kl == 1) | (kl == 2)) & (shape_l == shape_r)
    return sq_sq | sq_60 | same


def smooth_pairs(shape: NDArray[np.int64], corners: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """The smooth pairs among :func:`adjacent_pairs`."""
    left, right = adjacent_pairs(shape, corners)
    m = smooth_mask(np.asarray(shape)[left], np.asarray(shape)[right])
    return left[m], right[m]

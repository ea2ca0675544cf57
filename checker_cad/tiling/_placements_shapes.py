"""The tile set of :mod:`checker_cad.tiling.placements`: shapes, slice masks, embedding.

The 19 shapes (15 rhombi, then 4 triangles) with their counter-clockwise edge directions
and kinds, the 12-bit slice masks of loop corners, the embedding of 4D lattice points into
a placement space (P^2 points as ``(x, 0, y, 0)``) and the recognition of a tile's shape
and anchor from its edge directions. See the :mod:`checker_cad.tiling.placements` module
docstring for the definitions; every name here is re-exported there.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.lattice import DIRECTIONS_4D, DIRECTIONS_P2

Space = Literal["p2", "4d"]
KIND_NAMES: tuple[str, ...] = ("square", "rhombus60", "rhombus30", "triangle")


def _shape_table() -> tuple[list[tuple[int, ...]], list[int]]:
    dirs: list[tuple[int, ...]] = []
    kind: list[int] = []
    for a in range(6):
        for b in range(a + 1, 6):
            dirs.append((a, b, a + 6, b + 6))
            kind.append({3: 0, 2: 1, 4: 1, 1: 2, 5: 2}[b - a])
    for d in range(4):
        dirs.append((d, d + 4, d + 8))
        kind.append(3)
    return dirs, kind


_DIRS, _KIND = _shape_table()
#: CCW edge directions of the 19 shapes (15 rhombi, then 4 triangles)
SHAPE_DIRS: tuple[tuple[int, ...], ...] = tuple(_DIRS)
#: (19,) int8 kind of each shape: 0 square, 1 rhombus60, 2 rhombus30, 3 triangle
SHAPE_KIND: NDArray[np.int8] = np.array(_KIND, dtype=np.int8)
N_RHOMBUS_SHAPES = 15
_FULL = (1 << 12) - 1


def _sector_mask(out_dir: int, in_dir: int) -> int:
    """12-bit mask of the slices inside a corner left by ``out_dir`` and entered by ``in_dir``.

    Slice ``j`` is the sector between directions ``j`` and ``j + 1``; the interior of a CCW
    corner runs from the outgoing direction counter-clockwise to the reversed incoming one.
    """
    n = (in_dir + 6 - out_dir) % 12
    m = 0
    for j in range(n):
        m |= 1 << ((out_dir + j) % 12)
    return m


def corner_slice_masks(dirs: "tuple[int, ...] | NDArray[np.int64]") -> NDArray[np.int64]:
    """Slice masks of the corners of a CCW loop of directions.

    Parameters
    ----------
    dirs : (k,) int
        Edge ``i`` leaves corner ``i``.

    Returns
    -------
    masks : (k,) int64
        Bit ``j`` set when slice ``j`` at corner ``i`` lies inside the loop.
    """
    d = [int(x) % 12 for x in dirs]
    return np.array([_sector_mask(d[i], d[i - 1]) for i in range(len(d))], dtype=np.int64)


_CORNER_MASK = [corner_slice_masks(s) for s in SHAPE_DIRS]


def _dirvec(space: Space) -> NDArray[np.int64]:
    if space == "4d":
        return DIRECTIONS_4D
    z = np.zeros(12, dtype=np.int64)
    return np.stack([DIRECTIONS_P2[:, 0], z, DIRECTIONS_P2[:, 1], z], axis=1)


def embed(P4: NDArray[np.int64], space: Space) -> NDArray[np.int64]:
    """4D lattice points -> embedded points of ``space`` (P^2 as ``(x, 0, y, 0)``)."""
    P4 = np.asarray(P4, dtype=np.int64)
    if space == "4d":
        return P4
    out = np.zeros(P4.shape, dtype=np.int64)
    out[..., 0] = P4[..., 0] + 2 * P4[..., 1]
    out[..., 2] = P4[..., 2] + 2 * P4[..., 3]
    return out


def _shape_offsets(space: Space) -> list[NDArray[np.int64]]:
    dv = _dirvec(space)
    out = []
    for s in SHAPE_DIRS:
        steps = dv[list(s)]
        out.append(np.vstack([np.zeros((1, 4), np.int64), np.cumsum(steps, axis=0)[:-1]]))
    return out


def canonical_shapes(dirs_seq: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Shape index and anchor corner of tiles given by their CCW edge directions.

    Parameters
    ----------
    dirs_seq : (t, c) int
        Edge directions of each tile starting at its first listed corner (c = 3 or 4).

    Returns
    -------
    shape : (t,) int64, ``-1`` when the directions are not a tile of the set
    rot : (t,) int64, index of the listed corner that is the shape's anchor
    """
    D = np.asarray(dirs_seq, dtype=np.int64) % 12
    t, c = D.shape
    table = {s: i for i, s in enumerate(SHAPE_DIRS)}
    shape = np.full(t, -1, dtype=np.int64)
    rot = np.zeros(t, dtype=np.int64)
    for r in range(c):
        R = np.roll(D, -r, axis=1)
        code = np.zeros(t, dtype=np.int64)
        for j in range(c):
            code = code * 12 + R[:, j]
        for s, i in table.items():
            if len(s) != c:
                continue
            sc = 0
            for j in range(c):
                sc = sc * 12 + s[j] % 12
            hit = code == sc
            shape[hit] = i
            rot[hit] = r
    return shape, rot


def _dir_index(delta: NDArray[np.int64], space: Space) -> NDArray[np.int64]:
    """Direction index of embedded edge vectors ``(..., 4)``; ``-1`` if none."""
    dv = _dirvec(space)
    eq = (np.asarray(delta)[..., None, :] == dv).all(axis=-1)
    return np.where(eq.any(axis=-1), eq.argmax(axis=-1), -1)

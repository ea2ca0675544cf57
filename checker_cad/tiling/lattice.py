"""The exact 4D lattice of rhombic tilings (paper Eq. 5 and 6).

A vertex is an integer 4-vector ``(A, B, C, D)`` standing for the Euclidean point
``(A + B*sqrt(3), C + D*sqrt(3))``. Edges have length 2 and half-edge direction
``k in 0..11`` points at angle ``30*k`` degrees. All predicates here are exact integer
arithmetic; floats appear only in :func:`to_xy` (drawing and export).

Numbers of the ring Z[sqrt 3] are stored as integer pairs ``(a, b)`` meaning ``a + b*sqrt(3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DIRECTIONS_4D",
    "SQRT3",
    "to_xy",
    "to_p2",
    "loop_vertices",
    "sign_z3",
    "twice_area_z3",
]

SQRT3 = float(np.sqrt(3.0))

#: (12, 4) int64: 4D vector of a half-edge of length 2 in direction k (angle 30k degrees)
DIRECTIONS_4D: NDArray[np.int64] = np.array(
    [
        [2, 0, 0, 0],  # 0:   (2, 0)
        [0, 1, 1, 0],  # 1:   (sqrt3, 1)
        [1, 0, 0, 1],  # 2:   (1, sqrt3)
        [0, 0, 2, 0],  # 3:   (0, 2)
        [-1, 0, 0, 1],  # 4:  (-1, sqrt3)
        [0, -1, 1, 0],  # 5:  (-sqrt3, 1)
        [-2, 0, 0, 0],  # 6:  (-2, 0)
        [0, -1, -1, 0],  # 7: (-sqrt3, -1)
        [-1, 0, 0, -1],  # 8: (-1, -sqrt3)
        [0, 0, -2, 0],  # 9:  (0, -2)
        [1, 0, 0, -1],  # 10: (1, -sqrt3)
        [0, 1, -1, 0],  # 11: (sqrt3, -1)
    ],
    dtype=np.int64,
)


def to_xy(P4: ArrayLike) -> NDArray[np.float64]:
    """Euclidean coordinates of 4D lattice points (floats: drawing and export only).

    Parameters
    ----------
    P4 : (..., 4) int
        Lattice points ``(A, B, C, D)``.

    Returns
    -------
    xy : (..., 2) float64
        ``(A + B*sqrt3, C + D*sqrt3)``.
    """
    P = np.asarray(P4, dtype=np.int64)
    return np.stack([P[..., 0] + SQRT3 * P[..., 1], P[..., 2] + SQRT3 * P[..., 3]], axis=-1)


def to_p2(P4: ArrayLike) -> NDArray[np.int64]:
    """Projection to the integer plane P^2, ``(A, B, C, D) -> (A + 2B, C + 2D)`` (Eq. 6).

    Parameters
    ----------
    P4 : (..., 4) int

    Returns
    -------
    p2 : (..., 2) int64
    """
    P = np.asarray(P4, dtype=np.int64)
    return np.stack([P[..., 0] + 2 * P[..., 1], P[..., 2] + 2 * P[..., 3]], axis=-1)


def loop_vertices(dirs: ArrayLike, start: ArrayLike = (0, 0, 0, 0)) -> NDArray[np.int64]:
    """Vertices of a loop of half-edge directions, starting at ``start``.

    Parameters
    ----------
    dirs : (k,) int
        Half-edge directions in ``0..11``.
    start : (4,) int
        4D coordinate of the first vertex.

    Returns
    -------
    verts : (k + 1, 4) int64
        ``verts[0] == start``; ``verts[k]`` equals ``start`` exactly when the loop closes.
    """
    d = np.asarray(dirs, dtype=np.int64) % 12
    steps = DIRECTIONS_4D[d]
    out = np.zeros((len(d) + 1, 4), dtype=np.int64)
    out[0] = np.asarray(start, dtype=np.int64)
    out[1:] = out[0] + np.cumsum(steps, axis=0)
    return out


def sign_z3(a: ArrayLike, b: ArrayLike) -> NDArray[np.int64]:
    """Exact sign of ``a + b*sqrt(3)`` for integer arrays ``a`` and ``b``.

    Returns
    -------
    s : int64 array of -1, 0 or 1, broadcast shape of ``a`` and ``b``.
    """
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    sa, sb = np.sign(a), np.sign(b)
    # differing signs: compare a^2 with 3 b^2
    mag = np.sign(a * a - 3 * b * b)  # >0: |a| dominates
    mixed = np.where(mag > 0, sa, np.where(mag < 0, sb, 0))
    return np.where(sa == sb, sa, np.where(sa == 0, sb, np.where(sb == 0, sa, mixed)))


def twice_area_z3(P4: ArrayLike) -> tuple[int, int]:
    """Exact twice signed area of a closed polygon of lattice points (shoelace formula).

    Parameters
    ----------
    P4 : (k, 4) int
        Polygon vertices, not repeating the first at the end.

    Returns
    -------
    (p, q) : tuple of int
        ``2 * area == p + q*sqrt(3)``; positive for counter-clockwise polygons.
    """
    P = np.asarray(P4, dtype=np.int64)
    A, B, C, D = P[:, 0], P[:, 1], P[:, 2], P[:, 3]
    An, Bn, Cn, Dn = (np.roll(x, -1) for x in (A, B, C, D))
    # x_i y_j - x_j y_i with x = A + B s, y = C + D s, s^2 = 3
    p = (A * Cn + 3 * B * Dn) - (An * C + 3 * Bn * D)
    q = (A * Dn + B * Cn) - (An * D + Bn * C)
    return int(p.sum()), int(q.sum())


# ----------------------------------------------------------------------------- extensions
# (tiler engineer) exact symmetries, the P^2 direction vectors and integer point keys.

#: (12, 2) int64: the half-edge directions projected to P^2 (Eq. 6); same cyclic order as E^2
DIRECTIONS_P2: NDArray[np.int64] = np.stack(
    [DIRECTIONS_4D[:, 0] + 2 * DIRECTIONS_4D[:, 1], DIRECTIONS_4D[:, 2] + 2 * DIRECTIONS_4D[:, 3]],
    axis=1,
)

#: (4, 4) int64: twice the rotation by +30 degrees acting on (A, B, C, D); exact on the lattice
ROT30_X2: NDArray[np.int64] = np.array(
    [[0, 3, -1, 0], [1, 0, 0, -1], [1, 0, 0, 3], [0, 1, 1, 0]], dtype=np.int64
)

#: (4, 4) int64: the reflection (x, y) -> (x, -y) acting on (A, B, C, D)
MIRROR_X: NDArray[np.int64] = np.diag([1, 1, -1, -1]).astype(np.int64)


def is_lattice_vector(P4: ArrayLike) -> NDArray[np.bool_]:
    """True where ``(A, B, C, D)`` is an integer combination of the 12 half-edges.

    The half-edges generate the index-4 sublattice ``A = D (mod 2)``, ``B = C (mod 2)``.
    """
    P = np.asarray(P4, dtype=np.int64)
    return ((P[..., 0] - P[..., 3]) % 2 == 0) & ((P[..., 1] - P[..., 2]) % 2 == 0)


def _rot_fraction(m: int) -> tuple[NDArray[np.int64], int]:
    """``(M, den)`` with rotation(30 m) = M / den, M integer (den is 1 or 2)."""
    R = np.eye(4, dtype=np.int64)
    den = 1
    for _ in range(int(m) % 12):
        R = ROT30_X2 @ R
        den *= 2
        while den > 1 and not (R % 2).any():
            R //= 2
            den //= 2
    return R, den


def linear_map_4d(rotation: int, mirror: bool = False) -> tuple[NDArray[np.int64], int]:
    """Exact linear isometry ``x -> R^rotation (M x if mirror else x)`` as ``(M, den)``.

    Parameters
    ----------
    rotation : int
        Multiple of 30 degrees.
    mirror : bool
        Apply the reflection ``(x, y) -> (x, -y)`` first.

    Returns
    -------
    M : (4, 4) int64
    den : int
        The map is ``M @ p / den``; the division is exact for lattice vectors.
        On directions it acts as ``k -> rotation + (-k if mirror else k)  (mod 12)``.
    """
    R, den = _rot_fraction(rotation)
    if mirror:
        R = R @ MIRROR_X
    return R, den


def point_keys(P: ArrayLike, lo: ArrayLike, span: ArrayLike) -> NDArray[np.int64]:
    """Injective int64 keys of integer points inside the box ``lo <= P < lo + span``.

    Parameters
    ----------
    P : (n, k) int
    lo, span : (k,) int

    Returns
    -------
    keys : (n,) int64; ``-1`` where a point lies outside the box.
    """
    Q = np.asarray(P, dtype=np.int64) - np.asarray(lo, dtype=np.int64)
    span = np.asarray(span, dtype=np.int64)
    ok = ((Q >= 0) & (Q < span)).all(axis=-1)
    key = np.zeros(Q.shape[:-1], dtype=np.int64)
    for j in range(Q.shape[-1]):
        key = key * span[j] + Q[..., j]
    return np.where(ok, key, -1)

"""Even out the boundary layer of a principal control mesh on its surface (issue 14, part 1).

The principal lattice reaches the face boundary through cells cut by it: where the boundary
crosses the lattice rows at a shallow angle a row ends in a *step* (a tall cell beside a
wedge), and the cells re-cut there have diagonal ratios of 3-5 that the planar optimiser
squeezes into slivers (black aspect 5-11 after ``panelize --planar``, measured on the demo
facade and a loft: BENCHMARKS.md). :func:`relax_boundary_layer` moves the vertices of the
first rings inside the boundary towards the mean of their neighbours, and the boundary vertices
along the boundary towards the mean of their two boundary neighbours, projected back onto the
surface and the boundary curves by the caller's functions: only around cells whose diagonal
ratio is above :data:`SELECT_RATIO` (elsewhere the layer keeps its principal directions). A
move that would flip a cell or
leave it with a larger diagonal ratio than both :data:`GOOD_RATIO` and its ratio before is
undone. So the layer's poor cells grade towards the lattice's shape, no cell ends worse than
both its ratio and :data:`GOOD_RATIO`, and the vertices stay on the surface and its boundary.

Pure numpy.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["LAYER_RINGS", "LAYER_ROUNDS", "GOOD_RATIO", "relax_boundary_layer", "diagonal_ratio"]

#: rings of vertices inside the boundary that are moved (the cells re-cut by the boundary
#: layer and the next row). Measured on the demo (default facade, edge 350, its planar run,
#: every cell selected): black aspect up to 5.3 with the boundary vertices alone (0 rings), 3.9
#: with 1 ring, 3.7 with 2
LAYER_RINGS = 2
#: smoothing rounds
LAYER_ROUNDS = 10
#: a cell may end a round with a larger diagonal ratio than before as long as it stays below this
GOOD_RATIO = 2.0
#: cells with a diagonal ratio above this are evened out (their vertices and their neighbours'
#: move). Measured on the demo facade (edge 350): with 1 (the whole layer) the diagonals of all
#: quads were a median 1.3 deg off principal (0.25 before), with 2 0.38 deg; the demo's black
#: aspect after its planar run 3.7 / 3.8 (5.4 without the relaxation)
SELECT_RATIO = 2.0
#: boundary vertices whose boundary turns by more than this (degrees) stay where they are
#: (the face's corners)
CORNER_DEG = 30.0

Project = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def diagonal_ratio(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Longer over shorter diagonal ``(m,)`` of quads ``F (m, 4)`` on vertices ``V (n, 3)``: the
    aspect of their black rectangles at ``lam = 0.5``."""
    Q = V[F]
    d1 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1)
    d2 = np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    return np.maximum(d1, d2) / np.maximum(np.minimum(d1, d2), 1e-300)


def _cell_normals(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Unnormalised normals ``(m, 3)`` of quads (cross product of the diagonals)."""
    Q = V[F]
    return np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])


def _layer_vertices(F: NDArray[np.int64], n: int, rings: int
                    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """``(edges (e, 2), ring (n,), prev (n,), next (n,))``: the unique edges, each vertex's ring
    number (0 on the boundary, ``rings + 1`` beyond), and each boundary vertex's neighbours
    along its boundary loop (-1 elsewhere)."""
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    ring = np.full(n, rings + 1, dtype=np.int64)
    ring[np.unique(edges[cnt == 1])] = 0
    for r in range(1, rings + 1):
        prev_ring = ring == r - 1
        hit = np.zeros(n, dtype=bool)
        hit[edges[prev_ring[edges[:, 0]], 1]] = True
        hit[edges[prev_ring[edges[:, 1]], 0]] = True
        ring[hit & (ring > r)] = r
    # directed boundary edges as the quads run them: one loop successor per boundary vertex
    d = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.minimum(d[:, 0], d[:, 1]) * n + np.maximum(d[:, 0], d[:, 1])
    _, inv, c = np.unique(key, return_inverse=True, return_counts=True)
    bd = d[c[inv] == 1]
    nxt, prv = np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64)
    nxt[bd[:, 0]] = bd[:, 1]
    prv[bd[:, 1]] = bd[:, 0]
    return edges, ring, prv, nxt


def relax_boundary_layer(V: NDArray[np.float64], F: NDArray[np.int64], project: Project,
                         project_boundary: Project, *, fixed: NDArray[np.bool_] | None = None,
                         rings: int = LAYER_RINGS, rounds: int = LAYER_ROUNDS) -> NDArray[np.float64]:
    """The control mesh with its boundary layer evened out (see the module docstring).

    Parameters
    ----------
    V : (n, 3) float64
        Vertices on the surface, the boundary ones on its boundary curves.
    F : (m, 4) int64
        Quads.
    project, project_boundary : callable
        ``(k, 3) -> (k, 3)`` foot points on the surface / on the boundary curves.
    fixed : (n,) bool, optional
        Vertices that must not move (the cones).
    rings : int
        Rings inside the boundary that move (the boundary itself slides along it).
    rounds : int
        Smoothing rounds.

    Returns
    -------
    (n, 3) float64
        A new array; the input is not modified.
    """
    V = np.asarray(V, dtype=np.float64).copy()
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    edges, ring, prv, nxt = _layer_vertices(F, n, rings)
    hold = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).copy()
    inner = np.flatnonzero((ring >= 1) & (ring <= rings) & ~hold)
    slide = np.flatnonzero((ring == 0) & (prv >= 0) & (nxt >= 0) & ~hold)
    a, b = V[slide] - V[prv[slide]], V[nxt[slide]] - V[slide]
    cosang = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    slide = slide[cosang > np.cos(np.radians(CORNER_DEG))]
    if inner.size + slide.size == 0:
        return V
    deg = np.bincount(edges.ravel(), minlength=n).astype(np.float64)
    inner_all, slide_all = inner, slide
    for _ in range(int(rounds)):
        ratio0, normal0 = diagonal_ratio(V, F), _cell_normals(V, F)
        # only the vertices of cells with a poor ratio, and their neighbours' cells', move
        poor = np.zeros(n, dtype=bool)
        poor[F[ratio0 > SELECT_RATIO]] = True
        near = poor.copy()
        near[edges[poor[edges[:, 0]], 1]] = True
        near[edges[poor[edges[:, 1]], 0]] = True
        inner, slide = inner_all[near[inner_all]], slide_all[near[slide_all]]
        if inner.size + slide.size == 0:
            break
        S = np.zeros_like(V)
        np.add.at(S, edges[:, 0], V[edges[:, 1]])
        np.add.at(S, edges[:, 1], V[edges[:, 0]])
        W = V.copy()
        if inner.size:
            W[inner] = project(0.5 * V[inner] + 0.5 * S[inner] / deg[inner, None])
        if slide.size:
            W[slide] = project_boundary(0.5 * V[slide] + 0.25 * (V[prv[slide]] + V[nxt[slide]]))
        W = _undo_worse(V, W, F, ratio0, normal0)
        if np.allclose(W, V, rtol=0.0, atol=1e-12 * max(float(np.ptp(V)), 1.0)):
            break
        V = W
    return V


def _undo_worse(V: NDArray[np.float64], W: NDArray[np.float64], F: NDArray[np.int64],
                ratio0: NDArray[np.float64], normal0: NDArray[np.float64]) -> NDArray[np.float64]:
    """``W`` with the moves undone (back to ``V``) of every vertex of a cell that the round
    flipped or left with a diagonal ratio above both :data:`GOOD_RATIO` and its ratio before;
    repeated until no cell is (each undo can worsen a neighbour)."""
    W = W.copy()
    for _ in range(len(F) + 1):
        ratio = diagonal_ratio(W, F)
        flipped = np.einsum("mc,mc->m", _cell_normals(W, F), normal0) <= 0
        bad = flipped | ((ratio > GOOD_RATIO) & (ratio > ratio0 * (1 + 1e-9)))
        moved = np.any(W[F] != V[F], axis=(1, 2))
        bad &= moved
        if not bad.any():
            return W
        back = np.unique(F[bad])
        W[back] = V[back]
    return V.copy()

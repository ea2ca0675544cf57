"""Small parametric quad meshes for examples, tests and benchmarks."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.quadmesh import QuadMesh

__all__ = ["grid_faces", "grid", "rhombic_grid", "torus", "height_field", "jittered_grid",
           "slab_with_holes", "double_torus"]


def grid_faces(nu: int, nv: int, *, wrap_u: bool = False, wrap_v: bool = False) -> NDArray[np.int64]:
    """Quads of an ``nu x nv`` grid of cells; vertex ``(i, j)`` has index ``i * (nv + 1) + j``.

    With wrapping, the grid has ``nu`` (resp. ``nv``) vertex columns in that direction instead.

    Returns
    -------
    F : (nu * nv, 4) int64, counter-clockwise for increasing ``i`` then ``j``.
    """
    cu = nu if wrap_u else nu + 1
    cv = nv if wrap_v else nv + 1
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1 = (i + 1) % cu
    j1 = (j + 1) % cv
    idx = lambda a, b: a * cv + b  # noqa: E731
    return np.stack([idx(i, j), idx(i1, j), idx(i1, j1), idx(i, j1)], axis=1).astype(np.int64)


def grid(nu: int, nv: int, *, size: tuple[float, float] = (1.0, 1.0)) -> QuadMesh:
    """A flat square grid of ``nu x nv`` cells in the xy-plane, each cell ``size`` big."""
    x, y = np.meshgrid(np.arange(nu + 1) * size[0], np.arange(nv + 1) * size[1], indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    return QuadMesh(V, grid_faces(nu, nv))


def rhombic_grid(nu: int, nv: int, *, angle_deg: float = 60.0) -> QuadMesh:
    """A flat grid of congruent rhombi (orthogonal diagonals) with the given acute angle."""
    a = np.radians(angle_deg)
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.array([np.cos(a), np.sin(a), 0.0])
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
    V = i.ravel()[:, None] * e1 + j.ravel()[:, None] * e2
    return QuadMesh(V, grid_faces(nu, nv))


def height_field(nu: int, nv: int, f, *, size: tuple[float, float] = (1.0, 1.0)) -> QuadMesh:  # noqa: ANN001
    """A grid lifted by ``z = f(x, y)`` (vectorised callable)."""
    g = grid(nu, nv, size=size)
    V = g.V.copy()
    V[:, 2] = f(V[:, 0], V[:, 1])
    return g.copy(V)


def torus(nu: int, nv: int, *, R: float = 2.0, r: float = 1.0) -> QuadMesh:
    """A closed torus with ``nu x nv`` quads (bipartite iff both counts are even)."""
    u = 2 * np.pi * np.arange(nu) / nu
    v = 2 * np.pi * np.arange(nv) / nv
    U, W = np.meshgrid(u, v, indexing="ij")
    U, W = U.ravel(), W.ravel()
    V = np.stack([(R + r * np.cos(W)) * np.cos(U), (R + r * np.cos(W)) * np.sin(U), r * np.sin(W)], axis=1)
    return QuadMesh(V, grid_faces(nu, nv, wrap_u=True, wrap_v=True))


def jittered_grid(n: int, jitter: float, seed: int = 0, shear: float = 0.0, curve: str = "saddle"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """An ``n x n`` quad grid on a surface with every interior vertex moved at random by up to
    ``jitter`` x the edge length in both parameter directions (a noisy scan, a hand-edited
    mesh), lifted back onto the surface.

    Returns ``V (n+1)^2 x 3`` float64 and ``F (n^2, 4)`` int64 (one row of vertices per u).
    ``curve``: ``"saddle"`` (``z = (x^2 - y^2) / 2`` over ``[-1, 1]^2``) or ``"wave"``
    (``z = 0.15 sin(2 pi x)``, a corrugated facade). ``shear`` shears the grid
    (``x += shear * y``): a parallelogram grid, its diagonals off the principal directions.
    """
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1), indexing="ij")
    h = 2.0 / n
    inner = np.zeros(u.shape, dtype=bool)
    inner[1:-1, 1:-1] = True
    x = u + shear * v + rng.uniform(-jitter * h, jitter * h, u.shape) * inner
    y = v + rng.uniform(-jitter * h, jitter * h, u.shape) * inner
    z = (x**2 - y**2) / 2.0 if curve == "saddle" else 0.15 * np.sin(2.0 * np.pi * x)
    V = np.stack([x, y, z], -1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


def slab_with_holes(nx: int, ny: int, holes: list[tuple[int, int, int, int]], *,
                    thickness: float = 1.0) -> QuadMesh:
    """The closed boundary of a one-cell-thick slab of ``nx x ny`` unit cells with rectangular
    holes cut through it: a quad mesh of genus ``len(holes)``, outward oriented.

    Parameters
    ----------
    nx, ny : int
    holes : list of (i0, j0, i1, j1)
        Cells ``i0 <= i < i1, j0 <= j < j1`` are removed. Keep every hole at least one cell from
        the outer border and from the other holes (the surface is then edge-manifold).
    thickness : float
        Height of the slab (its cells are ``1 x 1 x thickness``).
    """
    solid = np.ones((nx, ny), dtype=bool)
    for i0, j0, i1, j1 in holes:
        solid[i0:i1, j0:j1] = False
    pad = np.pad(solid, 1)  # pad[i + 1, j + 1] is cell (i, j); outside is empty
    idx = lambda i, j, k: (i * (ny + 1) + j) * 2 + k  # noqa: E731
    ci, cj = np.nonzero(solid)
    faces = [np.stack([idx(ci, cj, 1), idx(ci + 1, cj, 1), idx(ci + 1, cj + 1, 1), idx(ci, cj + 1, 1)], 1),
             np.stack([idx(ci, cj, 0), idx(ci, cj + 1, 0), idx(ci + 1, cj + 1, 0), idx(ci + 1, cj, 0)], 1)]
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        open_side = ~pad[ci + 1 + di, cj + 1 + dj]
        i, j = ci[open_side], cj[open_side]
        if di == 1:
            q = [idx(i + 1, j, 0), idx(i + 1, j + 1, 0), idx(i + 1, j + 1, 1), idx(i + 1, j, 1)]
        elif di == -1:
            q = [idx(i, j, 0), idx(i, j, 1), idx(i, j + 1, 1), idx(i, j + 1, 0)]
        elif dj == 1:
            q = [idx(i, j + 1, 0), idx(i, j + 1, 1), idx(i + 1, j + 1, 1), idx(i + 1, j + 1, 0)]
        else:
            q = [idx(i, j, 0), idx(i + 1, j, 0), idx(i + 1, j, 1), idx(i, j, 1)]
        faces.append(np.stack(q, 1))
    F = np.concatenate(faces).astype(np.int64)
    used, F = np.unique(F, return_inverse=True)
    k, rest = used % 2, used // 2
    V = np.stack([rest // (ny + 1), rest % (ny + 1), k * thickness], axis=1).astype(np.float64)
    return QuadMesh(V, F.reshape(-1, 4))


def double_torus(subdivisions: int = 2, *, size: float = 1.0) -> QuadMesh:
    """A smooth closed genus-2 quad mesh (a "double torus"): a slab of 8 x 4 cells with two
    2 x 2 holes, smoothed by ``subdivisions`` Catmull-Clark steps and scaled so that its
    length along x is about ``8 size``.

    The control mesh has irregular vertices (valence 3 and 5) at the slab's corners, and its
    vertices are 2-colourable after one step, so it has diagonal meshes (paper Fig. 24).
    """
    from checker_cad.mesh.subdivision import catmull_clark

    slab = slab_with_holes(8, 4, [(1, 1, 3, 3), (5, 1, 7, 3)], thickness=1.5)
    V, F = catmull_clark(slab.V - slab.V.mean(axis=0), slab.F, max(int(subdivisions), 1))
    return QuadMesh(V * (8.0 * size / np.ptp(V[:, 0])), F)

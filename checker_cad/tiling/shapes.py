"""Ready-made admissible boundaries: regular polygons, rectangles, circles and ellipses.

Sizes are in edge counts (every edge has length 2). All builders return a validated
:class:`~checker_cad.tiling.boundary.Boundary` whose first half-edge starts at the origin.

Circle and ellipse method
-------------------------
A convex admissible loop uses each direction at most once as a run, so it is described by
12 run lengths ``X_k >= 0``. For a centrally symmetric target (circle, ellipse) we take
``X_{k+6} = X_k``: the loop then closes *exactly* (opposite runs cancel in all four integer
coordinates) and it is a zonogon, which always has a rhombic tiling without triangles.
Its support function is linear in the run lengths,
``h_Z(u) = 1/2 * sum_k X_k |E_k . u|``, and for convex sets the Hausdorff distance is
``max_u |h_Z(u) - h_E(u)|`` with ``h_E(u) = sqrt((2a u_x)^2 + (2b u_y)^2)`` for the ellipse of
semi-axes ``2a, 2b``. So we solve the minimax fit as a small linear programme (scipy), then
search the integer lattice around its solution (every ``X_k`` within -1..+2 of the LP value,
4^6 candidates, vectorised) for the integer run lengths of least Hausdorff distance. The
result is the best centrally symmetric convex admissible approximation, and its exact
Hausdorff distance (sampled at 1/4 degree) is logged.

Examples
--------
>>> shape_boundary("12gon:2").n_edges
24
>>> shape_boundary("rectangle:4x2").twice_area()
(64, 0)
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.lattice import DIRECTIONS_4D, to_xy

__all__ = [
    "SHAPES",
    "shape_boundary",
    "hexagon",
    "dodecagon",
    "rectangle",
    "square",
    "triangle",
    "circle",
    "ellipse",
    "zonogon",
    "convex_hausdorff",
]

log = logging.getLogger("checker_cad.tiling.shapes")


def _count(name: str, value: object) -> int:
    try:
        n = int(value)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        raise BoundaryError(f"{name} must be a positive integer edge count, got {value!r}") from None
    if n != value and not (isinstance(value, str) and str(n) == value.strip()):
        raise BoundaryError(f"{name} must be a whole number of edges, got {value!r}")
    if n < 1:
        raise BoundaryError(f"{name} must be >= 1 edge, got {n}")
    return n


def _runs(runs: list[tuple[int, int]]) -> tuple[int, ...]:
    out: list[int] = []
    for d, n in runs:
        out.extend([d % 12] * int(n))
    return tuple(out)


def hexagon(side: int) -> Boundary:
    """Regular hexagon with ``side`` edges per side (directions 0, 2, 4, 6, 8, 10)."""
    n = _count("hexagon side", side)
    return Boundary(_runs([(2 * i, n) for i in range(6)]))


def dodecagon(side: int) -> Boundary:
    """Regular 12-gon with ``side`` edges per side (directions 0..11); 2*area = 6(2+sqrt3)(2n)^2."""
    n = _count("12-gon side", side)
    return Boundary(_runs([(i, n) for i in range(12)]))


def rectangle(w: int, h: int | None = None) -> Boundary:
    """Axis-aligned rectangle of ``w`` x ``h`` edges (``h`` defaults to ``w``)."""
    wn = _count("rectangle width", w)
    hn = _count("rectangle height", w if h is None else h)
    return Boundary(_runs([(0, wn), (3, hn), (6, wn), (9, hn)]))


def square(side: int) -> Boundary:
    """Axis-aligned square of ``side`` edges."""
    return rectangle(side, side)


def triangle(side: int) -> Boundary:
    """Equilateral triangle with ``side`` edges per side (directions 0, 4, 8)."""
    n = _count("triangle side", side)
    return Boundary(_runs([(0, n), (4, n), (8, n)]))


def zonogon(runs: "list[int] | tuple[int, ...]") -> Boundary:
    """Centrally symmetric convex loop with run lengths ``runs[k]`` for directions k and k+6.

    Parameters
    ----------
    runs : (6,) int >= 0
        Number of edges in directions ``k`` and ``k + 6`` for ``k = 0..5``; at least two
        must be non-zero.
    """
    X = [int(x) for x in runs]
    if len(X) != 6 or min(X) < 0 or sum(1 for x in X if x > 0) < 2:
        raise BoundaryError(f"zonogon needs 6 run lengths >= 0 with at least two non-zero, got {runs!r}")
    return Boundary(_runs([(k, X[k % 6]) for k in range(12)]))


# --------------------------------------------------------------------------- ellipse fit
_NU = 720  # support-function samples over a half turn (1/4 degree)


def _unit_dirs(n: int = _NU) -> np.ndarray:
    t = np.linspace(0.0, np.pi, n, endpoint=False)
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def _zonogon_support_matrix(U: np.ndarray) -> np.ndarray:
    """(n, 6): h_Z(u) = M @ X for run lengths X of directions 0..5."""
    E = to_xy(DIRECTIONS_4D[:6])  # (6, 2)
    return 0.5 * np.abs(U @ E.T)


def convex_hausdorff(runs: np.ndarray, a: float, b: float) -> np.ndarray:
    """Hausdorff distance between zonogons and the ellipse of semi-axes ``2a``, ``2b``.

    Parameters
    ----------
    runs : (..., 6) float
        Run lengths (the zonogon is centred on the ellipse's centre).
    a, b : float
        Semi-axes in edge counts.

    Returns
    -------
    d : (...) float64, ``max_u |h_Z(u) - h_E(u)|`` over 720 directions.
    """
    U = _unit_dirs()
    M = _zonogon_support_matrix(U)
    hE = np.hypot(2 * a * U[:, 0], 2 * b * U[:, 1])
    return np.abs(np.asarray(runs, dtype=float) @ M.T - hE).max(axis=-1)


def _fit_ellipse_runs(a: float, b: float) -> tuple[np.ndarray, float]:
    from scipy.optimize import linprog

    U = _unit_dirs(180)
    M = _zonogon_support_matrix(U)
    hE = np.hypot(2 * a * U[:, 0], 2 * b * U[:, 1])
    n = len(U)
    # variables X0..X5, t ; minimise t subject to |M X - hE| <= t
    c = np.r_[np.zeros(6), 1.0]
    A = np.block([[M, -np.ones((n, 1))], [-M, -np.ones((n, 1))]])
    rhs = np.r_[hE, -hE]
    res = linprog(c, A_ub=A, b_ub=rhs, bounds=[(0, None)] * 7, method="highs")
    x0 = res.x[:6] if res.status == 0 else np.full(6, np.pi * (a + b) / 12.0)
    base = np.floor(x0).astype(np.int64)
    offs = np.array(np.meshgrid(*[np.arange(-1, 3)] * 6, indexing="ij")).reshape(6, -1).T
    cand = np.maximum(base[None, :] + offs, 0)
    cand = np.unique(cand, axis=0)
    cand = cand[(cand > 0).sum(axis=1) >= 2]
    d = convex_hausdorff(cand, a, b)
    best = int(np.argmin(d))
    return cand[best], float(d[best])


def _radius(name: str, value: object) -> float:
    try:
        r = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise BoundaryError(f"{name} must be a positive number of edges, got {value!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise BoundaryError(f"{name} must be a positive number of edges, got {value!r}")
    return r


def ellipse(a: float, b: float, *, fine: bool = False) -> Boundary:
    """Best convex centrally symmetric admissible approximation of an axis-aligned ellipse.

    Parameters
    ----------
    a, b : float
        Semi-axes along x and y in edge counts (lengths ``2a`` and ``2b``).
    fine : bool
        Instead of the convex zonogon (whose 12 directions limit it to a few percent of the
        radius), follow the curve with a balanced non-convex loop
        (:func:`~checker_cad.tiling.outline.fit_outline`, ``balanced=True``): within about half
        an edge at any size, but a rhombus tiling is then not guaranteed.

    Returns
    -------
    Boundary
        A zonogon (see the module docstring for the method); always closes exactly.
    """
    a, b = _radius("ellipse semi-axis a", a), _radius("ellipse semi-axis b", b)
    if fine:
        from checker_cad.tiling.outline import fit_outline

        n = max(64, int(np.ceil(8 * (a + b))))
        t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False) - 0.5 * np.pi  # start at the bottom
        pts = np.stack([2.0 * a * np.cos(t), 2.0 * b * np.sin(t)], axis=1)
        res = fit_outline(pts, edge_length=2.0, balanced=True)
        log.info("ellipse(%g, %g, fine=True): %s", a, b, res.message)
        return res.boundary
    X, dist = _fit_ellipse_runs(a, b)
    log.info("ellipse(%g, %g): runs %s, Hausdorff distance %.3f (edge length 2)", a, b, X.tolist(), dist)
    return zonogon(X.tolist())


def circle(radius: float, *, fine: bool = False) -> Boundary:
    """Best convex centrally symmetric admissible approximation of a circle.

    Parameters
    ----------
    radius : float
        Radius in edge counts (length ``2 * radius``).
    fine : bool
        Follow the circle with a balanced non-convex loop instead (see :func:`ellipse`).
    """
    r = _radius("circle radius", radius)
    return ellipse(r, r, fine=fine)


#: shape name -> builder; sizes "N" or "WxH"
SHAPES: dict[str, Callable[..., Boundary]] = {
    "hexagon": hexagon,
    "dodecagon": dodecagon,
    "12gon": dodecagon,
    "rectangle": rectangle,
    "square": square,
    "triangle": triangle,
    "circle": circle,
    "ellipse": ellipse,
}

_TWO = {"rectangle", "ellipse"}


def shape_boundary(spec: str) -> Boundary:
    """Build a boundary from ``"NAME:SIZE"`` (CLI ``--shape``).

    Parameters
    ----------
    spec : str
        ``hexagon:N``, ``12gon:N`` / ``dodecagon:N``, ``rectangle:WxH``, ``square:N``,
        ``triangle:N``, ``circle:R``, ``ellipse:AxB`` (sizes in edge counts; circle and
        ellipse accept decimals).

    Raises
    ------
    BoundaryError
        Unknown name (the message lists the valid names) or bad size.
    """
    name, sep, size = str(spec).partition(":")
    name = name.strip().lower()
    if name not in SHAPES:
        raise BoundaryError(
            f"unknown shape {name!r}: valid names are {', '.join(sorted(SHAPES))} "
            "(use NAME:SIZE, e.g. 12gon:4, rectangle:6x3, ellipse:6x3)",
            shape=name,
        )
    if not sep or not size.strip():
        raise BoundaryError(f"shape {name!r} needs a size: '{name}:{'WxH' if name in _TWO else 'N'}'")
    parts = [p.strip() for p in size.lower().split("x")]
    if any(not p for p in parts) or len(parts) > 2:
        raise BoundaryError(f"bad size {size!r} for shape {name!r}: expected N or WxH")
    if len(parts) == 2 and name not in _TWO:
        raise BoundaryError(f"shape {name!r} takes one size N, got {size!r}")
    builder = SHAPES[name]
    if name in ("circle", "ellipse"):
        vals = [_radius(f"{name} size", p) for p in parts]
    else:
        vals = [_count(f"{name} size", p) for p in parts]
    if name == "ellipse" and len(vals) == 1:
        vals = vals * 2
    return builder(*vals)

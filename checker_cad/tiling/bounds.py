"""Exact lower bounds on the number of triangles of a tiling, and a size estimate.

Zone balance
------------
Walk the boundary of every tile counter-clockwise: interior edges are walked once in each
direction, so summed over all tiles the edges of line ``l`` (directions ``l`` and ``l + 6``)
give the boundary's balance ``b_l = n_l - n_{l+6}`` (outer loop counter-clockwise, holes
clockwise). A rhombus has edges ``a, b, a + 6, b + 6``: balance 0. The four triangles have
balances ``+v0`` (directions 0, 4, 8), ``+v1`` (1, 5, 9), ``-v0`` (2, 6, 10) and ``-v1``
(3, 7, 11) with ``v0 = e0 - e2 + e4`` and ``v1 = e1 - e3 + e5``. So ``b = k0 v0 + k1 v1``
with ``k0 = n_tri(0) - n_tri(2)`` and ``k1 = n_tri(1) - n_tri(3)``, and every tiling has at
least ``|k0| + |k1|`` triangles, with the same parity (the exact area row
``4 n_60 + 2 n_tri = q`` gives the parity too). A proven-infeasible tiling with that many
triangles raises the bound by 2.

Exact area
----------
Twice the area of a tiling is ``p + q sqrt3`` with ``p = 8 n_90 + 4 n_30`` and
``q = 4 n_60 + 2 n_tri`` (squares 4, 30 degree rhombi 2, 60 degree rhombi ``2 sqrt3``,
triangles ``sqrt3``). So a domain whose exact twice area has ``q < 2 * lower bound`` (in
particular ``q < 0``) or ``p < 0`` has **no tiling at all**, and ``n_tri <= q / 2``
(:func:`area_obstruction`). Outlines fitted mostly along the 0/90 degree lines (letters,
facades) often close with a few irrational correction edges that make ``q`` negative:
:func:`checker_cad.tiling.outline.fit_outline` screens its fits with this test.

Size
----
:func:`estimate_size` predicts the number of candidate points and placements of the P^2
model from the projected area (exact integer shoelace) before anything is enumerated, and
the peak memory of the run, so that a domain too big for the machine is refused at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from checker_cad.tiling.lattice import loop_vertices, to_p2

__all__ = ["TriangleBound", "triangle_lower_bound", "area_obstruction", "SizeEstimate", "estimate_size",
           "estimate_from_area",
           "available_memory", "memory_budget"]


@dataclass(frozen=True)
class TriangleBound:
    """A lower bound on the number of triangles.

    Attributes
    ----------
    value : int
    k0, k1 : int
        The net triangle counts of the two orientation pairs the boundary forces.
    reason : str
    """

    value: int
    k0: int
    k1: int
    reason: str


def triangle_lower_bound(boundary: Any) -> TriangleBound:
    """The zone-balance bound of the module docstring (exact, from the directions only)."""
    d = np.concatenate([np.asarray(boundary.dirs, dtype=np.int64)]
                       + [np.asarray(h.dirs, dtype=np.int64) for h in boundary.holes]) % 12
    cnt = np.bincount(d, minlength=12)
    b = cnt[:6] - cnt[6:]
    k0, k1 = int(b[0]), int(b[1])
    # a closed loop always satisfies b = k0 v0 + k1 v1 (the kernel of the 6 edge lines)
    lb = abs(k0) + abs(k1)
    reason = ("zone balance: every direction occurs as often as its opposite" if lb == 0 else
              f"zone balance: the boundary's direction counts force {abs(k0)} + {abs(k1)} "
              "net triangles")
    return TriangleBound(lb, k0, k1, reason)


def area_obstruction(boundary: Any) -> str | None:
    """Why the exact area proves that ``boundary`` has no tiling, or None (module docstring).

    Parameters
    ----------
    boundary : Boundary
        With ``twice_area() -> (p, q)`` (exact, ``p + q sqrt3``) and ``dirs`` / ``holes``.

    Returns
    -------
    str or None
        A sentence with the evidence; None when the area allows a tiling (necessary only).
    """
    p, q = boundary.twice_area()
    lb = triangle_lower_bound(boundary).value
    if p < 0 or p % 4:
        return (f"the exact area's rational part p = {p} (twice the area is p + q*sqrt3) is not "
                "8 n_90 + 4 n_30 >= 0 for any tile counts")
    if q < 2 * lb or (q // 2 - lb) % 2:
        return (f"the exact area's irrational part q = {q} (twice the area is p + q*sqrt3) must "
                f"be 4 n_60 + 2 n_tri with n_tri >= {lb} (zone balance), so no tiling exists")
    return None


@dataclass(frozen=True)
class SizeEstimate:
    """What a domain will cost before it is enumerated.

    Attributes
    ----------
    points : int
        Candidate points of the P^2 model (lattice points of the projected domain).
    placements : int
    tiles : int
        Expected number of tiles.
    bytes : int
        Expected peak memory of the tiling run.
    """

    points: int
    placements: int
    tiles: int
    bytes: int


#: measured on outlines and 12-gons: placements per P^2 point (with / without triangles)
PLACEMENTS_PER_POINT = (13.0, 17.5)
#: measured peak memory per placement (placements, incidence, CP-SAT model), bytes
BYTES_PER_PLACEMENT = 2600
#: the interpreter, numpy, OR-Tools
BASE_BYTES = 250 * 2**20


def estimate_size(boundary: Any, *, triangles: bool) -> SizeEstimate:
    """Estimate points, placements, tiles and peak memory of ``boundary`` (module docstring)."""
    def p2_area(V4: Any) -> int:
        P = to_p2(V4)
        x, y = P[:, 0], P[:, 1]
        return int(abs((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())) // 2

    area = p2_area(loop_vertices(boundary.dirs)[:-1])
    for h in boundary.holes:
        area -= p2_area(loop_vertices(h.dirs, h.start)[:-1])
    return estimate_from_area(float(boundary.area()), len(boundary.dirs), triangles=triangles,
                              p2_area=max(area, 0))


def estimate_from_area(area: float, n_edges: int, *, triangles: bool,
                       p2_area: float | None = None) -> SizeEstimate:
    """:func:`estimate_size` from the Euclidean area (lattice units, edge length 2) and the
    number of boundary edges, before any boundary exists (an outline not yet fitted).

    ``p2_area`` is the projected area (default ``area``: P^2 stretches irrational lengths by
    up to 2 / sqrt3, measured 1.00-1.17 times the Euclidean area on outlines and 12-gons,
    so the default is about a lower estimate, for refusing a domain up front).
    """
    a2 = float(area if p2_area is None else p2_area)
    points = int(max(a2, 0.0)) + int(n_edges) // 2 + 1
    placements = int(points * PLACEMENTS_PER_POINT[1 if triangles else 0])
    # the Euclidean area over an average tile of area ~3
    tiles = int(max(float(area), 0.0) / 3.0) + 1
    return SizeEstimate(points, placements, tiles, BASE_BYTES + BYTES_PER_PLACEMENT * placements)


#: the default memory budget of one tiling run (the issue's target: 10,000 tiles in 4 GiB);
#: the environment variable ``CHECKER_CAD_TILING_MEMORY_GB`` overrides it
DEFAULT_BUDGET = 4 * 2**30


def memory_budget() -> int:
    """Bytes one tiling run may use: the smaller of the available memory and the budget
    (:data:`DEFAULT_BUDGET` or ``CHECKER_CAD_TILING_MEMORY_GB``)."""
    import os

    budget = DEFAULT_BUDGET
    env = os.environ.get("CHECKER_CAD_TILING_MEMORY_GB")
    if env:
        try:
            budget = int(float(env) * 2**30)
        except ValueError:
            pass
    return min(budget, available_memory())


def available_memory() -> int:
    """Bytes of memory available to this process (``MemAvailable``; 4 GiB if unknown)."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - psutil missing or unsupported platform
        try:
            with open("/proc/meminfo") as fh:
                for line in fh:
                    if line.startswith("MemAvailable:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
    return 4 * 2**30

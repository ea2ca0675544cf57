"""Which smooth regions are panelled, at what density, before any meshing.

A smooth region narrower than about two edge lengths (a fillet strip, a chamfer, a thin step
face) cannot carry a quad mesh of that edge length, and refusing the whole model for it
(the old behaviour) left most real CAD parts unpanelled. :func:`plan_regions` decides for
each region, from areas and edge lengths only (milliseconds per face, no meshing):

1. **merge**: a narrow region is joined to the neighbour it shares the longest nearly
   tangent edge with (normals within :data:`MERGE_ANGLE_DEG` along the whole edge: a G1
   edge whose CAD continuity flag says C0, as in many STEP files), and measured again;
2. **finer**: a region still narrow is meshed at its own edge length, half its width, when
   that is at least :data:`MIN_LOCAL_FRACTION` of the model's (regions are meshed apart,
   their meshes meet only along sharp edges, so no transition is needed);
3. **skip**: a region narrower still is left out and named (index, faces, area, reason).

A region curved tighter than the edge length (a cylinder, sphere, torus or cone whose radius
is under :data:`EDGE_PER_RADIUS` edge lengths) is meshed finer, or skipped, the same way.

The width of a region is that of the rectangle with the region's area ``A`` and boundary
length ``P``: ``w = (P/2 - sqrt(P^2/4 - 4A)) / 2`` (``P/4`` when no such rectangle exists,
``sqrt(A)`` for a closed region). A strip of width ``w`` gives exactly ``w``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EDGE_PER_RADIUS", "MERGE_ANGLE_DEG", "MIN_LOCAL_FRACTION", "NARROW_EDGES", "PlannedRegion",
           "RegionPlan", "plan_regions", "region_widths"]

#: a region narrower than this many edge lengths is merged, meshed finer or skipped
NARROW_EDGES = 2.0

#: two faces whose normals differ by at most this along their common edge are merged (degrees)
MERGE_ANGLE_DEG = 5.0

#: a curved region is meshed at most this many times its smallest radius of curvature (an
#: analytic face's, :attr:`~checker_cad.adapters.regions.FaceGraph.radius`) apart: about six
#: quads around a cylinder, 12 % of the radius between a quad and the surface; coarser, its
#: quads fold over on small cylinders and fillets
EDGE_PER_RADIUS = 1.0

#: a narrow region is meshed at half its width when that is at least this fraction of the
#: model's edge length; narrower regions are skipped
MIN_LOCAL_FRACTION = 0.25


@dataclass(frozen=True)
class PlannedRegion:
    """One region to panel.

    Attributes
    ----------
    shape : TopoDS_Shape
        The region's face, or a compound of its faces.
    faces : list of int
        Its faces' indices in the whole shape (from 0).
    area, width : float
        Model units squared, model units.
    edge_length : float
        The region's target edge length (the model's, or finer for a narrow region).
    merged_from : list of int
        The smooth-region numbers (from 1) joined into this one, itself included.
    """

    shape: Any
    faces: list[int]
    area: float
    width: float
    edge_length: float
    merged_from: list[int]


@dataclass
class RegionPlan:
    """The result of :func:`plan_regions`.

    Attributes
    ----------
    regions : list of PlannedRegion
        The regions to mesh, largest (by area) first.
    skipped : list of dict
        ``{"region", "faces", "area", "width", "reason"}`` per region left out.
    merged : list of dict
        ``{"region", "into", "angle_deg", "width"}`` per narrow region joined to a neighbour.
    finer : list of dict
        ``{"region", "width", "edge_length"}`` per region meshed finer than the model.
    edge_length : float
        The model's edge length.
    n_smooth_regions : int
        Before merging.
    seconds : float
    """

    regions: list[PlannedRegion]
    skipped: list[dict[str, Any]]
    merged: list[dict[str, Any]]
    finer: list[dict[str, Any]]
    edge_length: float
    n_smooth_regions: int
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def estimate_quads(self) -> float:
        """About area / edge length^2, summed over the planned regions."""
        return float(sum(r.area / r.edge_length ** 2 for r in self.regions))

    def to_dict(self) -> dict[str, Any]:
        return {"edge_length": self.edge_length, "n_smooth_regions": self.n_smooth_regions,
                "n_regions": len(self.regions), "merged": list(self.merged),
                "finer": list(self.finer), "skipped": list(self.skipped),
                "estimated_quads": self.estimate_quads(), "seconds": self.seconds}


def region_widths(graph: Any, groups: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Area ``(g,)`` and equivalent-rectangle width ``(g,)`` of each face group."""
    label = np.full(len(graph.faces), -1, dtype=np.int64)
    for g, faces in enumerate(groups):
        label[faces] = g
    area = np.array([graph.area[f].sum() for f in groups], dtype=np.float64)
    i, j = graph.pairs[:, 0], graph.pairs[:, 1]
    li = label[i]
    lj = np.where(j >= 0, label[np.maximum(j, 0)], -1)
    perim = np.zeros(len(groups))
    cut = (li != lj) & np.array([k != "degenerate" for k in graph.kind], dtype=bool)
    np.add.at(perim, li[cut], graph.length[cut])
    np.add.at(perim, lj[cut & (lj >= 0)], graph.length[cut & (lj >= 0)])
    half = perim / 2.0
    disc = half ** 2 - 4.0 * area
    width = np.where(disc >= 0, (half - np.sqrt(np.maximum(disc, 0.0))) / 2.0, perim / 4.0)
    width = np.where(perim > 1e-9 * np.sqrt(area), width, np.sqrt(area))  # closed: no boundary
    return area, width


def plan_regions(graph: Any, groups: list[list[int]], edge_length: float, *,
                 units: str = "model", merge_angle_deg: float = MERGE_ANGLE_DEG,
                 min_local_fraction: float = MIN_LOCAL_FRACTION) -> RegionPlan:
    """Merge, refine or skip the narrow regions of a shape (see the module docstring).

    Parameters
    ----------
    graph : FaceGraph
        Of the whole shape (:func:`~checker_cad.adapters.regions.face_graph`).
    groups : list of list of int
        Its smooth regions as face indices (:func:`~checker_cad.adapters.regions.smooth_groups`).
    edge_length : float
        The model's target edge length.
    units : str
        Named with the areas in ``skipped``.

    Returns
    -------
    RegionPlan
    """
    import time

    from checker_cad.adapters.regions import group_shape

    t0 = time.perf_counter()
    h = float(edge_length)
    n0 = len(groups)
    members = [[g + 1] for g in range(n0)]
    merged = _merge_narrow(graph, [list(g) for g in groups], members, h, merge_angle_deg)
    groups, members, merges = merged
    area, width = region_widths(graph, groups)
    planned, skipped, finer = [], [], []
    for g in np.argsort(-area, kind="stable"):
        g = int(g)
        faces = sorted(groups[g])
        h_r, radius = h, _region_radius(graph, faces)
        if width[g] < NARROW_EDGES * h or radius * EDGE_PER_RADIUS < h:
            h_r = min(float(width[g]) / NARROW_EDGES, EDGE_PER_RADIUS * radius, h)
            if h_r < min_local_fraction * h:
                skipped.append(_skip_entry(members[g], faces, area[g], width[g], units,
                                           _skip_reason(width[g], radius, h, units,
                                                        min_local_fraction)))
                continue
            finer.append({"region": members[g][0], "width": float(width[g]), "edge_length": h_r,
                          **({"radius": radius} if np.isfinite(radius) else {})})
        planned.append(PlannedRegion(group_shape(graph, faces), faces, float(area[g]),
                                     float(width[g]), h_r, members[g]))
    return RegionPlan(planned, skipped, merges, finer, h, n0,
                      time.perf_counter() - t0)


def _region_radius(graph: Any, faces: list[int]) -> float:
    """The smallest radius of curvature among the faces holding at least a quarter of the
    region's area (a fillet merged into a large plate does not set the plate's density)."""
    radius = getattr(graph, "radius", None)
    if radius is None:
        return float("inf")
    a = graph.area[faces]
    big = a >= 0.25 * a.sum()
    return float(np.min(radius[faces][big], initial=np.inf))


def _skip_reason(width: float, radius: float, h: float, units: str, fraction: float) -> str:
    """Why a region is skipped: narrower than, or curved tighter than, the edge length allows."""
    if width / NARROW_EDGES < fraction * h:
        return (f"{width:.3g} {units} wide, narrower than {NARROW_EDGES * fraction:g} x the edge "
                f"length {h:.4g}, with no tangent neighbour to merge into")
    return (f"radius of curvature {radius:.3g} {units}, under {fraction / EDGE_PER_RADIUS:g} x "
            f"the edge length {h:.4g}: its quads would fold over")


def _skip_entry(members: list[int], faces: list[int], area: float, width: float, units: str,
                reason: str) -> dict[str, Any]:
    return {"region": members[0], "merged_regions": members, "faces": [f + 1 for f in faces],
            "area": float(area), "area_units": f"{units}^2", "width": float(width),
            "reason": reason}


def _merge_narrow(graph: Any, groups: list[list[int]], members: list[list[int]], h: float,
                  max_angle: float) -> tuple[list[list[int]], list[list[int]], list[dict[str, Any]]]:
    """Join narrow groups to their most tangent-connected neighbour, in rounds (every narrow
    group of a round at once, narrowest first), until a round joins none."""
    merges: list[dict[str, Any]] = []
    angle_cache: dict[int, float] = {}
    while True:
        _, width = region_widths(graph, groups)
        label = np.full(len(graph.faces), -1, dtype=np.int64)
        for g, faces in enumerate(groups):
            label[faces] = g
        parent = list(range(len(groups)))
        root = _finder(parent)
        for g in np.argsort(width, kind="stable"):
            g = int(g)
            if width[g] >= NARROW_EDGES * h:
                break
            target = _best_neighbour(graph, label, g, max_angle, angle_cache)
            if target is None or root(target[0]) == root(g):
                continue
            merges.append({"region": members[g][0], "into": members[target[0]][0],
                           "angle_deg": target[1], "width": float(width[g])})
            parent[root(g)] = root(target[0])
        if all(parent[g] == g for g in range(len(groups))):
            return groups, members, merges
        joined: dict[int, tuple[list[int], list[int]]] = {}
        for g in range(len(groups)):
            faces, names = joined.setdefault(root(g), ([], []))
            faces += groups[g]
            names += members[g]
        groups = [v[0] for v in joined.values()]
        members = [v[1] for v in joined.values()]


def _finder(parent: list[int]) -> Any:
    """The root-finding function of the union-find forest ``parent`` (paths halved)."""
    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    return root


def _best_neighbour(graph: Any, label: np.ndarray, g: int, max_angle: float,
                    cache: dict[int, float]) -> tuple[int, float] | None:
    """The group sharing the longest nearly tangent boundary with group ``g``, and the
    largest angle along it; None when no edge of ``g`` is within ``max_angle``."""
    i, j = graph.pairs[:, 0], graph.pairs[:, 1]
    li = label[i]
    lj = np.where(j >= 0, label[np.maximum(j, 0)], -1)
    shared: dict[int, list[float]] = {}
    for k in np.flatnonzero(((li == g) ^ (lj == g)) & (lj >= 0)):
        k = int(k)
        if k not in cache:
            cache[k] = graph.dihedral_deg(k)
        if not cache[k] <= max_angle:
            continue
        other = int(lj[k] if li[k] == g else li[k])
        got = shared.setdefault(other, [0.0, 0.0])
        got[0] += float(graph.length[k])
        got[1] = max(got[1], cache[k])
    if not shared:
        return None
    best = max(shared, key=lambda o: shared[o][0])
    return best, shared[best][1]

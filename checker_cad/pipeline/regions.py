"""Shapes with sharp edges: one checkerboard per smooth region, merged into one result.

A solid such as a box cannot be meshed as one quad control mesh: quads and pattern faces
would fold over its 90-degree edges. :func:`split_regions` groups the faces into smooth regions
(:func:`checker_cad.adapters.regions.smooth_regions`, the projector's notion of "sharp");
:func:`checkerboard_regions` runs the per-surface pipeline (remesh -> optimise -> pattern) on
each region at one common edge length, so that no control quad and no panel straddles a
sharp edge, and :func:`merge_patterns` joins the regions' patterns into one
:class:`~checker_cad.mesh.Pattern` (the regions' meshes are disjoint: a vertex on a sharp edge
appears once per region).

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RegionsResult", "checkerboard_regions", "merge_meshes", "merge_patterns", "split_regions"]

log = logging.getLogger("checker_cad.pipeline")


def split_regions(shape_or_path: Any, method: str = "auto") -> list[Any] | None:
    """The smooth regions of a CAD input, or None when it is one region (or a mesh file).

    Parameters
    ----------
    shape_or_path : CAD object, CAD/mesh file path, or MeshInput
    method : str
        The meshing method; ``"as-is"`` and ``"instant-meshes"`` (mesh inputs) are never split.

    Returns
    -------
    list of TopoDS_Shape or None
        Two or more regions (largest first), or None: then the shape takes the one-surface path.
    """
    from checker_cad.adapters.inputs import MeshInput, load_input
    from checker_cad.adapters.regions import smooth_regions

    if method in ("as-is", "instant-meshes"):
        return None
    src = load_input(shape_or_path)
    if isinstance(src, MeshInput):
        return None
    regions = smooth_regions(src)
    return regions if len(regions) > 1 else None


def merge_patterns(patterns: list[Any], meshes: list[Any]) -> Any:
    """Join the patterns of disjoint control meshes into one pattern.

    Parameters
    ----------
    patterns : list of Pattern
        ``patterns[i]`` made from ``meshes[i]`` (same ``lam``).
    meshes : list of QuadMesh

    Returns
    -------
    Pattern
        Indices offset region by region: ``control_face`` and ``white_vertex`` refer to the
        concatenated control mesh (:func:`merge_meshes`), whose sorted edge list is the
        regions' edge lists one after the other, so ``edge_points`` stays valid.
    """
    from checker_cad.mesh import Pattern

    pv = np.cumsum([0] + [len(p.vertices) for p in patterns])
    cf = np.cumsum([0] + [m.n_faces for m in meshes])
    cv = np.cumsum([0] + [m.n_vertices for m in meshes])
    return Pattern(
        vertices=np.concatenate([p.vertices for p in patterns]),
        black=np.concatenate([p.black + pv[i] for i, p in enumerate(patterns)]),
        white=[w + pv[i] for i, p in enumerate(patterns) for w in p.white],
        control_face=np.concatenate([p.control_face + cf[i] for i, p in enumerate(patterns)]),
        white_vertex=np.concatenate([p.white_vertex + cv[i] for i, p in enumerate(patterns)]),
        edge_points=np.concatenate([p.edge_points + pv[i] for i, p in enumerate(patterns)]),
        lam=float(patterns[0].lam),
        bipartite=all(bool(p.bipartite) for p in patterns),
    )


def merge_meshes(meshes: list[Any]) -> Any:
    """Concatenate disjoint quad meshes (vertices are not welded)."""
    from checker_cad.mesh import QuadMesh

    off = np.cumsum([0] + [m.n_vertices for m in meshes])
    return QuadMesh(np.concatenate([m.V for m in meshes]),
                    np.concatenate([m.F + off[i] for i, m in enumerate(meshes)]))


@dataclass(frozen=True)
class RegionsResult:
    """A checkerboard made region by region (see :func:`checkerboard_regions`).

    Attributes
    ----------
    regions : list of CheckerboardResult
        One per smooth region, largest first (without panels).
    mesh : QuadMesh
        All regions' optimised control meshes, concatenated.
    pattern : Pattern
        All regions' patterns (:func:`merge_patterns`).
    metrics : PatternMetrics
        Of the merged pattern and mesh.
    normals : (p, 3) float64
    panels : list of Panel or None
    thickness : float or None
    bbox_diagonal : float
        Of the whole input; ``max_distance_rel`` is relative to it.
    timings : dict of str to float
    """

    regions: list[Any]
    mesh: Any
    pattern: Any
    metrics: Any
    normals: np.ndarray
    panels: list[Any] | None
    thickness: float | None
    bbox_diagonal: float
    timings: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)  # see CheckerboardResult.settings

    @property
    def success(self) -> bool:
        return all(r.success for r in self.regions)

    @property
    def iterations(self) -> int:
        return sum(int(r.optimised.iterations) for r in self.regions)

    @property
    def max_distance(self) -> float:
        return max(float(r.optimised.max_distance) for r in self.regions)

    @property
    def max_distance_rel(self) -> float:
        return self.max_distance / self.bbox_diagonal

    @property
    def message(self) -> str:
        bad = [i for i, r in enumerate(self.regions) if not r.success]
        if not bad:
            return str(self.regions[0].optimised.result.message)
        i = bad[0]
        r = self.regions[i]
        return (f"region {i + 1} of {len(self.regions)} ({r.control.mesh.n_faces} quads; "
                f"{len(bad)} region(s) unfinished): {r.optimised.result.message}; a region only a "
                f"few quads wide (a chamfer or fillet strip) often needs a finer --edge-length")

    def control_summary(self) -> str:
        methods = sorted({r.control.method for r in self.regions})
        return (f"{len(self.regions)} smooth regions ({', '.join(methods)}): {self.mesh.n_faces} "
                f"quads, {self.mesh.n_vertices} vertices, target edge "
                f"{self.regions[0].control.edge_length:.4g} (mean {self.mesh.mean_edge_length:.4g})")

    def region_reports(self) -> list[dict[str, Any]]:
        """A short JSON-safe record per region."""
        out = []
        for i, r in enumerate(self.regions):
            res, o = r.optimised.result, r.optimised
            out.append({
                "region": i + 1, "n_source_faces": _n_faces(r.control.source),
                "method": r.control.method, "n_faces": int(r.mesh.n_faces),
                "n_vertices": int(r.mesh.n_vertices), "success": bool(res.success),
                "message": str(res.message), "iterations": int(o.iterations),
                "max_abs_cos_initial": float(o.max_abs_cos_initial),
                "max_abs_cos": float(res.max_abs_cos), "max_planarity": float(res.max_planarity),
                "max_distance": float(o.max_distance), "max_distance_rel": float(o.max_distance_rel),
                "n_black": int(r.metrics.n_black), "n_white": int(r.metrics.n_white),
                "max_angle_dev_deg": float(r.metrics.max_angle_dev_deg),
            })
        return out

    def report(self) -> dict[str, Any]:
        """JSON-safe report: figures aggregated over the regions, and a per-region list."""
        rs = [r.optimised for r in self.regions]
        pd = max(float(r.control.projector.distance(r.pattern.vertices).max()) for r in self.regions)
        nv = np.array([r.mesh.n_vertices for r in self.regions], dtype=np.float64)
        mean_d = float(np.dot(nv, [o.mean_distance for o in rs]) / nv.sum())
        first_bad = next((o for o in rs if not o.result.success), rs[0])
        return {
            "status": int(first_bad.result.status),
            "success": self.success,
            "message": self.message,
            "iterations": self.iterations,
            "max_abs_cos": max(float(o.result.max_abs_cos) for o in rs),
            "max_abs_cos_initial": max(float(o.max_abs_cos_initial) for o in rs),
            "max_planarity": max(float(o.result.max_planarity) for o in rs),
            "max_ratio_error": max(float(o.result.max_ratio_error) for o in rs),
            "planarity_blocked": any(bool(o.schedule.get("planarity_blocked", False)) for o in rs),
            "wall_s": float(self.timings.get("optimise", 0.0)),
            "meshing": {
                "method": "regions",
                "n_regions": len(self.regions),
                "edge_length": float(self.regions[0].control.edge_length),
                "n_faces": int(self.mesh.n_faces),
                "n_vertices": int(self.mesh.n_vertices),
            },
            "distance": {
                "max_distance": self.max_distance,
                "max_distance_rel": self.max_distance_rel,
                "mean_distance": mean_d,
                "pattern_max_distance": pd,
                "pattern_max_distance_rel": pd / self.bbox_diagonal,
                "bbox_diagonal": self.bbox_diagonal,
            },
            "closeness": {"mode": "per region"},
            "pattern": self.metrics.to_dict(),
            "thickness": self.thickness,
            "n_panels": None if self.panels is None else len(self.panels),
            "timings": dict(self.timings),
            "regions": self.region_reports(),
        }

    def summary(self) -> str:
        return (f"{self.control_summary()}; optimiser {self.message} after {self.iterations} "
                f"iterations; max black angle error {self.metrics.max_angle_dev_deg:.3g} deg; "
                f"distance to surface {self.max_distance:.3g} ({self.max_distance_rel:.2e} x bbox)")


def _n_faces(shape: Any) -> int:
    from checker_cad.adapters.inputs import shape_faces

    return len(shape_faces(shape))


def checkerboard_regions(
    shape_or_path: Any,
    regions: list[Any],
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    method: Any = "auto",
    closed: bool | None = None,
    max_faces: int | None = None,
    lam: float = 0.5,
    thickness: float | None = None,
    **optimise_kwargs: Any,
) -> RegionsResult:
    """Run remesh -> optimise -> pattern on every region and merge the results.

    Parameters
    ----------
    shape_or_path : CAD object or path
        The whole input (for its bounding box, area and the ``closed`` check).
    regions : list of TopoDS_Shape
        Its smooth regions (:func:`split_regions`).
    edge_length, n_faces : float, int, optional
        Density of the whole shape: ``n_faces`` (about 400 with neither) is turned into one
        edge length over the total area, used in every region.
    method, max_faces : see :func:`~checker_cad.pipeline.remeshing.remesh`
    closed : bool, optional
        Require the whole shape to be closed (its regions are open by construction).
    lam : float
        Pattern parameter.
    thickness : float, optional
        Make panels of the merged pattern.
    **optimise_kwargs
        Passed to :func:`~checker_cad.pipeline.single.remesh_and_optimise` (planar, ratio,
        max_iter, callback, tolerance, ...).

    Returns
    -------
    RegionsResult

    Raises
    ------
    TooDenseError, OpenSurfaceError, and what the per-region stages raise
    """
    from checker_cad.adapters.gmsh_quad import edge_length_for
    from checker_cad.adapters.inputs import load_input, require_closed, shape_area, shape_bbox
    from checker_cad.mesh import pattern_metrics
    from checker_cad.pipeline.optimising import check_tolerance
    from checker_cad.pipeline.panels import timed_panels
    from checker_cad.pipeline.remeshing import _check_density

    t0 = time.perf_counter()
    shape = load_input(shape_or_path)
    if closed:
        require_closed(shape, what="the input shape")
    area = shape_area(shape)
    _check_density(area, edge_length, n_faces, max_faces, "the shape")
    h = edge_length_for(area, edge_length=edge_length, n_faces=n_faces)
    lo, hi = shape_bbox(shape)
    t: dict[str, float] = {"remesh": 0.0, "optimise": 0.0, "pattern": 0.0}
    diag_all = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    tolerance = optimise_kwargs.pop("tolerance", None)
    check_tolerance(tolerance)
    done = []
    for i, region in enumerate(regions):
        kw = dict(optimise_kwargs)
        if tolerance is not None:
            kw["tolerance"] = _region_tolerance(region, float(tolerance), diag_all)
        done.append(_one_region(region, i, len(regions), h, method, lam, thickness, kw, t))
    mesh = merge_meshes([r.mesh for r in done])
    pattern = merge_patterns([r.pattern for r in done], [r.mesh for r in done])
    normals = np.concatenate([r.normals for r in done])
    metrics = pattern_metrics(pattern, mesh)
    panels = timed_panels(pattern, normals, thickness, t)
    t["total"] = time.perf_counter() - t0
    res = RegionsResult(done, mesh, pattern, metrics, normals, panels, thickness,
                        float(np.linalg.norm(hi - lo)), t)
    log.info("%s", res.summary())
    return res


def _region_tolerance(region: Any, tolerance: float, diag_all: float) -> float | None:
    """A region's distance tolerance: ``tolerance`` is a fraction of the WHOLE shape's
    diagonal; a flat region needs none (its white faces are planar while its vertices stay in
    the plane)."""
    from checker_cad.adapters.inputs import shape_bbox
    from checker_cad.adapters.regions import is_flat

    if is_flat(region):
        return None
    rlo, rhi = shape_bbox(region)
    r_diag = float(np.linalg.norm(np.asarray(rhi) - np.asarray(rlo)))
    return min(tolerance * diag_all / max(r_diag, 1e-300), 0.5)


def _one_region(region: Any, i: int, n: int, h: float, method: Any, lam: float,
                thickness: float | None, kw: dict[str, Any], t: dict[str, float]) -> Any:
    """remesh -> optimise -> pattern of region ``i`` of ``n`` (its seconds added to ``t``)."""
    from checker_cad.adapters.inputs import shape_area
    from checker_cad.pipeline.single import CheckerboardResult, remesh_and_optimise
    from checker_cad.pipeline.pattern import make_pattern

    ts = time.perf_counter()
    try:
        control, opt = remesh_and_optimise(region, edge_length=h, method=method,
                                           max_faces=None, **kw)
    except Exception as err:
        # say which region failed (and how to help it), keeping the exception's type
        where = (f"region {i + 1} of {n} ({_n_faces(region)} face(s), area "
                 f"{shape_area(region):.4g}; a finer edge length than {h:.4g} may help)")
        try:
            wrapped = type(err)(f"{where}: {err}")
        except Exception:  # an exception type that needs other arguments
            raise err from None
        raise wrapped from err
    t["remesh"] += control.seconds
    t["optimise"] += time.perf_counter() - ts - control.seconds
    tp = time.perf_counter()
    pattern, metrics, normals = make_pattern(opt.mesh, lam=lam, projector=control.projector)
    t["pattern"] += time.perf_counter() - tp
    res = CheckerboardResult(control, opt, pattern, metrics, normals, None, thickness, {})
    log.info("region %d/%d: %s", i + 1, n, res.summary())
    return res

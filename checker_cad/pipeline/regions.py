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
        The meshing method; ``"as-is"`` and ``"instant-meshes"`` (mesh inputs) are never split;
        under ``"principal"`` a smooth region of several faces is split into its faces.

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
    if method == "principal":
        regions = _face_by_face(regions)
    return regions if len(regions) > 1 else None


def _face_by_face(regions: list[Any]) -> list[Any]:
    """The regions with every multi-face one split into its faces: the principal lattice is
    made on one face's parameter domain (:func:`~checker_cad.adapters.principal_remesh.
    principal_quad_mesh`), so ``method="principal"`` panels a smooth multi-face region face by
    face, its tangent seams becoming region boundaries (as sharp edges are)."""
    from checker_cad.adapters.inputs import shape_faces

    out: list[Any] = []
    for region in regions:
        faces = shape_faces(region)
        out.extend(faces if len(faces) > 1 else [region])
    return out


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
    planned: list[Any] = field(default_factory=list)  # PlannedRegion per entry of ``regions``
    skipped: list[dict[str, Any]] = field(default_factory=list)  # regions left out, and why
    plan: dict[str, Any] = field(default_factory=dict)  # RegionPlan.to_dict()
    total_area: float = 0.0  # of the whole input

    @property
    def success(self) -> bool:
        """Every region converged and none was skipped."""
        return all(r.success for r in self.regions) and not self.skipped

    @property
    def skipped_area(self) -> float:
        return float(sum(s["area"] for s in self.skipped))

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
        parts = []
        if bad:
            i = bad[0]
            r = self.regions[i]
            parts.append(f"region {i + 1} of {len(self.regions)} ({r.control.mesh.n_faces} quads; "
                         f"{len(bad)} region(s) unfinished): {r.optimised.result.message}; a "
                         "region only a few quads wide (a chamfer or fillet strip) often needs "
                         "a finer --edge-length")
        if self.skipped:
            first = self.skipped[0]
            parts.append(f"{len(self.skipped)} region(s) not panelled ({self.skipped_area:.4g} "
                         f"{first.get('area_units', '')} of {self.total_area:.4g}, named in "
                         f"report.json 'skipped_regions'), e.g. region {first['region']}: "
                         f"{first['reason']}")
        return "; ".join(parts) or str(self.regions[0].optimised.result.message)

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
            pr = self.planned[i] if i < len(self.planned) else None
            out.append({
                "region": i + 1, "n_source_faces": _n_faces(r.control.source),
                **({} if pr is None else {
                    "smooth_regions": list(pr.merged_from), "faces": [f + 1 for f in pr.faces],
                    "area": pr.area, "width": pr.width, "edge_length": float(r.control.edge_length)}),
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
            "skipped_regions": list(self.skipped),
            "merged_regions": list(self.plan.get("merged", [])),
            "finer_regions": list(self.plan.get("finer", [])),
            "region_plan": {k: v for k, v in self.plan.items()
                            if k not in ("merged", "finer", "skipped")},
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

    Before any meshing, :func:`~checker_cad.pipeline.region_plan.plan_regions` merges each
    region narrower than about two edge lengths into a tangent neighbour, or gives it a finer
    edge length, or skips it (named in ``RegionsResult.skipped``); a region whose meshing or
    optimisation fails is skipped too (with the error as its reason), and the rest of the
    shape is still panelled.

    Parameters
    ----------
    shape_or_path : CAD object or path
        The whole input (for its bounding box, area and the ``closed`` check).
    regions : list of TopoDS_Shape
        Its smooth regions (:func:`split_regions`).
    edge_length, n_faces : float, int, optional
        Density of the whole shape: ``n_faces`` (about 400 with neither) is turned into one
        edge length over the total area, used in every region but the narrow ones.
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
    TooDenseError, OpenSurfaceError
        Before any meshing.
    NothingPanellableError
        No region could be panelled (each one's reason in ``err.skipped``).
    """
    from checker_cad.adapters.gmsh_quad import edge_length_for
    from checker_cad.adapters.inputs import load_input, require_closed, shape_area, shape_bbox
    from checker_cad.deadline import stage
    from checker_cad.pipeline.optimising import check_tolerance

    t0 = time.perf_counter()
    shape = load_input(shape_or_path)
    if closed:
        require_closed(shape, what="the input shape")
    area = shape_area(shape)
    h = edge_length_for(area, edge_length=edge_length, n_faces=n_faces)
    stage("plan regions")
    plan = _plan(shape, regions, h, _units(shape_or_path), max_faces, edge_length, n_faces,
                 face_by_face=method == "principal")
    lo, hi = shape_bbox(shape)
    t: dict[str, float] = {"plan": plan.seconds, "remesh": 0.0, "optimise": 0.0, "pattern": 0.0}
    diag_all = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    tolerance = optimise_kwargs.pop("tolerance", None)
    check_tolerance(tolerance)
    done, kept, skipped = _run_planned(plan, method, lam, thickness, tolerance, diag_all,
                                       optimise_kwargs, t)
    mesh, pattern, normals, metrics, panels = _merged(done, thickness, t)
    t["total"] = time.perf_counter() - t0
    res = RegionsResult(done, mesh, pattern, metrics, normals, panels, thickness,
                        float(np.linalg.norm(hi - lo)), t, planned=kept, skipped=skipped,
                        plan=plan.to_dict(), total_area=float(area))
    log.info("%s", res.summary())
    return res


#: a region more than this fraction of whose black faces fold over (a coarse mesh on a tight
#: cylinder) is skipped and named: its pattern is broken, and its inside-out panels would
#: refuse the whole kit; a few folds in a large region are only warned about
FOLDED_SKIP_FRACTION = 0.05


#: seconds per panel of the report's figures, measured before the kit (every pattern vertex
#: projected exactly: about 10 s for 2,835 panels of a 55-face plate at load 6)
REPORT_S_PER_PANEL = 0.004


def _region_seconds(n_panels_done: int, pr: Any) -> float | None:
    """The seconds region ``pr`` may take under the run's time limit: what is left less the
    estimated kit (:func:`~checker_cad.pipeline.kit.kit_seconds`) and report figures
    (:data:`REPORT_S_PER_PANEL`) of the panels done so far and of this region's (two per
    quad, area / edge length^2 quads), so that the regions done get their kit (None: no
    limit)."""
    from checker_cad.deadline import remaining
    from checker_cad.pipeline.kit import kit_seconds

    left = remaining()
    if left is None:
        return None
    n = n_panels_done + int(2 * pr.area / pr.edge_length ** 2)
    kit_s, preview_s = kit_seconds(n)
    return left - kit_s - preview_s - REPORT_S_PER_PANEL * n


def _merged(done: list[Any], thickness: float | None,
            t: dict[str, float]) -> tuple[Any, Any, np.ndarray, dict[str, Any], Any]:
    """Merge the panelled regions into one mesh and pattern, with its metrics and panels.

    Parameters
    ----------
    done : list of CheckerboardResult
        The regions' results (``mesh``, ``pattern``, ``normals``), in order.
    thickness : float or None
        Panel thickness (None: no panels).
    t : dict of str to float
        Stage timings, updated with the panels' time.

    Returns
    -------
    mesh : QuadMesh
        The merged control mesh.
    pattern : Pattern
        The merged pattern.
    normals : (p, 3) float64
        Surface normals at the pattern vertices.
    metrics : dict
        :func:`~checker_cad.mesh.pattern_metrics` of the merged pattern.
    panels : list of Panel or None
        From :func:`~checker_cad.pipeline.panels.timed_panels`.
    """
    from checker_cad.mesh import pattern_metrics
    from checker_cad.pipeline.panels import timed_panels

    mesh = merge_meshes([r.mesh for r in done])
    pattern = merge_patterns([r.pattern for r in done], [r.mesh for r in done])
    normals = np.concatenate([r.normals for r in done])
    metrics = pattern_metrics(pattern, mesh)
    panels = timed_panels(pattern, normals, thickness, t)
    return mesh, pattern, normals, metrics, panels


def _units(shape_or_path: Any) -> str:
    """The input's length unit (``model`` for a shape or an unknown file)."""
    import os

    if isinstance(shape_or_path, (str, os.PathLike)):
        from checker_cad.pipeline.kit import input_units

        try:
            return input_units(shape_or_path)
        except Exception:  # an unreadable header: the numbers are still the file's
            return "model"
    return "model"


def _plan(shape: Any, regions: list[Any], h: float, units: str, max_faces: int | None,
          edge_length: float | None, n_faces: int | None, face_by_face: bool = False) -> Any:
    """The :class:`~checker_cad.pipeline.region_plan.RegionPlan` of ``regions`` at edge
    length ``h``, its density checked (all before any meshing); ``face_by_face``: every face
    its own region (:func:`_face_by_face`)."""
    from checker_cad.adapters.regions import face_graph
    from checker_cad.errors import NothingPanellableError
    from checker_cad.pipeline.region_plan import plan_regions
    from checker_cad.pipeline.remeshing import _check_density

    graph = face_graph(shape)
    groups = _groups_of(graph, regions)
    if face_by_face:
        groups = [[i] for g in groups for i in g]
    plan = plan_regions(graph, groups, h, units=units)
    plan.extra["units"] = units
    if not plan.regions:
        raise NothingPanellableError(
            f"no region of the shape can be panelled at edge length {h:.4g}: "
            + "; ".join(f"region {s['region']} ({s['reason']})" for s in plan.skipped[:5])
            + ". Use a finer --edge-length", skipped=plan.skipped)
    est = plan.estimate_quads()
    if n_faces is None:
        _check_density(est * h ** 2, h, None, max_faces, "the shape's panelled regions")
    else:
        _check_density(sum(r.area for r in plan.regions), edge_length, n_faces, max_faces,
                       "the shape")
    log.info("regions: %d smooth, %d to mesh (%d merged, %d finer, %d skipped), about %.0f "
             "quads, planned in %.2f s", plan.n_smooth_regions, len(plan.regions),
             len(plan.merged), len(plan.finer), len(plan.skipped), est, plan.seconds)
    return plan


def _groups_of(graph: Any, regions: list[Any]) -> list[list[int]]:
    """The face indices of each region shape in ``graph``'s numbering; the graph's own
    smooth regions when the shapes are not its faces (the file was read again)."""
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from checker_cad.adapters.inputs import shape_faces
    from checker_cad.adapters.regions import smooth_groups

    fmap = TopTools_IndexedMapOfShape()
    for f in graph.faces:
        fmap.Add(f)
    groups = []
    for region in regions:
        idx = [fmap.FindIndex(f) - 1 for f in shape_faces(region)]
        if min(idx, default=-1) < 0:
            return smooth_groups(graph)
        groups.append(idx)
    return groups


def _region_errors() -> tuple[tuple[type[BaseException], ...], tuple[type[BaseException], ...]]:
    """The errors that skip one region instead of refusing the model (bad geometry of that
    region, or a mesher's defect on it: an IndexError or KeyError), and those that always
    end the run."""
    from checker_cad.errors import (
        CheckerCadError,
        InterruptedRunError,
        OutputLockedError,
        TimeLimitReachedError,
    )

    return (CheckerCadError, ValueError, RuntimeError, LookupError, ArithmeticError), \
        (InterruptedRunError, TimeLimitReachedError, OutputLockedError)


def _run_planned(plan: Any, method: Any, lam: float, thickness: float | None,
                 tolerance: float | None, diag_all: float, optimise_kwargs: dict[str, Any],
                 t: dict[str, float]) -> tuple[list[Any], list[Any], list[dict[str, Any]]]:
    """Mesh and optimise each planned region; the results, their planned regions, and the
    skipped regions (the plan's and those that failed, with the error as the reason).

    Under a time limit every region after the first must leave the estimated kit of the
    regions done and its own (:func:`_region_seconds`): one that cannot is not started, one
    that runs out is stopped (its optimiser) or skipped (its mesher), and named.

    Raises
    ------
    NothingPanellableError
        Every region was skipped.
    """
    from checker_cad.deadline import current_stage, expired, stage, tighter
    from checker_cad.errors import NothingPanellableError, TimeLimitReachedError
    from checker_cad.pipeline.region_plan import _skip_entry

    catch, passthrough = _region_errors()
    done, kept, skipped = [], [], list(plan.skipped)
    n, n_panels = len(plan.regions), 0
    for i, pr in enumerate(plan.regions):
        budget = _region_seconds(n_panels, pr)
        if expired() or (done and budget is not None and budget <= 0):
            skipped.append(_skip_entry(pr.merged_from, pr.faces, pr.area, pr.width,
                                       plan.extra.get("units", "model"),
                                       "not started: the time limit ran out (the rest of it "
                                       "is the kit's)" if done else
                                       "not started: the time limit ran out"))
            continue
        stage(f"region {i + 1} of {n} ({len(pr.faces)} face(s), meshing and optimising)")
        kw = dict(optimise_kwargs)
        if tolerance is not None:
            kw["tolerance"] = _region_tolerance(pr.shape, float(tolerance), diag_all)
        try:
            with tighter(budget if done else None):  # the first region has the whole limit
                res = _one_region_finer(pr, i, n, method, lam, thickness, kw, t)
        except TimeLimitReachedError as err:  # this region is left; the others are kept
            log.warning("region %d of %d stopped by the time limit: %s", i + 1, n, err)
            skipped.append(_skip_entry(pr.merged_from, pr.faces, pr.area, pr.width,
                                       plan.extra.get("units", "model"),
                                       f"stopped by the time limit: {err}"))
            continue
        except passthrough:
            raise
        except catch as err:
            log.warning("region %d of %d skipped: %s", i + 1, n, err)
            skipped.append(_skip_entry(pr.merged_from, pr.faces, pr.area, pr.width,
                                       plan.extra.get("units", "model"),
                                       f"{type(err).__name__}: {err}"))
            continue
        folds = _folded_blacks(res.pattern, res.normals)
        if folds > FOLDED_SKIP_FRACTION * len(res.pattern.black):  # a broken pattern
            log.warning("region %d of %d skipped: %d black faces fold over", i + 1, n, folds)
            skipped.append(_skip_entry(pr.merged_from, pr.faces, pr.area, pr.width,
                                       plan.extra.get("units", "model"),
                                       f"{folds} of its {len(res.pattern.black)} black faces "
                                       "fold over (flipped control quads: too coarse for its "
                                       f"curvature at edge length {pr.edge_length:.4g})"))
            continue
        if folds:
            log.warning("region %d of %d: %d of its %d black faces fold over", i + 1, n, folds,
                        len(res.pattern.black))
        done.append(res)
        kept.append(pr)
        n_panels += len(res.pattern.black) + len(res.pattern.white)
    if not done and expired():
        raise TimeLimitReachedError("the time limit ran out before any region was panelled",
                                    stage=current_stage())
    if not done:
        raise NothingPanellableError(
            "no region of the shape could be panelled: " + "; ".join(
                f"region {s['region']} ({s['reason']})" for s in skipped[:5]), skipped=skipped)
    return done, kept, skipped


def _folded_blacks(pattern: Any, normals: np.ndarray) -> int:
    """How many black faces ``(b, 4)`` of ``pattern`` have a vector area (half the cross
    product of the diagonals) against the mean of their corners' ``normals (p, 3)``: a
    folded face, whose panel would have a negative volume."""
    Q = np.asarray(pattern.vertices)[pattern.black]
    area = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])
    return int((np.einsum("ij,ij->i", area, normals[pattern.black].sum(axis=1)) <= 0).sum())


def _one_region_finer(pr: Any, i: int, n: int, method: Any, lam: float,
                      thickness: float | None, kw: dict[str, Any], t: dict[str, float]) -> Any:
    """:func:`_one_region` at the planned edge length; a face the UV grid finds too small
    along one direction is tried once more at half that size (if not below a quarter of the
    planned edge length)."""
    from checker_cad.errors import FaceTooSmallError
    from checker_cad.pipeline.region_plan import MIN_LOCAL_FRACTION

    try:
        return _one_region(pr.shape, i, n, pr.edge_length, method, lam, thickness, kw, t)
    except FaceTooSmallError as err:
        h2 = 0.5 * float(getattr(err.__cause__, "size", 0.0) or getattr(err, "size", 0.0))
        if not h2 >= MIN_LOCAL_FRACTION * pr.edge_length or h2 >= pr.edge_length:
            raise
        log.info("region %d of %d: meshed at the finer edge length %.4g (%s)", i + 1, n, h2, err)
        return _one_region(pr.shape, i, n, h2, method, lam, thickness, kw, t)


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
    kw = dict(kw)
    # the pattern's boundary convention, as the one-call pipeline decided it
    boundary = kw.pop("white_boundary", "vertex")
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
    pattern, metrics, normals = make_pattern(opt.mesh, lam=lam, projector=control.projector,
                                             boundary=boundary,
                                             corners=opt.schedule.get("chord_corners"))
    t["pattern"] += time.perf_counter() - tp
    res = CheckerboardResult(control, opt, pattern, metrics, normals, None, thickness, {})
    log.info("region %d/%d: %s", i + 1, n, res.summary())
    return res

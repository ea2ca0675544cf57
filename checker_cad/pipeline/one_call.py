"""The one-call pipeline: :func:`checkerboard`, its :class:`CheckerboardResult` and :func:`save`.

:func:`remesh_and_optimise` chains stages 1 and 2 with one quality fallback (gmsh meshed
again with its deterministic algorithms); :func:`checkerboard` adds the pattern and, with a
thickness, the panels; :func:`save` writes a result to a directory.

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from checker_cad.pipeline.optimising import OptimiseStage, optimise
from checker_cad.pipeline.panels import timed_panels
from checker_cad.pipeline.pattern import make_pattern
from checker_cad.pipeline.quality import aspect_section, remesh_section
from checker_cad.pipeline.remeshing import DEFAULT_MAX_FACES, ControlMesh, Method, remesh

__all__ = ["CheckerboardResult", "checkerboard", "remesh_and_optimise", "save"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")


@dataclass(frozen=True)
class CheckerboardResult:
    """Everything :func:`checkerboard` made, with the figures a user wants.

    Attributes
    ----------
    control : ControlMesh
    optimised : OptimiseStage
    pattern : Pattern
    metrics : PatternMetrics
    normals : (p, 3) float64
        Surface normals at the pattern vertices.
    panels : list of Panel or None
        Thickened panels when ``thickness`` was given.
    thickness : float or None
    timings : dict of str to float
    """

    control: ControlMesh
    optimised: OptimiseStage
    pattern: Any
    metrics: Any
    normals: np.ndarray
    panels: list[Any] | None
    thickness: float | None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def mesh(self) -> Any:
        """The optimised control mesh."""
        return self.optimised.mesh

    @property
    def success(self) -> bool:
        return bool(self.optimised.result.success)

    @property
    def max_distance_rel(self) -> float:
        return self.optimised.max_distance_rel

    def report(self) -> dict[str, Any]:
        """JSON-safe report: meshing, optimizer figures, distances, pattern metrics, timings."""
        pattern_d = self.control.projector.distance(self.pattern.vertices)
        opt = self.optimised.result.to_dict()
        opt.pop("history", None)
        r = self.optimised.result
        headline = {  # the optimizer's figures at the top level, as `checker-cad optimize` writes them
            "status": int(r.status),
            "success": bool(r.success),
            "message": str(r.message),
            "iterations": int(self.optimised.iterations),
            "max_abs_cos": float(r.max_abs_cos),
            "max_abs_cos_initial": float(self.optimised.max_abs_cos_initial),
            "max_planarity": float(r.max_planarity),
            "max_ratio_error": float(r.max_ratio_error),
            "planarity_blocked": bool(self.optimised.schedule.get("planarity_blocked", False)),
            "wall_s": float(self.timings.get("optimise", r.wall_s)),
        }
        return {
            **headline,
            "meshing": {
                "method": self.control.method,
                "edge_length": self.control.edge_length,
                "n_faces": int(self.control.mesh.n_faces),
                "n_vertices": int(self.control.mesh.n_vertices),
                **{k: v for k, v in self.control.info.items() if _jsonable(v)},
            },
            "optimizer": {
                **opt,
                "iterations_total": self.optimised.iterations,
                "max_abs_cos_input": self.optimised.max_abs_cos_initial,
                "first_run": None if self.optimised.first is None else {
                    k: v for k, v in self.optimised.first.to_dict().items() if k != "history"
                },
            },
            "distance": {
                "max_distance": self.optimised.max_distance,
                "max_distance_rel": self.optimised.max_distance_rel,
                "mean_distance": self.optimised.mean_distance,
                "pattern_max_distance": float(pattern_d.max()),
                "pattern_max_distance_rel": float(pattern_d.max() / self.control.bbox_diagonal),
                "bbox_diagonal": self.control.bbox_diagonal,
                "rounds": self.optimised.rounds,
                "alignment": _alignment(self.control.projector, self.mesh),
            },
            "closeness": _json_safe(self.optimised.schedule),
            "remesh": remesh_section(self.control, self.pattern),
            "aspect": aspect_section(self.pattern),
            "pattern": self.metrics.to_dict(),
            "thickness": self.thickness,
            "n_panels": None if self.panels is None else len(self.panels),
            "timings": dict(self.timings),
        }

    def summary(self) -> str:
        r = self.optimised.result
        return (
            f"{self.control.summary()}; optimiser {r.message} after {self.optimised.iterations} "
            f"iterations, max |cos| {self.optimised.max_abs_cos_initial:.3g} -> {r.max_abs_cos:.3g}; max black angle "
            f"error {self.metrics.max_angle_dev_deg:.3g} deg; distance to surface "
            f"{self.optimised.max_distance:.3g} ({self.optimised.max_distance_rel:.2e} x bbox)"
        )


def _alignment(projector: Any, mesh: Any) -> dict[str, Any] | None:
    """How far the control mesh's diagonals are from the surface's principal directions
    (:func:`checker_cad.adapters.principal.diagonal_alignment`), None for mesh inputs."""
    if not hasattr(projector, "faces"):
        return None
    from checker_cad.adapters.principal import diagonal_alignment

    try:
        return diagonal_alignment(mesh.V, mesh.F, projector).summary()
    except (RuntimeError, ValueError, TypeError) as err:  # a diagnostic never fails a report
        log.info("principal-direction diagnostic failed: %s", err)
        return None


def _jsonable(v: Any) -> bool:
    return isinstance(v, (int, float, str, bool, type(None), list, tuple, dict))



def remesh_and_optimise(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    method: Method = "auto",
    closed: bool | None = None,
    target_distance: float = 1e-3,
    max_faces: int | None = DEFAULT_MAX_FACES,
    **optimise_kwargs: Any,
) -> tuple[ControlMesh, OptimiseStage]:
    """:func:`remesh` then :func:`optimise`, with one quality fallback.

    gmsh's quasi-structured algorithm (11) is not deterministic run to run; when its mesh
    ends farther than ``target_distance x`` the bounding-box diagonal from the surface (or the
    optimizer fails), the shape is meshed again with the deterministic Frontal-Delaunay
    attempts and the better result is kept (success first, then distance).
    """
    control = remesh(shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method,
                     closed=closed, max_faces=max_faces, planar=bool(optimise_kwargs.get("planar")))
    opt = _optimise_principal(control, optimise_kwargs)
    bad = (not opt.result.success) or opt.max_distance_rel > target_distance
    if bad and control.method == "gmsh" and control.info.get("algorithm") == "11":
        log.info("gmsh algorithm 11 result not good enough (%s, distance %.2e): trying 6 / 8",
                 opt.result.message, opt.max_distance_rel)
        try:
            c2 = remesh(shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
                        gmsh_attempts=("6", "8", "6+subdivide"))
            o2 = optimise(c2, **optimise_kwargs)
        except Exception as err:  # the first result stands
            log.info("fallback meshing failed: %s", err)
        else:
            key = lambda o: (not o.result.success, o.max_distance_rel)  # noqa: E731
            if key(o2) < key(opt):
                control, opt = c2, o2
    return control, opt


#: diagonal guard of a planar run on a principal control mesh: no diagonal shrinks below this
#: fraction of its input length (the half cells along a boundary that follows a curvature line
#: otherwise collapse into slivers: black aspect 16.8 with the default 0.1, 3.4 with 0.7)
PRINCIPAL_MIN_DIAGONAL = 0.7


def _optimise_principal(control: ControlMesh, optimise_kwargs: dict[str, Any]) -> OptimiseStage:
    """:func:`optimise`; a planar run on a principal mesh with a stiff diagonal guard
    (:data:`PRINCIPAL_MIN_DIAGONAL`), continued once from where it stopped if it ran out of
    steps, then, if that does not converge either, with the caller's guard (the better kept)."""
    from dataclasses import replace

    if control.method != "principal" or not optimise_kwargs.get("planar") or "min_diagonal" in optimise_kwargs:
        return optimise(control, **optimise_kwargs)
    opt = optimise(control, **optimise_kwargs, min_diagonal=PRINCIPAL_MIN_DIAGONAL)
    if not opt.result.success:
        mesh = opt.mesh
        b = np.asarray(mesh.boundary_vertex_mask)
        if b.any() and getattr(control.projector, "curves", None):
            V = mesh.V.copy()  # back onto the boundary curves, so that the next run keeps them there
            V[b] = control.projector.project_to_boundary(V[b]).foot
            mesh = mesh.copy(V=V)
        more = optimise(replace(control, mesh=mesh), **optimise_kwargs, min_diagonal=PRINCIPAL_MIN_DIAGONAL)
        opt = replace(more, schedule={**more.schedule, "max_abs_cos_initial": opt.max_abs_cos_initial,
                                      "iterations_before": int(more.schedule.get("iterations_before", 0)) + opt.iterations})
    if opt.result.success:
        return opt
    log.info("planar run with diagonal guard %.2g did not converge (%s): again with the default guard",
             PRINCIPAL_MIN_DIAGONAL, opt.result.message[:80])
    o2 = optimise(control, **optimise_kwargs)
    key = lambda o: (not o.result.success, o.max_distance_rel)  # noqa: E731
    return o2 if key(o2) < key(opt) else opt


# ---------------------------------------------------------------------------- one call
def checkerboard(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    planar: bool | float = False,
    thickness: float | None = None,
    ratio: Any = None,
    lam: float = 0.5,
    method: Method = "auto",
    closed: bool | None = None,
    close: float = 1.0,
    fix_boundary: bool = False,
    max_iter: int = 200,
    tolerance: float | None = None,
    **optimizer_kwargs: Any,
) -> Any:
    """From a surface (or a mesh file) to a checkerboard pattern, and panels if asked.

    Parameters
    ----------
    shape_or_path : build123d/cadquery/OCP shape, STEP/BREP/IGES/OBJ/STL/PLY/OFF path
    edge_length, n_faces : control-mesh density (see :func:`remesh`)
    planar : bool or float
        Planar white quads.
    thickness : float, optional
        Panel thickness; panels are made only when it is given.
    ratio : float or (m,) array, optional
        Diagonal ratio target(s) = black rectangle aspect ratio(s).
    lam : float
        Pattern parameter (0.5: midpoints).
    method, closed : see :func:`remesh`
    tolerance : float, optional
        With ``planar``: keep the control mesh within ``tolerance`` x the surface's bounding-box
        diagonal of the surface (e.g. 1e-3); planarity is then converged inside that band, or
        the result says it was blocked (``opt.schedule["planarity_blocked"]``). Default None:
        planarity first, the drift is reported.
    close, fix_boundary, max_iter, **optimizer_kwargs : see :func:`optimise`

    Returns
    -------
    CheckerboardResult or RegionsResult
        A shape whose faces meet at sharp edges (a box, a capped cylinder) is done one
        smooth region at a time and merged (:func:`~checker_cad.pipeline.regions.checkerboard_regions`),
        so that no quad or panel straddles a sharp edge; a smooth shape is one region.
    """
    from checker_cad.pipeline.regions import checkerboard_regions, split_regions

    regions = split_regions(shape_or_path, method)
    if regions is not None:
        return checkerboard_regions(
            shape_or_path, regions, edge_length=edge_length, n_faces=n_faces, method=method,
            closed=closed, lam=lam, thickness=thickness, planar=planar, ratio=ratio, close=close,
            fix_boundary=fix_boundary, max_iter=max_iter, tolerance=tolerance, **optimizer_kwargs,
        )
    t = {}
    t0 = time.perf_counter()
    control, opt = remesh_and_optimise(
        shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
        planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary, max_iter=max_iter,
        tolerance=tolerance, **optimizer_kwargs,
    )
    t["remesh"] = control.seconds
    t["optimise"] = time.perf_counter() - t0 - control.seconds
    t2 = time.perf_counter()
    pattern, metrics, normals = make_pattern(opt.mesh, lam=lam, projector=control.projector)
    t["pattern"] = time.perf_counter() - t2
    panels = timed_panels(pattern, normals, thickness, t)
    t["total"] = time.perf_counter() - t0
    res = CheckerboardResult(control, opt, pattern, metrics, normals, panels, thickness, t)
    log.info("%s", res.summary())
    return res


# ---------------------------------------------------------------------------- output
def save(
    result: CheckerboardResult,
    out_dir: Any,
    *,
    title: str | None = None,
    kit: bool = True,
    units: str = "mm",
) -> dict[str, Any]:
    """Write a result: ``control.obj``, ``pattern.json``, ``report.json``, ``preview.png`` and,
    with ``kit`` and a thickness, ``kit.step``, ``kit.stl`` and ``manifest.json``.

    Files are written atomically; other files in ``out_dir`` are left alone.

    Returns
    -------
    dict of str to Path
        The files written.
    """
    from pathlib import Path

    from checker_cad.io import atomic_write_json, write_obj, write_pattern_json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Any] = {
        "control": write_obj(out / "control.obj", result.mesh, header=title or "checker_cad control mesh"),
        "pattern": write_pattern_json(out / "pattern.json", result.pattern, extra={"units": units}),
    }
    if kit and result.thickness is not None:
        from checker_cad.errors import ExportError
        from checker_cad.fabrication.kit import write_kit

        kw = dict(units=units, preview=True, control=result.mesh, title=title)
        try:
            k = write_kit(out, result.pattern, result.normals, result.thickness, result.metrics, **kw)
        except (ExportError, IndexError, ValueError) as err:
            log.warning("%s; panels along the surface normals instead", err)
            k = write_kit(out, result.pattern, result.normals, result.thickness, result.metrics,
                          extrusion="vertex", **kw)
        paths.update({key: Path(v) for key, v in k.paths.items()})
    else:
        from checker_cad.render import render_preview

        paths["preview"] = render_preview(out / "preview.png", result.pattern, control=result.mesh, title=title)
    rep = result.report()
    paths["report"] = atomic_write_json(out / "report.json", _json_safe(rep))
    return paths


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj

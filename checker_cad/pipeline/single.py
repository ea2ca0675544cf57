"""One smooth surface: :func:`remesh_and_optimise` and the :class:`CheckerboardResult`.

Both :func:`~checker_cad.pipeline.one_call.checkerboard` (one surface) and
:func:`~checker_cad.pipeline.regions.checkerboard_regions` (one smooth region at a time)
build on this module, which imports neither of them.

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from checker_cad.io.jsonsafe import json_safe
from checker_cad.pipeline.optimising import OptimiseStage, optimise
from checker_cad.pipeline.quality import DEFAULT_MAX_ASPECT, aspect_section, remesh_section
from checker_cad.pipeline.remeshing import DEFAULT_MAX_FACES, ControlMesh, Method, remesh
from checker_cad.projection import BrepSurfaceProjector, SurfaceProjector

__all__ = ["CheckerboardResult", "measured_planarity", "remesh_and_optimise"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")


def measured_planarity(mesh: Any) -> float:
    """The white faces' largest planarity (x mean edge) of a control mesh, as the optimizer
    measures it with E_plan (NaN when it cannot be measured)."""
    from checker_cad.solve import measure

    try:
        return float(measure(mesh, planar=1.0).max_planarity)
    except Exception as err:  # noqa: BLE001 - a figure of the report, never its failure
        log.info("white-face planarity not measured (%s)", err)
        return float("nan")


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
    settings : dict
        What :func:`~checker_cad.pipeline.saving.save` needs to know of the call: ``source``
        (the input file, None for a shape), ``planar``, ``lam`` and ``tolerance``.
    """

    control: ControlMesh
    optimised: OptimiseStage
    pattern: Any
    metrics: Any
    normals: np.ndarray
    panels: list[Any] | None
    thickness: float | None
    timings: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def mesh(self) -> Any:
        """The optimised control mesh."""
        return self.optimised.mesh

    @property
    def message(self) -> str:
        return str(self.optimised.result.message)

    def control_summary(self) -> str:
        return self.control.summary()

    @property
    def success(self) -> bool:
        return bool(self.optimised.result.success)

    @property
    def max_distance_rel(self) -> float:
        return self.optimised.max_distance_rel

    def _max_planarity(self) -> float:
        """The white faces' planarity: the optimizer's with E_plan, else measured on the mesh
        (a run without ``planar`` has not made them flat; 0.0 would read as flat)."""
        r = self.optimised.result
        if self.settings.get("planar"):
            return float(r.max_planarity)
        return measured_planarity(self.mesh)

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
            "max_planarity": self._max_planarity(),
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
            "closeness": json_safe(self.optimised.schedule),
            "remesh": remesh_section(self.control, self.pattern),
            "aspect": aspect_section(self.pattern,
                                     self.settings.get("max_aspect", DEFAULT_MAX_ASPECT)),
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
    if not isinstance(projector, BrepSurfaceProjector):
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
    if not _wants_fallback(control, opt, target_distance):
        return control, opt
    log.info("gmsh algorithm 11 result not good enough (%s, distance %.2e): trying 6 / 8",
             opt.result.message, opt.max_distance_rel)
    try:
        c2 = remesh(shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
                    gmsh_attempts=("6", "8", "6+subdivide"))
        if not _density_ok(c2, control):
            log.info("fallback mesh not kept: %d quads, the first had %d", c2.mesh.n_faces,
                     control.mesh.n_faces)
            return control, opt
        o2 = optimise(c2, **optimise_kwargs)
    except Exception as err:  # the first result stands
        log.info("fallback meshing failed: %s", err)
        return control, opt
    key = lambda o: (not o.result.success, o.max_distance_rel)  # noqa: E731
    return (c2, o2) if key(o2) < key(opt) else (control, opt)


#: optimiser statuses a new mesh cannot help: the iteration budget or the time ran out
_BUDGET_STATUSES = (0, -5)  # Status.MAX_ITER, Status.TIME_LIMIT


def _wants_fallback(control: ControlMesh, opt: OptimiseStage, target_distance: float) -> bool:
    """Whether a gmsh algorithm-11 result is meshed again with the deterministic attempts:
    when it ended off the surface, or the optimiser failed for another reason than its
    budget (a bounded planar run stopping at ``max_iter`` would stop there on any mesh, and
    the re-mesh doubled its time: > 240 s on a filleted box), with time left."""
    from checker_cad.deadline import remaining

    if control.method != "gmsh" or control.info.get("algorithm") != "11":
        return False
    left = remaining()
    if left is not None and left < 2.0 * max(control.seconds, 1.0):
        return False
    failed = not opt.result.success and int(opt.result.status) not in _BUDGET_STATUSES
    return failed or opt.max_distance_rel > target_distance


def _density_ok(new: ControlMesh, first: ControlMesh) -> bool:
    """A fallback mesh is kept only near the density asked for: within 25 % of the first
    mesh's quad count, or closer to the target ``area / h^2`` than it (gmsh 6 puts a minimum
    of quads on each narrow fillet face: 953 for about 631 on a filleted box)."""
    from checker_cad.adapters.inputs import shape_area

    n0, n1 = first.mesh.n_faces, new.mesh.n_faces
    try:
        target = shape_area(first.source) / first.edge_length ** 2
    except Exception:  # not a CAD shape: the first mesh's count is the reference
        target = float(n0)
    if not (np.isfinite(target) and target > 0):
        target = float(n0)
    if 0.75 * target <= n1 <= 1.25 * target:
        return True
    return abs(np.log(n1 / target)) <= abs(np.log(n0 / target))


#: diagonal guard of a planar run on a principal control mesh: no diagonal shrinks below this
#: fraction of its input length (the half cells along a boundary that follows a curvature line
#: otherwise collapse into slivers: black aspect 16.8 with the default 0.1, 3.4 with 0.7)
PRINCIPAL_MIN_DIAGONAL = 0.7


def _optimise_principal(control: ControlMesh, optimise_kwargs: dict[str, Any]) -> OptimiseStage:
    """:func:`optimise`; a planar run on a principal mesh with a stiff diagonal guard
    (:data:`PRINCIPAL_MIN_DIAGONAL`), continued once from where it stopped if it ran out of
    steps, then, if that does not converge either, with the caller's guard (the better kept)."""
    if control.method != "principal" or not optimise_kwargs.get("planar") or "min_diagonal" in optimise_kwargs:
        return optimise(control, **optimise_kwargs)
    from checker_cad.pipeline.optimising import polish_orthogonality

    # the retries start from unpolished results; the one that stands is polished at the end
    opt = _optimise_principal_runs(control, optimise_kwargs)
    return polish_orthogonality(control, opt, **optimise_kwargs, min_diagonal=PRINCIPAL_MIN_DIAGONAL) \
        if opt.schedule.get("guard") == "principal" else polish_orthogonality(control, opt, **optimise_kwargs)


def _optimise_principal_runs(control: ControlMesh, optimise_kwargs: dict[str, Any]) -> OptimiseStage:
    """The runs of :func:`_optimise_principal`, unpolished (``schedule["guard"]`` says which
    diagonal guard the one that stands had)."""
    from dataclasses import replace

    optimise_kwargs = {**optimise_kwargs, "orthogonality_first": False}
    opt = optimise(control, **optimise_kwargs, min_diagonal=PRINCIPAL_MIN_DIAGONAL)
    if not opt.result.success:
        mesh = opt.mesh
        b = np.asarray(mesh.boundary_vertex_mask)
        proj = control.projector
        if b.any() and isinstance(proj, SurfaceProjector) and len(proj.curves):
            V = mesh.V.copy()  # back onto the boundary curves, so that the next run keeps them there
            V[b] = control.projector.project_to_boundary(V[b]).foot
            mesh = mesh.copy(V=V)
        more = optimise(replace(control, mesh=mesh), **optimise_kwargs, min_diagonal=PRINCIPAL_MIN_DIAGONAL)
        opt = replace(more, schedule={**more.schedule, "max_abs_cos_initial": opt.max_abs_cos_initial,
                                      "iterations_before": int(more.schedule.get("iterations_before", 0)) + opt.iterations})
    opt = replace(opt, schedule={**opt.schedule, "guard": "principal"})
    if opt.result.success:
        return opt
    log.info("planar run with diagonal guard %.2g did not converge (%s): again with the default guard",
             PRINCIPAL_MIN_DIAGONAL, opt.result.message[:80])
    o2 = optimise(control, **optimise_kwargs)
    key = lambda o: (not o.result.success, o.max_distance_rel)  # noqa: E731
    return o2 if key(o2) < key(opt) else opt


#: the package's one JSON conversion, under its old private name
_json_safe = json_safe

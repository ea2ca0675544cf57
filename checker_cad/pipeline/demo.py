"""The end-to-end demo on a built-in doubly curved facade (what ``checker-cad demo`` does).

facade B-spline surface (build123d) -> arc-length UV quad grid -> optimise diagonal
orthogonality (kept on the surface) -> checkerboard pattern -> thickened panels ->
``control.obj``, ``pattern.json``, ``kit.step``, ``kit.stl``, ``manifest.json``, ``preview.png``
(:data:`DEMO_FILES`). :func:`run_demo` returns a :class:`DemoReport`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from checker_cad.fabrication.exporters import KIT_KEYS, file_names
from checker_cad.pipeline.progress import ProgressLike, or_null

__all__ = ["DEMO_FILES", "DemoReport", "run_demo"]

#: the files the demo owns in its output folder (nothing else there is touched)
DEMO_FILES = file_names("control", "pattern", *KIT_KEYS)


@dataclass
class DemoReport:
    """The demo's figures (:meth:`to_json`; the optimizer's are in manifest.json too).

    Angle errors are in degrees, ``90 - angle`` between the diagonals; lengths in mm.
    """

    success: bool
    status_message: str
    n_faces: int
    n_vertices: int
    n_u: int
    n_v: int
    mean_edge_length: float
    iterations: int
    angle_error_before_deg: float
    angle_error_after_deg: float
    max_distance: float
    max_angle_dev_deg: float
    n_black: int
    n_white: int
    n_panels: int
    thickness: float
    gap: float
    total_volume: float
    files: list[str]
    out: str
    timings: dict[str, float] = field(default_factory=dict)
    time_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class _Bar:
    """The demo's progress tasks (one per stage)."""

    progress: ProgressLike
    tasks: dict[str, Any] = field(default_factory=dict)

    def task(self, name: str, total: int | None) -> Any:
        return self.progress.add_task(name, total=total)

    def advance(self, tid: Any, completed: int | None = None, total: int | None = None) -> None:
        self.progress.update(tid, completed=completed, total=total)

    def kit(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            name = {"panels": "thicken panels", "step": "STEP solids"}.get(stage, stage)
            self.tasks[stage] = self.task(name, total)
        self.advance(self.tasks[stage], done, total)


def run_demo(
    out: str | Path,
    *,
    edge_length: float = 350.0,
    thickness: float = 40.0,
    lam: float = 0.5,
    gap: float | None = None,
    width: float = 12000.0,
    height: float = 6000.0,
    depth: float = 1200.0,
    max_iter: int = 200,
    progress: ProgressLike | None = None,
) -> DemoReport:
    """The demo pipeline as a function.

    Parameters
    ----------
    out : path-like
        Output folder; only :data:`DEMO_FILES` are (over)written there, each atomically.
    edge_length, thickness, lam, gap, width, height, depth, max_iter
        See ``checker-cad demo --help`` (mm).
    progress : ProgressLike, optional
        One task per stage.

    Returns
    -------
    DemoReport
    """
    from checker_cad.fabrication.kit import _check_values
    from checker_cad.pipeline.folders import run_folder, run_id

    _check_values(thickness, gap, None)
    options = dict(edge_length=edge_length, thickness=thickness, lam=lam, gap=gap, width=width,
                   height=height, depth=depth, max_iter=max_iter)
    with run_folder(Path(out), run_id("demo", **options)) as run:
        report = _run_demo(run, Path(out), progress=progress, **options)
        run.commit()
    return report


def _run_demo(run: Any, out: Path, *, edge_length: float, thickness: float, lam: float,
              gap: float | None, width: float, height: float, depth: float, max_iter: int,
              progress: ProgressLike | None) -> DemoReport:
    """The demo's stages, writing into the staging folder of ``run``."""
    from checker_cad.adapters import facade_surface, uv_grid_mesh

    t_start = time.perf_counter()
    bar = _Bar(or_null(progress))
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    tid = bar.task("facade surface", 2)
    face = facade_surface(width, height, depth)
    bar.advance(tid, 1)
    mesh0, info = uv_grid_mesh(face, edge_length=edge_length)
    bar.advance(tid, 2)
    timings["surface_and_mesh"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    stage1, result, iterations = _optimise_on_surface(face, mesh0, max_iter, bar)
    timings["optimize"] = time.perf_counter() - t0
    mesh = result.mesh
    cos0, cos1 = float(stage1.max_abs_cos_initial), float(result.max_abs_cos)
    before = float(np.degrees(np.arcsin(min(cos0, 1.0))))
    after = float(np.degrees(np.arcsin(min(cos1, 1.0))))
    optimizer = {"status": int(result.status), "message": str(result.message),
                 "success": bool(result.success), "iterations": iterations,
                 "max_abs_cos_initial": cos0, "max_abs_cos": cos1,
                 "angle_error_before_deg": before, "angle_error_after_deg": after}

    t0 = time.perf_counter()
    pattern, metrics, normals, dist = _pattern(face, mesh, lam)
    timings["pattern"] = time.perf_counter() - t0
    optimizer["max_distance_to_surface"] = float(dist.max())

    t0 = time.perf_counter()
    kit = _write_files(run, mesh, pattern, metrics, normals, thickness, gap, bar, extra={
        "optimizer": optimizer, "control_mesh": info.to_dict(),
        "surface": {"width": width, "height": height, "depth": depth}})
    timings["kit"] = time.perf_counter() - t0

    return DemoReport(
        success=bool(result.success),
        status_message=str(result.message) if result.success
        else f"NOT converged (status {result.status}): {result.message}",
        n_faces=int(mesh.n_faces), n_vertices=int(mesh.n_vertices), n_u=info.n_u, n_v=info.n_v,
        mean_edge_length=float(mesh.mean_edge_length), iterations=iterations,
        angle_error_before_deg=before, angle_error_after_deg=after,
        max_distance=float(dist.max()), max_angle_dev_deg=float(metrics.max_angle_dev_deg),
        n_black=int(pattern.n_black), n_white=int(pattern.n_white), n_panels=kit.n_panels,
        thickness=float(thickness), gap=kit.gap, total_volume=kit.total_volume,
        files=list(DEMO_FILES), out=str(out), timings=timings,
        time_s=time.perf_counter() - t_start,
    )


def _optimise_on_surface(face: Any, mesh0: Any, max_iter: int, bar: _Bar) -> tuple[Any, Any, int]:
    """Two optimizer stages; returns both results and the steps of both.

    Point-to-plane closeness alone lets vertices slide along the surface (up to 240 mm,
    leaving a crease of 2.6:1 rectangles). Stage 1: closeness to the input *positions*
    (decaying) reaches orthogonal diagonals without sliding; stage 2: its vertices, projected
    onto the B-rep, re-converge with closeness to the surface (foot points refreshed every
    step; boundary vertices slide along the input boundary polyline). Measured: max rectangle
    aspect 1.86 instead of 2.63, 0.001 mm instead of 0.4 mm off the surface.
    """
    from checker_cad.solve import optimize

    reference: Any = "input"
    try:
        from checker_cad.adapters.projector import BrepProjector

        reference = BrepProjector(face)
    except ImportError:  # pragma: no cover - the projector ships with the package
        pass
    tid = bar.task("optimise diagonals", max_iter)
    done = [0]

    def callback(it: Any) -> None:
        bar.advance(tid, done[0] + it.iteration + 1)

    stage1 = optimize(mesh0, close=1.0, decay=0.7, reference=None, boundary="slide",
                      max_iter=max_iter, callback=callback)
    done[0] = int(stage1.iterations)
    start = mesh0.copy(V=reference(stage1.mesh.V)[0]) if callable(reference) else stage1.mesh
    result = optimize(start, close=1.0, decay=0.5, reference=reference, boundary="slide",
                      max_iter=max_iter, callback=callback)
    iterations = int(stage1.iterations) + int(result.iterations)
    bar.advance(tid, max(iterations, 1), max(iterations, 1))
    return stage1, result, iterations


def _pattern(face: Any, mesh: Any, lam: float) -> tuple[Any, Any, Any, Any]:
    """The pattern, its metrics, the surface normals at its vertices and the control mesh's
    distances to the face."""
    from checker_cad.adapters import surface_normals
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics

    pattern = checkerboard_pattern(mesh, lam=lam)
    metrics = pattern_metrics(pattern, mesh)
    normals = surface_normals(face, pattern.vertices)
    dist = SurfaceEvaluator(face).project(mesh.V)[1]
    return pattern, metrics, normals, dist


def _write_files(run: Any, mesh: Any, pattern: Any, metrics: Any, normals: Any,
                 thickness: float, gap: float | None, bar: _Bar, extra: dict[str, Any]) -> Any:
    """control.obj, pattern.json and the kit (its manifest gets ``extra``), into the staging
    folder of ``run``."""
    from checker_cad.fabrication import write_kit
    from checker_cad.io import write_obj, write_pattern_json

    out = run.staging
    write_obj(out / "control.obj", mesh, header="checker_cad demo control mesh (mm)")
    write_pattern_json(out / "pattern.json", pattern,
                       extra={"units": "mm", "metrics": metrics.to_dict()})
    return write_kit(
        run, pattern, normals, thickness, metrics, gap=gap, preview=True, control=mesh,
        title="checker_cad demo: freeform facade", extra=extra,
        extra_files={"control": "control.obj", "pattern": "pattern.json"}, progress=bar.kit,
    )

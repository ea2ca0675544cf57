"""The end-to-end demo on a built-in doubly curved facade (what ``checker-cad demo`` does).

facade B-spline surface (build123d) -> arc-length UV quad grid -> optimise diagonal
orthogonality and, by default, planar white faces (kept close to the surface) -> checkerboard
pattern -> thickened panels ->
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
from checker_cad.limits import DEFAULT_MAX_QUADS, DEPTH_LIMIT
from checker_cad.pipeline.progress import ProgressLike, or_null

__all__ = ["DEMO_FILES", "DemoReport", "run_demo"]

#: the files the demo owns in its output folder (nothing else there is touched)
DEMO_FILES = file_names("control", "pattern", *KIT_KEYS, "report")


@dataclass
class DemoReport:
    """The demo's figures (:meth:`to_json` is ``report.json``; the optimizer's are in
    manifest.json too).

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
    planar: bool
    max_planarity: float
    thickness: float
    gap: float
    total_volume: float
    files: list[str]
    out: str
    timings: dict[str, float] = field(default_factory=dict)
    time_s: float = 0.0
    seal: dict[str, Any] = field(default_factory=dict)
    #: every white panel measured (:func:`~checker_cad.pipeline.flatness.flatness_section`)
    flatness: dict[str, Any] = field(default_factory=dict)
    #: the boundary white panels cut as flat triangles (None: none, or not asked)
    folded: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        from checker_cad.io.jsonsafe import json_safe

        out = asdict(self)
        out.update(out.pop("seal"))  # run_id, manifest_sha256 at the top level
        return json_safe(out)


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
    max_quads: int | None = DEFAULT_MAX_QUADS,
    planar: bool = True,
    fold_boundary: bool = True,
    progress: ProgressLike | None = None,
) -> DemoReport:
    """The demo pipeline as a function.

    Parameters
    ----------
    out : path-like
        Output folder; only :data:`DEMO_FILES` are (over)written there, each atomically.
    edge_length, thickness, lam, gap, width, height, depth, max_iter
        See ``checker-cad demo --help`` (mm).
    max_quads : int or None
        Refuse, before any work, an ``edge_length`` estimated to give more control quads
        (None: no limit).
    planar : bool
        Also make the white faces planar (a kit cut from flat sheet; the default). The facade
        has umbilics, so its control mesh is the UV grid, not the principal lattice: the
        planar faces cost distance to the surface (reported in ``max_distance``).
    fold_boundary : bool
        With ``planar``: cut each boundary white panel that cannot be flat (the facade's
        boundary curves are curved, and not asymptotic) as a fan of flat triangles, so that
        every panel of the kit is flat (report.json ``folded`` names them). False: they stay
        whole, and the run fails on them.
    progress : ProgressLike, optional
        One task per stage.

    Returns
    -------
    DemoReport

    Raises
    ------
    ParameterError
        A value that is not a finite number in its range (the message names it).
    TooDenseError
        ``edge_length`` would give more than ``max_quads`` quads (with the estimate).
    OutputPathError, WriteError
        ``out`` cannot hold the files (before any work), or writing them failed (``out`` keeps
        its previous complete run).
    """
    from checker_cad.fabrication.kit import _check_values
    from checker_cad.io import check_output_folder
    from checker_cad.pipeline.folders import finish_run, run_folder, run_id

    _check_demo_values(edge_length=edge_length, thickness=thickness, lam=lam, gap=gap,
                       width=width, height=height, depth=depth, max_iter=max_iter)
    _check_density(width, height, depth, edge_length, max_quads)
    check_output_folder(out, DEMO_FILES)
    _check_values(thickness, gap, None)
    options = dict(edge_length=edge_length, thickness=thickness, lam=lam, gap=gap, width=width,
                   height=height, depth=depth, max_iter=max_iter, planar=bool(planar),
                   fold_boundary=bool(fold_boundary))
    rid = run_id("demo", **options)
    with run_folder(Path(out), rid) as run:
        report = _run_demo(run, Path(out), progress=progress, **options)
        finish_run(run, report, rid=rid)  # report.json sealing the kit's manifest, then the swap
    return report


def _check_demo_values(**values: Any) -> None:
    """Refuse a value that is not a finite number in its range, naming it (``nan`` too).

    Raises
    ------
    ParameterError
    """
    import math

    from checker_cad.errors import ParameterError

    for name, v in values.items():
        if v is None and name == "gap":
            continue
        ok = isinstance(v, (int, float)) and math.isfinite(float(v))
        if ok and name == "lam":
            ok = 0.0 < float(v) < 1.0
        elif ok and name == "depth":
            ok = abs(float(v)) <= DEPTH_LIMIT
        elif ok and name == "max_iter":
            ok = float(v) >= 0 and float(v) == int(v)
        elif ok:
            ok = float(v) > 0
        if not ok:
            want = {"lam": "a number in (0, 1)", "depth": f"a finite number within +-{DEPTH_LIMIT:g}",
                    "max_iter": "an integer >= 0"}.get(name, "a finite number > 0")
            raise ParameterError(f"demo: {name.replace('_', '-')} must be {want}, got {v!r}",
                                 name=name, value=v)


def _check_density(width: float, height: float, depth: float, edge_length: float,
                   max_quads: int | None) -> None:
    """Refuse, before any work, a grid estimated to exceed ``max_quads`` quads.

    The estimate is the facade's area (the bulge adds at most its depth to both sides' arc
    lengths) over ``edge_length ** 2``.

    Raises
    ------
    TooDenseError
    """
    from checker_cad.errors import TooDenseError

    if max_quads is None:
        return
    area = (float(width) + 2 * abs(float(depth))) * (float(height) + 2 * abs(float(depth)))
    estimate = area / float(edge_length) ** 2
    if estimate > max_quads:
        h_min = float(np.sqrt(area / max_quads))
        raise TooDenseError(
            f"--edge-length {float(edge_length):g} would give about {estimate:,.0f} control quads "
            f"on the {width:g} x {height:g} mm facade; the limit is {int(max_quads):,} "
            f"(--max-quads): use --edge-length {h_min:.3g} or more, or raise --max-quads",
            estimate=int(min(estimate, 2**62)), limit=int(max_quads), min_edge_length=h_min)


def _run_demo(run: Any, out: Path, *, edge_length: float, thickness: float, lam: float,
              gap: float | None, width: float, height: float, depth: float, max_iter: int,
              planar: bool, fold_boundary: bool, progress: ProgressLike | None) -> DemoReport:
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
    stage1, result, iterations = _optimise_on_surface(face, mesh0, max_iter, bar, planar)
    timings["optimize"] = time.perf_counter() - t0
    mesh = result.mesh
    cos0, cos1 = float(stage1.max_abs_cos_initial), float(result.max_abs_cos)
    before = float(np.degrees(np.arcsin(min(cos0, 1.0))))
    after = float(np.degrees(np.arcsin(min(cos1, 1.0))))
    optimizer = {"status": int(result.status), "message": str(result.message),
                 "success": bool(result.success), "iterations": iterations,
                 "max_abs_cos_initial": cos0, "max_abs_cos": cos1,
                 "angle_error_before_deg": before, "angle_error_after_deg": after,
                 "planar": bool(planar), "max_planarity": _max_planarity(result)}

    t0 = time.perf_counter()
    pattern, metrics, normals, dist = _pattern(face, mesh, lam)
    pattern, flat, folded = _flat_panels(pattern, mesh, planar, fold_boundary)
    timings["pattern"] = time.perf_counter() - t0
    optimizer["max_distance_to_surface"] = float(dist.max())

    t0 = time.perf_counter()
    kit = _write_files(run, mesh, pattern, metrics, normals, thickness, gap, bar, extra={
        "optimizer": optimizer, "control_mesh": info.to_dict(), "folded": folded,
        "surface": {"width": width, "height": height, "depth": depth}})
    timings["kit"] = time.perf_counter() - t0

    flat_ok = not planar or flat["n_non_flat"] == 0
    return DemoReport(
        success=bool(result.success) and flat_ok,
        status_message=_status(result, flat, folded, flat_ok),
        n_faces=int(mesh.n_faces), n_vertices=int(mesh.n_vertices), n_u=info.n_u, n_v=info.n_v,
        mean_edge_length=float(mesh.mean_edge_length), iterations=iterations,
        angle_error_before_deg=before, angle_error_after_deg=after,
        max_distance=float(dist.max()), max_angle_dev_deg=float(metrics.max_angle_dev_deg),
        n_black=int(pattern.n_black), n_white=int(pattern.n_white), n_panels=kit.n_panels,
        planar=bool(planar), max_planarity=float(flat["max"]), flatness=flat, folded=folded,
        thickness=float(thickness), gap=kit.gap, total_volume=kit.total_volume,
        files=list(DEMO_FILES), out=str(out), timings=timings,
        time_s=time.perf_counter() - t_start,
    )


def _flat_panels(pattern: Any, mesh: Any, planar: bool, fold: bool) -> tuple[Any, dict, dict | None]:
    """Measure every white panel; with ``planar`` and ``fold``, cut the boundary ones that are
    not flat as flat triangles. Returns the pattern, its ``flatness`` section and the
    ``folded`` one."""
    from checker_cad.pipeline.flatness import flatness_section, fold_boundary

    flat = flatness_section(pattern, mesh)
    if not (planar and fold and flat["n_non_flat"]):
        return pattern, flat, None
    pattern, folded = fold_boundary(pattern, mesh, flat)
    return pattern, flatness_section(pattern, mesh), folded


def _status(result: Any, flat: dict[str, Any], folded: dict[str, Any] | None, flat_ok: bool) -> str:
    """The demo's one-line status."""
    from checker_cad.pipeline.flatness import flatness_failure

    if not result.success:
        return f"NOT converged (status {result.status}): {result.message}"
    if not flat_ok:
        return f"targets missed: {flatness_failure(flat)}"
    if folded:
        return (f"{result.message}; {folded['n_folded']} curved-boundary white panels cut as "
                f"{folded['n_triangles']} flat triangles (report.json folded)")
    return str(result.message)


#: diagonal guard of the planar demo: no diagonal shrinks below this fraction of its input
#: length (without it the small facade's planar run ends with black rectangles of 25:1)
PLANAR_MIN_DIAGONAL = 0.7


def _max_planarity(result: Any) -> float:
    """The largest interior white-face planarity the optimizer measured (nan if none)."""
    value = getattr(result, "max_planarity", None)
    return float("nan") if value is None else float(value)


def _optimise_on_surface(face: Any, mesh0: Any, max_iter: int, bar: _Bar,
                         planar: bool = True) -> tuple[Any, Any, int]:
    """Two optimizer stages; returns both results and the steps of both.

    With ``planar`` both stages also make the interior white faces planar (E_plan, weight 1).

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

    plan = {"planar": 1.0, "min_diagonal": PLANAR_MIN_DIAGONAL} if planar else {}
    stage1 = optimize(mesh0, close=1.0, decay=0.7, reference=None, boundary="slide",
                      max_iter=max_iter, callback=callback, **plan)
    done[0] = int(stage1.iterations)
    start = mesh0.copy(V=reference(stage1.mesh.V)[0]) if callable(reference) else stage1.mesh
    result = optimize(start, close=1.0, decay=0.5, reference=reference, boundary="slide",
                      max_iter=max_iter, callback=callback, **plan)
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
        run_id=run.run_id,
        title="checker_cad demo: freeform facade", extra=extra,
        extra_files={"control": "control.obj", "pattern": "pattern.json"}, progress=bar.kit,
    )

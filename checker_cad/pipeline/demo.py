"""The end-to-end demo on a built-in doubly curved facade (what ``checker-cad demo`` does).

facade B-spline surface (build123d) -> principal quad control mesh (the cone route of
:func:`~checker_cad.pipeline.remeshing.remesh`; the arc-length UV grid with ``planar=False``)
-> optimise diagonal orthogonality and, by default, planar white faces (kept close to the
surface) -> checkerboard
pattern -> thickened panels ->
``control.obj``, ``pattern.json``, ``kit.step``, ``kit.stl``, ``manifest.json``, ``preview.png``
(:data:`DEMO_FILES`). :func:`run_demo` returns a :class:`DemoReport`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from checker_cad.fabrication.exporters import KIT_KEYS, file_names
from checker_cad.limits import (
    DEFAULT_MAX_QUADS,
    DEPTH_LIMIT,
    TimeBudget,
    check_size,
    lam_problem,
    optimizer_memory,
)
from checker_cad.pipeline.kit import KIT_BYTES_PER_QUAD, kit_seconds
from checker_cad.pipeline.kit import kit_options as _kit_options
from checker_cad.pipeline.progress import ProgressLike, or_null
from checker_cad.pipeline.quality import (DEFAULT_MAX_ASPECT, aspect_failure, aspect_section,
                                         remesh_section)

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
    #: the pattern's vertices' largest distance to the face (mm; issue 14: the edge midpoints sag)
    pattern_max_distance: float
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
    time_limit: float | None = None
    #: optional outputs left out for ``time_limit``: name -> why
    skipped: dict[str, str] = field(default_factory=dict)
    seal: dict[str, Any] = field(default_factory=dict)
    #: every white panel measured (:func:`~checker_cad.pipeline.flatness.flatness_section`)
    flatness: dict[str, Any] = field(default_factory=dict)
    #: the boundary white panels cut as flat triangles (None: none, or not asked)
    folded: dict[str, Any] | None = None
    #: the kit's congruence classes, joints and cut sheets (:func:`kit_figures`)
    kit_figures: dict[str, Any] = field(default_factory=dict)
    #: why no panel kit was made (None: the kit is there); the run then exits 1
    kit_error: str | None = None
    #: the black rectangles' aspect range and those over ``max_aspect``
    #: (:func:`~checker_cad.pipeline.quality.aspect_section`); a planar run with any fails
    aspect: dict[str, Any] = field(default_factory=dict)
    #: the remesher that made the control mesh ("principal" for a planar kit, else "uv-grid")
    control_method: str = "uv-grid"
    #: the remeshed input, as ``panelize`` reports it
    #: (:func:`~checker_cad.pipeline.quality.remesh_section`): method, alignment of its
    #: diagonals to the principal directions (median / p90 / max), umbilics, irregular
    #: vertices, coverage (pattern area / face area)
    remesh: dict[str, Any] = field(default_factory=dict)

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
    time_limit: float | None = None,
    started: float | None = None,
    fold_boundary: bool = True,
    max_aspect: float = DEFAULT_MAX_ASPECT,
    density: float | None = None,
    kit_options: Mapping[str, Any] | None = None,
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
        (None: no limit), or more than the available memory holds.
    planar : bool
        Also make the white faces planar (a kit cut from flat sheet; the default). The control
        mesh is then the principal remesher's (``remesh(method="auto", planar=True)``: on the
        facade, with its two umbilics, the cone route, whose diagonals follow the curvature
        lines), and the n-gon white faces of its irregular vertices are made flat too; without
        ``planar``, the arc-length UV grid.
    time_limit : float, optional
        Seconds for the whole run (within 10 % or 2 s): the optimizer gets what the kit
        (estimated per panel, :func:`kit_seconds`) leaves, the previews are skipped when they
        do not fit (``skipped`` says so); a limit that cannot hold the surface, one step and
        the kit is refused with the estimate.
    started : float, optional
        ``time.perf_counter()`` when the command started (the command line passes its
        process's start, :func:`checker_cad.limits.process_started`); default: this call.
    max_aspect : float
        With ``planar``: black rectangles longer than this times their width fail the run
        (report.json ``aspect`` names them, as ``panelize --max-aspect`` does).
    fold_boundary : bool
        With ``planar``: cut each boundary white panel that cannot be flat (the facade's
        boundary curves are curved, and not asymptotic) as a fan of flat triangles, so that
        every panel of the kit is flat (report.json ``folded`` names them). False: they stay
        whole, and the run fails on them.
    density : float, optional
        Mass per cubed mm, for the bill of materials' mass.
    kit_options : mapping, optional
        The kit's fabrication options (joint, offset, sheet, stl_per, mirror,
        congruence_tol; :func:`~checker_cad.pipeline.kit.kit_options` fills in the
        defaults), as ``checker-cad kit`` and ``panelize`` take them.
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
        ``edge_length`` would give more than ``max_quads`` quads, or need more memory than
        there is (with the estimate and the limit).
    OutputPathError, WriteError
        ``out`` cannot hold the files (before any work), or writing them failed (``out`` keeps
        its previous complete run).
    """
    from checker_cad.fabrication.kit import _check_values
    from checker_cad.io import check_output_folder
    from checker_cad.pipeline.folders import finish_run, run_folder, run_id

    t_start = time.perf_counter() if started is None else float(started)
    _check_demo_values(edge_length=edge_length, thickness=thickness, lam=lam, gap=gap,
                       width=width, height=height, depth=depth, max_iter=max_iter,
                       time_limit=time_limit)
    _check_density(width, height, depth, edge_length, max_quads, planar)
    check_output_folder(out, DEMO_FILES)
    _check_values(thickness, gap, density)
    fab = _kit_options(kit_options)
    options = dict(edge_length=edge_length, thickness=thickness, lam=lam, gap=gap, width=width,
                   height=height, depth=depth, max_iter=max_iter, planar=bool(planar),
                   fold_boundary=bool(fold_boundary), max_aspect=float(max_aspect))
    rid = run_id("demo", **options, density=density, kit_options=fab)
    budget = TimeBudget(time_limit, t_start)
    n_est = _estimated_quads(width, height, depth, edge_length)
    remesh_s = PRINCIPAL_S_PER_QUAD * n_est if planar else 0.0
    budget.require(SURFACE_S + remesh_s + STEP_S_PER_QUAD * n_est + kit_seconds(2 * n_est)[0],
                   f"the surface, one optimizer step and the kit of about {n_est:,} quads")
    with run_folder(Path(out), rid) as run:
        report = _run_demo(run, Path(out), progress=progress, budget=budget,
                           kit_kw=dict(density=density, options=fab), **options)
        # report.json sealing the kit's manifest (or a run manifest without a kit), then the swap
        finish_run(run, report, rid=rid, files={"control": "control.obj", "pattern": "pattern.json"})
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
        if v is None and name in ("gap", "time_limit"):
            continue
        ok = isinstance(v, (int, float)) and math.isfinite(float(v))
        if ok and name == "lam":
            ok = lam_problem(v) is None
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
                   max_quads: int | None, planar: bool = True) -> None:
    """Refuse, before any work, a grid estimated to exceed ``max_quads`` quads or the memory
    (:func:`checker_cad.limits.optimizer_memory`).

    The estimate is the facade's area (the bulge adds at most its depth to both sides' arc
    lengths) over ``edge_length ** 2``.

    Raises
    ------
    TooDenseError
    """
    from checker_cad.errors import TooDenseError

    area = (float(width) + 2 * abs(float(depth))) * (float(height) + 2 * abs(float(depth)))
    estimate = _estimated_quads(width, height, depth, edge_length)
    if max_quads is not None and estimate > max_quads:
        h_min = float(np.sqrt(area / max_quads))
        raise TooDenseError(
            f"--edge-length {float(edge_length):g} would give about {estimate:,.0f} control quads "
            f"on the {width:g} x {height:g} mm facade; the limit is {int(max_quads):,} "
            f"(--max-quads): use --edge-length {h_min:.3g} or more, or raise --max-quads",
            estimate=int(min(estimate, 2**62)), limit=int(max_quads), min_edge_length=h_min)
    n = int(min(estimate, 2**62))
    check_size(f"--edge-length {float(edge_length):g} on the {width:g} x {height:g} mm facade",
               n, None, memory=optimizer_memory(n, planar=planar) + n * KIT_BYTES_PER_QUAD,
               hint="use a larger --edge-length")


def _estimated_quads(width: float, height: float, depth: float, edge_length: float) -> int:
    """Control quads of the facade's grid: its area (the bulge adds at most its depth to both
    sides' arc lengths) over ``edge_length ** 2``, an upper bound (measured 612 for 987)."""
    area = (float(width) + 2 * abs(float(depth))) * (float(height) + 2 * abs(float(depth)))
    return int(min(area / float(edge_length) ** 2, 2**62))


def _run_demo(run: Any, out: Path, *, edge_length: float, thickness: float, lam: float,
              gap: float | None, width: float, height: float, depth: float, max_iter: int,
              planar: bool, fold_boundary: bool, max_aspect: float, progress: ProgressLike | None,
              budget: TimeBudget, kit_kw: dict[str, Any]) -> DemoReport:
    """The demo's stages, writing into the staging folder of ``run``, within ``budget``."""
    from checker_cad.adapters import facade_surface

    t_start = budget.start
    bar = _Bar(or_null(progress))
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    tid = bar.task("facade surface", 2)
    face = facade_surface(width, height, depth)
    bar.advance(tid, 1)
    mesh0, info, control = _control_mesh(face, edge_length, planar)
    bar.advance(tid, 2)
    timings["surface_and_mesh"] = time.perf_counter() - t0
    kit_s, preview_s, opt_limit = _stage_budget(budget, mesh0.n_faces)

    t0 = time.perf_counter()
    stage1, result, iterations = _optimise_on_surface(face, mesh0, max_iter, bar, planar,
                                                      time_limit=opt_limit)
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
    pattern_dist = _face_distance(face, pattern.vertices)
    timings["pattern"] = time.perf_counter() - t0
    optimizer["max_distance_to_surface"] = float(dist.max())
    optimizer["pattern_max_distance_to_surface"] = float(pattern_dist.max())

    t0 = time.perf_counter()
    previews = budget.allows("preview", preview_s, after_s=kit_s)
    if not previews:
        budget.skipped["kit_preview"] = budget.skipped["preview"]
    kit, kit_error = _kit_or_error(run, mesh, pattern, metrics, normals, thickness, gap, bar,
                                   extra={
        "optimizer": optimizer, "control_mesh": info, "folded": folded,
        "surface": {"width": width, "height": height, "depth": depth},
        **({"skipped": dict(budget.skipped)} if budget.skipped else {})}, previews=previews,
        **kit_kw)
    timings["kit"] = time.perf_counter() - t0

    flat_ok = not planar or flat["n_non_flat"] == 0
    # the black plates as cut (after the joint gap) are checked too: what the kit holds
    aspect = aspect_section(pattern, max_aspect, panels=None if kit is None else kit.panels)
    sliver = aspect_failure(aspect, planar, method=info.get("method"))
    written = [f for f in DEMO_FILES if f not in _skipped_files(budget.skipped)]
    return DemoReport(
        success=bool(result.success) and flat_ok and sliver is None and kit is not None,
        status_message=(_status(result, flat, folded, flat_ok, sliver) if kit is not None
                        else f"no panel kit: {kit_error}"),
        n_faces=int(mesh.n_faces), n_vertices=int(mesh.n_vertices), n_u=int(info.get("n_u", 0)), n_v=int(info.get("n_v", 0)),
        mean_edge_length=float(mesh.mean_edge_length), iterations=iterations,
        angle_error_before_deg=before, angle_error_after_deg=after,
        max_distance=float(dist.max()), pattern_max_distance=float(pattern_dist.max()),
        max_angle_dev_deg=float(metrics.max_angle_dev_deg),
        n_black=int(pattern.n_black), n_white=int(pattern.n_white),
        n_panels=0 if kit is None else kit.n_panels,
        planar=bool(planar), max_planarity=float(flat["max"]), flatness=flat, folded=folded,
        thickness=float(thickness), gap=float("nan") if kit is None else kit.gap,
        total_volume=0.0 if kit is None else kit.total_volume,
        files=written if kit is not None else [f for f in written if f in _NO_KIT_FILES],
        out=str(out), timings=timings, time_s=time.perf_counter() - t_start,
        time_limit=budget.limit, skipped=dict(budget.skipped), kit_error=kit_error,
        kit_figures=kit_figures(kit), aspect=aspect, control_method=str(info.get("method", "uv-grid")),
        remesh=remesh_section(control, pattern),
    )


def _control_mesh(face: Any, edge_length: float, planar: bool) -> tuple[Any, dict[str, Any], Any]:
    """The demo's control mesh, its record and its :class:`~checker_cad.pipeline.remeshing.
    ControlMesh` (for report.json's ``remesh`` section, as ``panelize`` writes it): for a
    planar kit the principal remesher as ``remesh(method="auto", planar=True)`` picks it (on
    the facade, with its two umbilics, the cone route: diagonals along the curvature lines,
    irregular vertices at the cones), else the arc-length UV grid (``n_u x n_v`` quads)."""
    from checker_cad.pipeline.remeshing import remesh

    control = remesh(face, edge_length=edge_length, method="auto" if planar else "uv-grid",
                     planar=bool(planar))
    return control.mesh, {**control.info, "method": control.method}, control


#: the files of a demo whose kit could not be made
_NO_KIT_FILES = file_names("control", "pattern", "manifest", "report")


def _kit_or_error(run: Any, *args: Any, **kwargs: Any) -> tuple[Any, str | None]:
    """:func:`_write_files`, or ``(None, why)`` when the panels cannot be made: the pattern's
    files and a report saying why are still written, and the run exits 1 (issue 15: a kit
    that cannot be made is a target missed, not bad input). Path and write errors propagate."""
    from checker_cad.errors import (ExportError, OutputLockedError, OutputPathError,
                                    ParameterError, WriteError)

    try:
        return _write_files(run, *args, **kwargs), None
    except (OutputPathError, WriteError, OutputLockedError, ParameterError):
        raise  # not the panels' fault
    except (ExportError, ValueError) as err:  # as pipeline.kit's fallbacks take them
        import shutil
        import warnings

        for name in [*file_names(*KIT_KEYS), "panels"]:  # no half kit beside the pattern
            path = run.staging / name
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        warnings.warn(f"no panel kit: {err}", stacklevel=2)
        return None, " ".join(str(err).split())


def kit_figures(kit: Any) -> dict[str, Any]:
    """What a fabricator reads first in a kit's manifest: ``n_classes``, ``n_black_classes``,
    ``n_sheets``, ``sheet_outlines`` / ``sheet_skipped`` (panels on the cut sheets / left
    off), ``n_panels``, ``joint`` and (mitred kits) ``mitre_axes``; None where not written."""
    m = getattr(kit, "manifest", None) or {}
    classes, sheets = m.get("classes") or {}, m.get("cutsheets") or {}
    return {"n_classes": classes.get("n_classes"),
            "n_black_classes": classes.get("n_black_classes"),
            "n_sheets": sheets.get("n_sheets"), "sheet_outlines": sheets.get("n_outlines"),
            "sheet_skipped": sheets.get("n_skipped"),
            "n_panels": sheets.get("n_panels", m.get("n_panels")), "joint": m.get("joint"),
            "mitre_axes": m.get("mitre_axes")}


#: seconds of one optimizer step per control quad, and of the facade surface and its grid
#: (the CAD kernel's import, mostly: 3 s on an idle machine, 13-18 s at load 8), for the
#: time limit's estimates
STEP_S_PER_QUAD = 0.0005
SURFACE_S = 3.0
#: seconds of the principal remesher (the cone route) per estimated quad, for a planar demo
#: (3.5-9 s for the default facade's 490 quads, 987 estimated, at load 2-6)
PRINCIPAL_S_PER_QUAD = 0.01
#: seconds of the pattern, its metrics and its distances to the B-rep per control quad
#: (0.76-0.90 s at 612 quads)
PATTERN_S_PER_QUAD = 0.0015


def _stage_budget(budget: TimeBudget, n_faces: int) -> tuple[float, float, float | None]:
    """The seconds of the pattern and kit, of the previews, and the optimizer's share, once
    the grid has ``n_faces`` quads.

    Raises
    ------
    ParameterError
        Not even one step and the kit fit.
    """
    kit_s, preview_s = kit_seconds(2 * n_faces)
    kit_s += PATTERN_S_PER_QUAD * n_faces  # the pattern and its distances come first
    step_s = STEP_S_PER_QUAD * n_faces
    budget.require(kit_s + step_s, f"one optimizer step and the kit of {n_faces:,} quads")
    return kit_s, preview_s, _optimizer_share(budget, kit_s, preview_s, step_s)


def _optimizer_share(budget: TimeBudget, kit_s: float, preview_s: float,
                     step_s: float) -> float | None:
    """The optimizer's seconds: what the kit and its previews leave, else what the kit leaves
    (the previews are then skipped), and at least one step."""
    left = budget.remaining()
    if left is None:
        return None
    room = left - kit_s - preview_s
    if room < step_s:
        room = left - kit_s
    return max(room, step_s)


def _skipped_files(skipped: dict[str, str]) -> set[str]:
    from checker_cad.fabrication.exporters import EXPORTERS

    return {EXPORTERS[k].filename for k in skipped if k in EXPORTERS}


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


def _status(result: Any, flat: dict[str, Any], folded: dict[str, Any] | None, flat_ok: bool,
            sliver: str | None = None) -> str:
    """The demo's one-line status (``sliver``: why the black aspect fails the run, if it does)."""
    from checker_cad.pipeline.flatness import flatness_failure

    if not result.success:
        return f"NOT converged (status {result.status}): {result.message}"
    if not flat_ok:
        return f"targets missed: {flatness_failure(flat)}"
    if sliver:
        return f"targets missed: {sliver}"
    if folded:
        return (f"{result.message}; {folded['n_folded']} curved-boundary white panels cut as "
                f"{folded['n_triangles']} flat triangles (report.json folded)")
    return str(result.message)


#: diagonal guard of the planar demo: no diagonal shrinks below this fraction of its input
#: length (without it the small facade's planar run ends with black rectangles of 25:1; on the
#: principal mesh of the default facade, edge 350: aspect 4.6 with 0.7, 3.7 with 0.8)
PLANAR_MIN_DIAGONAL = 0.8


def _max_planarity(result: Any) -> float:
    """The largest interior white-face planarity the optimizer measured (nan if none)."""
    value = getattr(result, "max_planarity", None)
    return float("nan") if value is None else float(value)


def _optimise_on_surface(face: Any, mesh0: Any, max_iter: int, bar: _Bar,
                         planar: bool = True, time_limit: float | None = None
                         ) -> tuple[Any, Any, int]:
    """Two optimizer stages; returns both results and the steps of both.

    ``time_limit`` (seconds, both stages): stage 1 gets 60 % of it, stage 2 what is left
    (at least a tenth, so that it takes a step).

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

    plan = {"planar": 1.0, "min_diagonal": PLANAR_MIN_DIAGONAL, "planar_ngons": True} if planar else {}
    t0 = time.perf_counter()
    stage1 = optimize(mesh0, close=1.0, decay=0.7, reference=None, boundary="slide",
                      max_iter=max_iter, callback=callback,
                      time_limit=None if time_limit is None else 0.6 * time_limit, **plan)
    done[0] = int(stage1.iterations)
    start = mesh0.copy(V=reference(stage1.mesh.V)[0]) if callable(reference) else stage1.mesh
    left = None if time_limit is None else max(time_limit - (time.perf_counter() - t0),
                                               0.1 * time_limit)
    result = optimize(start, close=1.0, decay=0.5, reference=reference, boundary="slide",
                      max_iter=max_iter, callback=callback, time_limit=left, **plan)
    iterations = int(stage1.iterations) + int(result.iterations)
    bar.advance(tid, max(iterations, 1), max(iterations, 1))
    return stage1, result, iterations


def _pattern(face: Any, mesh: Any, lam: float) -> tuple[Any, Any, Any, Any]:
    """The pattern, its metrics, the surface normals at its vertices and the control mesh's
    distances to the face."""
    from checker_cad.adapters import surface_normals
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics

    pattern = checkerboard_pattern(mesh, lam=lam)
    metrics = pattern_metrics(pattern, mesh)
    normals = surface_normals(face, pattern.vertices)
    return pattern, metrics, normals, _face_distance(face, mesh.V)


def _face_distance(face: Any, P: np.ndarray) -> np.ndarray:
    """Distances ``(k,)`` of the points ``P (k, 3)`` to the face (mm)."""
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator

    return SurfaceEvaluator(face).project(P)[1]


def _write_files(run: Any, mesh: Any, pattern: Any, metrics: Any, normals: Any,
                 thickness: float, gap: float | None, bar: _Bar, extra: dict[str, Any],
                 previews: bool = True, density: float | None = None,
                 options: dict[str, Any] | None = None) -> Any:
    """control.obj, pattern.json and the kit (its manifest gets ``extra``; ``previews``: with
    preview.png and kit_preview.png), into the staging folder of ``run``."""
    from checker_cad.fabrication import write_kit
    from checker_cad.io import write_obj, write_pattern_json

    out = run.staging
    write_obj(out / "control.obj", mesh, header="checker_cad demo control mesh (mm)")
    write_pattern_json(out / "pattern.json", pattern,
                       extra={"units": "mm", "metrics": metrics.to_dict()})
    return write_kit(
        run, pattern, normals, thickness, metrics, gap=gap, preview=previews, control=mesh,
        run_id=run.run_id, density=density,
        options=options if previews else {**dict(options or {}), "kit_preview": False},
        title="checker_cad demo: freeform facade", extra=extra,
        extra_files={"control": "control.obj", "pattern": "pattern.json"}, progress=bar.kit,
    )

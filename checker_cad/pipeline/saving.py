"""Write a checkerboard result to a folder: :func:`save`, and :func:`panelize` (one call from
an input file to the folder, what ``checker-cad panelize`` does).

:func:`save` writes ``control.obj``, ``pattern.json`` (in the input's units), ``report.json``
(:meth:`PanelizeReport.to_json`: meshing and optimizer figures, distances to the input
surface), ``kit.step``, ``kit.stl``, ``manifest.json`` and ``preview.png`` (the files of
:data:`PANELIZE_FILES`); other files in the folder are never touched. The report is written
before the kit too, so that its figures survive a kit that cannot be made.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from checker_cad.fabrication.exporters import KIT_KEYS, file_names
from checker_cad.io.jsonsafe import json_safe
from checker_cad.pipeline.kit import (
    KitOutcome,
    default_thickness,
    input_units,
    write_kit_with_fallback,
)
from checker_cad.pipeline.kit import kit_options as _kit_options
from checker_cad.pipeline.progress import ProgressLike, or_null
from checker_cad.pipeline.quality import (DEFAULT_MAX_ASPECT, DENSITY_FAILS, aspect_failure,
                                         aspect_section, kit_aspect)

__all__ = ["MAX_DRIFT_REL", "PANELIZE_FILES", "PanelizeReport", "panelize", "save"]

#: the files :func:`save` owns in its output folder
PANELIZE_FILES = file_names("control", "pattern", "report", *KIT_KEYS)

#: a kit whose control mesh ends further than this from the input (relative to the bounding-box
#: diagonal) is not a success (exit code 1), with a warning in the report
MAX_DRIFT_REL = 0.01


@dataclass
class PanelizeReport:
    """What :func:`save` wrote; :meth:`to_json` is ``report.json``.

    Attributes
    ----------
    result : CheckerboardResult or RegionsResult
    units : str
    thickness : float
        The panels' (given, or :func:`~checker_cad.pipeline.kit.default_thickness`).
    kit : KitOutcome or None
        None until the kit is written (or with ``kit=False``).
    timings : dict of str to float
        The result's stages, ``kit`` and ``total``.
    paths : dict of str to Path
        The files written.
    kit_error : str or None
        Why no kit could be made (the run then fails, exit code 1; the other files are
        written).
    written : list of str
        The names of the files the run wrote (``report.json``'s ``files``).
    """

    result: Any
    units: str
    thickness: float
    kit: KitOutcome | None = None
    timings: dict[str, float] = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)
    seal: dict[str, Any] = field(default_factory=dict)
    kit_error: str | None = None
    written: list[str] = field(default_factory=list)
    _figures: dict[str, Any] | None = field(default=None, repr=False)
    _flatness: dict[str, Any] | None = field(default=None, repr=False)

    def _result_report(self) -> dict[str, Any]:
        """``result.report()``, measured once (the alignment diagnostic is not free)."""
        if self._figures is None:
            self._figures = self.result.report()
        return copy.deepcopy(self._figures)

    @property
    def settings(self) -> dict[str, Any]:
        return dict(getattr(self.result, "settings", None) or {})

    @property
    def aspect(self) -> dict[str, Any]:
        """The black rectangles' aspect range and the panels over the call's ``max_aspect``;
        with the kit, its black plates as cut too (``kit``: after the joint gap)."""
        got = self._result_report().get("aspect")
        limit = float(self.settings.get("max_aspect", DEFAULT_MAX_ASPECT))
        if got is None or got.get("max_allowed") != limit:
            got = aspect_section(self.result.pattern, limit)
        if self.kit is not None:  # the plates as cut, after the joint gap: what is written
            got["kit"] = kit_aspect(self.kit.kit.panels, limit)
        return got

    @property
    def warnings(self) -> list[str]:
        """Warnings that fail the run: the mesh drifted off the input surface, or a planar run
        made black slivers (longer than ``max_aspect`` x their width)."""
        out = []
        if self.kit_error:
            out.append(f"no panel kit: {self.kit_error}")
        flipped = (self.kit.kit.manifest or {}).get("inside_out") if self.kit is not None else None
        if flipped:
            ids = ", ".join(str(d["id"]) for d in flipped[:12])
            out.append(f"{len(flipped)} sliver or self-crossing (bow-tie) panel(s) are not in "
                       f"the kit: OCP's STEP reader would read them inside out (panel ids {ids}; "
                       "report.json inside_out_dropped gives each one's reason); a finer "
                       "--edge-length may help")
        clash = (self.kit.kit.manifest or {}).get("clash") if self.kit is not None else None
        if clash and clash.get("dropped"):
            ids = ", ".join(str(d["id"]) for d in clash["dropped"][:12])
            out.append(f"{len(clash['dropped'])} panel(s) overlapped a neighbour and are not in "
                       f"the kit (panel ids {ids}; report.json clash_dropped): the pattern has "
                       "slivers there; a finer --edge-length or more --max-iter may help")
        drift = self.result.max_distance_rel
        if drift is not None and drift > MAX_DRIFT_REL and not self.settings.get("free_shape"):
            out.append(
                f"the control mesh ended {drift:.1%} of the bounding-box diagonal away from the "
                f"input surface (more than {MAX_DRIFT_REL:.0%}): the panels do not follow the "
                "design. Sharp edges and closed solids are the usual cause: try a finer "
                "--edge-length, or panelize the faces of the solid separately")
        control = getattr(self.result, "control", None)
        sliver = aspect_failure(self.aspect, bool(self.settings.get("planar")),
                                getattr(control, "method", None))
        if sliver:
            out.append(sliver)
        flat = self.flatness
        if flat is not None:
            from checker_cad.pipeline.flatness import flatness_failure

            why = flatness_failure(flat)
            if why:
                out.append(why)
        return out + (self._density_notes() if DENSITY_FAILS else [])

    @property
    def flatness(self) -> dict[str, Any] | None:
        """Planar runs: which white panels are not flat (:func:`~checker_cad.pipeline.flatness.
        flatness_section`), measured once; None without ``planar``."""
        if not self.settings.get("planar"):
            return None
        if self._flatness is None:
            from checker_cad.pipeline.flatness import flatness_section

            opt = getattr(self.result, "optimised", None)
            self._flatness = flatness_section(
                self.result.pattern, self.result.mesh, schedule=getattr(opt, "schedule", None),
                white_boundary=self.settings.get("white_boundary"))
        return self._flatness

    @property
    def notes(self) -> list[str]:
        """Warnings that do not fail the run."""
        out = []
        if self.kit is not None and self.kit.thickness_reduced_from is not None:
            out.append(f"the default thickness {self.kit.thickness_reduced_from:.4g} was too thick "
                       "for this pattern (panels would turn over): the panels are "
                       f"{self.kit.kit.panels[0].thickness:.4g} thick (give --thickness to choose)")
        deg = (self.kit.kit.manifest or {}).get("degenerate") if self.kit is not None else None
        if deg and deg.get("n_dropped"):
            out.append(f"{deg['n_dropped']} degenerate pattern face(s) (collinear corners, no or "
                       "folded area, or standing edge-on to the surface) are not in the kit: "
                       "report.json degenerate_panels")
        return out + self._shape_notes() + self._coverage_notes() + (
            [] if DENSITY_FAILS else self._density_notes())

    @property
    def density(self) -> dict[str, Any] | None:
        """The control mesh's quad count against ``area / L^2`` (or the region plan's estimate):
        :func:`~checker_cad.pipeline.quality.density_section`; None for a mesh file's input."""
        from checker_cad.pipeline.quality import density_section

        r = self._result_report()
        n = (r.get("meshing") or {}).get("n_faces")
        plan = r.get("region_plan") or getattr(self.result, "plan", None)
        control = getattr(self.result, "control", None)
        if isinstance(plan, dict) and plan.get("estimated_quads"):
            return density_section(n, float(plan["estimated_quads"]), "regions")
        face_area = (r.get("remesh") or {}).get("face_area")
        if n is None or control is None or not face_area:
            return None
        return density_section(n, float(face_area) / float(control.edge_length) ** 2,
                               str(control.method))

    def _density_notes(self) -> list[str]:
        from checker_cad.pipeline.quality import density_note

        note = density_note(self.density)
        return [note] if note else []

    def _coverage_notes(self) -> list[str]:
        """A coverage under the target, named (:func:`~checker_cad.pipeline.quality.coverage_note`)."""
        from checker_cad.pipeline.quality import coverage_note

        mesh = getattr(self.result, "mesh", None)
        closed = mesh is not None and not bool(mesh.boundary_vertex_mask.any())
        note = coverage_note(self._result_report().get("remesh"), closed)
        return [note] if note else []

    def _shape_notes(self) -> list[str]:
        s = self.settings
        drift = self.result.max_distance_rel
        if s.get("free_shape") and drift is not None and drift > MAX_DRIFT_REL:
            return [f"--free-shape: the surface changed shape, the control mesh ends {drift:.1%} "
                    "of the bounding-box diagonal away from the input surface"]
        if s.get("tolerance") is not None and not s.get("planar"):
            return ["--tolerance only acts with --planar (without planar white faces the mesh "
                    "stays on the surface anyway); it was ignored"]
        return []

    @property
    def success(self) -> bool:
        return bool(self.result.success) and not self.warnings

    def to_json(self) -> dict[str, Any]:
        """The JSON-safe report (``report.json``); before the kit, ``"kit": "not written"``."""
        report = self._result_report()
        s = self.settings
        report["thickness"] = self.thickness
        report["aspect"] = self.aspect
        report["density"] = self.density
        if self.flatness is not None:
            report["flatness"] = self.flatness
        if s.get("fold_boundary"):
            report["folded"] = s.get("folded")  # boundary white panels cut as flat triangles
        if s.get("planar"):
            # the kit's outer edge against the boundary curves (chords under the default)
            report["white_boundary"] = s.get("white_boundary", "vertex")
            report["boundary_gap"] = s.get("boundary_gap")
        if self.kit is not None:
            report["n_panels"] = len(self.kit.kit.panels)
            if self.kit.thickness_reduced_from is not None:
                report["thickness"] = float(self.kit.kit.panels[0].thickness)
                report["thickness_reduced_from"] = self.kit.thickness_reduced_from
            classes = (getattr(self.kit.kit, "manifest", None) or {}).get("classes") or {}
            report["n_classes"] = classes.get("n_classes")  # congruence classes
            report["timings"] = dict(self.timings)
        report.update({"input": s.get("source"), "units": self.units,
                       "planar": bool(s.get("planar")), "lam": float(s.get("lam", 0.5)),
                       "files": list(self.written)})
        if self.kit is None:
            report["kit"] = "not written" if self.kit_error is None else "failed"
            if self.kit_error is not None:
                report.update({"kit_error": self.kit_error, "warnings": self.warnings + self.notes,
                               "success": False})
        else:
            report["degenerate_panels"] = (self.kit.kit.manifest or {}).get("degenerate")
            report["clash_dropped"] = ((self.kit.kit.manifest or {}).get("clash") or {}).get(
                "dropped", [])
            report["inside_out_dropped"] = (self.kit.kit.manifest or {}).get("inside_out") or []
        if not s.get("planar") and not report.get("max_planarity"):
            # without E_plan nothing made the white faces flat: their measured planarity
            from checker_cad.pipeline.single import measured_planarity

            report["max_planarity"] = measured_planarity(self.result.mesh)
        # the headline figures at the top level too
        report["max_distance"] = report["distance"]["max_distance"]
        report["max_distance_rel"] = report["distance"]["max_distance_rel"]
        if self.kit is not None:
            report.update({"gap": float(self.kit.kit.gap), "extrusion": self.kit.extrusion,
                           "warnings": self.warnings + self.notes, "success": self.success})
        report.update(self.seal)  # run_id, manifest_sha256 (once written)
        return json_safe(report)


def save(result: Any, out_dir: Any, *, title: str | None = None, kit: bool = True,
         units: str | None = None, gap: float | None = None, density: float | None = None,
         kit_options: Mapping[str, Any] | None = None,
         progress: ProgressLike | None = None,
         figures: dict[str, Any] | None = None) -> PanelizeReport:
    """Write a result: ``control.obj``, ``pattern.json``, ``report.json``, ``manifest.json`` and,
    with ``kit``, the kit files (``kit.step``, ``kit.stl``, ``kit.3mf``, ``manifest.csv``,
    ``preview.png``; without: ``preview.png`` alone). The files ``checker-cad panelize``
    writes for the same input and options, all or nothing (one staging folder swapped in).

    Parameters
    ----------
    result : CheckerboardResult or RegionsResult
        From :func:`~checker_cad.pipeline.one_call.checkerboard`.
    out_dir : path-like or RunFolder
        The output folder (the run's files replace the previous run's as a whole; other files
        there are kept).
    title : str, optional
        The control mesh's header and the preview's title (default: from the input file name).
    kit : bool
        Write the panel kit, ``result.thickness`` thick (default: 10 % of the control mesh's
        mean edge length).
    units : str, optional
        Default: the input file's (:func:`~checker_cad.pipeline.kit.input_units`), mm for a
        shape.
    gap : float, optional
        Joint gap between panels (> 0).
    density : float, optional
        Mass per cubed unit for the bill of materials (``manifest.csv``).
    kit_options : mapping, optional
        The kit's fabrication options (joint, offset, sheet, stl_per, mirror, congruence_tol;
        :func:`~checker_cad.pipeline.kit.kit_options` fills in the defaults), as
        ``checker-cad kit`` takes them.
    progress : ProgressLike, optional
    figures : dict, optional
        ``result.report()`` when the caller measured it already (:func:`panelize` does,
        before it decides whether the kit fits in its time limit).

    Returns
    -------
    PanelizeReport
        Also ``report.json``; its ``paths`` are the files written.

    Raises
    ------
    ExportError
        The kit could not be made, or the folder is locked by another run (nothing written).
    """
    from checker_cad.errors import (ExportError, OutputLockedError, OutputPathError,
                                    ParameterError, WriteError)
    from checker_cad.pipeline.folders import finish_run, run_folder, run_id

    t0 = time.perf_counter()
    source = (getattr(result, "settings", None) or {}).get("source")
    name = Path(source).name if source else None
    units = units or (input_units(source) if source else "mm")
    thickness = result.thickness if result.thickness else default_thickness(result)
    report = PanelizeReport(result, units, float(thickness), _figures=figures)
    fab = _kit_options(kit_options)
    rid = run_id("panelize", [source] if source else [], settings=report.settings,
                 thickness=float(thickness), gap=gap, units=units, density=density, kit=kit,
                 kit_options=fab)
    run = run_folder(out_dir, rid)
    with run if not run.active else _entered(run):
        stage = run.staging
        report.paths.update(_write_mesh_and_pattern(result, stage, title, units, name, source))
        files = {"control": "control.obj", "pattern": "pattern.json"}
        if kit:
            try:
                report.kit = _kit(report, run, gap=gap, source=source,
                                  title=title or (f"checker-cad panelize {name}" if name else None),
                                  progress=progress, run_id=rid, density=density, files=files,
                                  options=fab)
            except (OutputPathError, WriteError, OutputLockedError, ParameterError):
                raise  # not the panels' fault
            except ExportError as err:
                # the pattern is there: its files, the preview and a report that says why
                report.kit_error = str(err)
        _kit_paths_or_preview(report, stage, files, title, t0)
        report.written = _written(report.paths)
        out = finish_run(run, report, files=files, rid=rid)
    _moved(report, out, stage)
    return report


def _kit_paths_or_preview(report: PanelizeReport, stage: Path, files: dict[str, str],
                          title: str | None, t0: float) -> None:
    """After the kit: its paths and timings into ``report``, or, without a kit, the preview.

    Parameters
    ----------
    report : PanelizeReport
        The report being written (``report.kit`` None when no kit was made or it failed).
    stage : Path
        The staging folder.
    files : dict of str to str
        The run's files by key; ``"preview"`` is added when the preview is rendered here.
    title : str, optional
        The preview's title.
    t0 : float
        ``time.perf_counter()`` when :func:`save` started (the kit's time).
    """
    result = report.result
    if report.kit is not None:
        report.paths.update(report.kit.kit.paths)
        timings = {k: v for k, v in result.timings.items() if k != "total"}
        timings["kit"] = time.perf_counter() - t0
        timings["total"] = float(result.timings.get("total", 0.0)) + timings["kit"]
        report.timings = timings
    else:
        from checker_cad.render import render_preview

        report.paths["preview"] = render_preview(
            stage / "preview.png", result.pattern, control=result.mesh, title=title,
            subtitle=_preview_subtitle(result))
        files["preview"] = "preview.png"


def _moved(report: PanelizeReport, out: Path, stage: Path) -> None:
    """Point ``report``'s paths (and its kit's) from the staging folder to ``out``.

    Parameters
    ----------
    report : PanelizeReport
        The finished run's report, updated in place.
    out : Path
        The output folder the staging folder became.
    stage : Path
        The staging folder the paths were written in.
    """
    report.paths = {k: out / Path(p).relative_to(stage) for k, p in report.paths.items()}
    report.paths["report"] = out / "report.json"
    report.paths["manifest"] = out / "manifest.json"
    if report.kit is not None:
        report.kit = dataclasses.replace(report.kit, kit=report.kit.kit.moved(out))


def _preview_subtitle(result: Any) -> str:
    """The preview's second line: the face counts, and "not optimised" (with the black faces'
    largest angle deviation) when the optimizer did not reach its targets."""
    from checker_cad.pipeline.panelize_summary import RECTANGLE_DEG

    m = result.metrics
    dev = float(m.max_angle_dev_deg)
    black = (f"{m.n_black} black rectangles" if dev <= RECTANGLE_DEG
             else f"{m.n_black} black quads (up to {dev:.3g} deg off rectangles)")
    head = "" if result.success else "not optimised: "
    return f"{head}{black}, {m.n_white} white faces"


def _written(paths: dict[str, Path]) -> list[str]:
    """The names of the files of a run (``paths``, plus report.json and manifest.json), in
    :data:`PANELIZE_FILES` order."""
    names = {Path(p).name for p in paths.values()} | {"report.json", "manifest.json"}
    return [n for n in PANELIZE_FILES if n in names] + sorted(names - set(PANELIZE_FILES))


def _check_kit_values(thickness: float | None, gap: float | None, density: float | None) -> None:
    """Refuse a thickness, gap or density that is not > 0 before any work."""
    from checker_cad.fabrication.kit import _check_values

    _check_values(1.0 if thickness is None else float(thickness), gap, density)


class _entered:
    """A RunFolder the caller entered already: leave its lock to the caller."""

    def __init__(self, run: Any) -> None:
        self.run = run

    def __enter__(self) -> Any:
        return self.run

    def __exit__(self, *exc: Any) -> None:
        return None


def _write_mesh_and_pattern(result: Any, out: Path, title: str | None, units: str,
                            name: str | None, source: str | None) -> dict[str, Path]:
    from checker_cad.io import write_obj, write_pattern_json

    header = title or (f"checker_cad control mesh of {name}" if name else "checker_cad control mesh")
    extra = {"units": units, **({"source": source} if source else {})}
    return {"control": write_obj(out / "control.obj", result.mesh, header=header),
            "pattern": write_pattern_json(out / "pattern.json", result.pattern, extra=extra)}


def _write_report(report: PanelizeReport, out: Path) -> Path:
    from checker_cad.io import atomic_write_json

    return atomic_write_json(out / "report.json", report.to_json())


def _kit(report: PanelizeReport, out: Any, *, gap: float | None, source: str | None,
         title: str | None, progress: ProgressLike | None, run_id: str,
         density: float | None, files: dict[str, str], options: dict[str, Any]) -> KitOutcome:
    bar = or_null(progress)
    task = bar.add_task("kit", total=None, info="panels, STEP, STL, preview")

    def kit_progress(stage: str, done: int, total: int) -> None:
        bar.update(task, completed=done, total=total, info=stage)

    return write_kit_with_fallback(out, report.result, report.thickness, gap=gap,
                                   units=report.units, source=source, title=title,
                                   subtitle=_preview_subtitle(report.result),
                                   thinner=not report.result.thickness, progress=kit_progress,
                                   run_id=run_id, density=density, extra_files=files,
                                   options=options)


def _kit_fits(result: Any, time_limit: float | None, t0: float) -> str | None:
    """None when the kit (its estimate, :func:`~checker_cad.pipeline.kit.kit_seconds`, previews
    included) fits in what is left of ``time_limit``; else the stage the run stops at."""
    if time_limit is None:
        return None
    from checker_cad.pipeline.kit import kit_seconds

    n_panels = len(result.pattern.black) + len(result.pattern.white)
    kit_s, preview_s = kit_seconds(n_panels)
    left = float(time_limit) - (time.perf_counter() - t0)
    if kit_s + preview_s <= left:
        return None
    return (f"kit (not started: {n_panels:,} panels take about {kit_s + preview_s:.0f} s, "
            f"{max(left, 0.0):.0f} s were left)")


def panelize(input_path: str | Path, out: str | Path, *, thickness: float | None = None,
             gap: float | None = None, density: float | None = None, max_iter: int = 200,
             kit_options: Mapping[str, Any] | None = None,
             progress: ProgressLike | None = None, time_limit: float | None = None,
             started: float | None = None, **checkerboard_kwargs: Any) -> Any:
    """From an input file to a folder with the pattern and the panel kit: what
    ``checker-cad panelize`` does, :func:`~checker_cad.pipeline.one_call.checkerboard` then
    :func:`save`.

    Parameters
    ----------
    input_path : path-like
        .step/.stp, .brep, .iges/.igs, or a mesh: .obj, .stl, .ply, .off.
    out : path-like
        Output folder.
    thickness : float, optional
        Panel thickness (default: 10 % of the control mesh's mean edge length).
    gap : float, optional
        Joint gap between panels (> 0).
    density : float, optional
        Mass per cubed unit (the bill of materials' ``mass``).
    max_iter : int
    kit_options : mapping, optional
        The kit's fabrication options (joint, offset, sheet, stl_per, mirror,
        congruence_tol), as ``checker-cad kit`` takes them (see :func:`save`).
    progress : ProgressLike, optional
        Tasks ``remesh``, ``optimise`` and ``kit``.
    time_limit : float, optional
        Seconds for the whole run: when they run out (meshing, optimising, between regions)
        the run stops and writes a report naming the stage it reached, and a preview of the
        pattern it had (:func:`~checker_cad.pipeline.time_limited.write_time_limited`).
    started : float, optional
        ``time.perf_counter()`` when the command started, from which ``time_limit`` counts
        (the command line passes its process's start,
        :func:`checker_cad.limits.process_started`); default: this call.
    **checkerboard_kwargs
        :func:`~checker_cad.pipeline.one_call.checkerboard`'s (edge_length, n_faces, planar,
        tolerance, ratio, lam, method, closed, max_faces, orient, min_diagonal...).

    Returns
    -------
    PanelizeReport, or TimeLimitReport when ``time_limit`` ran out (``success`` False)

    Raises
    ------
    CadInputError
        The input is missing or ``out`` is not a folder (before any work).
    OutputLockedError
        Another live run writes into ``out`` (before any work).
    ParameterError
        ``thickness`` or ``gap`` not > 0 (before any work).
    """
    from checker_cad.pipeline.folders import run_folder
    from checker_cad.pipeline.one_call import checkerboard

    input_path, out = Path(input_path), Path(out)
    _check_panelize_input(input_path, out, thickness, gap, density, kit_options)
    bar = or_null(progress)
    task, otask, callback = _progress_tasks(bar, input_path.name, max_iter)
    from checker_cad.deadline import current_stage, expired, stage
    from checker_cad.deadline import time_limit as limit_time
    from checker_cad.errors import ParameterError, TimeLimitReachedError
    from checker_cad.pipeline.time_limited import compute_limit

    if time_limit is not None and not time_limit > 0:
        raise ParameterError(f"time_limit must be > 0 seconds, got {time_limit!r}")
    t0 = time.perf_counter() if started is None else float(started)
    # the folder is locked for the whole run (a second run into it is refused before any work)
    on_stage = (lambda name: bar.update(task, info=name)) if progress is not None else None
    # the stages get the limit less the time a report of a stopped run takes to write
    stages_s = compute_limit(time_limit)
    if stages_s is not None:
        stages_s = max(stages_s - (time.perf_counter() - t0), 0.0)
    with run_folder(out, "panelize") as run, limit_time(stages_s, on_stage):
        # the panels are made by the kit: none in the result (the same files, made once)
        try:
            # an explicit joint gap is the one the planar rounds hold the plates as cut with
            held = ({"aspect_inset": float(gap)}
                    if gap is not None and checkerboard_kwargs.get("planar") else {})
            result = checkerboard(input_path, max_iter=max_iter, callback=callback,
                                  **held, **checkerboard_kwargs)
        except TimeLimitReachedError as err:
            return _time_limited(run, input_path, err.stage or current_stage(), time_limit, t0)
        if expired():
            return _time_limited(run, input_path, current_stage(), time_limit, t0, result)
        result = dataclasses.replace(result, thickness=thickness)
        # the report's figures (every pattern vertex projected, the principal alignment:
        # seconds on a many-face shape) before the kit's estimate, which then sees what is left
        stage("report figures")
        figures = result.report()
        if expired():
            return _time_limited(run, input_path, current_stage(), time_limit, t0, result)
        kit_stage = _kit_fits(result, time_limit, t0)
        if kit_stage is not None:  # the kit's estimate does not fit in what is left
            return _time_limited(run, input_path, kit_stage, time_limit, t0, result)
        _progress_done(bar, task, otask, result, max_iter)
        return save(result, run, gap=gap, density=density, kit_options=kit_options,
                    progress=progress, figures=figures)


def _check_panelize_input(input_path: Path, out: Path, thickness: float | None,
                          gap: float | None, density: float | None,
                          kit_options: Mapping[str, Any] | None) -> None:
    """:func:`panelize`'s refusals before any work: the input file, the output folder, the
    kit values and options.

    Parameters
    ----------
    input_path : Path
        The input file (must exist).
    out : Path
        The output folder (created when missing, refused when it cannot take the files).
    thickness, gap, density : float, optional
        The kit values (each > 0 when given).
    kit_options : mapping, optional
        The kit's fabrication options.

    Raises
    ------
    CadInputError, OutputPathError, ParameterError
        As in :func:`panelize`.
    """
    from checker_cad.errors import CadInputError
    from checker_cad.pipeline.folders import make_folder

    if not input_path.is_file():
        raise CadInputError(f"input file not found: {input_path}")
    make_folder(out, CadInputError, PANELIZE_FILES)
    _check_kit_values(thickness, gap, density)
    _kit_options(kit_options)  # a bad option is refused before any work


def _progress_tasks(bar: Any, name: str, max_iter: int) -> tuple[Any, Any, Any]:
    """:func:`panelize`'s "remesh" and "optimise" progress tasks and the optimizer callback.

    Parameters
    ----------
    bar : progress bar
        From :func:`~checker_cad.pipeline.progress.or_null`.
    name : str
        The input file's name (shown on the "remesh" task).
    max_iter : int
        The "optimise" task's total.

    Returns
    -------
    task, otask : task ids
        The "remesh" and "optimise" tasks.
    callback : callable
        ``callback(info)``: advances ``otask`` by one iteration, showing the iterate's
        max |cos| when it has one.
    """
    task = bar.add_task("remesh", total=1, info=str(name))
    otask = bar.add_task("optimise", total=max_iter, info="")

    def callback(info: Any) -> None:
        cos = info.figures.get("max_abs_cos")
        bar.update(otask, advance=1, info="" if cos is None else f"max |cos| {cos:.2e}")

    return task, otask, callback


def _time_limited(run: Any, input_path: Path, stage: str, time_limit: float | None, t0: float,
                  result: Any = None) -> Any:
    """:func:`panelize`'s stop at the time limit: the report of the stage it reached.

    Parameters
    ----------
    run : staging run
        The locked output folder's run.
    input_path : Path
        The input file.
    stage : str
        The stage the run stops at.
    time_limit : float or None
        The limit in seconds.
    t0 : float
        ``time.perf_counter()`` when the run started.
    result : CheckerboardResult or RegionsResult, optional
        What was done before the stop.

    Returns
    -------
    TimeLimitReport
        From :func:`~checker_cad.pipeline.time_limited.write_time_limited`.
    """
    from checker_cad.pipeline.time_limited import write_time_limited

    return write_time_limited(run, input_path, stage, float(time_limit or 0),
                              time.perf_counter() - t0, result)


def _progress_done(bar: Any, task: Any, otask: Any, result: Any, max_iter: int) -> None:
    """Complete :func:`panelize`'s two tasks with the result's summary and message.

    Parameters
    ----------
    bar : progress bar
        The run's bar.
    task, otask : task ids
        The "remesh" and "optimise" tasks.
    result : CheckerboardResult or RegionsResult
        The finished run (``max_iter`` iterations per region at most).
    max_iter : int
        Iterations per optimiser run.
    """
    n_runs = max_iter * len(getattr(result, "regions", None) or [None])
    bar.update(task, completed=1, info=result.control_summary())
    bar.update(otask, completed=n_runs, total=n_runs, info=result.message[:60])

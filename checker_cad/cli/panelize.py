"""``checker-cad panelize``: a CAD surface or mesh file in, a checkerboard panel kit out.

INPUT (.step/.stp, .brep, .iges/.igs, .obj, .stl, .ply, .off) -> quad control mesh (UV grid,
gmsh or Instant Meshes) -> optimised for orthogonal diagonals (optionally planar white
faces), kept on the input surface -> checkerboard pattern -> panels. Writes into ``--out``:
``control.obj``, ``pattern.json`` (in the input's units), ``report.json`` (meshing and
optimizer figures, maximum distance to the input surface, absolute and relative to the
bounding-box diagonal), ``kit.step``, ``kit.stl``, ``manifest.json`` and ``preview.png``.
Other files in the folder are never touched.
"""

from __future__ import annotations

import argparse

from checker_cad.cli._args import (
    add_guard_options,
    bbox_fraction,
    guard_kwargs,
    non_negative,
    open_unit,
    positive_float,
    positive_int,
)
import logging
import time
from pathlib import Path
from typing import Any

__all__ = ["register", "run", "PANELIZE_FILES"]

log = logging.getLogger("checker_cad.cli.panelize")

#: the files panelize owns in its output folder
PANELIZE_FILES = (
    "control.obj",
    "pattern.json",
    "report.json",
    "kit.step",
    "kit.stl",
    "manifest.json",
    "preview.png",
)




#: a kit whose control mesh ends further than this from the input (relative to the bounding-box
#: diagonal) is not a success: exit code 1, with a warning in the summary and report.json
MAX_DRIFT_REL = 0.01








def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``panelize`` sub-command (light imports only)."""
    parser = subparsers.add_parser(
        "panelize",
        help="turn a CAD surface or mesh file into a checkerboard pattern and panel kit",
        description="Remesh INPUT into a quad control mesh, optimise it for orthogonal "
        "diagonals on the input surface (--planar: also planar white faces), subdivide it "
        "into a checkerboard pattern with black rectangles and thicken it into panels. "
        "Writes " + ", ".join(PANELIZE_FILES) + " into --out; other files there are left alone.",
    )
    parser.add_argument("input", type=Path, metavar="INPUT",
                        help="surface: .step/.stp, .brep, .iges/.igs, or mesh: .obj, .stl, .ply, .off")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    dens = parser.add_mutually_exclusive_group()
    dens.add_argument("--edge-length", type=positive_float, metavar="L",
                      help="target control-mesh edge length, in the input's units")
    dens.add_argument("--n-faces", type=positive_int, metavar="N",
                      help="target number of control quads instead (default about 400)")
    parser.add_argument("--max-quads", type=positive_int, default=500_000, metavar="N",
                        help="refuse, before meshing, a density estimated (area / L^2) to give "
                             "more control quads than this (default 500000)")
    parser.add_argument("--planar", action="store_true", help="also make the white quads planar")
    parser.add_argument("--tolerance", type=bbox_fraction, default=None, metavar="REL",
                        help="with --planar: keep the control mesh within REL x the bounding-box "
                             "diagonal of the surface (e.g. 0.001); planarity is then reached "
                             "inside that band or reported as blocked (default: planarity "
                             "first, the drift is reported)")
    parser.add_argument("--thickness", type=positive_float, metavar="T",
                        help="panel thickness in the input's units (default: 10%% of the edge length)")
    parser.add_argument("--ratio", type=positive_float, metavar="R",
                        help="aspect ratio of every black rectangle (diagonal ratio target)")
    parser.add_argument("--lam", type=open_unit, default=0.5,
                        help="pattern parameter lambda in (0, 1) (default 0.5: edge midpoints)")
    parser.add_argument("--method", "--remesher", dest="method",
                        choices=["auto", "principal", "uv-grid", "gmsh", "instant-meshes", "as-is"],
                        default="auto", help="control-mesh method (default auto: principal "
                        "curvature lines for one face with --planar)")
    parser.add_argument("--max-aspect", type=positive_float, default=4.0, metavar="A",
                        help="with --planar: black rectangles longer than A x their width fail "
                             "the run (exit 1, panel ids in report.json; default 4)")
    parser.add_argument("--closed", action="store_true",
                        help="require a closed surface (error on open edges)")
    parser.add_argument("--gap", type=non_negative, default=None, metavar="G",
                        help="joint gap between panels")
    parser.add_argument("--max-iter", type=positive_int, default=200, help="optimizer steps (default 200)")
    add_guard_options(parser, orient=None, min_diagonal=None)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run panelize; 0 on success, 1 when the optimizer did not converge or the mesh ended more
    than 1 % of the bounding-box diagonal off the input surface (files are still written)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from checker_cad.errors import CadInputError

    if not args.input.is_file():
        raise CadInputError(f"input file not found: {args.input}")
    if args.out.exists() and not args.out.is_dir():
        raise CadInputError(f"--out {args.out} exists and is not a folder: give a folder path")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CadInputError(f"cannot create the output folder {args.out}: {err.strerror}") from err
    console = Console(stderr=True)
    progress = Progress(
        TextColumn("{task.description:<10}"), BarColumn(), TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(), console=console, disable=args.no_progress, transient=False,
    )
    with progress:
        summary = panelize(args, progress)
    print("\n".join(summary["lines"]))
    return 0 if summary["success"] else 1


def panelize(args: argparse.Namespace, progress: Any) -> dict[str, Any]:
    """The work of ``run`` (separate so that it can be called without a console)."""
    import numpy as np

    from checker_cad.errors import ExportError
    from checker_cad.fabrication.kit import write_kit
    from checker_cad.io import atomic_write_json, write_obj, write_pattern_json
    from checker_cad.pipeline import CheckerboardResult, make_pattern, remesh_and_optimise
    from checker_cad.pipeline.regions import checkerboard_regions, split_regions

    t0 = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    task = progress.add_task("remesh", total=1, info=str(args.input.name))
    otask = progress.add_task("optimise", total=args.max_iter, info="")

    def callback(info: Any) -> None:
        cos = getattr(info, "max_abs_cos", None)
        progress.update(otask, advance=1, info="" if cos is None else f"max |cos| {cos:.2e}")

    regions = split_regions(args.input, args.method)
    if regions is None:  # one smooth surface
        control, opt = remesh_and_optimise(
            args.input, edge_length=args.edge_length, n_faces=args.n_faces, method=args.method,
            closed=True if args.closed else None, planar=bool(args.planar), ratio=args.ratio,
            max_iter=args.max_iter, callback=callback, max_faces=args.max_quads,
            tolerance=args.tolerance, **guard_kwargs(args),
        )
        progress.update(task, completed=1, info=control.summary())
        progress.update(otask, completed=args.max_iter, info=opt.result.message[:60])
        timings = {"remesh": control.seconds}
        t1 = t0 + control.seconds
        timings["optimise"] = time.perf_counter() - t1

        t2 = time.perf_counter()
        pattern, metrics, normals = make_pattern(opt.mesh, lam=args.lam, projector=control.projector)
        timings["pattern"] = time.perf_counter() - t2
        thickness = float(args.thickness) if args.thickness else 0.1 * float(control.mesh.mean_edge_length)
        result: Any = CheckerboardResult(control, opt, pattern, metrics, normals, None, thickness, timings)
        control_line, mesh = control.summary(), opt.mesh
    else:  # smooth regions split at sharp edges, one control mesh each, merged
        progress.update(otask, total=args.max_iter * len(regions))
        result = checkerboard_regions(
            args.input, regions, edge_length=args.edge_length, n_faces=args.n_faces,
            method=args.method, closed=True if args.closed else None, max_faces=args.max_quads,
            lam=args.lam, planar=bool(args.planar), ratio=args.ratio, max_iter=args.max_iter,
            callback=callback, tolerance=args.tolerance, **guard_kwargs(args),
        )
        control_line, mesh = result.control_summary(), result.mesh
        progress.update(task, completed=1, info=control_line)
        progress.update(otask, completed=args.max_iter * len(regions), info=result.message[:60])
        timings = {k: result.timings[k] for k in ("remesh", "optimise", "pattern")}
        pattern, metrics, normals = result.pattern, result.metrics, result.normals
        thickness = float(args.thickness) if args.thickness else 0.1 * float(
            np.mean([r.control.mesh.mean_edge_length for r in result.regions]))

    units = _input_units(args.input)
    write_obj(out / "control.obj", mesh, header=f"checker_cad control mesh of {args.input.name}")
    write_pattern_json(out / "pattern.json", pattern, extra={"units": units, "source": str(args.input)})

    ktask = progress.add_task("kit", total=None, info="panels, STEP, STL, preview")

    def kit_progress(stage: str, done: int, total: int) -> None:
        progress.update(ktask, completed=done, total=total, info=stage)

    t3 = time.perf_counter()
    kit_kw = dict(gap=args.gap, units=units, preview=True, control=mesh,
                  title=f"checker-cad panelize {args.input.name}", progress=kit_progress)
    report = result.report()
    report.update({"input": str(args.input), "units": units, "planar": bool(args.planar),
                   "lam": float(args.lam), "files": list(PANELIZE_FILES), "kit": "not written",
                   "max_distance": report["distance"]["max_distance"],
                   "max_distance_rel": report["distance"]["max_distance_rel"]})
    # the figures survive even if the kit cannot be made
    atomic_write_json(out / "report.json", _clean(report, np))
    extrusion = "auto"
    try:
        kit = write_kit(out, pattern, normals, thickness, metrics, extrusion="auto",
                        extra={"source": str(args.input), "extrusion_fallback": False}, **kit_kw)
    except (ExportError, IndexError, ValueError) as err:
        # planar prisms on an irregular mesh (white triangles, tilted plates) may need a gap
        # larger than small panels allow, or fold: fall back to panels along the normals
        log.warning("panel kit with plate prisms failed (%s); using extrusion='vertex'", err)
        extrusion = "vertex"
        try:
            try:
                kit = write_kit(out, pattern, normals, thickness, metrics, extrusion="vertex",
                                extra={"source": str(args.input), "extrusion_fallback": True}, **kit_kw)
            except ExportError as err3:
                if args.gap is not None:  # the user's gap is kept
                    raise
                # very thin rectangles (orthogonality alone may squeeze some) are narrower than
                # the default joint: a joint of a quarter of the thinnest black panel
                P = pattern.vertices
                B = np.asarray(pattern.black)
                sides = np.linalg.norm(P[np.roll(B, -1, axis=1)] - P[B], axis=2).min()
                kit_kw["gap"] = 0.25 * float(sides)
                log.warning("%s; retrying with a joint gap of %.3g", err3, kit_kw["gap"])
                kit = write_kit(out, pattern, normals, thickness, metrics, extrusion="vertex",
                                extra={"source": str(args.input), "extrusion_fallback": True}, **kit_kw)
        except (ExportError, IndexError, ValueError) as err2:
            raise ExportError(
                f"the panel kit could not be made ({err2}); control.obj, pattern.json and "
                "report.json were written. Try a finer --edge-length, a thinner --thickness, a "
                "smaller --gap, or --ratio 1 (squares) when the control mesh is far from "
                "orthogonal diagonals"
            ) from err2
    timings["kit"] = time.perf_counter() - t3
    timings["total"] = time.perf_counter() - t0
    report.pop("kit", None)
    report["thickness"] = thickness
    report["timings"] = dict(timings)
    report.update({
        "input": str(args.input),
        "units": units,
        "planar": bool(args.planar),
        "lam": float(args.lam),
        "n_panels": len(kit.panels),
        "gap": float(kit.gap),
        "extrusion": extrusion,
        "files": list(PANELIZE_FILES),
    })
    # the headline figures at the top level too
    report["max_distance"] = report["distance"]["max_distance"]
    report["max_distance_rel"] = report["distance"]["max_distance_rel"]
    notes = []  # warnings that do not fail the run
    if args.tolerance is not None and not args.planar:
        notes.append("--tolerance only acts with --planar (without planar white faces the mesh "
                     "stays on the surface anyway); it was ignored")
    warnings_ = []
    drift = report["max_distance_rel"]
    if drift is not None and drift > MAX_DRIFT_REL:
        warnings_.append(
            f"the control mesh ended {drift:.1%} of the bounding-box diagonal away from the input "
            f"surface (more than {MAX_DRIFT_REL:.0%}): the panels do not follow the design. Sharp "
            "edges and closed solids are the usual cause: try a finer --edge-length, or panelize "
            "the faces of the solid separately"
        )
    from checker_cad.pipeline.quality import aspect_failure, aspect_section

    report["aspect"] = aspect_section(pattern, args.max_aspect)
    sliver = aspect_failure(report["aspect"], bool(args.planar))
    if sliver:
        warnings_.append(sliver)
    report["warnings"] = warnings_ + notes
    ok = bool(result.success) and not warnings_
    report["success"] = ok
    atomic_write_json(out / "report.json", _clean(report, np))
    lines = [
        f"checker-cad panelize: {report['message']}" + ("" if not warnings_ else " -- but off the surface"),
        *[f"  WARNING        {w}" for w in warnings_ + notes],
        f"  control mesh   {control_line}",
        f"  optimizer      {report['iterations']} iterations, max |cos| {report['max_abs_cos_initial']:.3g} -> "
        f"{report['max_abs_cos']:.3g}" + (f", max planarity {report['max_planarity']:.3g} (interior "
                                          f"4-corner white faces)" if args.planar else ""),
        f"  surface        max distance {report['max_distance']:.4g} ({report['max_distance_rel']:.2e} x bbox diagonal)",
        *_closeness_lines(report),
        f"  pattern        {metrics.n_black} black rectangles (max angle deviation "
        f"{metrics.max_angle_dev_deg:.3g} deg), {metrics.n_white} white faces"
        + (f"; white faces off-plane by at most {metrics.max_white_planarity:.3g} x their edge, all "
           f"of them (boundary and irregular-vertex ones are exempt from E_plan, paper Sec. 3.3)"
           if args.planar else ""),
        f"  black aspect   {report['aspect']['min']:.3g} to {report['aspect']['max']:.3g} "
        f"(limit {args.max_aspect:g}{' with --planar' if not args.planar else ''})",
        *_remesh_lines(report),
        f"  panels         {len(kit.panels)} solids, thickness {thickness:.4g}, gap {kit.gap:.3g}",
        f"  files          {', '.join(PANELIZE_FILES)} in {out}",
        f"  time           {timings['total']:.1f} s",
    ]
    return {"success": ok, "lines": lines, "report": report}


def _remesh_lines(report: dict[str, Any]) -> list[str]:
    """The principal remesher's alignment and coverage, or why it was not used."""
    r = report.get("remesh") or {}
    out = []
    if r.get("fallback_reason"):
        out.append(f"  WARNING        {r['requested']} remesher not used: {r['fallback_reason']}")
    al = r.get("alignment") or {}
    if al.get("median_deg") is not None:
        cov = r.get("coverage")
        out.append(f"  remesh         diagonals {al['median_deg']:.3g} deg (median), {al['p90_deg']:.3g} "
                   f"(p90), {al['max_deg']:.3g} (max) off the principal directions"
                   + ("" if cov is None else f"; coverage {100 * cov:.2f}%"))
    return out


def _closeness_lines(report: dict[str, Any]) -> list[str]:
    """The closeness schedule and the principal-direction diagnostic, when they say something."""
    sched = report.get("closeness") or {}
    al = (report.get("distance") or {}).get("alignment") or {}
    out = []
    if sched.get("mode") == "tolerance band":
        dist = float(report.get("max_distance") or 0.0)
        inside = dist <= float(sched["tolerance_abs"]) * (1 + 1e-9)
        out.append(
            f"  closeness      band of {sched['band_abs']:.4g} around the surface (tolerance "
            f"{sched['tolerance_abs']:.4g}) after drifting {sched['drift_at_handover_rel']:.2e} x bbox; "
            f"ends {dist:.4g} from it, " + ("within the tolerance" if inside else "OUTSIDE the tolerance")
            + ("; the targets were NOT reached within it" if sched.get("planarity_blocked")
               else "; the targets were reached within it"))
    if al and al.get("principal_angle_mean_deg") is not None and (
            sched.get("mode") == "tolerance band" or report.get("planarity_blocked")):
        out.append(
            f"  principal dirs diagonals off the principal curvature directions by "
            f"{al['principal_angle_mean_deg']:.3g} deg on average (max {al['principal_angle_max_deg']:.3g}, "
            f"{100 * al['fraction_over_10_deg']:.0f}% of quads over 10 deg)")
    return out


def _input_units(path: Path) -> str:
    """Length unit of the input's numbers (pattern.json and control.obj keep them)."""
    suffix = path.suffix.lower()
    if suffix in (".step", ".stp"):
        from checker_cad.adapters.inputs import step_length_unit

        return step_length_unit(path)[0]
    if suffix in (".iges", ".igs"):
        return "mm"  # OCP's IGES reader converts to mm
    return "model"  # BREP and mesh files carry no unit


def _clean(obj: Any, np: Any) -> Any:
    """Make a report JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v, np) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v, np) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist(), np)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj

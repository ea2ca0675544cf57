"""``checker-cad panelize``: a CAD surface or mesh file in, a checkerboard panel kit out.

INPUT (.step/.stp, .brep, .iges/.igs, .obj, .stl, .ply, .off) -> quad control mesh (UV grid,
gmsh or Instant Meshes) -> optimised for orthogonal diagonals (optionally planar white
faces), kept on the input surface -> checkerboard pattern -> panels. This module parses the
arguments and calls :func:`checker_cad.pipeline.saving.panelize`, which writes ``control.obj``,
``pattern.json``, ``report.json``, ``kit.step``, ``kit.stl``, ``manifest.json`` and
``preview.png`` into ``--out`` (other files there are never touched), and prints the summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from checker_cad.fabrication.exporters import KIT_KEYS, file_names
from checker_cad.cli._args import (
    add_guard_options,
    add_max_quads_option,
    aspect_ratio,
    bbox_fraction,
    joint_gap,
    guard_kwargs,
    non_negative,
    open_unit,
    positive_float,
    positive_int,
)

__all__ = ["register", "run", "PANELIZE_FILES", "REMESHERS", "options_from_args"]

#: the files panelize owns in its output folder (from the exporters registry, which is light)
PANELIZE_FILES = file_names("control", "pattern", "report", *KIT_KEYS)

#: the ``--method`` choices (the control-mesh methods of :func:`checker_cad.pipeline.remesh`)
REMESHERS = ["auto", "principal", "uv-grid", "gmsh", "instant-meshes", "as-is"]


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
    add_max_quads_option(parser)
    parser.add_argument("--planar", action="store_true", help="also make the white quads planar")
    parser.add_argument("--tolerance", type=bbox_fraction, default=None, metavar="REL",
                        help="with --planar: keep the control mesh within REL x the bounding-box "
                             "diagonal of the surface (e.g. 0.001); planarity is then reached "
                             "inside that band or reported as blocked (default: planarity "
                             "first, the drift is reported)")
    parser.add_argument("--free-shape", action="store_true",
                        help="with --planar: let the closeness pull decay to zero, so that the "
                             "surface may change shape as far as flat white panels with "
                             "rectangular black ones need (paper Fig. 24); the drift is reported, "
                             "not a failure (--tolerance is ignored)")
    parser.add_argument("--thickness", type=positive_float, metavar="T",
                        help="panel thickness in the input's units (default: 10%% of the edge length)")
    parser.add_argument("--ratio", type=aspect_ratio, metavar="R",
                        help="aspect ratio of every black rectangle (diagonal ratio target)")
    parser.add_argument("--lam", type=open_unit, default=0.5,
                        help="pattern parameter lambda in (0, 1) (default 0.5: edge midpoints)")
    parser.add_argument("--method", "--remesher", dest="method", choices=REMESHERS,
                        default="auto", help="control-mesh method (default auto: principal "
                        "curvature lines for one face with --planar)")
    parser.add_argument("--max-aspect", type=positive_float, default=4.0, metavar="A",
                        help="with --planar: black rectangles longer than A x their width fail "
                             "the run (exit 1, panel ids in report.json; default 4)")
    parser.add_argument("--closed", action="store_true",
                        help="require a closed surface (error on open edges)")
    parser.add_argument("--gap", type=joint_gap, default=None, metavar="G",
                        help="joint gap between panels, > 0")
    parser.add_argument("--density", type=positive_float, default=None, metavar="RHO",
                        help="mass per cubed unit, for the mass column of manifest.csv")
    parser.add_argument("--max-iter", type=positive_int, default=200, help="optimizer steps (default 200)")
    add_guard_options(parser, orient=None, min_diagonal=None)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`checker_cad.pipeline.saving.panelize` (a new option
    is one parser line and one entry here)."""
    kw = {
        "edge_length": args.edge_length, "n_faces": args.n_faces, "max_faces": args.max_quads,
        "planar": bool(args.planar), "tolerance": args.tolerance, "thickness": args.thickness,
        "ratio": args.ratio, "lam": args.lam, "method": args.method,
        "closed": True if args.closed else None, "gap": args.gap, "max_iter": args.max_iter,
        "density": args.density,
        "max_aspect": args.max_aspect,
    }
    if args.free_shape:
        kw["free_shape"] = True
    kw.update(guard_kwargs(args))  # the optimizer's guards only when given (checked)
    return kw


def run(args: argparse.Namespace) -> int:
    """Run panelize; 0 on success, 1 when the optimizer did not converge or the mesh ended more
    than 1 % of the bounding-box diagonal off the input surface (files are still written)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from checker_cad.pipeline.saving import panelize

    progress = Progress(
        TextColumn("{task.description:<10}"), BarColumn(), TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(), console=Console(stderr=True), disable=args.no_progress,
        transient=False,
    )
    with progress:
        report = panelize(args.input, args.out, progress=progress, **options_from_args(args))
    print("\n".join(summary_lines(report, args.out)))
    return 0 if report.success else 1


def summary_lines(report: Any, out: Path) -> list[str]:
    """The printed summary of a :class:`~checker_cad.pipeline.saving.PanelizeReport`."""
    r = report.to_json()
    m = report.result.metrics
    warnings_, notes = report.warnings, report.notes
    planar = bool(r["planar"])
    return [
        f"checker-cad panelize: {r['message']}" + ("" if not warnings_ else " -- but see the warnings"),
        *[f"  WARNING        {w}" for w in warnings_ + notes],
        f"  control mesh   {report.result.control_summary()}",
        f"  optimizer      {r['iterations']} iterations, max |cos| {r['max_abs_cos_initial']:.3g} -> "
        f"{r['max_abs_cos']:.3g}" + (f", max planarity {r['max_planarity']:.3g} (the white "
                                     f"faces E_plan held)" if planar else ""),
        f"  surface        max distance {r['max_distance']:.4g} ({r['max_distance_rel']:.2e} x bbox diagonal)",
        *_closeness_lines(r),
        f"  pattern        {m.n_black} black rectangles (max angle deviation "
        f"{m.max_angle_dev_deg:.3g} deg), {m.n_white} white faces"
        + (f"; white faces off-plane by at most {m.max_white_planarity:.3g} x their edge"
           if planar else ""),
        *_flatness_lines(r),
        _aspect_line(r["aspect"], planar),
        *_remesh_lines(r),
        f"  panels         {r['n_panels']} solids in {r.get('n_classes')} congruence classes, "
        f"thickness {r['thickness']:.4g}, gap {r['gap']:.3g}",
        f"  files          {', '.join(r['files'])} in {out}",
        f"  time           {r['timings']['total']:.1f} s",
    ]


def _flatness_lines(report: dict[str, Any]) -> list[str]:
    """Planar runs: how many white panels are flat, the others by id, and the shape change."""
    fl = report.get("flatness")
    if fl is None:
        return []
    rows = fl["non_flat"]
    line = (f"  white panels   {fl['n_white'] - len(rows)} of {fl['n_white']} flat within "
            f"{fl['limit']:.0e} x their edge")
    if rows:
        ids = ", ".join(str(r["panel_id"]) for r in rows[:12])
        line += (f"; NOT flat: panels {ids}" + (f" and {len(rows) - 12} more" if len(rows) > 12
                                                 else "") + f" (worst {fl['max']:.2e})")
    out = [line]
    sched = report.get("closeness") or {}
    orth = sched.get("orthogonality_first")
    if orth:
        out.append(f"  orthogonality  first: max |cos| {orth['max_abs_cos_before']:.2e} -> "
                   f"{orth['max_abs_cos']:.2e} in {orth['steps']} E_orth steps from the best "
                   f"planar state (planarity {orth['max_planarity_before']:.2e} -> "
                   f"{orth['max_planarity']:.2e})")
    free = sched.get("free_shape")
    if free:
        out.append(f"  shape change   flat panels needed {free['max_distance_rel']:.2e} x bbox "
                   "of drift; the mesh was held near the surface instead (--free-shape allows it)")
    return out


def _aspect_line(aspect: dict[str, Any], planar: bool) -> str:
    if aspect.get("min") is None:
        return "  black aspect   no black rectangles"
    return (f"  black aspect   {aspect['min']:.3g} to {aspect['max']:.3g} (limit "
            f"{aspect['max_allowed']:g}{'' if planar else ' with --planar'})")


def _remesh_lines(report: dict[str, Any]) -> list[str]:
    """The principal remesher's alignment and coverage, or why it was not used."""
    r = report.get("remesh") or {}
    out = []
    if r.get("fallback_reason"):
        out.append(f"  WARNING        {r['requested']} remesher not used: {r['fallback_reason']}")
    al = r.get("alignment") or {}
    if al.get("median_deg") is not None:
        cov = r.get("coverage")
        out.append(f"  remesh         diagonals {al['median_deg']:.3g} deg (median), "
                   f"{al['p90_deg']:.3g} (p90), {al['max_deg']:.3g} (max) off the principal "
                   "directions" + ("" if cov is None else f"; coverage {100 * cov:.2f}%"))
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

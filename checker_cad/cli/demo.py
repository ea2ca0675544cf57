"""``checker-cad demo``: the end-to-end run on a built-in doubly curved facade.

Parses the arguments, calls :func:`checker_cad.pipeline.demo.run_demo` (facade B-spline
surface -> principal quad control mesh (UV grid with ``--no-planar``) -> optimised diagonals
and flat white faces -> checkerboard pattern -> panels ->
``control.obj``, ``pattern.json``, ``kit.step``, ``kit.stl``, ``manifest.json``,
``preview.png``) and prints its summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from checker_cad.fabrication.exporters import KIT_KEYS, file_names
from checker_cad.cli._args import add_max_quads_option, add_time_limit_option, depth, \
    open_unit, positive_float, positive_int
from checker_cad.cli._kit_args import add_kit_options, kit_args, sheets_text

__all__ = ["register", "run", "options_from_args", "DEMO_FILES"]

#: the files the demo owns in its output folder (from the exporters registry, which is light)
DEMO_FILES = file_names("control", "pattern", *KIT_KEYS, "report")


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``demo`` sub-command (light imports only)."""
    parser = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on a built-in freeform facade and write a panel kit",
        description="Build a doubly curved 12 m x 6 m B-spline facade in build123d, remesh it "
        "into a quad control mesh whose diagonals follow its principal curvature lines (the UV "
        "grid with --no-planar), optimise its diagonals to be orthogonal and its white faces "
        "flat, subdivide it into a checkerboard pattern with black rectangles and thicken every "
        "face into a solid panel. Writes " + ", ".join(DEMO_FILES) + " into --out "
        "(other files there are left alone). Units: mm.",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    parser.add_argument("--edge-length", type=positive_float, default=350.0, metavar="L",
                        help="target control-mesh edge length in mm (default 350: ~600 quads)")
    parser.add_argument("--thickness", type=positive_float, default=40.0, metavar="T",
                        help="panel thickness in mm (default 40)")
    parser.add_argument("--lam", type=open_unit, default=0.5,
                        help="pattern parameter lambda in (0, 1): lam*D1 + (1-lam)*D2 (default 0.5)")
    parser.add_argument("--width", type=positive_float, default=12000.0, help="facade width in mm")
    parser.add_argument("--height", type=positive_float, default=6000.0, help="facade height in mm")
    parser.add_argument("--depth", type=depth, default=1200.0, help="facade bulge in mm")
    add_max_quads_option(parser)
    add_time_limit_option(parser)
    parser.add_argument("--max-iter", type=positive_int, default=200, help="optimizer steps (default 200)")
    parser.add_argument("--planar", action=argparse.BooleanOptionalAction, default=True,
                        help="also make the white faces planar, for panels cut from flat sheet "
                        "(default; --no-planar: rectangles only, closer to the surface)")
    parser.add_argument("--max-aspect", type=positive_float, default=4.0, metavar="A",
                        help="with --planar: black rectangles longer than A x their width fail the "
                        "run, named in report.json (default 4)")
    parser.add_argument("--fold-boundary", action=argparse.BooleanOptionalAction, default=True,
                        help="with --planar, cut the boundary white panels that cannot be flat on "
                        "the facade's curved boundary as flat triangles (default; "
                        "--no-fold-boundary: keep them whole, and the run fails on them)")
    add_kit_options(parser)  # --gap, --density, --joint, --sheet... as `checker-cad kit`
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`checker_cad.pipeline.demo.run_demo`."""
    return {name: getattr(args, name) for name in ("edge_length", "thickness", "lam",
                                                    "width", "height", "depth", "max_iter",
                                                    "planar", "fold_boundary", "max_aspect")} | {
        "max_quads": args.max_quads, "time_limit": args.time_limit, **kit_args(args)}


def run(args: argparse.Namespace) -> int:
    """Run the demo from parsed arguments; returns 0 on success, 1 if not converged."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from checker_cad.errors import ExportError
    from checker_cad.pipeline.demo import run_demo

    if args.out.exists() and not args.out.is_dir():
        raise ExportError(f"--out {args.out} is a file; give a folder (it is created if missing)")
    progress = Progress(TextColumn("{task.description:<22}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), console=Console(stderr=True), transient=False,
                        disable=args.no_progress)
    try:
        with progress:
            report = run_demo(args.out, progress=progress,
                              started=getattr(args, "_started", None), **options_from_args(args))
    except OSError as err:
        raise ExportError(f"cannot write the demo into {args.out}: {err}") from err
    _print_summary(report.to_json())
    return 0 if report.success else 1


def _flat_line(s: dict[str, Any]) -> str:
    """How flat the white panels are, all of them."""
    f, folded = s.get("flatness") or {}, s.get("folded")
    if not f:
        return ""
    flat = f["n_white"] - f["n_non_flat"]
    text = f"; {flat} of {f['n_white']} white panels flat within {f['limit']:.0e} x their edge"
    if folded:
        text += f" ({folded['n_folded']} boundary ones cut as {folded['n_triangles']} flat triangles)"
    return text + ("" if s["planar"] else " (--no-planar)")


def _mesh_kind(s: dict[str, Any]) -> str:
    """``n_u x n_v`` for the UV grid, else the remesher's name."""
    if s.get("control_method", "uv-grid") == "uv-grid":
        return f"UV grid {s['n_u']} x {s['n_v']}"
    return f"{s['control_method']} remesher"


def _aspect_text(s: dict[str, Any]) -> str:
    """``, aspect MIN-MAX`` of the black rectangles (none when not in the report)."""
    a = s.get("aspect") or {}
    if a.get("max") is None:
        return ""
    return f", aspect {a['min']:.2f}-{a['max']:.2f}"


def _classes_line(k: dict[str, Any]) -> list[str]:
    """The kit's congruence classes, joints and cut sheets (none when not in the report)."""
    if k.get("n_classes") is None:
        return []
    joint = k.get("joint") or "gap"
    if k.get("mitre_axes") == "pencil":
        joint += " (on one pencil of node axes)"
    sheets = sheets_text(k.get("n_sheets"), k.get("sheet_outlines"), k.get("sheet_skipped"),
                         k.get("n_panels"))
    return [f"  classes        {k['n_classes']} congruence classes ({k['n_black_classes']} "
            f"black), {joint} joints; cut sheets: {sheets}"]


def _print_summary(s: dict[str, Any]) -> None:
    lines = [
        f"checker-cad demo: {s['status_message']}",
        f"  control mesh   {s['n_faces']} quads, {s['n_vertices']} vertices "
        f"({_mesh_kind(s)}, mean edge {s['mean_edge_length']:.1f} mm)",
        f"  optimizer      {s['iterations']} iterations, max diagonal-angle error "
        f"{s['angle_error_before_deg']:.4g} deg -> {s['angle_error_after_deg']:.3g} deg "
        f"(90 - angle), max distance to surface {s['max_distance']:.3g} mm "
        f"(pattern {s['pattern_max_distance']:.3g} mm)",
        f"  pattern        {s['n_black']} black rectangles (max corner-angle deviation "
        f"{s['max_angle_dev_deg']:.3g} deg{_aspect_text(s)}), {s['n_white']} white faces"
        + _flat_line(s),
        (f"  panels         {s['n_panels']} solids, thickness {s['thickness']:g} mm, joint gap "
         f"{s['gap']:.3g} mm, total volume {s['total_volume'] / 1e9:.4g} m^3"
         if not s.get("kit_error") else "  panels         NO KIT (see the warning; report.json: kit_error)"),
        *([] if s.get("kit_error") else _classes_line(s.get("kit_figures") or {})),
        f"  files          {', '.join(s['files'])} in {s['out']}",
        f"  time           {s['time_s']:.1f} s"
        + ("" if s.get("time_limit") is None else f" (--time-limit {s['time_limit']:g} s)"),
        *(f"  skipped        {name}: {why}" for name, why in (s.get("skipped") or {}).items()),
    ]
    print("\n".join(lines))

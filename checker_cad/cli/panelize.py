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
    guard_kwargs,
    open_unit,
    positive_float,
    positive_int,
)
from checker_cad.cli._kit_args import add_kit_options, kit_args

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
    parser.add_argument("--fold-boundary", action="store_true",
                        help="with --planar: cut each boundary white panel that cannot be flat "
                             "(a curved boundary that is not an asymptotic curve) as flat "
                             "triangles around its boundary vertex; report.json 'folded' names "
                             "them (default: they stay whole and fail the run)")
    parser.add_argument("--white-boundary", choices=("projected", "chord", "exact"),
                        default="projected",
                        help="with --planar: the boundary white panels. projected (default): "
                             "the boundary vertex moved onto the plane of the panel's edge "
                             "points (flat by construction); chord: the edge points only (the "
                             "kit's edge along chords between them, about twice the gap); "
                             "exact: closed through the boundary vertex on the boundary curve "
                             "(flat only where the boundary is straight; the others fail the "
                             "run). report.json boundary_gap: the kit's edge to the curve")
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
    add_kit_options(parser)  # --gap, --density, --joint, --sheet... as `checker-cad kit`
    parser.add_argument("--max-iter", type=positive_int, default=200, help="optimizer steps (default 200)")
    parser.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                        help="seconds for the whole run: at the limit report.json names the "
                             "stage reached, preview.png shows the pattern so far, exit 1")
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
        "closed": True if args.closed else None, "max_iter": args.max_iter,
        "max_aspect": args.max_aspect, **kit_args(args),
    }
    if getattr(args, "time_limit", None) is not None:
        kw["time_limit"] = args.time_limit
    if args.free_shape:
        kw["free_shape"] = True
    if args.fold_boundary:
        kw["fold_boundary"] = True
    if args.white_boundary != "projected":
        kw["white_boundary"] = args.white_boundary
    kw.update(guard_kwargs(args))  # the optimizer's guards only when given (checked)
    return kw


def run(args: argparse.Namespace) -> int:
    """Run panelize; 0 on success, 1 when the optimizer did not converge or the mesh ended more
    than 1 % of the bounding-box diagonal off the input surface (files are still written)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from checker_cad.pipeline.panelize_summary import summary_lines
    from checker_cad.pipeline.saving import panelize

    progress = Progress(
        TextColumn("{task.description:<10}"), BarColumn(), TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(), console=Console(stderr=True), disable=args.no_progress,
        transient=False,
    )
    with progress:
        report = panelize(args.input, args.out, progress=progress,
                          started=getattr(args, "_started", None), **options_from_args(args))
    if getattr(report, "time_limited", False):
        print(f"{report.message}\nreport: {args.out / 'report.json'}")
        return 1
    print("\n".join(summary_lines(report, args.out)))
    return 0 if report.success else 1

"""``checker-cad kit PATTERN.json --thickness T --out DIR``: a fabrication kit from any pattern.

A tiler's flat facade gives flat plates, an optimised 3D pattern panels along its normals.
Parses the arguments and calls :func:`checker_cad.pipeline.kit.kit_from_pattern` (the kit
writers ``panelize`` and ``demo`` use), then prints the summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from checker_cad.cli._args import add_max_quads_option, add_time_limit_option, joint_gap, \
    positive_float
from checker_cad.fabrication.exporters import KIT_KEYS, file_names

__all__ = ["register", "run", "KIT_COMMAND_FILES"]

#: what ``checker-cad kit`` writes (light: from the registry)
KIT_COMMAND_FILES = file_names("pattern", *KIT_KEYS, "report")


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``kit`` sub-command (light imports only)."""
    parser = subparsers.add_parser(
        "kit", help="thicken a pattern.json into a fabrication kit",
        description="Thicken the faces of PATTERN (a pattern.json of checker-cad tile, "
        "optimize or panelize) into solid panels and write " + ", ".join(KIT_COMMAND_FILES)
        + " into --out, all or nothing (the previous kit stays until the new one is complete).")
    parser.add_argument("pattern", type=Path, metavar="PATTERN", help="a pattern.json")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    parser.add_argument("--thickness", required=True, type=positive_float, metavar="T",
                        help="panel thickness, in the pattern's units")
    parser.add_argument("--gap", type=joint_gap, default=None, metavar="G",
                        help="joint gap between panels, > 0 (default 0.2%% of the mean edge)")
    parser.add_argument("--density", type=positive_float, default=None, metavar="RHO",
                        help="mass per cubed unit, for the mass column of manifest.csv")
    parser.add_argument("--units", default=None, metavar="U",
                        help="length unit (default: the pattern file's, else 'model')")
    add_fabrication_options(parser)
    add_max_quads_option(parser)
    add_time_limit_option(parser)
    return parser


def add_fabrication_options(parser: argparse.ArgumentParser) -> None:
    """Joints, cut sheets, panel STLs and congruence classes (fabrication kit options)."""
    parser.add_argument("--joint", choices=("gap", "mitre"), default="gap",
                        help="gap: panels inset by the joint gap (default); mitre: side faces "
                        "on the bisector planes of neighbouring panels, meeting without a gap")
    parser.add_argument("--offset", choices=("outside", "inside", "centred"), default=None,
                        help="where the pattern surface lies in the panels' thickness "
                        "(default outside: panels grow along the normals)")
    parser.add_argument("--sheet", type=positive_float, nargs=2, default=None,
                        metavar=("W", "H"), help="stock sheet size for cutsheets.dxf "
                        "(default 2500 x 1250 mm when the outlines fit)")
    parser.add_argument("--stl-per", choices=("class", "panel"), default="class",
                        help="panels/: one STL per congruence class (default) or per panel")
    parser.add_argument("--mirror", action="store_true",
                        help="congruence classes also group mirror images")
    parser.add_argument("--congruence-tol", type=positive_float, default=None, metavar="TOL",
                        help="largest corner deviation within a congruence class, model units")


def fabrication_options(args: argparse.Namespace) -> dict[str, Any]:
    """The kit options of :func:`add_fabrication_options` (``write_kit(options=...)``)."""
    return {"joint": args.joint, "offset": args.offset,
            "sheet": None if args.sheet is None else tuple(args.sheet),
            "stl_per": args.stl_per, "mirror": bool(args.mirror),
            "congruence_tol": args.congruence_tol}


def run(args: argparse.Namespace) -> int:
    """Write the kit; 0 on success."""
    from checker_cad.pipeline.kit import kit_from_pattern

    report = kit_from_pattern(args.pattern, args.out, thickness=args.thickness, gap=args.gap,
                              density=args.density, units=args.units,
                              options=fabrication_options(args), max_quads=args.max_quads,
                              time_limit=args.time_limit,
                              started=getattr(args, "_started", None))
    r = report.to_json()
    u = r["units"]
    print("\n".join([
        f"checker-cad kit: {r['n_panels']} panels from {args.pattern}"
        + (" (flat pattern: plates along +z)" if r["planar_input"] else ""),
        f"  panels         {r['n_black']} black, {r['n_white']} white, thickness "
        f"{r['thickness']:.4g} {u}, joint gap {r['gap']:.3g} {u}",
        f"  totals         area {r['total_area']:.6g} {u}^2, volume {r['total_volume']:.6g} {u}^3"
        + ("" if r["density"] is None else
           f", mass {r['total_volume'] * r['density']:.6g} (density {r['density']:g})"),
        f"  classes        {r['n_classes']} congruence classes ({r['n_black_classes']} black), "
        f"{r['joint']} joints; cut sheets: {r['n_sheets']}",
        f"  files          {', '.join(r['files'])} in {args.out} (run {r['run_id']})",
        f"  time           {r['timings']['total']:.1f} s"
        + ("" if r.get("time_limit") is None else f" (--time-limit {r['time_limit']:g} s)"),
        *(f"  skipped        {name}: {why}" for name, why in (r.get("skipped") or {}).items()),
    ]))
    return 0

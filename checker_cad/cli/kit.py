"""``checker-cad kit PATTERN.json --thickness T --out DIR``: a fabrication kit from any pattern.

A tiler's flat facade gives flat plates, an optimised 3D pattern panels along its normals.
Parses the arguments and calls :func:`checker_cad.pipeline.kit.kit_from_pattern` (the kit
writers ``panelize`` and ``demo`` use), then prints the summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from checker_cad.cli._args import add_max_quads_option, add_time_limit_option, positive_float
from checker_cad.cli._kit_args import add_kit_options, kit_args, sheets_text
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
    parser.add_argument("--units", default=None, metavar="U",
                        help="length unit (default: the pattern file's, else 'model')")
    add_kit_options(parser)
    add_max_quads_option(parser)
    add_time_limit_option(parser)
    return parser


def fabrication_options(args: argparse.Namespace) -> dict[str, Any]:
    """The kit options given (:func:`~checker_cad.cli._args.add_kit_options`), for
    ``write_kit(options=...)``; the pipeline fills in the defaults of the others."""
    return dict(kit_args(args)["kit_options"] or {})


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
        f"{r['joint']} joints; cut sheets: "
        + sheets_text(r["n_sheets"], r.get("sheet_outlines"), r.get("sheet_skipped"),
                      r["n_panels"]),
        f"  files          {', '.join(r['files'])} in {args.out} (run {r['run_id']})",
        f"  time           {r['timings']['total']:.1f} s"
        + ("" if r.get("time_limit") is None else f" (--time-limit {r['time_limit']:g} s)"),
        *(f"  skipped        {name}: {why}" for name, why in (r.get("skipped") or {}).items()),
    ]))
    return 0

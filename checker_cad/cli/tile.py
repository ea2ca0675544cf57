"""``checker-cad tile``: rhombic tiling of an admissible boundary and its 2D pattern.

Parses the arguments, calls :func:`checker_cad.pipeline.tile.tile_to_folder` (which writes
``tiling.json``, ``control.obj``, ``pattern.json``, ``pattern.svg``, ``pattern.png`` and
``pattern.dxf`` into ``--out``, and ``--solutions K > 1`` into ``DIR/solution_k/``) and prints
one line per solution.
"""

from __future__ import annotations

import argparse
from typing import Any

from checker_cad.cli._args import positive_float, positive_int, seed, style_weight

__all__ = ["register", "run", "options_from_args", "write_outputs"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``tile`` parser (light imports only)."""
    p = subparsers.add_parser(
        "tile",
        help="tile a boundary with 90/60/30 degree rhombi (CP-SAT) and write the 2D pattern",
        description="Rhombic tiling of an admissible boundary (paper Section 5) and its "
        "checkerboard pattern with three rectangle kinds.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--boundary", metavar="DIRS", help="CCW loop of directions, e.g. '0x4,1x4,...'")
    src.add_argument("--shape", metavar="NAME:SIZE", help="12gon:4, hexagon:3, rectangle:6x3, circle:5 ...")
    src.add_argument("--outline", metavar="FILE", help="closed outline: an .svg file (path/shapes) or a .dxf file (closed polyline); "
                     "inner loops become holes")
    p.add_argument("--outline-size", type=int, default=None, metavar="EDGES",
                   help="target size of the outline approximation, in edge lengths")
    p.add_argument("--hole", action="append", default=[], metavar="A,B,C,D:DIRS",
                   help="clockwise hole loop starting at a 4D point (repeatable)")
    p.add_argument("--triangles", action="store_true", help="allow equilateral triangles (minimised)")
    p.add_argument("--symmetry", default=None,
                   help="rot2|rot3|rot4|rot6|rot12|mirror-x|mirror-y|mirror-d|mirror-a|mirror@DEG, "
                   "comma-separated to combine")
    p.add_argument("--style", choices=["smooth", "fractured"], default=None, help="global style (Eq. 10)")
    p.add_argument("--style-weight", type=style_weight, default=1, help="weight of the style term")
    p.add_argument("--control", metavar="FILE.json", default=None,
                   help='local control: {"enforce": [tile...], "forbid": [tile...], '
                   '"weights": [[tile, w]...]}, a tile being its 3-4 corners [[A,B,C,D], ...] CCW')
    p.add_argument("--solutions", type=positive_int, default=1, metavar="K", help="K distinct solutions")
    p.add_argument("--time-limit", type=positive_float, default=60.0, metavar="S",
                   help="seconds for the whole run (enumeration, search, writes); at the limit the "
                   "best complete tiling is written")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--workers", type=positive_int, default=2, help="CP-SAT workers")
    p.add_argument("--space", choices=["auto", "p2", "4d"], default="auto", help="placement space")
    p.add_argument("--search", choices=["auto", "fixed", "portfolio"], default="auto")
    p.add_argument("--no-warm-start", action="store_true", help="no constructive zonogon warm start")
    p.add_argument("--lam", type=float, default=0.5,
                   help="pattern parameter lambda in (0, 1) (0.5: midpoints)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress display on stderr")
    return p


def write_outputs(result: Any, out: Any, *, lam: float = 0.5, solution: int = 1) -> Any:
    """:func:`checker_cad.pipeline.tile.write_outputs` (kept here for older scripts)."""
    from checker_cad.pipeline.tile import write_outputs as write

    return write(result, out, lam=lam, solution=solution)


def options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`checker_cad.pipeline.tile.tile_to_folder`."""
    return {
        "boundary": args.boundary, "shape": args.shape, "outline": args.outline,
        "outline_size": args.outline_size, "holes": args.hole, "triangles": args.triangles,
        "symmetry": args.symmetry, "style": args.style, "style_weight": args.style_weight,
        "control": args.control, "solutions": args.solutions, "time_limit": args.time_limit,
        "seed": args.seed, "workers": args.workers, "space": args.space, "search": args.search,
        "warm_start": not args.no_warm_start, "lam": args.lam,
    }


def run(args: argparse.Namespace) -> int:
    """Run the tiler and write the outputs: 0 when every solve succeeded, 1 when no complete
    tiling was found in the time limit, 130 on Ctrl-C (the best tiling so far is written)."""
    import sys

    from rich.console import Console
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from checker_cad.errors import TilingTimeoutError
    from checker_cad.pipeline.tile import tile_to_folder

    if sys.stderr.isatty():
        progress: Any = Progress(SpinnerColumn(), TextColumn("{task.description}"),
                                 TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                 console=Console(stderr=True), transient=True,
                                 disable=args.no_progress)
    else:  # a log, not a terminal: one line per phase, at most one every 2 s within it
        progress = _LineProgress(disabled=args.no_progress)
    try:
        with progress:
            report = tile_to_folder(args.out, progress=progress,
                                    started=getattr(args, "_started", None),
                                    **options_from_args(args))
    except TilingTimeoutError as err:
        print(f"checker-cad tile: {err}", file=sys.stderr)
        return 1
    for k, r in enumerate(report.results, start=1):
        print(_line(k, r))
    if len(report.results) < args.solutions:
        print(f"only {len(report.results)} distinct solutions found (asked for {args.solutions})")
    if report.interrupted:
        print(f"interrupted: saved the best complete tiling found so far to {report.out}")
        return 130
    print(f"wrote {report.out} in {report.seconds:.2f} s")
    return 0 if report.success else 1


class _LineProgress:
    """The progress protocol of :mod:`checker_cad.pipeline.progress` as plain stderr lines."""

    def __init__(self, disabled: bool) -> None:
        self.disabled, self.last, self.when = disabled, "", 0.0

    def __enter__(self) -> "_LineProgress":
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def add_task(self, description: str, *, total: float | None = None, **fields: Any) -> int:
        return 0

    def update(self, task_id: Any, **fields: Any) -> None:
        import sys
        import time

        desc = str(fields.get("description", self.last))
        now = time.monotonic()
        if self.disabled or (desc == self.last and now - self.when < 2.0):
            return
        self.last, self.when = desc, now
        info = fields.get("info")
        print(f"{desc}{' - ' + info if info else ''}", file=sys.stderr, flush=True)


def _line(k: int, r: Any) -> str:
    """One summary line of a solution: status, tiles by kind, triangles against the bound."""
    s = r.stats
    kinds = r.kind_counts()
    tri = f"{s.triangles} triangles"
    if s.lower_bound is not None:
        tri += (f" = lower bound {s.lower_bound}, proven minimal" if s.gap == 0 else
                f", lower bound {s.lower_bound}, gap {s.gap}")
    return (f"solution {k}: {s.status}{' (proven)' if s.proven else ''} via {s.method} - "
            f"{s.tiles} tiles ({kinds['square']} squares, {kinds['rhombus60']} rhombus60, "
            f"{kinds['rhombus30']} rhombus30, {tri}), {s.placements} placements "
            f"[{s.space}], {s.smooth_pairs} smooth pairs, {s.solve_s:.2f} s")

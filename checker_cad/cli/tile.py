"""``checker-cad tile``: rhombic tiling of an admissible boundary and its 2D pattern.

Writes into ``--out DIR``: ``tiling.json``, ``control.obj`` (the rhombi as a quad mesh),
``pattern.json``, ``pattern.svg``, ``pattern.png`` and ``pattern.dxf``. With
``--solutions K > 1`` solution ``k`` (1-based) is also written into ``DIR/solution_k/``
(the first solution is in ``DIR`` itself and in ``DIR/solution_1``); ``solution_k`` folders left
by an earlier run with more solutions lose their tiling files (a user's own files stay).
"""

from __future__ import annotations

import argparse

from checker_cad.cli._args import positive_float, positive_int
from checker_cad.fabrication.exporters import file_names
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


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
    p.add_argument("--style-weight", type=int, default=1, help="weight of the style term")
    p.add_argument("--control", metavar="FILE.json", default=None,
                   help='local control: {"enforce": [tile...], "forbid": [tile...], '
                   '"weights": [[tile, w]...]}, a tile being its 3-4 corners [[A,B,C,D], ...] CCW')
    p.add_argument("--solutions", type=positive_int, default=1, metavar="K", help="K distinct solutions")
    p.add_argument("--time-limit", type=positive_float, default=60.0, metavar="S",
                   help="seconds per solve")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=positive_int, default=2, help="CP-SAT workers")
    p.add_argument("--space", choices=["auto", "p2", "4d"], default="auto", help="placement space")
    p.add_argument("--search", choices=["auto", "fixed", "portfolio"], default="auto")
    p.add_argument("--no-warm-start", action="store_true", help="no constructive zonogon warm start")
    p.add_argument("--lam", type=float, default=0.5, help="pattern parameter lambda (0.5: midpoints)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    return p






def _boundary(args: argparse.Namespace) -> Any:
    from checker_cad.tiling.boundary import Boundary, parse_dirs, parse_hole

    if args.boundary is not None:
        b = Boundary(parse_dirs(args.boundary))
    elif args.shape is not None:
        from checker_cad.tiling.shapes import shape_boundary

        b = shape_boundary(args.shape)
    else:
        from checker_cad.tiling.outline import outline_boundary

        kw = {} if args.outline_size is None else {"size": args.outline_size}
        b = outline_boundary(args.outline, **kw)
    if args.hole:
        b = b.with_holes(*[parse_hole(h) for h in args.hole])
    return b


def _control(path: str | None) -> dict[str, Any]:
    """Read the ``--control`` JSON file into ``enforce`` / ``forbid`` / ``weights`` arguments."""
    if path is None:
        return {}
    import json

    from checker_cad.errors import TilingError

    def tile_corners(t: Any, where: str) -> list[list[int]]:
        # a tile is its 3 or 4 corners, each an exact 4D lattice point [A, B, C, D]
        ok = isinstance(t, list) and len(t) in (3, 4) and all(
            isinstance(p, list) and len(p) == 4 and all(isinstance(c, int) and not isinstance(c, bool) for c in p)
            for p in t
        )
        if not ok:
            raise TilingError(
                f"--control {path}: {where} is {json.dumps(t)[:80]}; a tile must be a list of its "
                "3 or 4 corners, each a 4D lattice point [A, B, C, D] of integers, counter-clockwise"
            )
        return [list(p) for p in t]

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise TilingError(f"--control {path}: {err}; expected JSON with enforce/forbid/weights") from err
    if not isinstance(data, dict):
        raise TilingError(f"--control {path}: expected a JSON object with enforce/forbid/weights")
    out: dict[str, Any] = {
        key: [tile_corners(t, f"{key}[{i}]") for i, t in enumerate(data.get(key, []) or [])]
        for key in ("enforce", "forbid")
    }
    if data.get("weights"):
        weights = []
        for i, item in enumerate(data["weights"]):
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[1], (int, float))):
                raise TilingError(f"--control {path}: weights[{i}] must be [tile, weight]")
            weights.append((tile_corners(item[0], f"weights[{i}]"), float(item[1])))
        out["weights"] = weights
    return out


#: the files a tiling writes into a solution folder
SOLUTION_FILES = file_names("tiling", "control", "pattern", "svg", "png", "dxf")


def _remove_stale_solutions(out: Path, keep: int) -> None:
    """Remove our files from ``solution_k`` folders of an earlier run with ``k > keep``.

    Only our own output files are removed, and a folder only when it is empty afterwards, so
    a user's files are never touched.
    """
    import re

    for d in out.glob("solution_*"):
        m = re.fullmatch(r"solution_(\d+)", d.name)
        if not (m and d.is_dir() and int(m.group(1)) > keep):
            continue
        for name in SOLUTION_FILES:
            f = d / name
            if f.is_file():
                f.unlink()
        if not any(d.iterdir()):
            d.rmdir()


def write_outputs(result: Any, out: Path, *, lam: float = 0.5, solution: int = 1) -> list[Path]:
    """Write the six output files of one tiling into ``out`` (atomically)."""
    import logging

    from checker_cad.io import write_obj, write_pattern_json
    from checker_cad.tiling.tiling_json import write_tiling_json

    out.mkdir(parents=True, exist_ok=True)
    written = [write_tiling_json(out / "tiling.json", result, solution=solution)]
    V, F = result.quad_mesh()
    written.append(write_obj(out / "control.obj", V, F, header="checker_cad rhombic tiling (rhombi only)"))
    pattern = result.pattern(lam)
    written.append(write_pattern_json(out / "pattern.json", pattern, extra={"tiling": "tiling.json"}))
    tiles_xy = [result.vertices[t] for t in result.tiles]
    try:
        from checker_cad.io.pattern2d import write_pattern_dxf, write_pattern_svg
        from checker_cad.render.pattern2d import render_pattern_png
    except ImportError as err:  # the 2D writers are not part of this build
        logging.getLogger("checker_cad.cli.tile").warning("2D writers unavailable: %s", err)
        return written
    written.append(write_pattern_svg(out / "pattern.svg", pattern, tiles_xy=tiles_xy))
    written.append(render_pattern_png(out / "pattern.png", pattern, tiles_xy=tiles_xy))
    written.append(write_pattern_dxf(out / "pattern.dxf", pattern, tiles_xy=tiles_xy))
    return [Path(w) for w in written]


def run(args: argparse.Namespace) -> int:
    """Run the tiler and write the outputs."""
    import time

    from rich.console import Console

    from checker_cad.tiling.model import TilingParams
    from checker_cad.tiling.solve import tile_solutions

    err = Console(stderr=True)
    from checker_cad.errors import ParameterError

    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ParameterError(f"--out {out_dir} exists and is not a folder: give a folder path")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"cannot create the output folder {out_dir}: {exc.strerror}") from exc
    b = _boundary(args)
    params = TilingParams(
        time_limit=args.time_limit, seed=args.seed, workers=args.workers, search=args.search,
        warm_start=not args.no_warm_start,
    )
    t0 = time.perf_counter()
    with err.status(f"tiling: {len(b.dirs)} boundary edges, {len(b.holes)} holes ...") as status:
        def on_solution(obj: float, t: float) -> None:
            status.update(f"tiling: solution with objective {obj:g} after {t:.1f} s ...")

        ctl = _control(args.control)
        results = tile_solutions(
            b, max(1, args.solutions), triangles=args.triangles, symmetry=args.symmetry,
            style=args.style, style_weight=args.style_weight, params=params, space=args.space,
            on_solution=on_solution, **ctl,
        )
        status.update("writing outputs ...")
        out = Path(args.out)
        write_outputs(results[0], out, lam=args.lam, solution=1)
        if args.solutions > 1:
            for k, r in enumerate(results, start=1):
                write_outputs(r, out / f"solution_{k}", lam=args.lam, solution=k)
        _remove_stale_solutions(out, len(results) if args.solutions > 1 else 0)
    for k, r in enumerate(results, start=1):
        s = r.stats
        kinds = r.kind_counts()
        print(
            f"solution {k}: {s.status}{' (proven)' if s.proven else ''} via {s.method} - "
            f"{s.tiles} tiles ({kinds['square']} squares, {kinds['rhombus60']} rhombus60, "
            f"{kinds['rhombus30']} rhombus30, {s.triangles} triangles), {s.placements} placements "
            f"[{s.space}], {s.smooth_pairs} smooth pairs, {s.solve_s:.2f} s"
        )
    if len(results) < args.solutions:
        print(f"only {len(results)} distinct solutions exist (asked for {args.solutions})")
    print(f"wrote {out} in {time.perf_counter() - t0:.2f} s")
    return 0 if all(r.stats.success for r in results) else 1

"""``checker-cad demo``: the end-to-end run on a built-in doubly curved facade.

facade B-spline surface (build123d) -> arc-length UV quad grid -> optimise diagonal
orthogonality (kept on the surface) -> checkerboard pattern -> thickened panels ->
``control.obj``, ``pattern.json``, ``kit.step``, ``kit.stl``, ``manifest.json``, ``preview.png``.
"""

from __future__ import annotations

import argparse

from checker_cad.cli._args import open_unit, positive_float, positive_int
from checker_cad.fabrication.exporters import KIT_KEYS, file_names
import time
from pathlib import Path
from typing import Any

__all__ = ["register", "run", "run_demo", "DEMO_FILES"]

#: the files the demo owns in its output folder (nothing else there is touched)
DEMO_FILES = file_names("control", "pattern", *KIT_KEYS)




def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``demo`` sub-command (light imports only)."""
    parser = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on a built-in freeform facade and write a panel kit",
        description="Build a doubly curved 12 m x 6 m B-spline facade in build123d, sample a "
        "quad control mesh over its UV domain, optimise its diagonals to be orthogonal, "
        "subdivide it into a checkerboard pattern with black rectangles and thicken every "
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
    parser.add_argument("--gap", type=positive_float, default=None, metavar="G",
                        help="joint gap between panels in mm, > 0 so that kit.stl stays "
                        "watertight (default: 0.2%% of the mean pattern edge, raised where tilted "
                        "panels need it)")
    parser.add_argument("--width", type=positive_float, default=12000.0, help="facade width in mm")
    parser.add_argument("--height", type=positive_float, default=6000.0, help="facade height in mm")
    parser.add_argument("--depth", type=float, default=1200.0, help="facade bulge in mm")
    parser.add_argument("--max-iter", type=positive_int, default=200, help="optimizer steps (default 200)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the demo from parsed arguments; returns 0 on success, 1 if not converged."""
    from rich.console import Console

    from checker_cad.errors import ExportError

    if args.out.exists() and not args.out.is_dir():
        raise ExportError(f"--out {args.out} is a file; give a folder (it is created if missing)")
    console = Console(stderr=True)
    try:
        summary = run_demo(
            args.out,
            edge_length=args.edge_length,
            thickness=args.thickness,
            lam=args.lam,
            gap=args.gap,
            width=args.width,
            height=args.height,
            depth=args.depth,
            max_iter=args.max_iter,
            console=None if args.no_progress else console,
        )
    except OSError as err:
        raise ExportError(f"cannot write the demo into {args.out}: {err}") from err
    _print_summary(summary)
    return 0 if summary["success"] else 1


def _print_summary(s: dict[str, Any]) -> None:
    lines = [
        f"checker-cad demo: {s['status_message']}",
        f"  control mesh   {s['n_faces']} quads, {s['n_vertices']} vertices "
        f"({s['n_u']} x {s['n_v']}, mean edge {s['mean_edge_length']:.1f} mm)",
        f"  optimizer      {s['iterations']} iterations, max diagonal-angle error "
        f"{s['angle_error_before_deg']:.4g} deg -> {s['angle_error_after_deg']:.3g} deg "
        f"(90 - angle), max distance to surface {s['max_distance']:.3g} mm",
        f"  pattern        {s['n_black']} black rectangles (max corner-angle deviation "
        f"{s['max_angle_dev_deg']:.3g} deg), {s['n_white']} white faces",
        f"  panels         {s['n_panels']} solids, thickness {s['thickness']:g} mm, joint gap "
        f"{s['gap']:.3g} mm, total volume {s['total_volume'] / 1e9:.4g} m^3",
        f"  files          {', '.join(s['files'])} in {s['out']}",
        f"  time           {s['time_s']:.1f} s",
    ]
    print("\n".join(lines))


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
    console: Any = None,
) -> dict[str, Any]:
    """The demo pipeline as a function; returns the summary dict (also stored in manifest.json).

    Parameters
    ----------
    out : path-like
        Output folder; only :data:`DEMO_FILES` are (over)written there, each atomically.
    edge_length, thickness, lam, gap, width, height, depth, max_iter
        See ``checker-cad demo --help`` (mm).
    console : rich.console.Console, optional
        Shows a progress bar when given.

    Returns
    -------
    dict
        Counts, optimizer figures (angle errors in degrees: ``90 - angle`` between diagonals),
        the file names and timings.
    """
    import contextlib

    import numpy as np

    from checker_cad.adapters import facade_surface, surface_normals, uv_grid_mesh
    from checker_cad.fabrication import write_kit
    from checker_cad.io import write_obj, write_pattern_json
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics
    from checker_cad.solve import optimize

    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    progress_cm: Any = contextlib.nullcontext(None)
    if console is not None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        progress_cm = Progress(TextColumn("{task.description:<22}"), BarColumn(),
                               MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                               transient=False)
    with progress_cm as progress:

        def task(name: str, total: int) -> Any:
            return None if progress is None else progress.add_task(name, total=total)

        def advance(tid: Any, completed: int | None = None, total: int | None = None) -> None:
            if progress is not None and tid is not None:
                progress.update(tid, completed=completed, total=total)

        t0 = time.perf_counter()
        tid = task("facade surface", 2)
        face = facade_surface(width, height, depth)
        advance(tid, 1)
        mesh0, info = uv_grid_mesh(face, edge_length=edge_length)
        advance(tid, 2)
        timings["surface_and_mesh"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        # closeness to the B-rep (foot points refreshed every step) keeps the interior on the
        # surface; boundary vertices slide along the input boundary polyline
        reference: Any = "input"
        try:
            from checker_cad.adapters.projector import BrepProjector

            reference = BrepProjector(face)
        except ImportError:  # pragma: no cover - the projector ships with the package
            pass
        tid = task("optimise diagonals", max_iter)

        done = [0]

        def callback(it: Any) -> None:
            advance(tid, done[0] + it.iteration + 1)

        # point-to-plane closeness alone lets vertices slide along the surface (up to 240 mm,
        # leaving a crease of 2.6:1 rectangles). Stage 1: closeness to the input *positions*
        # (decaying) reaches orthogonal diagonals without sliding; stage 2: its vertices,
        # projected onto the B-rep, re-converge with closeness to the surface. Measured: max
        # rectangle aspect 1.86 instead of 2.63, 0.001 mm instead of 0.4 mm off the surface.
        stage1 = optimize(mesh0, close=1.0, decay=0.7, reference=None, boundary="slide",
                          max_iter=max_iter, callback=callback)
        done[0] = int(stage1.iterations)
        start = mesh0.copy(V=reference(stage1.mesh.V)[0]) if callable(reference) else stage1.mesh
        result = optimize(start, close=1.0, decay=0.5, reference=reference, boundary="slide",
                          max_iter=max_iter, callback=callback)
        iterations = int(stage1.iterations) + int(result.iterations)
        advance(tid, max(iterations, 1), max(iterations, 1))
        timings["optimize"] = time.perf_counter() - t0
        mesh = result.mesh

        t0 = time.perf_counter()
        pattern = checkerboard_pattern(mesh, lam=lam)
        metrics = pattern_metrics(pattern, mesh)
        normals = surface_normals(face, pattern.vertices)
        dist = _distance_to_face(face, mesh.V)
        timings["pattern"] = time.perf_counter() - t0

        write_obj(out / "control.obj", mesh, header="checker_cad demo control mesh (mm)")
        write_pattern_json(out / "pattern.json", pattern,
                           extra={"units": "mm", "metrics": metrics.to_dict()})

        tids: dict[str, Any] = {}

        def kit_progress(stage: str, done: int, total: int) -> None:
            if stage not in tids:
                tids[stage] = task({"panels": "thicken panels", "step": "STEP solids"}.get(stage, stage), total)
            advance(tids[stage], done, total)

        t0 = time.perf_counter()
        cos0, cos1 = float(stage1.max_abs_cos_initial), float(result.max_abs_cos)
        before = float(np.degrees(np.arcsin(min(cos0, 1.0))))
        after = float(np.degrees(np.arcsin(min(cos1, 1.0))))
        optimizer = {
            "status": int(result.status),
            "message": str(result.message),
            "success": bool(result.success),
            "iterations": iterations,
            "max_abs_cos_initial": cos0,
            "max_abs_cos": cos1,
            "angle_error_before_deg": before,
            "angle_error_after_deg": after,
            "max_distance_to_surface": float(dist.max()),
        }
        kit = write_kit(
            out, pattern, normals, thickness, metrics, gap=gap, preview=True, control=mesh,
            title="checker_cad demo: freeform facade",
            extra={"optimizer": optimizer, "control_mesh": info.to_dict(),
                   "surface": {"width": width, "height": height, "depth": depth}},
            extra_files={"control": "control.obj", "pattern": "pattern.json"},
            progress=kit_progress,
        )
        timings["kit"] = time.perf_counter() - t0

    return {
        "success": bool(result.success),
        "status_message": str(result.message) if result.success
        else f"NOT converged (status {result.status}): {result.message}",
        "n_faces": int(mesh.n_faces),
        "n_vertices": int(mesh.n_vertices),
        "n_u": info.n_u,
        "n_v": info.n_v,
        "mean_edge_length": float(mesh.mean_edge_length),
        "iterations": iterations,
        "angle_error_before_deg": before,
        "angle_error_after_deg": after,
        "max_distance": float(dist.max()),
        "max_angle_dev_deg": float(metrics.max_angle_dev_deg),
        "n_black": int(pattern.n_black),
        "n_white": int(pattern.n_white),
        "n_panels": kit.n_panels,
        "thickness": float(thickness),
        "gap": kit.gap,
        "total_volume": kit.total_volume,
        "files": list(DEMO_FILES),
        "out": str(out),
        "timings": timings,
        "time_s": time.perf_counter() - t_start,
    }


def _distance_to_face(face: Any, P: Any) -> Any:
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator

    return SurfaceEvaluator(face).project(P)[1]

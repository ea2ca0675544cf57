"""``checker-cad optimize``: optimise a quad control mesh (paper Sec. 4) and subdivide it.

Parses the arguments and calls :func:`checker_cad.pipeline.optimize_mesh.optimize_mesh`, which
writes ``control.obj``, ``pattern.json``, ``report.json`` (and ``preview.png``) into ``--out``
and holds the retry ladder (:mod:`checker_cad.pipeline.retry`) and every default.

Exit code 0 when the optimizer converged, 1 when it did not (the files are still written,
with the best iterate), 2 on bad input.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from checker_cad.cli._args import add_guard_options, add_max_quads_option, non_negative

__all__ = ["register", "run", "parse_ratios", "options_from_args"]

#: for the help text only (``--help`` imports no numpy): the pipeline's
#: :data:`~checker_cad.pipeline.optimize_mesh.PREVIEW_MAX_FACES` rules
_PREVIEW_MAX_FACES_HELP = 5000

_RATIOS_HELP = (
    "target aspect ratio |d1|/|d2| of the black rectangles (diagonals v0-v2 over v1-v3 of "
    "each control quad). Syntax: a single number for every face ('1.5'); a comma list cycled "
    "over the faces in order ('1,1.414': face k gets item k mod len); or "
    "'random:1,1.414,1.732[:SEED]' for a random choice per face (seed default 0). Every "
    "ratio must lie in [0.001, 1000]."
)


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``optimize`` parser (light imports only)."""
    p = subparsers.add_parser(
        "optimize",
        help="optimise a quad mesh for orthogonal diagonals (+ ratios, planar white faces)",
        description="Optimise a quad control mesh so that its checkerboard pattern has black "
        "rectangles (orthogonal diagonals, paper Eq. 1), optionally with target aspect "
        "ratios (Eq. 2) and planar white faces (Eq. 3); write control.obj, pattern.json and "
        "report.json. Exit code 1 if the targets were not met.",
        epilog="--ratios syntax: " + _RATIOS_HELP.replace("%", "%%"),
    )
    p.add_argument("mesh", metavar="MESH.obj", help="input quad mesh (OBJ with only quads)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--planar", action="store_true",
                   help="also make every white face planar (E_plan): interior, boundary and "
                   "n-gon ones; those that cannot be flat are named (exit 1)")
    p.add_argument("--planar-weight", type=non_negative, default=1.0, metavar="W",
                   help="weight of E_plan with --planar (default 1)")
    p.add_argument("--planar-boundary", action="store_true",
                   help="kept for old scripts: boundary white faces are now constrained by "
                   "default with --planar")
    p.add_argument("--planar-interior-only", action="store_true",
                   help="with --planar, only the interior 4-corner white faces (the paper's "
                   "Sec. 3.3 exemption of boundary and n-gon white faces)")
    p.add_argument("--free-shape", action="store_true",
                   help="with --planar: the closeness pull decays to zero and the mesh may "
                   "leave the input surface as far as flat white faces need (paper Fig. 24); "
                   "without it a planar run needing more than 1%% of shape change is held "
                   "near the surface, keeps orthogonal diagonals and exits 1")
    p.add_argument("--ratios", default=None, metavar="SPEC", help=_RATIOS_HELP.replace("%", "%%"))
    p.add_argument("--congruent", type=non_negative, default=0.0, metavar="W",
                   help="weight keeping all rectangles congruent (default 0: off)")
    p.add_argument("--fair", type=non_negative, default=0.0, metavar="W",
                   help="initial weight of the fairness term on the diagonal meshes (decays)")
    p.add_argument("--close", type=non_negative, default=None, metavar="W",
                   help="initial weight of closeness to the input (default 1; multiplied by "
                   "--decay after every accepted step)")
    p.add_argument("--decay", type=float, default=None, metavar="D",
                   help="decay factor of the closeness and fairness weights, in (0, 1] "
                   "(default 0.5 with --reference surface, 0.1 with positions)")
    p.add_argument("--reference", choices=["auto", "surface", "positions"], default="auto",
                   help="closeness as distance to the input surface (point-to-plane to foot "
                   "points, refreshed each step) or to the input vertex positions; auto "
                   "(default): surface, but positions with --planar (planar white faces need "
                   "the surface itself to change)")
    p.add_argument("--boundary", choices=["free", "slide", "fixed"], default="free",
                   help="boundary vertices move freely, slide along the boundary, or stay")
    p.add_argument("--fix", default=None, metavar="IDS",
                   help="comma-separated 0-based vertex indices that must not move")
    add_guard_options(p)
    p.add_argument("--method", choices=["lm", "sobolev"], default="lm",
                   help="LM, or the Laplacian-preconditioned extension (paper Sec. 4)")
    p.add_argument("--max-iter", type=int, default=None, metavar="N",
                   help="LM steps per attempt (default 100; 400 for the automatic low-drift "
                   "retry with --method sobolev)")
    p.add_argument("--time-limit", type=non_negative, default=None, metavar="S",
                   help="stop after S seconds (status -5, best iterate written)")
    p.add_argument("--tol-cos", type=non_negative, default=1e-12, metavar="T",
                   help="convergence: max |cos| of the diagonal angle (default 1e-12)")
    p.add_argument("--tol-planarity", type=non_negative, default=1e-8, metavar="T",
                   help="convergence with --planar: max white-face planarity / mean edge "
                   "(default 1e-8)")
    p.add_argument("--lambda", dest="lam", type=float, default=0.5, metavar="L",
                   help="pattern parameter lambda of lambda*D1+(1-lambda)*D2 (default 0.5)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--preview", action=argparse.BooleanOptionalAction, default=None,
                   help="render preview.png (default: for meshes of at most "
                   f"{_PREVIEW_MAX_FACES_HELP} quads)")
    add_max_quads_option(p)
    return p


def parse_ratios(spec: str | None, n_faces: int) -> Any:
    """:func:`checker_cad.pipeline.optimize_mesh.parse_ratios`."""
    from checker_cad.pipeline.optimize_mesh import parse_ratios as parse

    return parse(spec, n_faces)


#: parser destination -> MeshOptions field, for the options that are passed as they are
_OPTIONS = ("planar", "planar_weight", "planar_boundary", "ratios", "congruent", "fair", "close",
            "decay", "reference", "boundary", "fix", "method", "max_iter", "time_limit",
            "tol_cos", "tol_planarity", "lam", "orient", "min_diagonal", "preview",
            "max_quads")


def options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`~checker_cad.pipeline.optimize_mesh.MeshOptions` of parsed arguments."""
    kw = {name: getattr(args, name) for name in _OPTIONS}
    kw["planar_boundary"] = kw["planar_ngons"] = not args.planar_interior_only
    kw["free_shape"] = bool(args.free_shape)
    return kw


def run(args: argparse.Namespace) -> int:
    """Run the optimizer from parsed arguments; 0 if converged, 1 if not."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
        TimeElapsedColumn

    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    progress = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
        console=Console(stderr=True), transient=False, disable=args.no_progress,
    )
    with progress:
        report = optimize_mesh(args.mesh, args.out, progress=progress,
                               started=getattr(args, "_started", None),
                               **options_from_args(args))
    started = getattr(args, "_started", None)
    wall = None if started is None else time.perf_counter() - started
    _summary(report.to_json(), Path(args.out), report.files, wall)
    return 0 if report.success else 1


def _summary(r: dict[str, Any], out: Path, files: tuple[str, ...],
             wall: float | None = None) -> None:
    def g(key: str) -> str:
        v = r.get(key)
        return "n/a" if v is None else f"{v:.3g}"

    warn = r.get("warnings", [])
    head = f"checker-cad optimize: {r['message']}"
    if warn:
        head += f" -- but with {len(warn)} warning(s):"
    lines = [head]
    lines += [f"  WARNING      {w}" for w in warn]
    lines += [
        f"  mesh         {r['n_faces']} quads, {r['n_vertices']} vertices",
        f"  iterations   {r['iterations']} (status {r['status']})",
        f"  max |cos|    {g('max_abs_cos_initial')} -> {g('max_abs_cos')}",
        f"  planarity    {g('max_planarity')} x mean edge ({r.get('n_planar_faces', 0)} "
        "white faces / windows held by E_plan)",
        *_planar_lines(r),
        f"  ratio error  {g('max_ratio_error')}",
        f"  flipped      {r.get('flipped_faces', 0)} faces",
        f"  diagonals    long/short <= {g('max_diagonal_ratio')}, shortest "
        f"{g('min_diagonal_fraction')} x its input length ({r.get('n_diagonal_guard', 0)} quads "
        f"at the guard {g('min_diagonal_guard')})",
        f"  drift        {g('max_surface_distance')} max distance to the input surface "
        f"({100 * (r.get('max_surface_distance_rel_bbox') or 0.0):.2f}% of its bbox diagonal)"
        + (f"; pattern {r['pattern_max_surface_distance']:.4g} "
           f"({100 * r['pattern_max_surface_distance_rel_bbox']:.2f}%)"
           if r.get("pattern_max_surface_distance") is not None else ""),
        (f"  time         {wall:.2f} s wall (read, optimise, write; the optimiser "
         f"{r.get('wall_s_total', r['wall_s']):.2f} s" if wall is not None else
         f"  time         the optimiser {r.get('wall_s_total', r['wall_s']):.2f} s")
        + (f", its solver {r['solve_s']:.2f} s" if r.get("solve_s") is not None else "")
        + (")" if wall is not None else ""),
        f"  files        {', '.join(files)}"
        f" in {out}",
    ]
    if r.get("diagonal_principal_angle_median_deg") is not None:
        lines.insert(-2, f"  curvature    the input's diagonals are a median "
                         f"{r['diagonal_principal_angle_median_deg']:.1f} deg (p90 "
                         f"{r['diagonal_principal_angle_p90_deg']:.1f}) from its principal "
                         "directions (planar white faces need about 0)")
    print("\n".join(lines))


def _planar_lines(r: dict[str, Any]) -> list[str]:
    """With --planar: the white panels that are not flat, the orthogonality polish and the
    shape change that planarity needed."""
    fl = r.get("flatness")
    if fl is None:
        return []
    rows = fl["non_flat"]
    line = (f"  flat panels  {fl['n_white'] - len(rows)} of {fl['n_white']} white faces within "
            f"{fl['limit']:.0e} x their edge")
    if rows:
        ids = ", ".join(str(x["white"]) for x in rows[:12])
        line += (f"; NOT flat (pattern.json white ids): {ids}"
                 + (f" and {len(rows) - 12} more" if len(rows) > 12 else "")
                 + f" (worst {fl['max']:.2e})")
    out = [line]
    pr = r.get("planar_priorities") or {}
    orth = pr.get("orthogonality_first")
    if orth:
        out.append(f"  orthogonal   first: max |cos| {orth['max_abs_cos_before']:.2e} -> "
                   f"{orth['max_abs_cos']:.2e} in {orth['steps']} E_orth steps; planarity "
                   f"{orth['max_planarity_before']:.2e} -> {orth['max_planarity']:.2e}")
    need = pr.get("free_shape_needed")
    if need:
        out.append(f"  shape change flat white faces needed {100 * need['max_distance_rel']:.2f}% "
                   "of the bbox diagonal of drift; held near the surface instead "
                   "(--free-shape allows it)")
    return out

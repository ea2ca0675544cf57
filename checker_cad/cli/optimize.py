"""``checker-cad optimize``: optimise a quad control mesh (paper Sec. 4) and subdivide it.

Writes into ``--out DIR`` (only these files, each atomically):

* ``control.obj``: the optimised control mesh (same vertex and face order as the input);
* ``pattern.json``: its checkerboard pattern (the foundation's schema, plus ``optimizer``);
* ``report.json``: the optimizer's figures (``status``, ``message``, ``success``,
  ``iterations``, ``max_abs_cos``, ``max_abs_cos_initial``, ``max_planarity``,
  ``max_planarity_face``, ``max_ratio_error``, ``flipped_faces``, ``n_faces``, ``wall_s``,
  ``max_diagonal_ratio`` (long / short diagonal, max over the quads),
  ``min_diagonal_fraction``, ``n_diagonal_guard`` (quads at the ``--min-diagonal`` guard),
  ``warnings`` (a list, e.g. when the mesh drifted more than 1 % of the bounding-box diagonal
  from the input surface; the status is not changed by it), ``history``...) and the pattern
  metrics.

Exit code 0 when the optimizer converged, 1 when it did not (the files are still written,
with the best iterate), 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from checker_cad.cli._args import add_guard_options, guard_kwargs, non_negative

__all__ = ["register", "run", "parse_ratios", "OUTPUT_FILES"]

import logging

log = logging.getLogger("checker_cad.cli.optimize")

OUTPUT_FILES = ("control.obj", "pattern.json", "report.json")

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
                   help="also make the 4-corner white faces planar (E_plan)")
    p.add_argument("--planar-weight", type=non_negative, default=1.0, metavar="W",
                   help="weight of E_plan with --planar (default 1)")
    p.add_argument("--planar-boundary", action="store_true",
                   help="with --planar, also the 4-corner white faces of boundary vertices "
                   "(exempt by default, as in the paper; often over-constrains the boundary)")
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
    p.add_argument("--max-iter", type=int, default=100, metavar="N", help="LM steps (default 100)")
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
    return p


def parse_ratios(spec: str | None, n_faces: int) -> Any:
    """Target ratio per face ``(n_faces,)`` from the ``--ratios`` syntax (None if no spec).

    Raises
    ------
    TargetError
        Malformed spec, or a ratio <= 0.
    """
    import numpy as np

    from checker_cad.errors import TargetError
    from checker_cad.solve import random_ratios

    if spec is None:
        return None
    text = spec.strip()
    try:
        if text.startswith("random:"):
            parts = text[len("random:"):].split(":")
            if len(parts) > 2:
                raise ValueError("too many ':'")
            choices = _numbers(parts[0])
            seed = int(parts[1]) if len(parts) == 2 else 0
            if not choices:
                raise ValueError("no ratios")
            _check_range(spec, choices)
            return random_ratios(n_faces, choices, seed=seed)
        values = _numbers(text)
    except TargetError:
        raise
    except ValueError as err:
        raise TargetError(
            f"--ratios {spec!r} is not valid ({err}); expected '1.5', '1,1.414' or "
            "'random:1,1.414,1.732[:SEED]'"
        ) from None
    if not values:
        raise TargetError(f"--ratios {spec!r} holds no number")
    _check_range(spec, values)
    return np.resize(np.asarray(values, dtype=np.float64), n_faces)


#: diagonal ratios outside [1/RATIO_LIMIT, RATIO_LIMIT] are rejected up front: a black
#: rectangle 1000 times longer than wide is no panel, and LM ran 100 steps into nothing (QA F7)
RATIO_LIMIT = 1e3


def _numbers(text: str) -> list[float]:
    """The comma-separated numbers of ``text``; an empty item is an error (QA F7)."""
    items = text.split(",")
    if any(not x.strip() for x in items) and text.strip():
        raise ValueError("an empty item between commas")
    return [float(x) for x in items if x.strip()]


def _check_range(spec: str, values: list[float]) -> None:
    from checker_cad.errors import TargetError

    if any(not (math.isfinite(v) and v > 0) for v in values):
        raise TargetError(f"--ratios {spec!r}: every ratio must be a finite number > 0")
    bad = [v for v in values if not (1.0 / RATIO_LIMIT <= v <= RATIO_LIMIT)]
    if bad:
        raise TargetError(
            f"--ratios {spec!r}: ratio {bad[0]:g} is out of range; a black rectangle's aspect "
            f"ratio must lie in [{1.0 / RATIO_LIMIT:g}, {RATIO_LIMIT:g}]")


def _attempt(reference: str, decay: float, close: float, result: Any) -> dict[str, Any]:
    """The figures of one failed optimisation attempt, for ``report["fallback"]``."""
    return {"reference": reference, "close": float(close), "decay": float(decay),
            "status": int(result.status), "message": str(result.message),
            "iterations": int(result.iterations), "max_abs_cos": float(result.max_abs_cos)}


def _parse_fix(spec: str | None) -> Any:
    import numpy as np

    from checker_cad.errors import SolverError

    if not spec:
        return None
    try:
        return np.array([int(x) for x in spec.split(",") if x.strip()], dtype=np.int64)
    except ValueError:
        raise SolverError(f"--fix {spec!r}: expected comma-separated vertex indices") from None


def run(args: argparse.Namespace) -> int:
    """Run the optimizer from parsed arguments; 0 if converged, 1 if not."""
    import numpy as np

    from checker_cad.errors import MeshFormatError, SolverError
    from checker_cad.io import atomic_write_json, read_obj, write_obj, write_pattern_json
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics
    from checker_cad.solve import optimize

    path = Path(args.mesh)
    if not path.is_file():
        raise MeshFormatError(f"input mesh {str(path)!r} does not exist or is not a file",
                              path=str(path))
    if args.max_iter < 0:
        raise SolverError(f"--max-iter {args.max_iter} must be >= 0")
    reference = args.reference
    if reference == "auto":
        reference = "positions" if args.planar else "surface"
    close = 1.0 if args.close is None else args.close
    decay = args.decay if args.decay is not None else (0.5 if reference == "surface" else 0.1)
    if not 0.0 < decay <= 1.0:
        raise SolverError(f"--decay {decay} must be in (0, 1]")
    guard_kwargs(args)  # checks --min-diagonal
    if not 0.0 < args.lam < 1.0:
        raise SolverError(f"--lambda {args.lam} must lie strictly between 0 and 1")
    mesh = read_obj(path)
    ratios = parse_ratios(args.ratios, mesh.n_faces)
    fixed = _parse_fix(args.fix)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SolverError(f"--out {str(out)!r} exists and is not a folder")

    t_run = time.perf_counter()

    def remaining() -> float | None:
        """What is left of --time-limit for this attempt: the limit covers the whole run,
        retries included."""
        if args.time_limit is None:
            return None
        return max(float(args.time_limit) - (time.perf_counter() - t_run), 0.0)

    def solve(reference: str, decay: float, close: float) -> Any:
        with _Progress(args.max_iter, enabled=not args.no_progress) as bar:
            return optimize(
                mesh,
                planar=args.planar_weight if args.planar else 0.0,
                planar_boundary=args.planar_boundary,
                ratio=ratios,
                congruent=args.congruent,
                fair=args.fair,
                close=close,
                reference="input" if reference == "surface" else None,
                decay=decay,
                boundary=args.boundary,
                fixed=fixed,
                method=args.method,
                max_iter=args.max_iter,
                time_limit=remaining(),
                tol_cos=args.tol_cos,
                tol_planarity=args.tol_planarity,
                min_diagonal=args.min_diagonal,
                orient=args.orient,
                callback=bar.update,
                )

    result = solve(reference, decay, close)
    fallback = None
    attempts: list[dict[str, Any]] = []
    # a run stopped by --time-limit (-5) or by the user (-1) is not retried: a retry would
    # spend the time limit again
    if (not result.success and args.reference == "auto" and reference == "surface"
            and result.status not in (-1, -5)):
        # Surface closeness with the diagonal guard can stall on closed or strongly curved
        # inputs (and its path through the far-from-orthogonal start is sensitive to
        # rounding). The automatic reference then retries with closeness to the input
        # positions, first with the same pull, then (when the guard and the orientation
        # hinge meet and stall it) with the library's weak default pull. Every attempt is
        # recorded in the report.
        first = result
        ladder = [("positions", 0.1 if args.decay is None else decay, close)]
        if args.close is None:
            ladder.append(("positions", 0.1 if args.decay is None else decay, 1e-2))
        attempts.append(_attempt("surface", decay, close, first))
        for reference, decay, close in ladder:
            left = remaining()
            if left is not None and left <= 0.0:
                break  # --time-limit used up: the last attempt's result stands
            log.warning("%s closeness did not converge (%s); retrying with closeness to the "
                        "input positions (close=%g)", attempts[-1]["reference"],
                        attempts[-1]["message"], close)
            result = solve(reference, decay, close)
            if result.success or result.status in (-1, -5):
                break
            attempts.append(_attempt(reference, decay, close, result))
        fallback = dict(attempts[0])
        fallback["attempts"] = attempts
    opt_mesh = result.mesh if result.mesh is not None else mesh.copy(V=result.V)
    pattern = checkerboard_pattern(opt_mesh, lam=args.lam)
    metrics = pattern_metrics(pattern, opt_mesh)
    report = result.to_dict()
    report["input"] = str(path)
    report["options"] = {
        "planar": bool(args.planar), "planar_weight": args.planar_weight,
        "planar_boundary": bool(args.planar_boundary), "ratios": args.ratios,
        "congruent": args.congruent, "fair": args.fair, "close": close, "decay": decay,
        "reference": reference, "boundary": args.boundary, "fix": args.fix,
        "method": args.method, "max_iter": args.max_iter,
        "time_limit": args.time_limit, "tol_cos": args.tol_cos,
        "tol_planarity": args.tol_planarity, "lambda": args.lam,
        "min_diagonal": args.min_diagonal, "orient": args.orient,
    }
    report["fallback"] = fallback
    if fallback is not None:
        # the drift advice must not send the user back to the reference that just failed
        hint = ("or measure it to the input surface (reference='input' / --reference "
                "surface)")
        report["warnings"] = [
            w.replace(hint, "(measuring it to the input surface was tried first and did not "
                            "converge: see fallback.attempts)")
            for w in report.get("warnings", [])]
    report["wall_s_total"] = time.perf_counter() - t_run  # every attempt (wall_s: the last)
    report["planarity_note"] = (
        "max_planarity: largest distance of a 4-corner white-face corner from its best-fit "
        "plane divided by the control mesh's mean edge length; max_planarity_face: divided by "
        "that white face's own mean edge length (as checker_cad.mesh.white_planarity). Only "
        "the white quads of interior vertices with four quads are constrained (paper Sec. 3.3)"
        "; the 4-corner white faces of boundary vertices in two quads are exempt unless "
        "--planar-boundary is given, and reported as max_planarity_boundary(_face); white "
        "faces with more than four corners are always exempt"
    )
    report["mean_edge_length"] = float(opt_mesh.mean_edge_length)
    report["pattern_metrics"] = _json_safe(metrics.to_dict())
    out.mkdir(parents=True, exist_ok=True)
    write_obj(out / "control.obj", opt_mesh, header=f"checker_cad optimized control mesh of {path.name}")
    brief = {k: report[k] for k in ("status", "message", "success", "iterations", "max_abs_cos",
                                    "max_planarity", "max_ratio_error")}
    write_pattern_json(out / "pattern.json", pattern, extra={"optimizer": brief})
    atomic_write_json(out / "report.json", _json_safe(report))
    _summary(report, out, np)
    return 0 if result.success else 1


def _json_safe(obj: Any) -> Any:
    """Replace non-finite floats by None and numpy scalars by Python ones, recursively."""
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and not hasattr(obj, "__len__"):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _summary(r: dict[str, Any], out: Path, np: Any) -> None:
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
        "4-corner white faces)",
        f"  ratio error  {g('max_ratio_error')}",
        f"  flipped      {r.get('flipped_faces', 0)} faces",
        f"  diagonals    long/short <= {g('max_diagonal_ratio')}, shortest "
        f"{g('min_diagonal_fraction')} x its input length ({r.get('n_diagonal_guard', 0)} quads "
        f"at the guard {g('min_diagonal_guard')})",
        f"  drift        {g('max_surface_distance')} max distance to the input surface "
        f"({100 * (r.get('max_surface_distance_rel_bbox') or 0.0):.2f}% of its bbox diagonal)",
        f"  time         {r['wall_s']:.2f} s",
        f"  files        {', '.join(OUTPUT_FILES)} in {out}",
    ]
    print("\n".join(lines))


class _Progress:
    """A rich progress bar on stderr showing the current residuals (no-op when disabled)."""

    def __init__(self, total: int, enabled: bool = True) -> None:
        self.total = max(int(total), 1)
        self.enabled = enabled and sys.stderr is not None
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> "_Progress":
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
                TimeElapsedColumn

            self._progress = Progress(
                TextColumn("optimize"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                console=Console(stderr=True), transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task("optimize", total=self.total, info="")
        return self

    def update(self, info: Any) -> None:
        if self._progress is None:
            return
        f = info.figures
        text = f"max|cos| {f.get('max_abs_cos', float('nan')):.2e}"
        if "max_planarity" in f:
            text += f"  planarity {f['max_planarity']:.2e}"
        if "max_ratio_error" in f:
            text += f"  ratio err {f['max_ratio_error']:.2e}"
        text += f"  E {f.get('total', float('nan')):.2e}"
        self._progress.update(self._task, completed=info.iteration, info=text)

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=self.total)
            self._progress.__exit__(*exc)

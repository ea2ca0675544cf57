"""``checker-cad optimize``: optimise a quad control mesh (paper Sec. 4) and subdivide it.

Writes into ``--out DIR`` (only these files, each atomically; ``preview.png`` too, see below):

* ``control.obj``: the optimised control mesh (same vertex and face order as the input);
* ``pattern.json``: its checkerboard pattern (the foundation's schema, plus ``optimizer``);
* ``report.json``: the optimizer's figures (``status``, ``message``, ``success``,
  ``iterations``, ``max_abs_cos``, ``max_abs_cos_initial``, ``max_planarity``,
  ``max_planarity_face``, ``max_ratio_error``, ``flipped_faces``, ``n_faces``, ``wall_s``,
  ``max_diagonal_ratio`` (long / short diagonal, max over the quads),
  ``min_diagonal_fraction``, ``n_diagonal_guard`` (quads at the ``--min-diagonal`` guard),
  ``warnings`` (a list, e.g. when the mesh drifted more than 1 % of the bounding-box diagonal
  from the input surface; the status is not changed by it), ``history``...) and the pattern
  metrics;
* ``preview.png``: the pattern on its surface with the control mesh (matplotlib), by default
  for meshes of at most :data:`PREVIEW_MAX_FACES` quads (rendering takes about 1.5 s at 3.5k
  quads, 5 s at 10k); ``--preview`` always, ``--no-preview`` never.

With ``--reference auto`` (the default without ``--planar``) a first attempt with decaying
surface closeness that does not converge, or converges more than 1 % of the bounding-box
diagonal off the input surface, is retried: see :func:`_ladder`. The attempts not kept are in
``report["fallback"]["attempts"]`` (or ``report["drift_retry"]`` when the first result stands).

Exit code 0 when the optimizer converged, 1 when it did not (the files are still written,
with the best iterate), 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from checker_cad.cli._args import add_guard_options, guard_kwargs, non_negative
from checker_cad.fabrication.exporters import file_names

__all__ = ["register", "run", "parse_ratios", "OUTPUT_FILES"]

import logging

log = logging.getLogger("checker_cad.cli.optimize")

OUTPUT_FILES = file_names("control", "pattern", "report")
#: ``preview.png`` is rendered by default up to this many quads (``--preview`` / ``--no-preview``)
PREVIEW_MAX_FACES = 5000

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
                   f"{PREVIEW_MAX_FACES} quads)")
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


DEFAULT_MAX_ITER = 100
"""LM steps per attempt when ``--max-iter`` is not given."""

SOBOLEV_MAX_ITER = 400
"""Steps of the automatic low-drift retry (``--method sobolev``, constant pull to the input
surface) when ``--max-iter`` is not given: the Laplacian-preconditioned phase is slow (the
botanic-garden bubble: 258 steps, 2 s)."""

SOBOLEV_PATIENCE = 50
"""The low-drift retry is abandoned when its max |cos| is still above the input's after this
many steps (spot: 0.937 -> 0.999 at step 50, no convergence in 400 steps, 11 s)."""

RUNG_MIN_S = 20.0
RUNG_TIME_FACTOR = 5.0
"""The low-drift retry stops after ``max(RUNG_MIN_S, RUNG_TIME_FACTOR x the first attempt's
wall time)`` seconds (and within ``--time-limit``), and then counts as failed."""

DRIFT_LIMIT = 0.01
"""Drift (fraction of the input's bounding-box diagonal) above which a converged first attempt
with the automatic reference is retried with the low-drift rung (issue 3: a disk-like input with
closeness stays within 1 %)."""


@dataclass(frozen=True)
class _Rung:
    """One automatic retry: closeness reference, its weight and decay, method, step budget."""

    reference: str
    decay: float
    close: float
    method: str
    max_iter: int
    low_drift: bool = False  # only accepted when it converges within DRIFT_LIMIT

    @property
    def reference_name(self) -> str:
        return "surface" if self.reference == "surface" else "positions"

    def attempt(self, result: Any, reason: str | None = None) -> dict[str, Any]:
        """:func:`_attempt` of this rung's run."""
        return _attempt(self.reference, self.decay, self.close, self.method, result, reason)


def _drift(result: Any) -> float:
    return float(result.extra.get("max_surface_distance_rel_bbox", 0.0))


def _ladder(first: Any, args: argparse.Namespace, decay: float, close: float,
            max_iter: int) -> list[_Rung]:
    """The automatic retries after the first attempt (surface closeness, ``--reference auto``).

    * The low-drift rung, when the first attempt did not converge or drifted more than
      :data:`DRIFT_LIMIT` (and ``--decay`` was not given): the Laplacian-preconditioned method
      with a constant pull to the input surface. Plain LM from a far-from-orthogonal start
      throws quads into folds in its first steps; the smoothed steps do not. Measured with CLI
      defaults: the disk-like bubble converged with 0.00 % drift (258 steps; the positions
      fallback: 2.9 %), six_quad 0.00 % (1.59 %).
    * When the first attempt did not converge: closeness to the input positions, first with
      the same pull, then (when the guard and the orientation hinge meet and stall it) with
      the library's weak default pull (closed or strongly curved inputs, where surface
      closeness with the diagonal guard can stall).
    """
    drifted = first.success and _drift(first) > DRIFT_LIMIT
    if first.success and not drifted:
        return []
    rungs = []
    if args.decay is None:
        rungs.append(_Rung("surface", 1.0, close, "sobolev",
                           SOBOLEV_MAX_ITER if args.max_iter is None else max_iter,
                           low_drift=True))
    if not first.success:
        d = 0.1 if args.decay is None else decay
        rungs.append(_Rung("positions", d, close, args.method, max_iter))
        if args.close is None:
            rungs.append(_Rung("positions", d, 1e-2, args.method, max_iter))
    return rungs


def _attempt(reference: str, decay: float, close: float, method: str, result: Any,
             reason: str | None = None) -> dict[str, Any]:
    """The figures of one optimisation attempt that was not kept, for the report."""
    out = {"reference": reference, "close": float(close), "decay": float(decay),
           "method": method, "status": int(result.status), "message": str(result.message),
           "iterations": int(result.iterations), "max_abs_cos": float(result.max_abs_cos),
           "max_surface_distance_rel_bbox": _drift(result)}
    out["reason"] = reason or (f"{reference} closeness did not converge ({result.message})"
                     if not result.success else
                     f"{reference} closeness converged but drifted {100 * _drift(result):.2f}% "
                     f"of the bounding-box diagonal from the input surface (more than "
                     f"{100 * DRIFT_LIMIT:g}%)")
    return out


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
    if args.max_iter is not None and args.max_iter < 0:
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

    def solve(reference: str, decay: float, close: float, method: str, max_iter: int,
              watch: Any = None, budget: float | None = None, label: str = "optimize") -> Any:
        left = remaining()
        limit = left if budget is None else (budget if left is None else min(left, budget))
        with _Progress(max_iter, enabled=not args.no_progress, watch=watch,
                       label=label) as bar:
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
                method=method,
                max_iter=max_iter,
                time_limit=limit,
                tol_cos=args.tol_cos,
                tol_planarity=args.tol_planarity,
                min_diagonal=args.min_diagonal,
                orient=args.orient,
                callback=bar.update,
                )

    max_iter = DEFAULT_MAX_ITER if args.max_iter is None else args.max_iter
    method = args.method
    result = solve(reference, decay, close, method, max_iter)
    fallback, drift_retry = None, None
    # a run stopped by --time-limit (-5) or by the user (-1) is not retried: a retry would
    # spend the time limit again
    if (args.reference == "auto" and reference == "surface"
            and result.status not in (-1, -5)):
        first = result
        ladder = _ladder(first, args, decay, close, max_iter)
        attempts = [_attempt("surface", decay, close, method, first)]
        tried: list[tuple[Any, Any]] = [(first, None)]
        cos_in = first.max_abs_cos_initial
        for rung in ladder:
            left = remaining()
            if left is not None and left <= 0.0:
                break  # --time-limit used up: the results so far stand
            log.warning("%s; retrying with closeness to the input %s (close=%g, decay=%g, "
                        "method %s)", attempts[-1]["reason"], rung.reference_name, rung.close,
                        rung.decay, rung.method)
            watch = ((lambda info: info.iteration >= SOBOLEV_PATIENCE
                      and info.figures["max_abs_cos"] > cos_in) if rung.low_drift else None)
            # the slow low-drift rung gets a time budget of its own (a few times the first
            # attempt's), so that it cannot turn a 100k-quad run into minutes
            budget = (max(RUNG_MIN_S, RUNG_TIME_FACTOR * first.wall_s) if rung.low_drift
                      else None)
            res = solve(rung.reference, rung.decay, rung.close, rung.method, rung.max_iter,
                        watch, budget, label=f"retry ({rung.reference_name}, {rung.method})")
            user_left = remaining()
            if res.status == -1 and watch is not None:
                # stopped by the watch, not by the user: no progress, the ladder goes on
                attempts.append(rung.attempt(res, f"no progress: max|cos| still above the "
                                             f"input's {cos_in:.3g} after {SOBOLEV_PATIENCE} "
                                             "steps"))
                continue
            if res.status == -5 and budget is not None and (user_left is None or user_left > 0):
                # its own budget ran out, not --time-limit: a failed attempt
                attempts.append(rung.attempt(res, f"not converged within its time budget of "
                                             f"{budget:.3g} s"))
                continue
            tried.append((res, rung))
            # stopped by the user or the time limit, or converged (close enough, where the rung
            # is there for the drift): this result stands
            if res.status in (-1, -5) or (
                    res.success and (not rung.low_drift or _drift(res) <= DRIFT_LIMIT)):
                break
            attempts.append(rung.attempt(res))
        if tried[-1][0].status not in (-1, -5):
            # the converged result that stays closest to the input surface, else the last
            done = [t for t in tried if t[0].success]
            tried = [min(done, key=lambda t: _drift(t[0]))] if done else tried
        res, rung = tried[-1]
        if rung is not None:
            result = res
            reference, decay, close, method = rung.reference, rung.decay, rung.close, rung.method
            max_iter = rung.max_iter
            fallback = dict(attempts[0])
            fallback["attempts"] = attempts
        elif ladder:
            drift_retry = attempts[1:]  # the first result stands: it converged, the retry not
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
        "method": method, "max_iter": max_iter,
        "time_limit": args.time_limit, "tol_cos": args.tol_cos,
        "tol_planarity": args.tol_planarity, "lambda": args.lam,
        "min_diagonal": args.min_diagonal, "orient": args.orient,
    }
    report["fallback"] = fallback
    report["drift_retry"] = drift_retry
    if fallback is not None or drift_retry:
        # the drift advice must not send the user back to what was just tried
        from checker_cad.solve.api import DRIFT_HINT_SOBOLEV, DRIFT_HINT_SURFACE

        where = "fallback.attempts" if fallback is not None else "drift_retry"
        sob = any(a["method"] == "sobolev" and a["reference"] == "surface" and a["decay"] == 1.0
                  for a in (fallback or {}).get("attempts", []) + (drift_retry or []))
        warnings = []
        for w in report.get("warnings", []):
            w = w.replace(DRIFT_HINT_SURFACE, "(measuring it to the input surface was tried "
                                              f"first and did not converge: see {where})")
            if sob:
                w = w.replace(DRIFT_HINT_SOBOLEV, "the constant pull to the input surface with "
                                                  f"--method sobolev was tried: see {where}")
            warnings.append(w)
        report["warnings"] = warnings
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
    preview = (args.preview if args.preview is not None
               else opt_mesh.F.shape[0] <= PREVIEW_MAX_FACES)
    report["preview"] = None
    if preview:
        from checker_cad.render import render_preview

        dev = float(metrics.max_angle_dev_deg)
        sub = (f"{pattern.n_black} black rectangles, {len(pattern.white)} white faces"
               + (f"; corners within {dev:.1g} deg of 90" if math.isfinite(dev) else "")
               + ("" if result.success else f"; not converged (status {result.status})"))
        render_preview(out / "preview.png", pattern, control=opt_mesh,
                       title=f"{path.stem}, optimised", subtitle=sub)
        report["preview"] = "preview.png"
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
        f"  files        {', '.join(OUTPUT_FILES + (('preview.png',) if r.get('preview') else ()))}"
        f" in {out}",
    ]
    if r.get("diagonal_principal_angle_median_deg") is not None:
        lines.insert(-2, f"  curvature    the input's diagonals are a median "
                         f"{r['diagonal_principal_angle_median_deg']:.1f} deg (p90 "
                         f"{r['diagonal_principal_angle_p90_deg']:.1f}) from its principal "
                         "directions (planar white faces need about 0)")
    print("\n".join(lines))


class _Progress:
    """A rich progress bar on stderr showing the current residuals (no-op when disabled)."""

    def __init__(self, total: int, enabled: bool = True, watch: Any = None,
                 label: str = "optimize") -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.watch = watch  # watch(info) -> True stops the run (status -1)
        self.enabled = enabled and sys.stderr is not None
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> "_Progress":
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
                TimeElapsedColumn

            self._progress = Progress(
                TextColumn(self.label), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                console=Console(stderr=True), transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.label, total=self.total, info="")
        return self

    def update(self, info: Any) -> bool:
        stop = bool(self.watch is not None and self.watch(info))
        if self._progress is None:
            return stop
        f = info.figures
        text = f"max|cos| {f.get('max_abs_cos', float('nan')):.2e}"
        if "max_planarity" in f:
            text += f"  planarity {f['max_planarity']:.2e}"
        if "max_ratio_error" in f:
            text += f"  ratio err {f['max_ratio_error']:.2e}"
        text += f"  E {f.get('total', float('nan')):.2e}"
        self._progress.update(self._task, completed=info.iteration, info=text)
        return stop

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=self.total)
            self._progress.__exit__(*exc)

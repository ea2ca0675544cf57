"""Optimise a quad control mesh file and write it out (what ``checker-cad optimize`` does).

:func:`optimize_mesh` reads an OBJ quad mesh, runs :func:`checker_cad.solve.optimize` (paper
Sec. 4) with the retry ladder of :mod:`checker_cad.pipeline.retry` and writes into ``out``
(only these files, each atomically):

* ``control.obj``: the optimised control mesh (same vertex and face order as the input);
* ``pattern.json``: its checkerboard pattern (the foundation's schema, plus ``optimizer``);
* ``report.json``: :meth:`OptimizeReport.to_json`, the optimizer's figures (``status``,
  ``message``, ``success``, ``iterations``, ``max_abs_cos``, ``max_planarity``, the diagonal
  guard figures, ``warnings``, ``history``...), the options, the retries and the pattern
  metrics;
* ``preview.png``: the pattern on its surface with the control mesh, by default for meshes of
  at most :data:`PREVIEW_MAX_FACES` quads (rendering takes about 1.5 s at 3.5k quads, 5 s at
  10k).

Every default of the command line is here (:class:`MeshOptions`), so that a script gets the
command's files.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from checker_cad.fabrication.exporters import file_names
from checker_cad.limits import DEFAULT_MAX_QUADS, time_slack
from checker_cad.limits import RATIO_LIMIT as _RATIO_LIMIT
from checker_cad.io.jsonsafe import json_safe
from checker_cad.pipeline.progress import ProgressLike
from checker_cad.pipeline.retry import DEFAULT_MAX_ITER, Attempts, LadderOutcome, Rung, run_ladder

__all__ = ["OUTPUT_FILES", "PREVIEW_MAX_FACES", "RATIO_LIMIT", "MeshOptions", "OptimizeReport",
           "optimize_mesh", "parse_fix", "parse_ratios"]

OUTPUT_FILES = file_names("control", "pattern", "report", "manifest")
#: ``preview.png`` is rendered by default up to this many quads
PREVIEW_MAX_FACES = 5000

#: diagonal ratios outside [1/RATIO_LIMIT, RATIO_LIMIT] are rejected up front: a black
#: rectangle 1000 times longer than wide is no panel, and LM ran 100 steps into nothing (QA F7);
#: the one definition is :data:`checker_cad.limits.RATIO_LIMIT` (panelize --ratio uses it too)
RATIO_LIMIT = _RATIO_LIMIT

PLANARITY_NOTE = (
    "max_planarity: largest distance of a 4-corner white-face corner from its best-fit "
    "plane divided by the control mesh's mean edge length; max_planarity_face: divided by "
    "that white face's own mean edge length (as checker_cad.mesh.white_planarity). Every "
    "white face is constrained: the interior 4-corner ones (paper Sec. 3.3), the boundary "
    "vertices' and the n-gons of irregular vertices (4-point windows); --planar-interior-only "
    "keeps the paper's exemption. White faces that cannot be flat are listed in flatness"
)


@dataclass(frozen=True)
class MeshOptions:
    """The options of :func:`optimize_mesh`, with the command line's defaults.

    ``close``, ``decay`` and ``max_iter`` left at None take the defaults below *and* leave
    the retry ladder free to change them (a given value is kept by every retry).

    Attributes
    ----------
    planar, planar_weight, planar_boundary, planar_ngons
        Planar white faces (E_plan), its weight, and the boundary vertices' white faces and
        the n-gon ones of irregular vertices too (default: every white face is flat).
    free_shape : bool
        With ``planar``: the mesh may leave the input surface as far as planar white faces
        need (closeness decaying to zero, paper Fig. 24); without it a planar run that needs
        more than :data:`~checker_cad.pipeline.retry.DRIFT_LIMIT` of shape change is held
        near the surface and fails, with orthogonal diagonals
        (:func:`~checker_cad.pipeline.planar_mesh.finish_planar`).
    ratios : str or None
        Target aspect ratios: ``"1.5"``, ``"1,1.414"`` (cycled) or ``"random:1,1.414[:SEED]"``.
    congruent, fair : float
        Weights of the congruence and fairness terms (0: off).
    close : float or None
        Initial closeness weight (default 1).
    decay : float or None
        Decay of closeness and fairness, in (0, 1] (default 0.5 with the surface reference,
        0.1 with positions).
    reference : {"auto", "surface", "positions"}
        ``auto``: surface, but positions with ``planar``; the retries need ``auto``.
    boundary : {"free", "slide", "fixed"}
    fix : str or None
        Comma-separated 0-based vertex indices that must not move.
    method : {"lm", "sobolev"}
        ``lm`` with ``planar`` and ``free_shape`` runs ``solve.optimize``'s ``"smooth"``.
    max_iter : int or None
        Steps per attempt (default :data:`~checker_cad.pipeline.retry.DEFAULT_MAX_ITER`).
    time_limit : float or None
        Seconds for the whole run, retries included.
    tol_cos, tol_planarity : float
        Convergence tolerances.
    lam : float
        Pattern parameter lambda in (0, 1).
    orient, min_diagonal : float or None
        Orientation hinge weight and diagonal guard (None: the library's defaults).
    preview : bool or None
        Render ``preview.png`` (None: up to :data:`PREVIEW_MAX_FACES` quads).
    max_quads : int or None
        Refuse, before reading the mesh, a file of more control quads (its ``f`` lines,
        counted), or one whose optimizer would need more than the available memory
        (:func:`checker_cad.limits.optimizer_memory`; None: no quad limit, memory still checked).
    """

    planar: bool = False
    planar_weight: float = 1.0
    planar_boundary: bool = True
    planar_ngons: bool = True
    free_shape: bool = False
    ratios: str | None = None
    congruent: float = 0.0
    fair: float = 0.0
    close: float | None = None
    decay: float | None = None
    reference: str = "auto"
    boundary: str = "free"
    fix: str | None = None
    method: str = "lm"
    max_iter: int | None = None
    time_limit: float | None = None
    tol_cos: float = 1e-12
    tol_planarity: float = 1e-8
    lam: float = 0.5
    orient: float | None = 1.0
    min_diagonal: float | None = 0.1
    preview: bool | None = None
    max_quads: int | None = DEFAULT_MAX_QUADS

    @property
    def first_rung(self) -> Rung:
        """The first attempt, with every default resolved."""
        reference = self.reference
        if reference == "auto":
            reference = "positions" if self.planar else "surface"
        close = 1.0 if self.close is None else float(self.close)
        decay = self.decay if self.decay is not None else (0.5 if reference == "surface" else 0.1)
        max_iter = DEFAULT_MAX_ITER if self.max_iter is None else int(self.max_iter)
        method = self.method
        if self.planar and self.free_shape and method == "lm":
            # the shape change of planar white faces: LM with the Laplacian in its damping
            # (issue 21, the wave facade: 275 -> FREE_SHAPE_STEPS steps, see solve.api)
            method = "smooth"
        return Rung(reference, decay, close, method, max_iter)

    def check(self) -> None:
        """Refuse values out of range (the command line's messages).

        Raises
        ------
        SolverError
        """
        from checker_cad.errors import SolverError
        from checker_cad.limits import lam_problem

        if self.max_iter is not None and self.max_iter < 0:
            raise SolverError(f"--max-iter {self.max_iter} must be >= 0")
        decay = self.first_rung.decay
        if not 0.0 < decay <= 1.0:
            raise SolverError(f"--decay {decay} must be in (0, 1]")
        if self.min_diagonal is not None and not 0.0 <= self.min_diagonal < 1.0:
            raise SolverError(f"--min-diagonal {self.min_diagonal} must be in [0, 1) (0 "
                              "disables the diagonal guard)")
        if lam_problem(self.lam):
            raise SolverError(f"--lambda: {lam_problem(self.lam)}")

    def solver_kwargs(self, ratios: Any, fixed: Any) -> dict[str, Any]:
        """The arguments of :func:`checker_cad.solve.optimize` that every attempt shares."""
        return {
            "planar": self.planar_weight if self.planar else 0.0,
            "planar_boundary": self.planar_boundary, "planar_ngons": self.planar_ngons,
            "ratio": ratios,
            "congruent": self.congruent, "fair": self.fair, "boundary": self.boundary,
            "fixed": fixed, "tol_cos": self.tol_cos, "tol_planarity": self.tol_planarity,
            "min_diagonal": self.min_diagonal, "orient": self.orient,
        }

    def report_options(self, rung: Rung) -> dict[str, Any]:
        """The options as reported, with the attempt that stands."""
        return {
            "planar": bool(self.planar), "planar_weight": self.planar_weight,
            "planar_boundary": bool(self.planar_boundary),
            "planar_ngons": bool(self.planar_ngons), "free_shape": bool(self.free_shape),
            "ratios": self.ratios,
            "congruent": self.congruent, "fair": self.fair, "close": rung.close,
            "decay": rung.decay, "reference": rung.reference, "boundary": self.boundary,
            "fix": self.fix, "method": rung.method, "max_iter": rung.max_iter,
            "time_limit": self.time_limit, "tol_cos": self.tol_cos,
            "tol_planarity": self.tol_planarity, "lambda": self.lam,
            "min_diagonal": self.min_diagonal, "orient": self.orient,
        }


# ---------------------------------------------------------------------------- parsing
def parse_ratios(spec: str | None, n_faces: int) -> Any:
    """Target ratio per face ``(n_faces,)`` from the ``ratios`` syntax (None if no spec).

    Raises
    ------
    TargetError
        Malformed spec, or a ratio <= 0 or out of :data:`RATIO_LIMIT`.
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


def _numbers(text: str) -> list[float]:
    """The comma-separated numbers of ``text``; an empty item is an error (QA F7)."""
    items = text.split(",")
    if any(not x.strip() for x in items) and text.strip():
        raise ValueError("an empty item between commas")
    return [float(x) for x in items if x.strip()]


def _check_range(spec: str, values: list[float]) -> None:
    from checker_cad.errors import TargetError
    from checker_cad.limits import ratio_problem

    if any(not (math.isfinite(v) and v > 0) for v in values):
        raise TargetError(f"--ratios {spec!r}: every ratio must be a finite number > 0")
    bad = [v for v in values if ratio_problem(v)]
    if bad:
        raise TargetError(f"--ratios {spec!r}: ratio {bad[0]:g} is out of range; "
                          f"{ratio_problem(bad[0])}")


def parse_fix(spec: str | None) -> Any:
    """The vertex indices of a comma-separated ``fix`` spec (None if empty)."""
    import numpy as np

    from checker_cad.errors import SolverError

    if not spec:
        return None
    try:
        return np.array([int(x) for x in spec.split(",") if x.strip()], dtype=np.int64)
    except ValueError:
        raise SolverError(f"--fix {spec!r}: expected comma-separated vertex indices") from None


# ---------------------------------------------------------------------------- report
@dataclass
class OptimizeReport:
    """What :func:`optimize_mesh` did; :meth:`to_json` is ``report.json``.

    Attributes
    ----------
    input : str
    options : MeshOptions
    outcome : LadderOutcome
        The result that stands, its attempt and the retries.
    mesh : QuadMesh
        The optimised control mesh.
    pattern : Pattern
    metrics : PatternMetrics
    wall_s_total : float
        Every attempt (the result's ``wall_s``: the last).
    preview : str or None
        ``"preview.png"`` when rendered.
    out : Path
    """

    input: str
    options: MeshOptions
    outcome: LadderOutcome
    mesh: Any
    pattern: Any
    metrics: Any
    wall_s_total: float
    preview: str | None = None
    out: Path | None = None
    seal: dict = field(default_factory=dict)
    priorities: dict[str, Any] | None = None
    #: the pattern's vertices' largest distance to the input mesh (issue 14), absolute and
    #: over its bbox diagonal (``pattern_max_surface_distance[_rel_bbox]`` in report.json)
    pattern_distance: dict[str, float] | None = None
    _flatness: dict[str, Any] | None = None

    @property
    def flatness(self) -> dict[str, Any] | None:
        """With ``planar``: the white panels that are not flat
        (:func:`~checker_cad.pipeline.flatness.flatness_section`)."""
        if not self.options.planar:
            return None
        if self._flatness is None:
            from checker_cad.pipeline.flatness import flatness_section

            self._flatness = flatness_section(self.pattern, self.mesh,
                                              schedule=self.priorities)
        return self._flatness

    @property
    def success(self) -> bool:
        flat = self.flatness
        return bool(self.outcome.result.success) and not (flat and flat["non_flat"])

    @property
    def files(self) -> tuple[str, ...]:
        return OUTPUT_FILES + (("preview.png",) if self.preview else ())

    def to_json(self) -> dict[str, Any]:
        """The JSON-safe report (``report.json``)."""
        o = self.outcome
        report = o.result.to_dict()
        report["input"] = self.input
        report["options"] = self.options.report_options(o.rung)
        report["fallback"] = o.fallback
        report["drift_retry"] = o.drift_retry
        if o.fallback is not None or o.drift_retry:
            report["warnings"] = _retried_warnings(report.get("warnings", []), o)
        report["wall_s_total"] = self.wall_s_total
        report["planarity_note"] = PLANARITY_NOTE
        report["mean_edge_length"] = float(self.mesh.mean_edge_length)
        report["pattern_metrics"] = json_safe(self.metrics.to_dict())
        report["preview"] = self.preview
        report.update(self.pattern_distance or {})
        if self.options.planar:
            report["planar_priorities"] = self.priorities
            report["flatness"] = self.flatness
            if self.flatness["non_flat"]:
                from checker_cad.pipeline.flatness import flatness_failure

                report["success"] = False
                report["warnings"] = [*report.get("warnings", []), flatness_failure(self.flatness)]
        report.update(self.seal)  # run_id, manifest_sha256 (once written)
        return json_safe(report)


def _retried_warnings(warnings: list[str], o: LadderOutcome) -> list[str]:
    """The drift advice, without sending the user back to what the retries just tried."""
    from checker_cad.solve.api import DRIFT_HINT_SOBOLEV, DRIFT_HINT_SURFACE

    where = "fallback.attempts" if o.fallback is not None else "drift_retry"
    tried = (o.fallback or {}).get("attempts", []) + (o.drift_retry or [])
    sob = any(a["method"] == "sobolev" and a["reference"] == "surface" and a["decay"] == 1.0
              for a in tried)
    out = []
    for w in warnings:
        w = w.replace(DRIFT_HINT_SURFACE, "(measuring it to the input surface was tried "
                                          f"first and did not converge: see {where})")
        if sob:
            w = w.replace(DRIFT_HINT_SOBOLEV, "the constant pull to the input surface with "
                                              f"--method sobolev was tried: see {where}")
        out.append(w)
    return out


# ---------------------------------------------------------------------------- the run
def optimize_mesh(mesh_path: str | Path, out: str | Path, *,
                  progress: ProgressLike | None = None, started: float | None = None,
                  **options: Any) -> OptimizeReport:
    """Optimise the quad mesh of an OBJ file and write the files above into ``out``.

    Parameters
    ----------
    mesh_path : path-like
        OBJ file with only quads.
    out : path-like
        Output folder (created; other files there are left alone).
    progress : ProgressLike, optional
        One task per optimizer attempt.
    started : float, optional
        ``time.perf_counter()`` when the command started, for ``time_limit`` (the command line
        passes its process's start, :func:`checker_cad.limits.process_started`); default: now.
    **options
        :class:`MeshOptions` fields.

    Returns
    -------
    OptimizeReport
        ``success`` is False (the files are still written, with the best iterate) when the
        optimizer did not converge.

    Raises
    ------
    MeshFormatError, SolverError, TargetError, ParameterError
        Bad input, before any work (ParameterError: ``time_limit`` cannot hold one step and
        the files).
    TooDenseError
        More than ``max_quads`` quads, or more than the memory holds (before reading the mesh;
        the message gives the estimate and the limit).
    OutputPathError
        ``out`` cannot receive the files (before any work).
    WriteError
        Writing failed (disk full...): ``out`` keeps its previous complete run.
    """
    from checker_cad.errors import MeshFormatError
    from checker_cad.io import check_output_folder, read_obj
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics
    from checker_cad.pipeline.folders import finish_run, run_folder, run_id

    t_start = time.perf_counter() if started is None else float(started)
    opts = MeshOptions(**options)
    path = Path(mesh_path)
    if not path.is_file():
        raise MeshFormatError(f"input mesh {str(path)!r} does not exist or is not a file",
                              path=str(path))
    opts.check()
    n_counted = _check_mesh_size(path, opts)
    if opts.time_limit is not None:  # refused before reading when even a fast read cannot fit
        read_min = _READ_S_PER_QUAD_MIN * n_counted
        _solver_budget(opts.time_limit, time.perf_counter() - t_start + read_min, read_min,
                       n_counted, read="reading it would take at least")
    out = check_output_folder(out, OUTPUT_FILES + ("preview.png",))
    t_read = time.perf_counter()
    mesh = read_obj(path)
    read_s = time.perf_counter() - t_read
    ratios = parse_ratios(opts.ratios, mesh.n_faces)
    fixed = parse_fix(opts.fix)
    budget = _solver_budget(opts.time_limit, time.perf_counter() - t_start, read_s, mesh.n_faces)
    rid = run_id("optimize", [path], **{k: getattr(opts, k) for k in opts.__dataclass_fields__
                                        if k != "max_quads"})  # a guard, not a result's input
    with run_folder(out, rid) as run:  # the lock is held for the whole run
        outcome, priorities, attempts = _optimised(mesh, opts, ratios, fixed, budget, progress,
                                                   read_s)
        result = outcome.result
        opt_mesh = result.mesh if result.mesh is not None else mesh.copy(V=result.V)
        pattern = checkerboard_pattern(opt_mesh, lam=opts.lam)
        report = OptimizeReport(str(path), opts, outcome, opt_mesh, pattern,
                                pattern_metrics(pattern, opt_mesh), attempts.elapsed(), out=out,
                                priorities=priorities,
                                pattern_distance=_pattern_distance(mesh, pattern.vertices))
        _write(report, path, run.staging, t_start)
        files = {"control": "control.obj", "pattern": "pattern.json",
                 **({"preview": "preview.png"} if report.preview else {})}
        finish_run(run, report, files=files, rid=rid)
    return report


def _optimised(mesh: Any, opts: MeshOptions, ratios: Any, fixed: Any, budget: float | None,
               progress: ProgressLike | None,
               read_s: float) -> tuple[LadderOutcome, dict[str, Any] | None, "_Budgeted"]:
    """Run the retry ladder on the read mesh, then (planar) the remaining white faces.

    With ``planar`` the ladder constrains the interior white faces only; the boundary and
    n-gon ones are added from its result
    (:func:`~checker_cad.pipeline.planar_mesh.finish_planar`).

    Parameters
    ----------
    mesh : QuadMesh
        The input mesh.
    opts : MeshOptions
        The command's options.
    ratios, fixed : array or None
        Parsed ``ratios`` and ``fix`` (:func:`parse_ratios`, :func:`parse_fix`).
    budget : float or None
        Solver seconds (:func:`_solver_budget`).
    progress : ProgressLike, optional
        One task per attempt.
    read_s : float
        Seconds the read took (sets the per-step time estimate).

    Returns
    -------
    outcome : LadderOutcome
    priorities : dict or None
        The planar run's priorities (None without ``planar``).
    attempts : _Budgeted
        The attempts made (for their elapsed time).
    """
    kwargs = opts.solver_kwargs(ratios, fixed)
    inner = ({**kwargs, "planar_boundary": False, "planar_ngons": False} if opts.planar
             else kwargs)
    attempts = _Budgeted(mesh, inner, budget, progress)
    attempts.step_s = _STEP_PER_READ * read_s
    outcome = run_ladder(attempts, opts.first_rung, auto=opts.reference == "auto",
                         decay_given=opts.decay is not None,
                         close_given=opts.close is not None,
                         max_iter_given=opts.max_iter is not None)
    priorities = None
    if opts.planar:
        from checker_cad.pipeline.planar_mesh import finish_planar

        outcome, priorities = finish_planar(outcome, attempts, kwargs,
                                            free_shape=opts.free_shape)
    return outcome, priorities, attempts


def _pattern_distance(mesh: Any, P: Any) -> dict[str, float]:
    """The largest distance of the points ``P (k, 3)`` (the pattern's vertices) to the input
    ``mesh``, absolute and over its bounding-box diagonal."""
    import numpy as np

    from checker_cad.solve.projector import TriangleMeshProjector

    d = float(TriangleMeshProjector(mesh.V, mesh.F).max_distance(P))
    bbox = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
    return {"pattern_max_surface_distance": d,
            "pattern_max_surface_distance_rel_bbox": d / bbox if bbox else 0.0}


def count_obj_faces(path: str | Path) -> int:
    """The number of ``f`` records of an OBJ file, counted in 8 MiB chunks (memory-flat: a
    1 GB file is counted in about a second, before any parsing)."""
    count, last = 0, b"\n"
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 23):
            text = last + chunk
            count += text.count(b"\nf ") + text.count(b"\nf\t")
            last = chunk[-1:]
    return count


def _check_mesh_size(path: Path, opts: MeshOptions) -> int:
    """Refuse, before reading, a mesh of more than ``opts.max_quads`` quads or one whose
    optimizer run would exceed the available memory; the number of its faces.

    Raises
    ------
    TooDenseError
    """
    from checker_cad.limits import check_size, optimizer_memory

    n = count_obj_faces(path)
    check_size(f"the mesh {path.name!r}", n, opts.max_quads,
               memory=optimizer_memory(n, planar=opts.planar),
               hint="coarsen it (e.g. panelize with a larger --edge-length) or split it")
    return n


#: the optimizer's first step and the files after it, in units of the time spent reading the
#: mesh (measured at 100k quads: reading 1.5-3.4 s, one step with its set-up 3.1-3.7 times
#: that, pattern, metrics and files 2.9-4.5 times), so that the estimate follows the machine
_STEP_PER_READ = 4.0
_AFTER_PER_READ = 4.5
#: seconds every run spends regardless of its size (report, manifest, swapping the folder in)
_FIXED_S = 0.3
#: the fastest reading measured, seconds per quad (1.5 s at 100k quads on an idle machine):
#: a time limit that cannot hold even that is refused before the mesh is read
_READ_S_PER_QUAD_MIN = 1.5e-5


class _Budgeted(Attempts):
    """Attempts that start no retry unless one more step fits in what is left (a step
    overshoots the limit by its own length, the optimizer checking its clock after each)."""

    step_s: float = 0.0

    def remaining(self) -> float | None:
        left = super().remaining()
        return 0.0 if left is not None and left < self.step_s else left


def _solver_budget(time_limit: float | None, elapsed: float, read_s: float,
                   n_faces: int, *, read: str = "it took to read the mesh") -> float | None:
    """The optimizer's share of the command's ``time_limit``.

    The optimizer checks its clock after each step, so its share is what is left after reading
    the mesh, minus one step (its overshoot) and the pattern and files that follow.

    Parameters
    ----------
    time_limit : float or None
        Seconds for the whole command (None: no limit).
    elapsed : float
        Seconds spent so far (options, reading).
    read_s : float
        Of which reading the mesh (or, before it, the least it can take).
    n_faces : int
    read : str
        How ``read_s`` was found, for the message.

    Returns
    -------
    float or None

    Raises
    ------
    ParameterError
        Not even one step and the files fit in ``time_limit`` plus :func:`time_slack` (the
        message gives the estimate).
    """
    from checker_cad.errors import ParameterError

    if time_limit is None:
        return None
    after = (_STEP_PER_READ + _AFTER_PER_READ) * read_s + _FIXED_S
    budget = float(time_limit) - elapsed - after
    need = elapsed + after
    if need > float(time_limit) + time_slack(float(time_limit)):
        raise ParameterError(
            f"--time-limit {float(time_limit):g} s cannot hold one optimizer step and the output "
            f"files of {n_faces:,} quads: they take about {need:.3g} s on this machine (estimated "
            f"from the {read_s:.2g} s {read}); give --time-limit {need * 1.2:.2g} "
            "or more, or leave it out", time_limit=float(time_limit), estimate=need)
    return max(budget, 0.0)


def _preview_wanted(report: OptimizeReport, t_start: float) -> bool:
    """``preview`` as given; by default up to :data:`PREVIEW_MAX_FACES` quads and only while
    the time limit leaves room for it."""
    wanted = report.options.preview
    if wanted is not None:
        return bool(wanted)
    limit = report.options.time_limit
    if limit is not None and time.perf_counter() - t_start > 0.8 * float(limit):
        return False
    return report.mesh.F.shape[0] <= PREVIEW_MAX_FACES


def _write(report: OptimizeReport, path: Path, out: Path, t_start: float) -> None:
    """control.obj, pattern.json and preview.png (when wanted) into the staging folder ``out``
    (report.json and manifest.json follow in :func:`~checker_cad.pipeline.folders.finish_run`)."""
    from checker_cad.io import write_obj, write_pattern_json

    write_obj(out / "control.obj", report.mesh,
              header=f"checker_cad optimized control mesh of {path.name}")
    data = report.to_json()
    brief = {k: data[k] for k in ("status", "message", "success", "iterations", "max_abs_cos",
                                  "max_planarity", "max_ratio_error")}
    write_pattern_json(out / "pattern.json", report.pattern, extra={"optimizer": brief})
    if _preview_wanted(report, t_start):
        _render_preview(report, path, out)
        report.preview = "preview.png"


def _render_preview(report: OptimizeReport, path: Path, out: Path) -> None:
    from checker_cad.render import render_preview

    result, pattern = report.outcome.result, report.pattern
    dev = float(report.metrics.max_angle_dev_deg)
    sub = (f"{pattern.n_black} black rectangles, {len(pattern.white)} white faces"
           + (f"; corners within {dev:.1g} deg of 90" if math.isfinite(dev) else "")
           + ("" if result.success else f"; not converged (status {result.status})"))
    render_preview(out / "preview.png", pattern, control=report.mesh,
                   title=f"{path.stem}, optimised", subtitle=sub)


"""The optimise retry ladder of :func:`~checker_cad.pipeline.optimize_mesh.optimize_mesh`.

With the automatic closeness reference (surface closeness) a first attempt that does not
converge, or converges more than :data:`DRIFT_LIMIT` of the bounding-box diagonal off the input
surface, is retried along :func:`ladder`. :class:`Attempts` runs one optimizer attempt within
the run's time limit; :func:`run_ladder` runs the first attempt and the retries and says which
result stands (:class:`LadderOutcome`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from checker_cad.pipeline.progress import ProgressLike, figures_text, or_null
from checker_cad.solve.result import Status

__all__ = ["DEFAULT_MAX_ITER", "DRIFT_LIMIT", "RUNG_MIN_S", "RUNG_TIME_FACTOR", "SOBOLEV_MAX_ITER",
           "SOBOLEV_PATIENCE", "STOPPED", "Attempts", "LadderOutcome", "Rung", "ladder",
           "run_ladder"]

# the package's one logger
log = logging.getLogger("checker_cad.pipeline")

DEFAULT_MAX_ITER = 100
"""LM steps per attempt when ``max_iter`` is not given."""

SOBOLEV_MAX_ITER = 400
"""Steps of the automatic low-drift retry (``method="sobolev"``, constant pull to the input
surface) when ``max_iter`` is not given: the Laplacian-preconditioned phase is slow (the
botanic-garden bubble: 258 steps, 2 s)."""

SOBOLEV_PATIENCE = 50
"""The low-drift retry is abandoned when its max |cos| is still above the input's after this
many steps (spot: 0.937 -> 0.999 at step 50, no convergence in 400 steps, 11 s)."""

RUNG_MIN_S = 20.0
RUNG_TIME_FACTOR = 5.0
"""The low-drift retry stops after ``max(RUNG_MIN_S, RUNG_TIME_FACTOR x the first attempt's
wall time)`` seconds (and within the time limit), and then counts as failed."""

DRIFT_LIMIT = 0.01
"""Drift (fraction of the input's bounding-box diagonal) above which a converged first attempt
with the automatic reference is retried with the low-drift rung (issue 3: a disk-like input with
closeness stays within 1 %)."""

#: a run stopped by the callback (the user) or by the time limit is not retried: a retry would
#: spend the time limit again
STOPPED = (Status.CALLBACK, Status.TIME_LIMIT)


def drift(result: Any) -> float:
    """The result's largest distance to the input surface / its bounding-box diagonal."""
    return float(result.extra.get("max_surface_distance_rel_bbox", 0.0))


@dataclass(frozen=True)
class Rung:
    """One optimizer attempt: closeness reference, its weight and decay, method, step budget."""

    reference: str  # "surface" or "positions"
    decay: float
    close: float
    method: str
    max_iter: int
    low_drift: bool = False  # only accepted when it converges within DRIFT_LIMIT

    @property
    def reference_name(self) -> str:
        return "surface" if self.reference == "surface" else "positions"

    def record(self, result: Any, reason: str | None = None) -> dict[str, Any]:
        """The figures of this rung's run, for the report (when it was not kept)."""
        out = {"reference": self.reference, "close": float(self.close), "decay": float(self.decay),
               "method": self.method, "status": int(result.status), "message": str(result.message),
               "iterations": int(result.iterations), "max_abs_cos": float(result.max_abs_cos),
               "max_surface_distance_rel_bbox": drift(result)}
        out["reason"] = reason or (
            f"{self.reference} closeness did not converge ({result.message})"
            if not result.success else
            f"{self.reference} closeness converged but drifted {100 * drift(result):.2f}% of the "
            f"bounding-box diagonal from the input surface (more than {100 * DRIFT_LIMIT:g}%)")
        return out


def ladder(first: Any, first_rung: Rung, *, decay_given: bool, close_given: bool,
           max_iter_given: bool) -> list[Rung]:
    """The automatic retries after the first attempt (surface closeness, reference ``auto``).

    * When an LM first attempt did not converge: the same closeness with ``method="smooth"``
      (a low-drift rung: a result that converges further than :data:`DRIFT_LIMIT` from the
      surface is kept only if no later rung converges closer).
    * The low-drift rung, when the first attempt did not converge or drifted more than
      :data:`DRIFT_LIMIT` (and no decay was given): the Laplacian-preconditioned method with a
      constant pull to the input surface. Plain LM from a far-from-orthogonal start throws
      quads into folds in its first steps; the smoothed steps do not (the first attempt's own
      smoothed first steps, ``checker_cad.solve.api.SMOOTH_WEIGHT``, make this rung rarer on
      inputs far from orthogonal: the torus now converges at once). Measured with the
      defaults: the disk-like bubble converged with 0.00 % drift (258 steps; the positions
      fallback: 2.9 %), six_quad 0.00 % (1.59 %).
    * When the first attempt did not converge: closeness to the input positions, first with
      the same pull, then (when the guard and the orientation hinge meet and stall it, and no
      closeness weight was given) with the library's weak default pull (closed or strongly
      curved inputs, where surface closeness with the diagonal guard can stall).
    """
    drifted = first.success and drift(first) > DRIFT_LIMIT
    if first.success and not drifted:
        return []
    f = first_rung
    rungs = []
    if not first.success and f.method == "lm":
        # the same closeness with the Laplacian in the damping until the targets are near
        # (``solve.optimize(method="smooth")``): a shape change that plain LM cannot find
        # (issue 21: the 100 x 100 grid sheared by 1 stalls at its input; this converges)
        rungs.append(Rung(f.reference, f.decay, f.close, "smooth", f.max_iter, low_drift=True))
    if not decay_given:
        rungs.append(Rung("surface", 1.0, f.close, "sobolev",
                          f.max_iter if max_iter_given else SOBOLEV_MAX_ITER, low_drift=True))
    if not first.success:
        d = f.decay if decay_given else 0.1
        rungs.append(Rung("positions", d, f.close, f.method, f.max_iter))
        if not close_given:
            rungs.append(Rung("positions", d, 1e-2, f.method, f.max_iter))
    return rungs


class Attempts:
    """Optimizer attempts on one mesh, all within one time limit (retries included).

    Parameters
    ----------
    mesh : QuadMesh
    solver_kwargs : dict
        The keyword arguments of :func:`checker_cad.solve.optimize` that every attempt shares
        (built once, by the caller's options).
    time_limit : float or None
        Seconds for the whole run.
    progress : ProgressLike, optional
        One task per attempt.
    """

    def __init__(self, mesh: Any, solver_kwargs: dict[str, Any], time_limit: float | None,
                 progress: ProgressLike | None = None) -> None:
        self.mesh = mesh
        self.solver_kwargs = solver_kwargs
        self.time_limit = time_limit
        self.progress = or_null(progress)
        self.t0 = time.perf_counter()

    def remaining(self) -> float | None:
        """What is left of the time limit (None without one)."""
        if self.time_limit is None:
            return None
        return max(float(self.time_limit) - (time.perf_counter() - self.t0), 0.0)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def run(self, rung: Rung, watch: Callable[[Any], bool] | None = None,
            budget: float | None = None, label: str = "optimize") -> Any:
        """One attempt; ``watch(info) -> True`` stops it (status ``CALLBACK``), ``budget`` caps
        its seconds within the time limit."""
        from checker_cad.solve import optimize

        left = self.remaining()
        limit = left if budget is None else (budget if left is None else min(left, budget))
        total = max(int(rung.max_iter), 1)
        task = self.progress.add_task(label, total=total, info="")

        def callback(info: Any) -> bool:
            self.progress.update(task, completed=info.iteration, info=figures_text(info.figures))
            return bool(watch is not None and watch(info))

        try:
            return optimize(self.mesh, close=rung.close,
                            reference="input" if rung.reference == "surface" else None,
                            decay=rung.decay, method=rung.method, max_iter=rung.max_iter,
                            time_limit=limit, callback=callback, **self.solver_kwargs)
        finally:
            self.progress.update(task, completed=total)


@dataclass
class LadderOutcome:
    """Which attempt stands and what the others did.

    Attributes
    ----------
    result : OptimizeResult
        The result that stands.
    rung : Rung
        The attempt that made it (its reference, decay, close, method, max_iter are reported).
    fallback : dict or None
        When a retry stands: the first attempt's record, with every record in ``"attempts"``.
    drift_retry : list of dict or None
        When the first result stands after retries: the retries' records.
    """

    result: Any
    rung: Rung
    fallback: dict[str, Any] | None = None
    drift_retry: list[dict[str, Any]] | None = None
    records: list[dict[str, Any]] = field(default_factory=list)


def run_ladder(attempts: Attempts, first_rung: Rung, *, auto: bool, decay_given: bool,
               close_given: bool, max_iter_given: bool) -> LadderOutcome:
    """The first attempt, and with ``auto`` (the automatic surface reference) the retries."""
    first = attempts.run(first_rung)
    if not (auto and first_rung.reference == "surface" and first.status not in STOPPED):
        return LadderOutcome(first, first_rung)
    rungs = ladder(first, first_rung, decay_given=decay_given, close_given=close_given,
                   max_iter_given=max_iter_given)
    records = [first_rung.record(first)]
    tried = _climb(attempts, rungs, first, records)
    if tried[-1][0].status not in STOPPED:
        # the converged result that stays closest to the input surface, else the last
        done = [t for t in tried if t[0].success]
        tried = [min(done, key=lambda t: drift(t[0]))] if done else tried
    res, rung = tried[-1]
    if rung is not None:
        fallback = dict(records[0])
        fallback["attempts"] = records
        return LadderOutcome(res, rung, fallback=fallback, records=records)
    return LadderOutcome(first, first_rung, drift_retry=records[1:] if rungs else None,
                         records=records)


def _climb(attempts: Attempts, rungs: list[Rung], first: Any,
           records: list[dict[str, Any]]) -> list[tuple[Any, Rung | None]]:
    """Run the rungs until one stands; ``records`` gets every attempt that does not. Returns the
    results that count, ``(first, None)`` first."""
    tried: list[tuple[Any, Rung | None]] = [(first, None)]
    for rung in rungs:
        left = attempts.remaining()
        if left is not None and left <= 0.0:
            break  # the time limit is used up: the results so far stand
        log.warning("%s; retrying with closeness to the input %s (close=%g, decay=%g, "
                    "method %s)", records[-1]["reason"], rung.reference_name, rung.close,
                    rung.decay, rung.method)
        res, failed = _try_rung(attempts, rung, first)
        if failed is not None:
            records.append(failed)
            continue
        tried.append((res, rung))
        # stopped by the user or the time limit, or converged (close enough, where the rung
        # is there for the drift): this result stands
        if res.status in STOPPED or (
                res.success and (not rung.low_drift or drift(res) <= DRIFT_LIMIT)):
            break
        records.append(rung.record(res))
    return tried


def _try_rung(attempts: Attempts, rung: Rung, first: Any) -> tuple[Any, dict[str, Any] | None]:
    """Run one rung; the record of a failure that does not count as a result (the low-drift
    rung without progress, or out of its own time budget), else None."""
    cos_in = first.max_abs_cos_initial
    watch = ((lambda info: info.iteration >= SOBOLEV_PATIENCE
              and info.figures["max_abs_cos"] > cos_in) if rung.low_drift else None)
    # the slow low-drift rung gets a time budget of its own (a few times the first attempt's),
    # so that it cannot turn a 100k-quad run into minutes
    budget = max(RUNG_MIN_S, RUNG_TIME_FACTOR * first.wall_s) if rung.low_drift else None
    res = attempts.run(rung, watch, budget,
                       label=f"retry ({rung.reference_name}, {rung.method})")
    user_left = attempts.remaining()
    if res.status == Status.CALLBACK and watch is not None:
        # stopped by the watch, not by the user: no progress, the ladder goes on
        return res, rung.record(res, f"no progress: max|cos| still above the input's "
                                     f"{cos_in:.3g} after {SOBOLEV_PATIENCE} steps")
    if res.status == Status.TIME_LIMIT and budget is not None and (
            user_left is None or user_left > 0):
        # its own budget ran out, not the time limit: a failed attempt
        return res, rung.record(res, f"not converged within its time budget of {budget:.3g} s")
    return res, None

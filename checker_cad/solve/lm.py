"""Damped Levenberg-Marquardt (and its Sobolev-preconditioned variant) on a :class:`Problem`.

This module is the algorithm; :mod:`checker_cad.solve.api` is the interface.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from checker_cad.solve.linsolve import STABLE_PATTERN_MIN_ROWS, StepSolver
from checker_cad.solve.problem import Problem
from checker_cad.solve.result import STATUS_MESSAGES, Status

__all__ = ["LMSettings", "LMOutcome", "IterationInfo", "run_lm"]

log = logging.getLogger("checker_cad.solve.lm")


@dataclass(frozen=True)
class IterationInfo:
    """What the callback sees after every step.

    Attributes
    ----------
    iteration : int
    accepted : bool
        Whether this step was accepted.
    x : (n_vars,) float64
        Current iterate (scaled units; copy-free view, do not modify).
    figures : dict of str to float
        ``max_abs_cos``, energies per term, ``mu`` ...
    """

    iteration: int
    accepted: bool
    x: np.ndarray
    figures: dict[str, float]


@dataclass(frozen=True)
class LMSettings:
    """Settings of :func:`run_lm` (see ``optimize`` for their meaning)."""

    max_iter: int = 100
    method: str = "lm"
    mu0: float = 1e-4
    mu_min: float = 1e-12
    mu_max: float = 1e16
    #: smallest factor by which an accepted step lowers ``mu`` (Nielsen's rule
    #: ``mu *= max(mu_shrink, 1 - (2 rho - 1)^3)``; the classical floor is 1/3)
    mu_shrink: float = 1.0 / 3.0
    decay: float = 0.1
    soft_cutoff: float = 1e-4
    stall_window: int = 10
    stall_rtol: float = 1e-2
    max_rejections: int = 40
    laplacian: sp.spmatrix | None = None
    guard: Callable[[np.ndarray], bool] | None = None
    sobolev_switch: float = 5e-2
    n_block: int = 0
    #: conjugate gradients preconditioned by the previous factorisation before factorising
    #: again (Woodbury systems of >= 20k rows). Off: at 100k quads none of 7 attempts
    #: converged in 10 iterations (each failure ~0.1 s), now that the systems keep their
    #: pattern between steps and the attempts are made at all
    reuse: bool = False
    chord: bool = False  # see checker_cad.solve.api.CHORD_STEPS
    release: Callable[[dict[str, float]], bool] | None = None
    time_limit: float | None = None
    callback: Callable[[IterationInfo], Any] | None = None


@dataclass
class LMOutcome:
    """Raw outcome of :func:`run_lm` (scaled units)."""

    x: np.ndarray
    status: int
    message: str
    iterations: int
    accepted: int
    history: dict[str, list[float]] = field(default_factory=dict)
    figures: dict[str, float] = field(default_factory=dict)
    solve_s: float = 0.0
    n_factor: int = 0
    n_reused: int = 0
    n_chord: int = 0
    backend: str = "superlu"


#: a chord step is tried only after a fresh step that moved no unknown by more than this (in
#: the solver's units, mean edge length 1): far from the solution the Jacobian changes too much
#: between steps and chord steps were rejected (10k grid: 3 of 4 rejected without this test)
CHORD_MAX_STEP = 1e-2


#: below this max |cos| an iterate never counts as "more skewed than the input" when ranking
#: unfinished runs (a planar run that trades 3.6e-5 for 4.6e-4 while gaining planarity keeps
#: its progress; one that goes from 0.69 to 0.998 does not)
BEST_SKEW_FREE = 0.1


def _rank(figs: dict[str, float], cos_in: float = math.inf) -> tuple[float, bool, float]:
    """Order of iterates for "the best iterate": fewer quads flipped against the input first
    (``n_flipped``, when measured: a folded mesh is no use for fabrication, QA F19), then not
    more skewed than the input (``max_abs_cos <= max(cos_in, BEST_SKEW_FREE)``: a lower energy
    with a much worse worst rectangle is no improvement to the user; seen on a 6k-quad saddle
    grid with E_plan, 0.69 -> 0.998), then the hard energy ``merit``."""
    return (float(figs.get("n_flipped", 0.0)),
            bool(float(figs.get("max_abs_cos", 0.0)) > max(cos_in, BEST_SKEW_FREE)),
            float(figs.get("merit", math.inf)))



def _mask(keep: np.ndarray | None, J: sp.csr_matrix) -> np.ndarray:
    """The row mask of the reduced Jacobian (all True when nothing was dropped)."""
    return keep if keep is not None else np.ones(J.shape[0], dtype=bool)


def run_lm(
    problem: Problem,
    x0: np.ndarray,
    *,
    soft_weights: dict[str, float],
    measure: Callable[[np.ndarray], dict[str, float]],
    converged: Callable[[dict[str, float]], bool],
    settings: LMSettings,
) -> LMOutcome:
    """Minimise the problem's energy from ``x0``.

    ``measure(x)`` returns the figures of an iterate, with at least ``merit`` (the hard energy
    used to rank iterates, after ``n_flipped`` if present) and ``max_abs_cos``; ``converged(figures)`` is the stopping test.
    Soft terms start at ``soft_weights`` and are multiplied by ``settings.decay`` after every
    accepted step (and set to 0 below ``soft_cutoff``).
    """
    t_begin = time.perf_counter()
    free = problem.free_idx
    x = np.array(x0, dtype=np.float64)
    w_soft = {k: float(v) for k, v in soft_weights.items()}
    problem.set_weights(w_soft)
    problem.refresh(x)
    sticky: np.ndarray | None = None

    def reduced(x_: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix, np.ndarray | None]:
        # residuals and Jacobian without inactive hinge rows; from STABLE_PATTERN_MIN_ROWS
        # the rows kept once stay kept (a stable sparsity pattern for the step solver)
        nonlocal sticky
        r_, J_, keep_ = problem.evaluate_active(x_, sticky)
        if keep_ is not None and J_.shape[0] >= STABLE_PATTERN_MIN_ROWS:
            sticky = keep_
        return r_, J_, keep_

    r, J, keep = reduced(x)
    figs = measure(x)
    history: dict[str, list[float]] = {}

    def record(figures: dict[str, float], mu: float) -> None:
        row = dict(figures)
        row["mu"] = mu
        for k, v in row.items():
            history.setdefault(k, []).append(float(v))

    record(figs, math.nan)
    cos_in = float(figs.get("max_abs_cos", math.inf))
    best_x, best_key, best_figs = x.copy(), _rank(figs, cos_in), figs
    if converged(figs):
        return LMOutcome(x, Status.CONVERGED, STATUS_MESSAGES[Status.CONVERGED], 0, 0, history, figs)

    def release(figures: dict[str, float]) -> bool:
        # near the solution the regularisers only slow the end down: a weight decayed by 0.1
        # per step holds the hard residual at its own size, one step per decade, where
        # Gauss-Newton alone converges quadratically (hypar 64 quads: 6 -> 4 steps)
        if settings.release is None or not any(v > 0 for v in w_soft.values()):
            return False
        if not settings.release(figures):
            return False
        for k in w_soft:
            w_soft[k] = 0.0
        problem.set_weights(w_soft)
        return True

    if release(figs):
        r, J, keep = reduced(x)

    L = settings.laplacian if settings.method == "sobolev" else None
    sobolev = L is not None
    if sobolev:
        L_lu = spla.splu(sp.csc_matrix(L), permc_spec="MMD_AT_PLUS_A")
    mu = settings.mu0 if not sobolev else 1e-2
    nu = 2.0
    status = Status.MAX_ITER
    rejections = 0
    accepted = 0
    merits: list[float] = [figs["merit"]]
    solve_s = 0.0
    it = 0
    ident = problem.identity_part(x)
    stepper = StepSolver(settings.n_block, reuse=settings.reuse)
    chord_next = False
    n_chord = 0
    for it in range(1, settings.max_iter + 1):
        use_chord = False
        dw, dwr, c_id = ident
        cost = float(r @ r) + c_id
        g = J.T @ r + dwr
        t0 = time.perf_counter()
        if sobolev and figs["max_abs_cos"] <= settings.sobolev_switch:
            sobolev = False
            mu = settings.mu0
        if sobolev:
            D = np.ones(problem.n_free)
            c = L_lu.solve(g)
            dx = stepper.step(J, dw + mu * D, c, _mask(keep, J))
        else:
            c = g
            use_chord = chord_next and stepper.can_chord()
            if use_chord:
                # a chord step: the previous factorisation applied to the new gradient (one
                # solve instead of a factorisation); checked by the same gain ratio below
                dx = stepper.chord(c)
                n_chord += 1
            else:
                colsq = np.bincount(J.indices, weights=J.data**2, minlength=problem.n_free) + dw
                D = np.maximum(colsq, 1e-9 * max(float(colsq.max(initial=0.0)), 1e-300))
                dx = stepper.step(J, dw + mu * D, c, _mask(keep, J))
        solve_s += time.perf_counter() - t0
        ok = bool(np.all(np.isfinite(dx)))
        pred = 0.0
        if ok:
            Jdx = J @ dx
            backtracked = False
            for alpha in (1.0, 0.5, 0.25):
                # a failed full step is retried shorter along the same direction (cheap: no new
                # factorisation) before the damping is raised
                step = alpha * dx
                x_new = x.copy()
                x_new[free] += step
                cost_new = problem.trial_cost(x_new)
                lin = r + alpha * Jdx
                model = (float(lin @ lin) + c_id + 2.0 * float(step @ dwr)
                         + float((dw * step) @ step))
                pred = cost - model
                ok = math.isfinite(cost_new)
                if ok and settings.guard is not None and not settings.guard(x_new):
                    ok = False  # e.g. the step would flip a face: retry with more damping
                if ok and pred > 0 and cost_new < cost and (cost - cost_new) / pred > 1e-4:
                    backtracked = alpha < 1.0
                    break
        if ok and pred > 0 and cost_new < cost:
            rho = (cost - cost_new) / pred
        else:
            rho = -1.0
        step_ok = ok and rho > 1e-4
        # Shamanskii-type alternation: after a fresh, well-predicted step (rho > 0.5) with the
        # soft regularisers gone (they change the matrix by x decay per step), the next step
        # reuses its factorisation; a chord step that fails costs no damping, the next step
        # is then a fresh one from the same point
        chord_next = (settings.chord and step_ok and not use_chord and rho > 0.5
                      and float(np.max(np.abs(step), initial=0.0)) < CHORD_MAX_STEP
                      and not any(v > 0 for v in w_soft.values()))
        if step_ok:
            x = x_new
            accepted += 1
            rejections = 0
            if use_chord:
                pass  # the damping of the reused factorisation stays in force
            elif backtracked:
                mu *= 2.0
            else:
                mu = max(settings.mu_min,
                         mu * max(settings.mu_shrink, 1.0 - (2.0 * rho - 1.0) ** 3))
            nu = 2.0
            changed = False
            for k in w_soft:
                if w_soft[k] > 0.0:
                    w_soft[k] *= settings.decay
                    if w_soft[k] < settings.soft_cutoff * soft_weights[k]:
                        w_soft[k] = 0.0
                    changed = True
            if changed:
                problem.set_weights(w_soft)
            problem.refresh(x)
            r, J, keep = reduced(x)
            figs = measure(x)
            if release(figs):
                r, J, keep = reduced(x)
            ident = problem.identity_part(x)
            if not math.isfinite(figs["merit"]):
                status = Status.DIVERGED
                record(figs, mu)
                break
            key = _rank(figs, cos_in)
            if key < best_key:
                best_x, best_key, best_figs = x.copy(), key, figs
            merits.append(figs["merit"])
        elif not use_chord:
            rejections += 1
            mu *= nu
            nu *= 2.0
        record(figs, mu)
        if settings.callback is not None:
            try:
                stop = settings.callback(IterationInfo(it, step_ok, x, dict(figs, mu=mu)))
            except StopIteration:
                stop = True
            if stop:
                status = Status.CALLBACK
                break
        if converged(figs):
            status = Status.CONVERGED
            break
        if settings.time_limit is not None and time.perf_counter() - t_begin > settings.time_limit:
            status = Status.TIME_LIMIT
            break
        w_left = any(v > 0 for v in w_soft.values())
        if mu > settings.mu_max or rejections >= settings.max_rejections:
            # no step reduces the energy: with the regularisers gone this is a stationary point
            # with residual, i.e. the hard targets conflict
            status = Status.STALLED if w_left else Status.CONFLICT
            break
        if step_ok and not w_left and len(merits) > settings.stall_window:
            old = merits[-settings.stall_window - 1]
            if old - merits[-1] <= settings.stall_rtol * max(old, 1e-300) + 1e-300:
                status = Status.CONFLICT
                break
    if status != Status.CONVERGED and best_key < _rank(figs, cos_in):
        x, figs = best_x, best_figs
    if not np.all(np.isfinite(x)):  # never hand back NaN geometry
        x, figs = best_x, best_figs
    log.info("LM: status %d after %d steps (%d accepted)", status, it, accepted)
    return LMOutcome(
        x, status, STATUS_MESSAGES[status], it, accepted, history, figs, solve_s,
        stepper.n_factor, stepper.n_reused, n_chord, stepper.backend,
    )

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

from checker_cad.solve._sparse import dot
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
    #: the floor of that factor once every soft weight is 0 (released or decayed): from there
    #: Gauss-Newton converges quadratically unless the damping holds it back (None: as
    #: ``mu_shrink``)
    mu_shrink_hard: float | None = None
    decay: float = 0.1
    soft_cutoff: float = 1e-4
    stall_window: int = 10
    stall_rtol: float = 1e-2
    max_rejections: int = 40
    laplacian: sp.spmatrix | None = None
    #: with ``method="lm"``: the graph Laplacian (kron I_3, free unknowns) added to the
    #: damping, ``mu (D + smooth_weight * mean(D) * L)``, while max |cos| > ``smooth_until``
    smooth: sp.spmatrix | None = None
    smooth_weight: float = 1.0
    smooth_until: float = 0.05
    #: the figures compared with ``smooth_until`` (the smoothing lasts while any is above)
    smooth_figures: tuple[str, ...] = ("max_abs_cos",)
    smooth_cg: int = 0
    #: ``x -> bool``, False where a step would make a sliver (``api.SLIVER_GUARD``). A full
    #: smoothed step it refuses is not retried shorter: the smoothing's share of the damping
    #: gets a floor (``smooth_floor``, then x ``smooth_floor_grow`` per refusal) that no
    #: longer falls with ``mu``, so the next steps move neighbours alike however small ``mu``
    #: gets; a plain step it refuses is retried shorter, then damped (as ``guard``)
    smooth_guard: Callable[[np.ndarray], bool] | None = None
    smooth_floor: float = 1e-2
    smooth_floor_grow: float = 3.0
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
    #: once ``near(figures)``, the soft weights decay by ``min(decay, near_decay)`` per step
    #: (a reference surface's pull, which is never released, fades faster near the solution)
    near: Callable[[dict[str, float]], bool] | None = None
    near_decay: float = 1.0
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
    used to rank iterates, after ``n_flipped`` if present) and ``max_abs_cos``;
    ``converged(figures)`` is the stopping test. Soft terms start at ``soft_weights`` and are
    multiplied by ``settings.decay`` after every accepted step (and set to 0 below
    ``soft_cutoff``).
    """
    return _LMRun(problem, x0, soft_weights, measure, converged, settings).run()


@dataclass
class _Trial:
    """A candidate step: the new point, its cost and the model's predicted decrease."""

    ok: bool
    x_new: np.ndarray | None = None
    cost_new: float = math.inf
    pred: float = 0.0
    step: np.ndarray | None = None
    backtracked: bool = False
    sliver: bool = False  # refused by ``smooth_guard``


class _LMRun:
    """The state of one :func:`run_lm` run; :meth:`run` is the loop."""

    def __init__(self, problem: Problem, x0: np.ndarray, soft_weights: dict[str, float],
                 measure: Callable[[np.ndarray], dict[str, float]],
                 converged: Callable[[dict[str, float]], bool], settings: LMSettings) -> None:
        self.t_begin = time.perf_counter()
        self.problem, self.measure, self.converged, self.s = problem, measure, converged, settings
        self.soft0 = soft_weights
        self.x = np.array(x0, dtype=np.float64)
        self.w_soft = {k: float(v) for k, v in soft_weights.items()}
        problem.set_weights(self.w_soft)
        problem.refresh(self.x)
        self.sticky: np.ndarray | None = None
        self.history: dict[str, list[float]] = {}
        self.status = Status.MAX_ITER
        self.it = self.accepted = self.rejections = self.n_chord = 0
        self.solve_s = 0.0
        self.chord_next = False
        self.nu = 2.0
        self.stepper = StepSolver(settings.n_block, reuse=settings.reuse)
        # a rejected inexact smoothed step: the smoothed steps are factorised from then on
        self.cg_used = self.cg_failed = False
        # the floor of the smoothing's damping (0 until a smoothed step would make a sliver)
        self.floor = 0.0
        self.smoothed = False  # whether the last direction was a smoothed step

    # ---------------------------------------------------------------- evaluation
    def reduced(self) -> None:
        """Residuals and Jacobian at ``x`` without inactive hinge rows; from
        STABLE_PATTERN_MIN_ROWS the rows kept once stay kept (a stable sparsity pattern for
        the step solver)."""
        r, J, keep = self.problem.evaluate_active(self.x, self.sticky)
        if keep is not None and J.shape[0] >= STABLE_PATTERN_MIN_ROWS:
            self.sticky = keep
        self.r, self.J, self.keep = r, J, keep

    def record(self, mu: float) -> None:
        row = dict(self.figs)
        row["mu"] = mu
        for k, v in row.items():
            self.history.setdefault(k, []).append(float(v))

    def release(self) -> bool:
        """Near the solution the regularisers only slow the end down: a weight decayed by 0.1
        per step holds the hard residual at its own size, one step per decade, where
        Gauss-Newton alone converges quadratically (hypar 64 quads: 6 -> 4 steps)."""
        if self.s.release is None or not self.soft_left():
            return False
        if not self.s.release(self.figs):
            return False
        for k in self.w_soft:
            self.w_soft[k] = 0.0
        self.problem.set_weights(self.w_soft)
        return True

    def soft_left(self) -> bool:
        return any(v > 0 for v in self.w_soft.values())

    def start(self) -> bool:
        """Evaluate ``x0``; True when it already meets the targets."""
        self.reduced()
        self.figs = self.measure(self.x)
        self.record(math.nan)
        self.cos_in = float(self.figs.get("max_abs_cos", math.inf))
        self.x_start = self.x.copy()
        self.best_x, self.best_key, self.best_figs = (self.x.copy(), _rank(self.figs, self.cos_in),
                                                      self.figs)
        if self.converged(self.figs):
            return True
        if self.release():
            self.reduced()
        L = self.s.laplacian if self.s.method == "sobolev" else None
        self.sobolev = L is not None
        if self.sobolev:
            self.L_lu = spla.splu(sp.csc_matrix(L), permc_spec="MMD_AT_PLUS_A")
        self.mu = self.s.mu0 if not self.sobolev else 1e-2
        self.merits: list[float] = [self.figs["merit"]]
        self.ident = self.problem.identity_part(self.x)
        return False

    # --------------------------------------------------------------------- steps
    def direction(self, g: np.ndarray) -> tuple[np.ndarray, bool]:
        """The step ``dx`` (Sobolev, chord or fresh damped Gauss-Newton) and whether it was a
        chord step."""
        dw = self.ident[0]
        J, n_free = self.J, self.problem.n_free
        if self.sobolev and self.figs["max_abs_cos"] <= self.s.sobolev_switch:
            self.sobolev = False
            self.mu = self.s.mu0
        if self.sobolev:
            D = np.ones(n_free)
            c = self.L_lu.solve(g)
            return self.stepper.step(J, dw + self.mu * D, c, _mask(self.keep, J)), False
        if self.chord_next and self.stepper.can_chord():
            # a chord step: the previous factorisation applied to the new gradient (one
            # solve instead of a factorisation); checked by the same gain ratio below
            self.n_chord += 1
            return self.stepper.chord(g), True
        colsq = np.bincount(J.indices, weights=J.data**2, minlength=n_free) + dw
        D = np.maximum(colsq, 1e-9 * max(float(colsq.max(initial=0.0)), 1e-300))
        if self.s.smooth is not None and max(
                (float(self.figs.get(k, 0.0)) for k in self.s.smooth_figures),
                default=0.0) > self.s.smooth_until:
            self.smoothed = True
            return self.smooth_step(J, dw + self.mu * D, g, float(np.mean(D))), False
        return self.stepper.step(J, dw + self.mu * D, g, _mask(self.keep, J)), False

    def smooth_step(self, J: sp.csr_matrix, M: np.ndarray, g: np.ndarray, d_mean: float
                    ) -> np.ndarray:
        """``(J^T J + diag(M) + mu w mean(D) L) dx = -g``: the damping also penalises
        displacements that differ between neighbours.

        With ``smooth_cg > 0``: at most that many conjugate-gradient steps on this system,
        preconditioned by the factorisation of the plain system ``J^T J + diag(M)`` and started
        from its step (an inexact smoothed step for the price of one plain factorisation);
        else a factorisation of the smoothed normal equations."""
        c = max(self.mu, self.floor) * self.s.smooth_weight * d_mean
        L = self.s.smooth
        if self.s.smooth_cg > 0 and not self.cg_failed:
            self.cg_used = True
            dx0 = self.stepper.step(J, M, g, _mask(self.keep, J))
            f = self.stepper._prec
            if f is not None and bool(np.all(np.isfinite(dx0))):
                Minv = 1.0 / M
                JT = J.T
                if J.shape[0] < J.shape[1]:  # the push-through form: f solves I + J M^-1 J^T
                    def prec(v: np.ndarray) -> np.ndarray:
                        u = Minv * v
                        return u - Minv * (JT @ f(J @ u))
                else:
                    prec = f
                n = g.shape[0]
                op = spla.LinearOperator((n, n), dtype=np.float64,
                                         matvec=lambda v: JT @ (J @ v) + M * v + c * (L @ v))
                pre = spla.LinearOperator((n, n), dtype=np.float64, matvec=prec)
                dx, _ = spla.cg(op, -g, x0=dx0, rtol=1e-3, atol=0.0,
                                maxiter=self.s.smooth_cg, M=pre)
                return dx
        from checker_cad.solve.linsolve import _normals_first, factor_spd

        A = (J.T @ J + sp.diags(M) + c * L).tocsr()
        A.sort_indices()
        nb, chol = self.stepper.n_block, self.stepper._chol
        f = None
        if nb > 0 and chol is not None:
            # with white-face normals: CHOLMOD eliminates them first (as the plain steps)
            p = A.shape[0] - nb
            f = chol.factor(A, symmetric_csr=True, ordering=lambda C: _normals_first(C, p))
        if f is None:
            f = factor_spd(A, chol, symmetric_csr=True)
        self.stepper.n_factor += 1
        return np.full_like(g, np.nan) if f is None else f(-g)

    def try_step(self, dx: np.ndarray, cost: float) -> _Trial:
        """A failed full step is retried shorter along the same direction (cheap: no new
        factorisation) before the damping is raised."""
        if not bool(np.all(np.isfinite(dx))):
            return _Trial(False)
        dw, dwr, c_id = self.ident
        r = self.r
        Jdx = self.J @ dx
        free = self.problem.free_idx
        trial = _Trial(False)
        sg = self.s.smooth_guard
        if self.smoothed and sg is not None:
            x_full = self.x.copy()
            x_full[free] += dx
            if not sg(x_full):
                return _Trial(False, sliver=True)
        # a plain step of a run with a sliver guard is bounded by it too (retried shorter,
        # then damped): plain steps right after the smoothed ones made parallel diagonals
        guards = [g for g in (self.s.guard, None if self.smoothed else sg) if g is not None]
        for alpha in (1.0, 0.5, 0.25):
            step = alpha * dx
            x_new = self.x.copy()
            x_new[free] += step
            cost_new = self.problem.trial_cost(x_new)
            lin = r + alpha * Jdx
            model = (dot(lin, lin) + c_id + 2.0 * dot(step, dwr) + dot(dw * step, step))
            pred = cost - model
            ok = math.isfinite(cost_new)
            if ok and not all(g(x_new) for g in guards):
                ok = False  # e.g. the step would flip a face: retry with more damping
            trial = _Trial(ok, x_new, cost_new, pred, step, False)
            if ok and pred > 0 and cost_new < cost and (cost - cost_new) / pred > 1e-4:
                trial.backtracked = alpha < 1.0
                break
        return trial

    def accept(self, t: _Trial, rho: float, use_chord: bool) -> bool:
        """Move to an accepted step: damping, soft weights, new evaluation and figures.
        False when the new energy is not finite (diverged)."""
        assert t.x_new is not None
        s = self.s
        self.x = t.x_new
        self.accepted += 1
        self.rejections = 0
        if use_chord:
            pass  # the damping of the reused factorisation stays in force
        elif t.backtracked:
            self.mu *= 2.0
        else:
            floor = s.mu_shrink
            if s.mu_shrink_hard is not None and not self.soft_left():
                floor = s.mu_shrink_hard
            self.mu = max(s.mu_min, self.mu * max(floor, 1.0 - (2.0 * rho - 1.0) ** 3))
        self.nu = 2.0
        if s.near is None:
            self.decay_soft(self.figs)
        self.problem.refresh(self.x)
        for g in (s.guard, s.smooth_guard):
            update = getattr(g, "update", None)
            if update is not None:
                update(self.x)  # a guard with per-iterate bounds (the barrier guard)
        if s.near is not None:
            # the pull fades by the figures of the iterate the step reached, not of the one it
            # left (a step later: the 10k-quad jittered saddle took one step more)
            self.decay_soft(self.measure(self.x))
        self.reduced()
        self.figs = self.measure(self.x)
        if self.release():
            self.reduced()
        self.ident = self.problem.identity_part(self.x)
        if not math.isfinite(self.figs["merit"]):
            return False
        key = _rank(self.figs, self.cos_in)
        if key < self.best_key:
            self.best_x, self.best_key, self.best_figs = self.x.copy(), key, self.figs
        self.merits.append(self.figs["merit"])
        return True

    def decay_soft(self, figs: dict[str, float]) -> None:
        """The soft weights times ``decay`` (``near_decay`` once ``near(figs)``)."""
        changed = False
        decay = self.s.decay
        if self.s.near is not None and self.s.near(figs):
            decay = min(decay, self.s.near_decay)
        for k in self.w_soft:
            if self.w_soft[k] > 0.0:
                self.w_soft[k] *= decay
                if self.w_soft[k] < self.s.soft_cutoff * self.soft0[k]:
                    self.w_soft[k] = 0.0
                changed = True
        if changed:
            self.problem.set_weights(self.w_soft)

    def iterate(self) -> bool:
        """One LM step; True when the run stops (``status`` set)."""
        s = self.s
        r = self.r
        cost = dot(r, r) + self.ident[2]
        g = self.J.T @ r + self.ident[1]
        t0 = time.perf_counter()
        self.cg_used = self.smoothed = False
        dx, use_chord = self.direction(g)
        self.solve_s += time.perf_counter() - t0
        t = self.try_step(dx, cost)
        rho = (cost - t.cost_new) / t.pred if (t.ok and t.pred > 0 and t.cost_new < cost) else -1.0
        step_ok = t.ok and rho > 1e-4
        # Shamanskii-type alternation: after a fresh, well-predicted step (rho > 0.5) with the
        # soft regularisers gone (they change the matrix by x decay per step), the next step
        # reuses its factorisation; a chord step that fails costs no damping, the next step
        # is then a fresh one from the same point
        self.chord_next = (s.chord and step_ok and not use_chord and rho > 0.5
                           and float(np.max(np.abs(t.step), initial=0.0)) < CHORD_MAX_STEP
                           and not self.soft_left())
        if step_ok:
            if not self.accept(t, rho, use_chord):
                self.status = Status.DIVERGED
                self.record(self.mu)
                return True
        elif t.sliver:
            # more smoothing, not more damping: a damped step of the same shape still makes
            # the sliver, only more slowly
            self.rejections += 1
            self.floor = max(self.floor * s.smooth_floor_grow, s.smooth_floor, self.mu)
        elif not use_chord:
            self.cg_failed = self.cg_failed or self.cg_used
            self.rejections += 1
            self.mu *= self.nu
            self.nu *= 2.0
        self.record(self.mu)
        return self.stopped(step_ok)

    def stopped(self, step_ok: bool) -> bool:
        """The stopping tests after a step (see ``optimize``); sets ``status``."""
        s = self.s
        if s.callback is not None:
            try:
                stop = s.callback(IterationInfo(self.it, step_ok, self.x,
                                                dict(self.figs, mu=self.mu)))
            except StopIteration:
                stop = True
            if stop:
                self.status = Status.CALLBACK
                return True
        if self.converged(self.figs):
            self.status = Status.CONVERGED
            return True
        if s.time_limit is not None and time.perf_counter() - self.t_begin > s.time_limit:
            self.status = Status.TIME_LIMIT
            return True
        w_left = self.soft_left()
        if self.mu > s.mu_max or self.rejections >= s.max_rejections:
            # no step reduces the energy: with the regularisers gone this is a stationary
            # point with residual, i.e. the hard targets conflict
            self.status = Status.STALLED if w_left else Status.CONFLICT
            return True
        if step_ok and not w_left and len(self.merits) > s.stall_window:
            old = self.merits[-s.stall_window - 1]
            if old - self.merits[-1] <= s.stall_rtol * max(old, 1e-300) + 1e-300:
                self.status = Status.CONFLICT
                return True
        return False

    def run(self) -> LMOutcome:
        if self.start():
            return LMOutcome(self.x, Status.CONVERGED, STATUS_MESSAGES[Status.CONVERGED], 0, 0,
                             self.history, self.figs)
        for self.it in range(1, self.s.max_iter + 1):
            if self.iterate():
                break
        x, figs = self.x, self.figs
        if self.status != Status.CONVERGED and self.best_key < _rank(figs, self.cos_in):
            x, figs = self.best_x, self.best_figs
        if not np.all(np.isfinite(x)):  # never hand back NaN geometry
            x, figs = self.best_x, self.best_figs
        message = STATUS_MESSAGES[self.status]
        if (self.status in (Status.MAX_ITER, Status.STALLED, Status.CONFLICT)
                and self.accepted > 0 and np.array_equal(x, self.x_start)):
            # accepted steps that end where they began move nothing: a stall, not "N
            # iterations" (issue 15: a planar run returning its input bit for bit); a run
            # stopped from outside (time limit, callback) keeps its own status
            self.status = Status.STALLED
            message = (f"stalled: {self.accepted} of {self.it} steps were accepted but none "
                       "improved on the input (flipped quads or a worse max |cos| than the "
                       "input ranks every iterate below it): the input is returned unchanged")
        log.info("LM: status %d after %d steps (%d accepted)", self.status, self.it,
                 self.accepted)
        st = self.stepper
        return LMOutcome(x, self.status, message, self.it, self.accepted,
                         self.history, figs, self.solve_s, st.n_factor, st.n_reused,
                         self.n_chord, st.backend)

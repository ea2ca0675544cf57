"""Validation and assembly of an :func:`~checker_cad.solve.optimize` run from :data:`TERMS`.

:func:`validate` checks the keywords against the registry and returns the weights, the
tolerances and the options; :func:`assemble` scales the input, builds the
:class:`~checker_cad.solve.residuals.base.TermContext`, lets every registered term prepare and
build itself, and returns an :class:`Assembly`: the :class:`Problem`, the start point, and the
figures (:class:`Figures`) and stopping test (:class:`Below`) that :func:`run_lm` uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from checker_cad.errors import SolverError
from checker_cad.solve.inputs import (
    check_diagonals,
    fixed_mask,
    mean_edge_length,
    quad_normals,
    resolve_reference,
)
from checker_cad.solve.problem import Problem
from checker_cad.solve.registry import TERMS, UnknownTermError, term_keywords, weight_keyword
from checker_cad.solve.residuals.base import Layout, Term, TermContext
from checker_cad.solve.residuals.orth import OrientTerm
from checker_cad.solve.residuals.planar import initial_normals
from checker_cad.solve.residuals.stars import boundary_corners, boundary_edges

__all__ = ["Assembly", "Below", "Figures", "TermChoice", "assemble", "validate"]

BOUNDARY_MODES = ("free", "slide", "fixed")


def check_weight(name: str, w: Any) -> float:
    """``float(w)``, which must be finite and >= 0."""
    w = float(w)
    if not (math.isfinite(w) and w >= 0):
        raise SolverError(f"weight {name}={w!r} must be finite and >= 0")
    return w


@dataclass(frozen=True)
class TermChoice:
    """The validated keywords of a run: weight per term key, tolerance per figure, options."""

    weights: dict[str, float]
    tolerances: dict[str, float]
    options: dict[str, Any]


def validate(given: dict[str, Any], n_faces: int) -> TermChoice:
    """Check the term keywords of ``optimize`` against :data:`TERMS`.

    Raises
    ------
    UnknownTermError
        A keyword that no registered term declares (also a ``TypeError``-like misuse).
    SolverError
        A weight that is negative or not finite, a negative tolerance, a bad option.
    TargetError
        An unreachable target (from the terms' ``check_options``).
    """
    known = term_keywords()
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise UnknownTermError(
            f"optimize() got an unexpected keyword {unknown[0]!r}: the registered terms take "
            f"{', '.join(sorted(known))}", name=unknown[0], known=tuple(sorted(known)))
    values = {**known, **given}
    weights: dict[str, float] = {}
    for key, cls in TERMS.items():
        kw = weight_keyword(cls)
        raw = values[kw] if kw is not None else cls.default_weight
        raw = cls.resolve_weight(raw, values)
        weights[key] = check_weight(kw or key, raw)
    tolerances: dict[str, float] = {}
    for cls in TERMS.values():
        if cls.tolerance is not None:
            tol = float(values[cls.tolerance])
            if not tol >= 0:
                raise SolverError("tolerances must be >= 0")
            tolerances[cls.tolerance] = tol
    options = {k: values[k] for cls in TERMS.values() for k in cls.options}
    for cls in TERMS.values():
        cls.check_options(options, n_faces)
    return TermChoice(weights, tolerances, options)


@dataclass
class Assembly:
    """A run ready for :func:`run_lm` (scaled units) and what its report needs.

    Attributes
    ----------
    ctx : TermContext
    V_in : (n, 3) float64
        The input, in its units.
    mesh : QuadMesh or None
    choice : TermChoice
    terms : list of Term
        The built terms, in the problem's row order.
    hard : dict of str to float
        Weight of every hard term by name.
    soft : dict of str to float
        Initial weight of every soft term by name (decayed by the solver).
    figure_terms : list of Term classes
        The registered terms whose figure is measured, in registry order.
    problem : Problem
    x0 : (n_vars,) float64
        The start: ``X0`` and the initial normals of the white faces.
    """

    ctx: TermContext
    V_in: np.ndarray
    mesh: Any
    choice: TermChoice
    terms: list[Term]
    hard: dict[str, float]
    soft: dict[str, float]
    figure_terms: list[type[Term]]
    problem: Problem
    x0: np.ndarray
    free: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, bool))

    @property
    def F(self) -> np.ndarray:
        return self.ctx.F

    @property
    def layout(self) -> Layout:
        return self.problem.layout

    @property
    def n_normals(self) -> int:
        return self.ctx.n_normals

    @property
    def limits(self) -> dict[str, float]:
        """The stopping test: figure -> tolerance, for the measured figures with one."""
        return {cls.figure: self.choice.tolerances[cls.tolerance]  # type: ignore[misc]
                for cls in self.figure_terms if cls.tolerance is not None}

    def figures_of(self, V_out: np.ndarray, Xs: np.ndarray) -> dict[str, float]:
        """Every measured figure of the result, by name (registry order)."""
        out: dict[str, float] = {}
        for cls in self.figure_terms:
            out.update(cls.report_figures(self.ctx, V_out, Xs))
        return out


def _context(V_in: np.ndarray, F: np.ndarray, choice: TermChoice, *, reference: Any,
             fixed: Any, boundary: str) -> TermContext:
    """The scaled input, the fixed vertices and the boundary (the terms' common data)."""
    if boundary not in BOUNDARY_MODES:
        raise SolverError(f"unknown boundary mode {boundary!r}: expected one of "
                          f"{BOUNDARY_MODES}")
    check_diagonals(V_in, F)
    projector = resolve_reference(reference, V_in, F)
    n = V_in.shape[0]
    center = V_in.mean(axis=0)
    scale = mean_edge_length(V_in, F)
    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    b_edges, b_mask = boundary_edges(F)
    b_mask = np.pad(b_mask, (0, n - b_mask.shape[0]))
    fixed_v = fixed_mask(fixed, n)
    if boundary == "fixed":
        fixed_v |= b_mask
    elif boundary == "slide":
        fixed_v[boundary_corners(V_in, F)] = True  # corners cannot slide along one line
    return TermContext(F=F, X0=(V_in - center) / scale, scale=scale, center=center, used=used,
                       fixed=fixed_v, boundary=boundary, boundary_edges=b_edges,
                       boundary_mask=b_mask, projector=projector,
                       options=dict(choice.options), weights=dict(choice.weights))


def assemble(V_in: np.ndarray, F: np.ndarray, mesh: Any, choice: TermChoice, *,
             reference: Any = None, fixed: Any = None, boundary: str = "free") -> Assembly:
    """Build the problem of a run: context, then ``prepare`` and ``build`` of every
    registered term in registry order (see :mod:`checker_cad.solve.registry`)."""
    ctx = _context(V_in, F, choice, reference=reference, fixed=fixed, boundary=boundary)
    for key, cls in TERMS.items():
        cls.prepare(ctx, choice.weights[key])
    terms: list[Term] = []
    hard: dict[str, float] = {}
    soft: dict[str, float] = {}
    figure_terms: list[type[Term]] = []
    for key, cls in TERMS.items():
        w = choice.weights[key]
        if cls.enabled(ctx, w):
            for term in cls.build(ctx, w):
                terms.append(term)
                (hard if term.hard else soft)[term.name] = w
        if cls.figure is not None and cls.figure_active(ctx, w):
            figure_terms.append(cls)
    n_normals = ctx.n_normals
    free = np.concatenate([np.repeat(~ctx.fixed & ctx.used, 3),
                           np.ones(3 * n_normals, dtype=bool)])
    problem = Problem(ctx.layout, terms, {**hard, **soft}, free)
    x0 = ctx.X0.ravel()
    if n_normals:
        assert ctx.white is not None
        x0 = np.concatenate([x0, initial_normals(ctx.X0, ctx.white.poly).ravel()])
    return Assembly(ctx, V_in, mesh, choice, terms, hard, soft, figure_terms, problem, x0, free)


class Figures:
    """The figures of an iterate, ``x -> dict`` (the ``measure`` of :func:`run_lm`).

    The energy of every term, ``n_flipped`` (quads flipped against the input), every measured
    term figure, ``merit`` (the weighted hard energy; inf when a figure is not finite) and
    ``total`` (the weighted energy). ``last_cos`` keeps the last ``max_abs_cos``.
    """

    def __init__(self, asm: Assembly) -> None:
        self.asm = asm
        self.names = [t.name for t in asm.terms]
        self.orient = next((t for t in asm.terms if isinstance(t, OrientTerm)), None)
        self.n0 = quad_normals(asm.ctx.X0, asm.F)  # flips counted as in the report
        self.last_cos = math.inf

    def __call__(self, x: np.ndarray) -> dict[str, float]:
        asm, problem = self.asm, self.asm.problem
        Vx, _ = asm.layout.split(x)
        en = problem.energies(x)
        figs = {k: en[k] for k in self.names}
        if self.orient is not None:
            # s_k <= 0 (a flip against the input) <=> the hinge residual s_k - tau <= -tau: the
            # same sign test as quad_normals . n0, read off the evaluated residuals
            r_or = problem.term_residual(self.orient, x)
            figs["n_flipped"] = float(np.count_nonzero(r_or <= -self.orient.tau))
        else:
            figs["n_flipped"] = float(np.count_nonzero(
                np.einsum("ij,ij->i", quad_normals(Vx, asm.F), self.n0) <= 0.0))
        for cls in asm.figure_terms:
            figs[cls.figure] = cls.figure_value(asm.ctx, Vx)  # type: ignore[index]
        self.last_cos = figs.get("max_abs_cos", math.inf)
        figs["merit"] = sum(w * en[k] for k, w in asm.hard.items())
        figs["total"] = sum(problem.weights[k] * en[k] for k in self.names)
        if not all(math.isfinite(v) for v in figs.values()):
            figs["merit"] = math.inf
        return figs


class Below:
    """``figures -> bool``: every figure named in ``limits`` is at most its limit (absent
    figures count as 0)."""

    def __init__(self, limits: dict[str, float]) -> None:
        self.limits = dict(limits)

    def __call__(self, figs: dict[str, float]) -> bool:
        return all(figs.get(k, 0.0) <= tol for k, tol in self.limits.items())

"""The term registry (solve/registry.py): a new energy term is one class and one line."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.errors import SolverError
from checker_cad.solve import TERMS, UnknownTermError, optimize, register_term
from checker_cad.solve.problem import Problem
from checker_cad.solve.registry import term_keywords, weight_keyword
from checker_cad.solve.residuals.base import Layout, Term, TermContext
from checker_cad.solve.residuals.orth import OrthTerm


class ToyTerm(Term):
    """Rows ``z_i`` (solver units: about the centroid) for every moving vertex: flattens the
    mesh onto the horizontal plane through its centroid."""

    name = key = "toy"
    hard = True
    figure = "max_toy_height"
    tolerance = "tol_toy"
    tolerance_default = 1e-9

    def __init__(self, vertices: np.ndarray) -> None:
        self.vertices = np.asarray(vertices, dtype=np.int64)
        self.n_rows = int(self.vertices.shape[0])
        self.rows = np.arange(self.n_rows, dtype=np.int64)
        self.cols = 3 * self.vertices + 2

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        return [cls(ctx.moving)]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        return float(np.abs(V[ctx.moving, 2]).max())

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return V[self.vertices, 2].copy(), np.ones(self.n_rows)


@pytest.fixture
def bumped(grid):
    return grid(6, 5, amp=0.2, bump=0.8, seed=3)


def test_a_toy_term_is_one_class_and_one_registry_line(bumped, monkeypatch):
    V, F = bumped
    plain = optimize(V, F)
    monkeypatch.setitem(TERMS, ToyTerm.key, ToyTerm)  # the one registry line
    res = optimize(V, F, toy=1.0)
    assert plain.success and res.success
    # the toy term changed the result: the mesh is flat now, the plain run kept its bump
    z_plain = np.ptp(plain.V[:, 2])
    z_toy = np.ptp(res.V[:, 2])
    assert z_plain > 0.5 and z_toy < 1e-6 * z_plain
    # it was weighted, measured every step, and its figure met its tolerance to converge
    assert res.history["toy"][0] > 0 and res.history["toy"][-1] < 1e-12
    assert len(res.history["max_toy_height"]) == res.iterations + 1
    assert res.extra["max_toy_height"] <= 1e-9
    assert res.max_abs_cos <= 1e-12  # E_orth still converged


def test_the_toy_tolerance_drives_convergence(bumped, monkeypatch):
    class Stubborn(ToyTerm):
        """A figure that never falls: the run converges only when its tolerance allows it."""

        @classmethod
        def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
            return 0.5

    V, F = bumped
    monkeypatch.setitem(TERMS, Stubborn.key, Stubborn)
    stuck = optimize(V, F, toy=1.0, max_iter=15)
    loose = optimize(V, F, toy=1.0, tol_toy=0.5, max_iter=15)
    assert not stuck.success and stuck.extra["max_toy_height"] == 0.5
    assert stuck.max_abs_cos <= 1e-12  # everything else was met
    assert loose.success and loose.iterations < stuck.iterations


def test_without_its_weight_the_toy_term_is_not_built(bumped, monkeypatch):
    V, F = bumped
    monkeypatch.setitem(TERMS, ToyTerm.key, ToyTerm)
    res = optimize(V, F)  # default weight 0
    assert "toy" not in res.history and "max_toy_height" not in res.extra
    np.testing.assert_array_equal(res.V, optimize(V, F, toy=0.0).V)


def test_unknown_keyword_raises_a_specific_error(bumped):
    V, F = bumped
    with pytest.raises(UnknownTermError, match="toy") as info:
        optimize(V, F, toy=1.0)  # not registered here
    assert isinstance(info.value, SolverError) and info.value.name == "toy"
    assert "orth" in info.value.known and "tol_cos" in info.value.known


def test_set_weights_with_an_unknown_name_raises(bumped):
    V, F = bumped
    n = V.shape[0]
    prob = Problem(Layout(n, np.zeros(0, dtype=np.int64)), [OrthTerm(F)], {"orth": 1.0},
                   np.ones(3 * n, dtype=bool))
    with pytest.raises(UnknownTermError, match="'planar' is no term") as info:
        prob.set_weights({"orth": 2.0, "planar": 1.0})
    assert info.value.known == ("orth",)
    assert prob.weights == {"orth": 1.0}  # nothing was changed
    prob.set_weights({"orth": 2.0})
    assert prob.weights == {"orth": 2.0}


def test_register_term_refuses_clashing_keywords(monkeypatch):
    monkeypatch.setattr("checker_cad.solve.registry.TERMS", dict(TERMS))

    class Clash(ToyTerm):
        key = "clash"
        tolerance = "tol_cos"  # declared by E_orth with another default
        tolerance_default = 1e-3

    class NoKey(ToyTerm):
        key = None

    with pytest.raises(SolverError, match="tol_cos"):
        register_term(Clash)
    with pytest.raises(SolverError, match="no registry key"):
        register_term(NoKey)
    from checker_cad.solve import registry

    assert register_term(ToyTerm) is ToyTerm and registry.TERMS["toy"] is ToyTerm
    assert "toy" not in TERMS  # the package's table is untouched (monkeypatched copy)


def test_the_built_in_terms_declare_their_keywords():
    kw = term_keywords()
    assert list(TERMS) == ["orth", "orient", "diagonal", "aspect_guard", "ratio", "congruent",
                           "planar", "slide", "curve_slide", "close", "fair"]
    assert all(cls.key == key for key, cls in TERMS.items())
    assert kw["orth"] == 1.0 and kw["tol_cos"] == 1e-12 and kw["tol_planarity"] == 1e-8
    assert kw["ratio_weight"] == 1.0 and kw["ratio"] is None and kw["min_diagonal"] == 0.1
    assert kw["aspect_limit"] == 0.0 and kw["tol_aspect"] == 1e-9  # the aspect guard: off
    assert kw["close"] is None  # resolved per run: 1.0 with planar white faces, else 1e-2
    assert kw["boundary_curve"] is None  # the exact-curve slide: off
    assert weight_keyword(TERMS["ratio"]) == "ratio_weight"
    assert weight_keyword(TERMS["diagonal"]) is None and weight_keyword(TERMS["slide"]) is None
    # every figure with a tolerance is in the stopping test of a run that measures it
    for cls in TERMS.values():
        assert (cls.figure is None) == (cls.tolerance is None)


def test_a_term_declared_without_build_or_figure_value_is_refused_at_definition():
    """A registry term that cannot be built, or declares a figure it cannot measure, is a
    TypeError when its class is defined, not a failure deep inside an optimisation."""
    from checker_cad.solve.residuals.base import Term

    with pytest.raises(TypeError, match="no build"):
        class NoBuild(Term):  # noqa: F841
            key = "no_build"
    with pytest.raises(TypeError, match="no figure_value"):
        class NoFigure(Term):  # noqa: F841
            key = "no_figure"
            figure = "max_nothing"

            @classmethod
            def build(cls, ctx, weight):
                return []

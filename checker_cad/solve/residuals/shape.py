"""Shape terms of the black rectangles: E_ratio (paper Eq. 2), congruence and fairness."""

from __future__ import annotations

import numpy as np

from checker_cad.errors import SolverError
from checker_cad.solve.inputs import resolve_ratio
from checker_cad.solve.residuals.base import Term, TermContext, hinge_values, vertex_cols
from checker_cad.solve.residuals.stars import Stars

__all__ = ["RatioTerm", "AspectGuardTerm", "cut_diagonal_ratio", "CongruenceTerm", "FairTerm", "diagonal_ratio"]


def diagonal_ratio(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``|v0 - v2| / |v1 - v3|`` per quad, ``(m,)``."""
    return np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1) / np.linalg.norm(
        V[F[:, 1]] - V[F[:, 3]], axis=1
    )


class RatioTerm(Term):
    """Rows ``|d1|^2 - r_k^2 |d2|^2`` with ``d1 = v0 - v2``, ``d2 = v1 - v3`` (Eq. 2).

    Parameters
    ----------
    F : (m, 4) int64
    target : (m,) float64
        Target ratio ``|d1| / |d2| > 0`` per quad.
    """

    name = "ratio"
    hard = True
    key = "ratio"
    weight_option = "ratio_weight"  # ``ratio`` is the target
    default_weight = 1.0
    figure = "max_ratio_error"
    figure_units = "input"
    tolerance = "tol_ratio"
    tolerance_default = 1e-8
    options = {"ratio": None, "face_types": None}

    @classmethod
    def check_options(cls, options: dict, n_faces: int) -> None:
        # the resolved target replaces the number / array / mapping given
        options["_target_ratio"] = resolve_ratio(options["ratio"], options["face_types"],
                                                 n_faces)

    @classmethod
    def prepare(cls, ctx: TermContext, weight: float) -> None:
        ctx.target_ratio = ctx.options["_target_ratio"]

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return ctx.target_ratio is not None and weight > 0

    @classmethod
    def figure_active(cls, ctx: TermContext, weight: float) -> bool:
        return ctx.target_ratio is not None  # measured (and tested) even at weight 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        assert ctx.target_ratio is not None
        return [cls(ctx.F, ctx.target_ratio)]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        t = ctx.target_ratio
        return float(np.max(np.abs(diagonal_ratio(V, ctx.F) - t) / t))

    def __init__(self, F: np.ndarray, target: np.ndarray) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        self.r2 = np.asarray(target, dtype=np.float64) ** 2
        m = self.F.shape[0]
        self.n_rows = m
        self.cols = vertex_cols(self.F).reshape(m, 12).ravel()
        self.rows = np.repeat(np.arange(m, dtype=np.int64), 12)

    def _d(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F = self.F
        return V[F[:, 0]] - V[F[:, 2]], V[F[:, 1]] - V[F[:, 3]]

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        d1, d2 = self._d(V)
        return np.einsum("ij,ij->i", d1, d1) - self.r2 * np.einsum("ij,ij->i", d2, d2)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d1, d2 = self._d(V)
        r = np.einsum("ij,ij->i", d1, d1) - self.r2 * np.einsum("ij,ij->i", d2, d2)
        g1 = 2.0 * d1
        g2 = -2.0 * self.r2[:, None] * d2
        return r, np.stack([g1, g2, -g1, -g2], axis=1).ravel()


class AspectGuardTerm(Term):
    """Log-hinge ``r = min(0, 2 ln A - |ln(|d1|^2 / |d2|^2)|)``: one row per quad.

    ``d1 = v0 - v2`` and ``d2 = v1 - v3`` are the quad's diagonals and ``A`` the largest
    admissible diagonal ratio (``aspect_limit``), the black rectangle's aspect at
    ``lam = 0.5`` once the diagonals are orthogonal. The term is zero while every quad's
    longer diagonal is at most ``A`` times its shorter one (so it never competes with the
    other hard terms there) and holds the rectangles within that aspect otherwise, in any
    unit (a ratio of lengths). 0 (default) disables it.

    ``aspect_inset`` ``g >= 0`` (a length, default 0) holds the plates as cut instead: the
    rectangle's sides ``|d1| / 2``, ``|d2| / 2`` each less the joint gap ``g`` (the kit insets
    every edge by ``g / 2``), i.e. ``|d| - 2 g`` in place of ``|d|`` in the ratio above, so
    ``(|d1| - 2 g) / (|d2| - 2 g) <= A`` per quad (a tighter limit on the smaller quads).

    Parameters
    ----------
    F : (m, 4) int64
    limit : float
        ``A > 1``.
    inset : float
        ``g >= 0``.
    """

    name = "aspect"
    hard = True
    key = "aspect_guard"
    weight_option = None  # weight 1, switched by aspect_limit
    default_weight = 1.0
    options = {"aspect_limit": 0.0, "aspect_inset": 0.0}
    #: ``max(0, largest diagonal ratio / A - 1)``: converged needs it at most ``tol_aspect``
    #: (a run that starts converged otherwise would not step at all: the hinge has no figure)
    figure = "aspect_excess"
    tolerance = "tol_aspect"
    tolerance_default = 1e-9

    #: a hinge: most rows are zero; ``evaluate_active`` gives the others (12 entries per row)
    hinge = True
    width = 12

    @classmethod
    def check_options(cls, options: dict, n_faces: int) -> None:
        a = float(options["aspect_limit"])
        if not (np.isfinite(a) and (a == 0.0 or a > 1.0)):
            raise SolverError(f"aspect_limit={a!r} must be > 1 (0 disables the aspect guard)")
        options["aspect_limit"] = a
        g = float(options["aspect_inset"] or 0.0)
        if not (np.isfinite(g) and g >= 0.0):
            raise SolverError(f"aspect_inset={g!r} must be a length >= 0")
        options["aspect_inset"] = g

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return ctx.options["aspect_limit"] > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        # the solver's units are the input's / ctx.scale (its mean edge)
        return [cls(ctx.F, ctx.options["aspect_limit"], ctx.options["aspect_inset"] / ctx.scale)]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        r = cut_diagonal_ratio(V, ctx.F, ctx.options["aspect_inset"] / ctx.scale)  # scaled V
        worst = float(np.max(np.maximum(r, 1.0 / r))) if r.size else 1.0
        return max(worst / float(ctx.options["aspect_limit"]) - 1.0, 0.0)

    @classmethod
    def shortfall(cls, report: dict[str, float], tol: float, figures: dict[str, float]
                  ) -> str | None:
        if figures.get("aspect_excess", 0.0) > tol:
            return (f"black aspect {figures['aspect_excess']:.2e} over the aspect guard "
                    "(aspect_limit)")
        return None

    def __init__(self, F: np.ndarray, limit: float, inset: float = 0.0) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        m = self.F.shape[0]
        self.bound = 2.0 * float(np.log(limit))
        self.c = 2.0 * float(inset)  # each diagonal's loss: its two half-sides lose g / 2
        self.n_rows = m
        # columns per row: v0, v2 (d1 = v0 - v2), v1, v3 (d2 = v1 - v3)
        self.cols = vertex_cols(self.F[:, [0, 2, 1, 3]]).reshape(m, 12).ravel()
        self.rows = np.repeat(np.arange(m, dtype=np.int64), 12)

    def _s(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        F = self.F
        d1, d2 = V[F[:, 0]] - V[F[:, 2]], V[F[:, 1]] - V[F[:, 3]]
        L1, L2 = np.linalg.norm(d1, axis=1), np.linalg.norm(d2, axis=1)
        u1, u2 = _cut(L1, self.c), _cut(L2, self.c)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = 2.0 * (np.log(u1) - np.log(u2))
        # d s / d d = 2 d / (|d| (|d| - c)): the q of the inset-free form, |d|^2, at c = 0
        return s, d1, d2, L1 * u1, L2 * u2

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        s = self._s(V)[0]
        return np.minimum(self.bound - np.abs(s), 0.0)

    def evaluate_active(self, V: np.ndarray, N: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residuals ``(m,)``, the rows over the limit ``act (k,)`` and their Jacobian values
        ``(k, 12)``."""
        s, d1, d2, q1, q2 = self._s(V)
        r = np.minimum(self.bound - np.abs(s), 0.0)
        act = np.flatnonzero(r < 0.0)
        sg = np.sign(s[act])[:, None]
        g1 = -sg * 2.0 * d1[act] / q1[act, None]  # d r / d d1
        g2 = sg * 2.0 * d2[act] / q2[act, None]  # d r / d d2
        return r, act, np.concatenate([g1, -g1, g2, -g2], axis=1)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, act, v = self.evaluate_active(V, N)
        return r, hinge_values(r.shape[0], self.width, act, v)


def _cut(L: np.ndarray, c: float) -> np.ndarray:
    """Diagonal lengths ``(m,)`` less the inset ``c``, kept positive (a plate narrower than
    its joints counts as a very long one)."""
    return L - c if c == 0.0 else np.maximum(L - c, 1e-9 * L + 1e-300)


def cut_diagonal_ratio(V: np.ndarray, F: np.ndarray, inset: float = 0.0) -> np.ndarray:
    """Larger over smaller diagonal per quad ``(m,)``, each less ``2 x inset``: the black
    plate's aspect as cut with the joint gap ``inset`` (:class:`AspectGuardTerm`)."""
    L1 = np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1)
    L2 = np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1)
    c = 2.0 * float(inset)
    r = _cut(L1, c) / _cut(L2, c)
    return np.maximum(r, 1.0 / r)


class CongruenceTerm(Term):
    """Rows ``|d1_k|^2 - a_t`` and ``|d2_k|^2 - b_t``: all rectangles of a type congruent.

    ``a_t``, ``b_t`` are the mean squared diagonal lengths of type ``t``, refreshed at every
    accepted iterate (held constant within a step).

    Parameters
    ----------
    F : (m, 4) int64
    types : (m,) int64
        Rectangle type of every quad (0..T-1).
    """

    name = "congruent"
    hard = True
    key = "congruent"
    figure = "max_congruence_error"
    tolerance = "tol_ratio"
    tolerance_default = 1e-8
    options = {"face_types": None}

    @classmethod
    def prepare(cls, ctx: TermContext, weight: float) -> None:
        if weight <= 0:
            return
        m = ctx.n_faces
        ft = ctx.options["face_types"]
        types = np.zeros(m, dtype=np.int64) if ft is None else np.asarray(ft)
        if types.shape[0] != m:
            raise SolverError(f"face_types has {types.shape[0]} entries, expected {m}")
        ctx.state["congruence_types"] = types

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        term = cls(ctx.F, ctx.state["congruence_types"])
        ctx.state["congruence_term"] = term
        return [term]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        return ctx.state["congruence_term"].max_error(V)

    def __init__(self, F: np.ndarray, types: np.ndarray) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        _, self.types = np.unique(np.asarray(types), return_inverse=True)
        self.types = self.types.ravel()
        m = self.F.shape[0]
        self.n_rows = 2 * m
        c = vertex_cols(self.F)  # (m, 4, 3)
        cols1 = np.concatenate([c[:, 0], c[:, 2]], axis=1)
        cols2 = np.concatenate([c[:, 1], c[:, 3]], axis=1)
        self.cols = np.concatenate([cols1, cols2]).ravel()
        self.rows = np.repeat(np.arange(2 * m, dtype=np.int64), 6)
        self.a = np.ones(int(self.types.max()) + 1)
        self.b = np.ones_like(self.a)

    def _sq(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        F = self.F
        d1 = V[F[:, 0]] - V[F[:, 2]]
        d2 = V[F[:, 1]] - V[F[:, 3]]
        return d1, d2, np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        _, _, s1, s2 = self._sq(V)
        cnt = np.bincount(self.types)
        self.a = np.bincount(self.types, weights=s1) / cnt
        self.b = np.bincount(self.types, weights=s2) / cnt

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        _, _, s1, s2 = self._sq(V)
        return np.concatenate([s1 - self.a[self.types], s2 - self.b[self.types]])

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d1, d2, s1, s2 = self._sq(V)
        r = np.concatenate([s1 - self.a[self.types], s2 - self.b[self.types]])
        v1 = np.concatenate([2 * d1, -2 * d1], axis=1)
        v2 = np.concatenate([2 * d2, -2 * d2], axis=1)
        return r, np.concatenate([v1, v2]).ravel()

    def max_error(self, V: np.ndarray) -> float:
        """Max relative deviation of a diagonal length from its type's mean length."""
        _, _, s1, s2 = self._sq(V)
        out = 0.0
        for s in (np.sqrt(s1), np.sqrt(s2)):
            mean = np.bincount(self.types, weights=s) / np.bincount(self.types)
            out = max(out, float(np.max(np.abs(s / mean[self.types] - 1.0))))
        return out


class FairTerm(Term):
    """Second differences ``v_a - 2 v_i + v_b`` along the diagonal-mesh polylines (Fig. 5c).

    Two polylines of the diagonal mesh cross at every interior valence-4 vertex ``i``; ``a, b``
    are the vertices opposite to ``i`` in two opposite quads. Three rows per polyline.
    """

    name = "fair"
    hard = False
    key = "fair"

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return weight > 0 and ctx.stars.center.shape[0] > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        return [cls(ctx.stars)]

    def __init__(self, stars: Stars) -> None:
        c = np.repeat(stars.center, 2)
        p = stars.pairs.reshape(-1, 2)
        self.a, self.i, self.b = p[:, 0], c, p[:, 1]
        k = c.shape[0]
        self.n_rows = 3 * k
        # row (poly, axis): columns a_axis, i_axis, b_axis
        ca, ci, cb = vertex_cols(self.a), vertex_cols(self.i), vertex_cols(self.b)
        self.cols = np.stack([ca, ci, cb], axis=2).ravel()
        self.rows = np.repeat(np.arange(3 * k, dtype=np.int64), 3)
        self._vals = np.tile(np.array([1.0, -2.0, 1.0]), 3 * k)

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return (V[self.a] - 2.0 * V[self.i] + V[self.b]).ravel()

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.residual(V, N), self._vals

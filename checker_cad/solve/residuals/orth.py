"""E_orth (paper Eq. 1): the two diagonals of every control quad are orthogonal."""

from __future__ import annotations

import math

import numpy as np

from checker_cad.errors import SolverError
from checker_cad.solve.residuals.base import Term, TermContext, hinge_values, vertex_cols

__all__ = ["OrthTerm", "OrientTerm", "DiagonalGuardTerm", "diagonal_cos", "diagonal_lengths", "cross",
           "quad_diagonals"]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of ``(k, 3)`` arrays (cheaper than ``np.cross`` for small k)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _diagonals(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``v0 - v2`` and ``v1 - v3``, ``(m, 3)`` each, from one ``np.take`` of the four corners
    (bit-identical to ``V[F[:, 0]] - V[F[:, 2]]``, 2-4x faster at 100k quads: the fancy index
    of a strided column is the slow part)."""
    P = np.take(V, np.ascontiguousarray(F.T), axis=0)  # (4, m, 3)
    D = P[:2] - P[2:]
    return D[0], D[1]


def quad_diagonals(V: np.ndarray, F: np.ndarray, shared: dict | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``d1 = v0 - v2`` and ``d2 = v1 - v3`` of every quad, ``(m, 3)`` each.

    ``shared``: a dict that lives for one evaluation of the problem (see ``Problem``); the
    terms on the same quads then gather them once instead of once each (E_orth and its two
    hinges: a fifth of a 10k-quad E_orth run went into the hinges' residuals).
    """
    if shared is None:
        return _diagonals(V, F)
    key = ("quad_diagonals", id(F))
    d = shared.get(key)
    if d is None:
        d = shared[key] = _diagonals(V, F)
    return d


def diagonal_cos(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed cosine of the angle between the diagonals of each quad.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64

    Returns
    -------
    (m,) float64
        ``d1 . d2 / (|d1| |d2|)`` with ``d1 = v0 - v2`` and ``d2 = v1 - v3``; NaN where a
        diagonal has zero length.
    """
    d1, d2 = _diagonals(V, F)
    den = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.einsum("ij,ij->i", d1, d2) / den


class OrthTerm(Term):
    """Residual ``r_k = (v_k1 - v_k3) . (v_k2 - v_k4)`` per quad ``k`` (one row each).

    Parameters
    ----------
    F : (m, 4) int64
        Control quads.
    """

    name = "orth"
    hard = True
    key = "orth"
    default_weight = 1.0
    figure = "max_abs_cos"
    figure_units = "input"
    tolerance = "tol_cos"
    tolerance_default = 1e-12

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return True  # max |cos| is always measured; orth=0 keeps the rows at weight 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        return [cls(ctx.F, normalized=ctx.invariant)]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        c = np.abs(diagonal_cos(V, ctx.F))
        return float(np.max(c)) if np.all(np.isfinite(c)) else math.inf

    @classmethod
    def report_figures(cls, ctx: TermContext, V_out: np.ndarray, Xs: np.ndarray
                       ) -> dict[str, float]:
        return {"max_abs_cos": float(np.max(np.abs(diagonal_cos(V_out, ctx.F))))}

    @classmethod
    def shortfall(cls, report: dict[str, float], tol: float, figures: dict[str, float]
                  ) -> str | None:
        cos1 = report["max_abs_cos"]
        return f"max|cos| {cos1:.2e} > tol_cos {tol:.0e}" if cos1 > tol else None

    def __init__(self, F: np.ndarray, normalized: bool = False) -> None:
        self.normalized = bool(normalized)
        self.F = np.asarray(F, dtype=np.int64)
        m = self.F.shape[0]
        self.n_rows = m
        # row k: columns of v0, v1, v2, v3 (3 each) -> (m, 12)
        self.cols = vertex_cols(self.F).reshape(m, 12).ravel()
        self.rows = np.repeat(np.arange(m, dtype=np.int64), 12)

    takes_shared = True

    def evaluate(self, V: np.ndarray, N: np.ndarray, shared: dict | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        d1, d2 = quad_diagonals(V, self.F, shared)
        r = np.einsum("ij,ij->i", d1, d2)
        if self.normalized:
            # r = cos = d1.d2 / (a b): dr/dd1 = d2/(ab) - r d1/a^2, dr/dd2 = d1/(ab) - r d2/b^2
            a2 = np.einsum("ij,ij->i", d1, d1)
            b2 = np.einsum("ij,ij->i", d2, d2)
            inv_ab = 1.0 / np.sqrt(a2 * b2)
            r = r * inv_ab
            g1 = d2 * inv_ab[:, None] - (r / a2)[:, None] * d1
            g2 = d1 * inv_ab[:, None] - (r / b2)[:, None] * d2
            return r, np.stack([g1, g2, -g1, -g2], axis=1).ravel()
        # dr/dv0 = d2, dr/dv1 = d1, dr/dv2 = -d2, dr/dv3 = -d1
        vals = np.stack([d2, d1, -d2, -d1], axis=1).ravel()
        return r, vals

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        F = self.F
        d1, d2 = _diagonals(V, F)
        r = np.einsum("ij,ij->i", d1, d2)
        if self.normalized:
            r = r / np.sqrt(np.einsum("ij,ij->i", d1, d1) * np.einsum("ij,ij->i", d2, d2))
        return r


class OrientTerm(Term):
    """Hinge ``r_k = min(0, s_k - tau)`` on the signed area ratio of each quad.

    ``s_k = (d1 x d2) . a_k / |a_k|^2`` with ``d1 = v2 - v0``, ``d2 = v3 - v1`` and ``a_k`` the
    same vector area on the input mesh: ``s_k = 1`` keeps the input's orientation and area,
    ``s_k <= 0`` is a flipped face. The term is zero on every face with ``s_k >= tau``, so it
    never competes with E_orth away from a fold; it pushes quads away from folding over.

    Parameters
    ----------
    V0 : (n, 3) float64
        Reference coordinates (the input, scaled).
    F : (m, 4) int64
    tau : float
        Smallest admissible area ratio.
    """

    name = "orient"
    hard = True
    key = "orient"
    default_weight = 1.0
    #: smallest admissible area ratio of the optimizer's hinge
    TAU = 0.03

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        return [cls(ctx.X0, ctx.F, tau=cls.TAU)]

    def __init__(self, V0: np.ndarray, F: np.ndarray, tau: float = 0.1) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        m = self.F.shape[0]
        a = cross(V0[self.F[:, 2]] - V0[self.F[:, 0]], V0[self.F[:, 3]] - V0[self.F[:, 1]])
        self.a = a / np.einsum("ij,ij->i", a, a)[:, None]
        self.tau = float(tau)
        self.n_rows = m
        self.cols = vertex_cols(self.F).reshape(m, 12).ravel()
        self.rows = np.repeat(np.arange(m, dtype=np.int64), 12)

    def _s(self, V: np.ndarray, shared: dict | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``s``, and ``v0 - v2``, ``v1 - v3`` (the negated ``d1``, ``d2``: the same cross
        product, exactly)."""
        e1, e2 = quad_diagonals(V, self.F, shared)
        s = np.einsum("ij,ij->i", cross(e1, e2), self.a)
        return s, e1, e2

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        s, _, _ = self._s(V)
        return np.minimum(s - self.tau, 0.0)

    #: a hinge: most rows are zero; ``evaluate_active`` gives the others (12 entries per row)
    hinge = True
    width = 12

    takes_shared = True

    def evaluate_active(self, V: np.ndarray, N: np.ndarray, shared: dict | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residuals ``(m,)``, the rows with a non-zero Jacobian row ``act (k,)`` and their
        values ``(k, 12)`` (row-major, aligned with ``rows``/``cols``)."""
        s, e1, e2 = self._s(V, shared)
        # only the (usually few) quads at the limit have a non-zero Jacobian row
        act = np.flatnonzero(s < self.tau)
        # d s / d d1 = d2 x a and d s / d d2 = a x d1 with d1 = -e1, d2 = -e2
        g1 = -cross(e2[act], self.a[act])
        g2 = -cross(self.a[act], e1[act])
        vals = np.stack([-g1, -g2, g1, g2], axis=1).reshape(-1, 12)
        return np.minimum(s - self.tau, 0.0), act, vals

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, act, v = self.evaluate_active(V, N)
        return r, hinge_values(r.shape[0], self.width, act, v)


def diagonal_lengths(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Lengths ``(m, 2)`` of the diagonals ``v0 - v2`` and ``v1 - v3`` of each quad."""
    d1, d2 = _diagonals(V, F)
    return np.stack([np.linalg.norm(d1, axis=1), np.linalg.norm(d2, axis=1)], axis=1)


class DiagonalGuardTerm(Term):
    """Log-hinge ``r = min(0, ln(q / t^2))`` on ``q = |d|^2 / |d^0|^2`` for both diagonals.

    ``d`` is a diagonal of a quad (``v0 - v2`` or ``v1 - v3``), ``d^0`` the same diagonal on
    the input and ``t`` the smallest admissible length fraction. Rows ``2 k`` and ``2 k + 1``
    belong to quad ``k``. The term is zero while every diagonal keeps at least ``t`` of its
    input length, so it never competes with E_orth there; it grows without bound as a
    diagonal collapses (a barrier), which stops E_orth from being met by shrinking one
    diagonal of a quad to nothing (QA F10). Its Jacobian rows are also kept a little above the
    limit (:attr:`BAND`).

    Parameters
    ----------
    V0 : (n, 3) float64
        Reference coordinates (the input, scaled).
    F : (m, 4) int64
    tau : float
        Smallest admissible length of a diagonal relative to its input length, in (0, 1).
    """

    name = "diagonal"
    hard = True
    key = "diagonal"
    weight_option = None  # weight 1, switched by min_diagonal
    default_weight = 1.0
    options = {"min_diagonal": 0.1}

    @classmethod
    def check_options(cls, options: dict, n_faces: int) -> None:
        t = float(options["min_diagonal"])
        if not (math.isfinite(t) and 0.0 <= t < 1.0):
            raise SolverError(f"min_diagonal={t!r} must be in [0, 1) (0 disables the "
                              "diagonal guard)")
        options["min_diagonal"] = t

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return ctx.options["min_diagonal"] > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        return [cls(ctx.X0, ctx.F, tau=ctx.options["min_diagonal"])]

    def __init__(self, V0: np.ndarray, F: np.ndarray, tau: float = 0.1) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        m = self.F.shape[0]
        L0 = diagonal_lengths(V0, self.F)
        self.log_t = np.log(float(tau) ** 2 * L0**2)  # (m, 2): ln(t^2 |d0|^2)
        with np.errstate(divide="ignore"):
            self._inv_t2 = 1.0 / (float(tau) ** 2 * L0**2)  # (m, 2): 1 / (t^2 |d0|^2)
        self.tau = float(tau)
        self.n_rows = 2 * m
        ends = self.F[:, [0, 2, 1, 3]].reshape(m, 2, 2)  # quad, diagonal, (head, tail)
        self.cols = vertex_cols(ends).reshape(-1)  # (m * 2 * 6,)
        self.rows = np.repeat(np.arange(2 * m, dtype=np.int64), 6)

    def _q(self, V: np.ndarray, shared: dict | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = np.stack(quad_diagonals(V, self.F, shared), axis=1)  # (m, 2, 3)
        L2 = np.einsum("ijk,ijk->ij", d, d)
        with np.errstate(divide="ignore"):
            s = np.log(L2) - self.log_t  # ln(q / t^2)
        return s, d, L2

    def fractions(self, V: np.ndarray) -> np.ndarray:
        """``|d| / |d^0|`` per quad and diagonal, ``(m, 2)``."""
        s, _, _ = self._q(V)
        return self.tau * np.exp(0.5 * s)

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        # the logarithm only where the hinge is active (it is zero elsewhere)
        F = self.F
        d1, d2 = _diagonals(V, F)
        q = np.stack([np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)], axis=1)
        q *= self._inv_t2
        r = np.zeros(q.shape)
        low = q < 1.0
        if np.any(low):
            with np.errstate(divide="ignore"):
                r[low] = np.log(q[low])
        return r.ravel()

    #: a hinge: most rows are zero; ``evaluate_active`` gives the others (6 entries per row)
    hinge = True
    width = 6
    #: the Jacobian rows of the diagonals with ``ln(q / t^2) < BAND`` (up to 16 % longer than
    #: the limit) are kept (their residual stays 0 above the limit): the step's model holds a
    #: diagonal at the guard where it is, instead of seeing it free one step (and pushing it
    #: through) and pinned the next. Issue 21, 100 x 100 sheared saddle grids (10 % jitter),
    #: the command's first attempt (with ``api.BARRIER_WITH_SMOOTH`` off), seeds 0 and 1:
    #: shear 0.5 32, 26 steps -> 14, 16; shear 1 100 (max |cos| 4e-5), 61 -> 24, 23 (band
    #: 0.1: 15, 19 and 27, 26; 0.03: 17 and 34 on seed 0); jittered saddles unchanged
    BAND = 0.3

    takes_shared = True

    def evaluate_active(self, V: np.ndarray, N: np.ndarray, shared: dict | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residuals ``(2m,)``, the rows with a non-zero Jacobian row ``act (k,)`` (row
        ``2 q + k`` is diagonal ``k`` of quad ``q``) and their values ``(k, 6)``."""
        s, d, L2 = self._q(V, shared)
        # only the diagonals below the guard, or within BAND above it, have a Jacobian row
        q, k = np.nonzero(s < self.BAND)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = 2.0 * d[q, k] / L2[q, k, None]  # d r / d head
        return np.minimum(s, 0.0).ravel(), 2 * q + k, np.concatenate([g, -g], axis=1)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, act, v = self.evaluate_active(V, N)
        return r, hinge_values(r.shape[0], self.width, act, v)

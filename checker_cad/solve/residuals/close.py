"""Closeness terms: to the input positions, or point-to-plane to a reference surface."""

from __future__ import annotations

from typing import Callable

import numpy as np

from checker_cad.solve.projector import PolylineProjector
from checker_cad.errors import SolverError
from checker_cad.solve.residuals.base import Projector, Term, TermContext, vertex_cols

__all__ = ["AnchorTerm", "MidpointReferenceTerm", "ReferenceTerm", "SlideTerm", "ScaledProjector"]


class ScaledProjector:
    """A projector in the input's units seen in the solver's: ``P -> (foot, normal)`` with
    ``P`` and ``foot`` in units of ``(X - center) / scale``."""

    def __init__(self, projector: Projector, scale: float, center: np.ndarray) -> None:
        self.projector, self.scale, self.center = projector, scale, center

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        foot, nrm = self.projector(P * self.scale + self.center)
        return (np.asarray(foot) - self.center) / self.scale, np.asarray(nrm)


def _foot_and_unit_normal(projector: Projector, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P (k, 3) -> (foot (k, 3), unit normal (k, 3))``; a zero normal stays zero."""
    foot, nrm = projector(P)
    nrm = np.asarray(nrm, dtype=np.float64)
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    return np.asarray(foot, dtype=np.float64), np.where(ln > 0, nrm / np.where(ln > 0, ln, 1.0), 0.0)


class AnchorTerm(Term):
    """Residual ``v_i - p_i`` (three rows per vertex): stay near target positions ``P``.

    Parameters
    ----------
    P : (k, 3) float64
        Target positions.
    vertices : (k,) int64
        The vertices that are pulled to ``P``.
    name : str
    """

    hard = False
    identity = True
    key = "close"
    default_weight = None  # 1.0 with planar white faces, else 1e-2 (see resolve_weight)
    #: ``close_midpoints``: row weight of :class:`MidpointReferenceTerm` on the interior edges
    #: with planar white faces and a reference surface (0: not built)
    options = {"close_midpoints": 0.0}

    @classmethod
    def check_options(cls, options: dict, n_faces: int) -> None:
        w = float(options["close_midpoints"] or 0.0)
        if not (np.isfinite(w) and w >= 0.0):
            raise SolverError(f"close_midpoints={w!r} must be >= 0 (0: the edge midpoints "
                              "are not held on the reference)")
        options["close_midpoints"] = w

    @classmethod
    def resolve_weight(cls, weight: float | None, given: dict) -> float | None:
        # E_plan is strongly non-linear: a weaker pull let the first steps throw quads into a
        # fold on a 70 x 70 freeform grid (40+ iterations instead of 10)
        if weight is None:
            return 1.0 if float(given.get("planar", 0.0)) > 0 else 1e-2
        return weight

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        """Closeness to the input positions, or to the reference surface
        (:class:`ReferenceTerm`, point-to-point on the boundary)."""
        moving = ctx.moving
        if ctx.projector is None:
            return [cls(ctx.X0[moving], moving, name="close")]
        scaled = ScaledProjector(ctx.projector, ctx.scale, ctx.center)
        terms: list[Term] = [ReferenceTerm(scaled, moving, point_rows=ctx.boundary_mask[moving],
                                           name="close")]
        w_mid = ctx.options.get("close_midpoints", 0.0)
        if w_mid > 0 and ctx.n_normals > 0:
            E = interior_edges(ctx.F, ctx.boundary_mask, ctx.fixed)
            if E.shape[0]:
                # a reference that records the drift (the pipeline's dead band) keeps the
                # control mesh's: the midpoints are seen through its untracked view
                mid = ScaledProjector(getattr(ctx.projector, "untracked", ctx.projector),
                                      ctx.scale, ctx.center)
                terms.append(MidpointReferenceTerm(mid, E, name="close", row_weight=w_mid))
        return terms

    def __init__(self, P: np.ndarray, vertices: np.ndarray, name: str = "close") -> None:
        self.name = name
        self.P = np.array(P, dtype=np.float64).reshape(-1, 3)
        self.vertices = np.asarray(vertices, dtype=np.int64)
        k = self.vertices.shape[0]
        self.n_rows = 3 * k
        self.cols = vertex_cols(self.vertices).ravel()
        self.rows = np.arange(3 * k, dtype=np.int64)
        self._vals = np.ones(3 * k)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (V[self.vertices] - self.P).ravel(), self._vals

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return (V[self.vertices] - self.P).ravel()


def interior_edges(F: np.ndarray, boundary_mask: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """The edges ``(e, 2) int64`` of the quads ``F (m, 4)`` with no boundary vertex and at
    least one vertex not fixed (sorted pairs, each once)."""
    E = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    E = np.unique(E, axis=0)
    return E[~boundary_mask[E].any(axis=1) & ~fixed[E].all(axis=1)]


class ReferenceTerm(Term):
    """Distance to foot points on a reference surface, refreshed at every accepted iterate.

    One row ``n_i . (v_i - f_i)`` (point-to-plane) per vertex; vertices in ``point_rows`` (the
    boundary) get the three rows ``v_i - f_i`` (point-to-point) instead, so that they cannot
    slide off the edge of the reference surface, where point-to-plane measures nothing.

    Parameters
    ----------
    projector : callable
        ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` in the solver's (scaled) units.
    vertices : (k,) int64
    point_rows : (k,) bool, optional
        Which of ``vertices`` use point-to-point rows.
    name : str
    """

    hard = False

    def __init__(
        self,
        projector: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        vertices: np.ndarray,
        point_rows: np.ndarray | None = None,
        name: str = "close",
    ) -> None:
        self.name = name
        self.projector = projector
        self.vertices = np.asarray(vertices, dtype=np.int64)
        k = self.vertices.shape[0]
        pts = np.zeros(k, dtype=bool) if point_rows is None else np.asarray(point_rows, bool)
        self.plane_idx = np.flatnonzero(~pts)
        self.point_idx = np.flatnonzero(pts)
        kp, kq = self.plane_idx.shape[0], self.point_idx.shape[0]
        self.n_rows = kp + 3 * kq
        cols_p = vertex_cols(self.vertices[self.plane_idx]).ravel()
        cols_q = vertex_cols(self.vertices[self.point_idx]).ravel()
        self.cols = np.concatenate([cols_p, cols_q])
        self.rows = np.concatenate([np.repeat(np.arange(kp, dtype=np.int64), 3),
                                    kp + np.arange(3 * kq, dtype=np.int64)])
        self._ones = np.ones(3 * kq)
        self.foot = np.zeros((k, 3))
        self.normal = np.zeros((k, 3))

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        self.foot, self.normal = _foot_and_unit_normal(self.projector, V[self.vertices])

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        d = V[self.vertices] - self.foot
        rp = np.einsum("ij,ij->i", d[self.plane_idx], self.normal[self.plane_idx])
        return np.concatenate([rp, d[self.point_idx].ravel()])

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        vals = np.concatenate([self.normal[self.plane_idx].ravel(), self._ones])
        return self.residual(V, N), vals


class MidpointReferenceTerm(Term):
    """Distance of the edge midpoints ``m_e = (v_a + v_b) / 2`` to a reference surface.

    The pattern's vertices are the control mesh's edge midpoints, which sag below a curved
    surface by about ``h^2 k / 8`` when only the control vertices are held on it. One row
    ``w n_e . (m_e - f_e)`` (point-to-plane) per edge, foot ``f_e`` and unit normal ``n_e``
    refreshed at every accepted iterate; its Jacobian is ``0.5 w n_e`` on both vertices.
    ``w`` (``row_weight``) scales these rows against the control vertices' under one weight.

    Built by :meth:`AnchorTerm.build` on the interior edges (no boundary vertex) when the
    option ``close_midpoints`` (the row weight) is positive, with planar white faces and a
    reference surface; the pipeline sets it for planar runs on a B-rep (issue 14). Measured
    on 2026-12-22 at row weight 0.5: the hypar of tests/cli/test_panelize_principal.py at edge
    300 went from 1.22e-3 to 7.1e-4 x bbox (pattern) and 4.0e-4 to 3.3e-4 (control mesh);
    0.25 gave 7.8e-4 / 3.0e-4, 1.0 gave 7.6e-4 / 4.9e-4 (and the two-cone facade's control
    mesh 1.3e-3). With every edge's midpoint, every per-face round of the facade stopped
    unconverged (aspect-15 slivers): the boundary edges' midpoints sag off the chords of the
    boundary curves, where the boundary vertices are held. Under the pipeline's dead band the
    rows see the wider band of ``TrackedReference.untracked``.

    Parameters
    ----------
    projector : callable
        ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` in the solver's (scaled) units.
    edges : (e, 2) int64
    name : str
    row_weight : float
    """

    hard = False

    def __init__(
        self,
        projector: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        edges: np.ndarray,
        name: str = "close",
        row_weight: float = 0.5,
    ) -> None:
        self.w = float(row_weight)
        self.name = name
        self.projector = projector
        self.edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        e = self.edges.shape[0]
        self.n_rows = e
        self.cols = vertex_cols(self.edges).reshape(e, 6).ravel()
        self.rows = np.repeat(np.arange(e, dtype=np.int64), 6)
        self.foot = np.zeros((e, 3))
        self.normal = np.zeros((e, 3))

    def _mid(self, V: np.ndarray) -> np.ndarray:
        return 0.5 * (V[self.edges[:, 0]] + V[self.edges[:, 1]])

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        self.foot, self.normal = _foot_and_unit_normal(self.projector, self._mid(V))

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return self.w * np.einsum("ij,ij->i", self._mid(V) - self.foot, self.normal)

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        half = 0.5 * self.w * self.normal
        return self.residual(V, N), np.concatenate([half, half], axis=1).ravel()


class SlideTerm(Term):
    """Boundary vertices slide along the input boundary polyline.

    Two rows per vertex: the components of ``v_i - f_i`` orthogonal to the polyline tangent at
    the foot point ``f_i`` (refreshed at every accepted iterate).

    Parameters
    ----------
    projector : callable
        ``projector(P (k, 3)) -> (foot (k, 3), unit tangent (k, 3))``.
    vertices : (k,) int64
    """

    name = "slide"
    hard = True
    key = "slide"
    weight_option = None  # weight 1, switched by boundary="slide"
    default_weight = 1.0

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return ctx.boundary == "slide" and ctx.boundary_edges.shape[0] > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        slide_v = np.flatnonzero(ctx.boundary_mask & ~ctx.fixed)
        return [cls(PolylineProjector(ctx.X0, ctx.boundary_edges), slide_v)]

    def __init__(
        self, projector: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], vertices: np.ndarray
    ) -> None:
        self.projector = projector
        self.vertices = np.asarray(vertices, dtype=np.int64)
        k = self.vertices.shape[0]
        self.n_rows = 2 * k
        self.cols = np.repeat(vertex_cols(self.vertices), 2, axis=0).ravel()
        self.rows = np.repeat(np.arange(2 * k, dtype=np.int64), 3)
        self.foot = np.zeros((k, 3))
        self.U = np.zeros((k, 2, 3))

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        foot, t = self.projector(V[self.vertices])
        # two unit vectors orthogonal to t
        a = np.where(np.abs(t[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        u1 = np.cross(t, a)
        u1 /= np.linalg.norm(u1, axis=1, keepdims=True)
        u2 = np.cross(t, u1)
        self.foot = foot
        self.U = np.stack([u1, u2], axis=1)

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return np.einsum("kaj,kj->ka", self.U, V[self.vertices] - self.foot).ravel()

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.residual(V, N), self.U.ravel()

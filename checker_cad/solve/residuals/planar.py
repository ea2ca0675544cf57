"""E_plan (paper Eq. 3, Sec. 3.3): planar 4-corner white faces, normals as extra unknowns.

The white face of control vertex ``i`` is a homothetic copy of its ring of neighbours, so it
is planar iff the NEIGHBOURS are coplanar (they form a face of the other diagonal mesh). The
residuals are ``(v_next - v_prev) . n_i`` for the four consecutive ring pairs of ``i`` plus
``n_i . n_i - 1``; ``v_i`` itself is not constrained to the plane. By default only interior
vertices with four quads (4-corner white faces) get a normal, as in the paper (Sec. 3.3);
``planar_boundary`` adds the boundary vertices' white faces (``"chord"``: as the pattern's chord
convention makes them, :func:`checker_cad.mesh.pattern.checkerboard_pattern`; its corners
``planar_corners``, default decided on the input) and ``planar_ngons`` the n-gon
white faces of interior vertices in five or more quads (4-point windows, see
:func:`~checker_cad.solve.residuals.stars.white_quads`); ``planar_exempt`` (control vertex
ids) leaves chosen white faces out. The pipeline's ``--planar`` asks for all of them.
"""

from __future__ import annotations

import numpy as np

from typing import Any

from checker_cad.errors import SolverError
from checker_cad.mesh.topology import chord_keeps_vertex
from checker_cad.solve._bounds import max_under_bound
from checker_cad.solve.residuals.base import Term, TermContext, vertex_cols
from checker_cad.solve.residuals.stars import WhiteQuads, white_quads

__all__ = ["PlanarTerm", "UnitNormalTerm", "ring_planarity", "max_ring_planarity",
           "initial_normals"]


def ring_planarity(V: np.ndarray, ring: np.ndarray, lam: float = 0.5, *, per_face: bool = True
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Planarity of the 4-corner white faces of the stars.

    Parameters
    ----------
    V : (n, 3) float64
    ring : (k, 4) int64
        Cyclic ring neighbours (white face corners lie on the edges to them).
    lam : float
        Pattern parameter: the corners are ``c + (1 - lam) (v_j - c)`` (homothety ratio).
    per_face : bool
        Also compute ``per_face`` (else it is returned empty: the optimizer's per-step figure
        needs only ``dist``).

    Returns
    -------
    dist : (k,) float64
        Largest distance of a white-face corner from its best-fit plane (absolute units).
    per_face : (k,) float64
        ``dist`` divided by the white face's own mean edge length.
    """
    if ring.shape[0] == 0:
        return np.zeros(0), np.zeros(0)
    Q = V[ring]
    C = Q - Q.mean(axis=1, keepdims=True)
    # best-fit plane normal: eigenvector of the smallest eigenvalue of the 3x3 scatter matrix
    # (as accurate as the SVD here: the gap to the middle eigenvalue is of order 1; 1.6x faster)
    _, U = np.linalg.eigh(np.einsum("ksi,ksj->kij", C, C))
    d = np.abs(np.einsum("ksj,kj->ks", C, U[:, :, 0])).max(axis=1)
    if not per_face:
        return d * (1.0 - lam), np.zeros(0)
    el = np.linalg.norm(np.roll(Q, -1, axis=1) - Q, axis=2).mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(el > 0, d / el, 0.0)
    return d * (1.0 - lam), per


def max_ring_planarity(V: np.ndarray, ring: np.ndarray, lam: float = 0.5) -> float:
    """``ring_planarity(V, ring, lam)[0].max()`` (0 for no rings), without an eigen-solve per
    ring.

    The corners' squared distances to the best-fit plane sum to the smallest eigenvalue of the
    scatter matrix, which is at most their sum of squares to any other plane through the
    centroid; that of the diagonals' plane bounds each ring's largest distance from above.
    Rings are solved exactly in order of that bound, and no further once it falls below the
    largest distance found, so the result is the same (100k rings: 25 ms instead of 0.15 s).
    """
    k = ring.shape[0]
    if k == 0:
        return 0.0
    Q = V[ring]
    C = Q - Q.mean(axis=1, keepdims=True)
    n = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])
    ln = np.linalg.norm(n, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.einsum("ksj,kj->ks", C, n) / ln[:, None]
    bound = np.sqrt(np.einsum("ks,ks->k", h, h))
    # a degenerate diagonal pair gives no plane: such rings are solved exactly first; the
    # bound is in the units of ring_planarity's result (corners at (1 - lam) of the ring)
    bound = np.where(np.isfinite(bound), bound, np.inf) * ((1.0 + 1e-9) * (1.0 - lam))
    best = max_under_bound(
        bound, lambda idx: float(ring_planarity(V, ring[idx], lam, per_face=False)[0].max()),
        max(64, k // 256))
    return max(best, 0.0)


def initial_normals(V: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Unit normals of the best-fit planes of the rings, ``(k, 3)``, oriented by the ring."""
    if ring.shape[0] == 0:
        return np.zeros((0, 3))
    Q = V[ring]
    C = Q - Q.mean(axis=1, keepdims=True)
    _, _, vt = np.linalg.svd(C, full_matrices=False)
    n = vt[:, -1, :]
    ref = np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1])
    sgn = np.where(np.einsum("ij,ij->i", n, ref) < 0, -1.0, 1.0)
    return n * sgn[:, None]


class PlanarTerm(Term):
    """Rows ``(v_a - v_b) . n_s``: 4 per interior white quad ``s`` (consecutive ring
    neighbours), 3 per boundary white quad (``v_j - v_i``), see :class:`WhiteQuads`.

    Parameters
    ----------
    wq : WhiteQuads
    n_vertices : int
        The normal of white quad ``s`` is unknown slot ``s`` (columns ``3 n + 3 s + a``).
    normalized : bool
        Use ``(v_a - v_b) . n_s / |v_a - v_b|`` (scale-invariant).
    """

    name = "planar"
    hard = True
    key = "planar"
    figure = "max_planarity"
    tolerance = "tol_planarity"
    tolerance_default = 1e-8
    options = {"planar_boundary": False, "planar_ngons": False, "planar_exempt": None,
               "planar_corners": None}

    @classmethod
    def check_options(cls, options: dict[str, Any], n_faces: int) -> None:
        pb = options.get("planar_boundary")
        if isinstance(pb, str) and pb not in ("chord", "vertex"):
            raise SolverError(f"planar_boundary: {pb!r} is not True, False, 'vertex' or 'chord'")
        if isinstance(pb, str) and pb == "vertex":
            options["planar_boundary"] = True
        co = options.get("planar_corners")
        if co is not None:
            co = np.asarray(co)
            co = (np.flatnonzero(co) if co.dtype == bool else co).astype(np.int64).ravel()
            if co.size and co.min() < 0:
                raise SolverError("planar_corners: vertex ids must be >= 0")
            options["planar_corners"] = co
        ex = options.get("planar_exempt")
        if ex is not None:
            arr = np.asarray(ex)
            if arr.dtype == bool:
                arr = np.flatnonzero(arr)
            arr = arr.astype(np.int64).ravel()
            if arr.size and arr.min() < 0:
                raise SolverError("planar_exempt: vertex ids must be >= 0")
            options["planar_exempt"] = arr

    @classmethod
    def prepare(cls, ctx: TermContext, weight: float) -> None:
        # the white faces get normal unknowns: this fixes the layout of the unknowns
        if weight > 0:
            ex = ctx.options.get("planar_exempt")
            if ex is not None and ex.size and ex.max() >= ctx.n_vertices:
                raise SolverError(f"planar_exempt: vertex {int(ex.max())} out of range "
                                  f"({ctx.n_vertices} vertices)")
            pb = ctx.options["planar_boundary"]
            chord = isinstance(pb, str) and pb == "chord"
            # the chord convention's corners: given (the pipeline decides them once, for
            # E_plan and the pattern alike), else decided on the input (angles: any scale)
            keep = None
            if chord:
                co = ctx.options.get("planar_corners")
                if co is None:
                    keep = chord_keeps_vertex(ctx.X0, ctx.F)
                else:
                    keep = np.zeros(ctx.n_vertices, dtype=bool)
                    keep[co[co < ctx.n_vertices]] = True
            wq = white_quads(ctx.F, ctx.n_vertices, ctx.stars,
                             boundary="chord" if chord else bool(pb),
                             ngons=bool(ctx.options.get("planar_ngons", False)), exempt=ex,
                             keep=keep)
            ctx.white = wq if wq.center.shape[0] else None

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return weight > 0 and ctx.n_normals > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Term]:
        assert ctx.white is not None
        n = ctx.n_vertices
        return [cls(ctx.white, n, normalized=ctx.invariant), UnitNormalTerm(ctx.n_normals, n)]

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        assert ctx.white is not None
        return max_ring_planarity(V, ctx.white.poly)  # scaled: / mean edge

    @classmethod
    def report_figures(cls, ctx: TermContext, V_out: np.ndarray, Xs: np.ndarray
                       ) -> dict[str, float]:
        assert ctx.white is not None
        d, per_face = ring_planarity(Xs, ctx.white.poly)
        return {"max_planarity": float(d.max()), "max_planarity_face": float(per_face.max())}

    @classmethod
    def shortfall(cls, report: dict[str, float], tol: float, figures: dict[str, float]
                  ) -> str | None:
        if figures.get("max_planarity", 0) > 0:
            return f"white-face planarity {report['max_planarity']:.2e} x mean edge"
        return None

    def __init__(self, wq: WhiteQuads, n_vertices: int, normalized: bool = False) -> None:
        self.normalized = bool(normalized)
        self.slot = wq.slot
        self.a = wq.a
        self.b = wq.b
        rows = int(self.a.shape[0])
        self.n_rows = rows
        cols = np.concatenate(
            [vertex_cols(self.a), vertex_cols(self.b), vertex_cols(self.slot, 3 * n_vertices)],
            axis=1,
        )
        self.cols = cols.ravel()
        self.rows = np.repeat(np.arange(rows, dtype=np.int64), 9)

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        e = V[self.a] - V[self.b]
        r = np.einsum("ij,ij->i", e, N[self.slot])
        if self.normalized:
            r = r / np.linalg.norm(e, axis=1)
        return r

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e = V[self.a] - V[self.b]
        n = N[self.slot]
        r = np.einsum("ij,ij->i", e, n)
        if self.normalized:
            # r = e.n / |e|: dr/de = n/|e| - r e/|e|^2, dr/dn = e/|e|
            le = np.linalg.norm(e, axis=1)
            r = r / le
            ge = n / le[:, None] - (r / le**2)[:, None] * e
            return r, np.concatenate([ge, -ge, e / le[:, None]], axis=1).ravel()
        return r, np.concatenate([n, -n, e], axis=1).ravel()


class UnitNormalTerm(Term):
    """Rows ``n_s . n_s - 1`` (one per normal unknown)."""

    name = "unit"
    hard = True

    def __init__(self, n_normals: int, n_vertices: int) -> None:
        self.n_rows = n_normals
        self.cols = vertex_cols(np.arange(n_normals), 3 * n_vertices).ravel()
        self.rows = np.repeat(np.arange(n_normals, dtype=np.int64), 3)

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", N, N) - 1.0

    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.einsum("ij,ij->i", N, N) - 1.0, (2.0 * N).ravel()

"""Public interface of the Section 4 optimizer: :func:`optimize`."""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any, Callable

import numpy as np

from checker_cad.errors import NonManifoldError, OrientationError, SolverError
from checker_cad.mesh.curvature import diagonal_principal_angle
from checker_cad.mesh.topology import SurfaceTopology, surface_topology
from checker_cad.solve.inputs import (
    as_arrays,
    check_diagonals,
    fixed_mask,
    mean_edge_length,
    quad_normals,
    resolve_ratio,
    resolve_reference,
    sobolev_matrix,
)
from checker_cad.solve.lm import IterationInfo, LMSettings, run_lm
from checker_cad.solve.problem import Problem
from checker_cad.solve.projector import PolylineProjector, TriangleMeshProjector
from checker_cad.solve.residuals.base import Layout, Term
from checker_cad.solve.residuals.close import AnchorTerm, ReferenceTerm, SlideTerm
from checker_cad.solve.residuals.orth import (
    DiagonalGuardTerm,
    OrientTerm,
    OrthTerm,
    diagonal_cos,
    diagonal_lengths,
)
from checker_cad.solve.residuals.planar import (
    PlanarTerm,
    UnitNormalTerm,
    initial_normals,
    max_ring_planarity,
    ring_planarity,
)
from checker_cad.solve.residuals.shape import CongruenceTerm, FairTerm, RatioTerm, diagonal_ratio
from checker_cad.solve.residuals.stars import (
    boundary_corners,
    boundary_edges,
    regular_stars,
    white_quads,
)
from checker_cad.solve.result import OptimizeResult, Status

__all__ = ["optimize", "IterationInfo"]

log = logging.getLogger("checker_cad.solve.api")

_METHODS = ("lm", "sobolev")
_BOUNDARY = ("free", "slide", "fixed")


def _weight(name: str, w: float) -> float:
    w = float(w)
    if not (math.isfinite(w) and w >= 0):
        raise SolverError(f"weight {name}={w!r} must be finite and >= 0")
    return w


def optimize(
    mesh_or_V: Any,
    F: np.ndarray | None = None,
    *,
    orth: float = 1.0,
    ratio: Any = None,
    planar: float = 0.0,
    fair: float = 0.0,
    close: float | None = None,
    reference: Any = None,
    fixed: Any = None,
    method: str = "lm",
    max_iter: int = 100,
    tol_cos: float = 1e-12,
    callback: Callable[[IterationInfo], Any] | None = None,
    verbose: bool = False,
    face_types: Any = None,
    ratio_weight: float = 1.0,
    congruent: float = 0.0,
    boundary: str = "free",
    orient: float = 1.0,
    tol_planarity: float = 1e-8,
    tol_ratio: float = 1e-8,
    decay: float | None = None,
    planar_boundary: bool = False,
    time_limit: float | None = None,
    min_diagonal: float = 0.1,
) -> OptimizeResult:
    """Optimise a quad control mesh for a checkerboard pattern with black rectangles (Sec. 4).

    Minimises ``orth E_orth + ratio_weight E_ratio + planar E_plan + congruent E_cong +
    orient E_orient + E_diagonal + [slide E_slide] + close E_close + fair E_fair`` by damped
    Levenberg-Marquardt on an analytic sparse Jacobian. The mesh is scaled to mean edge length
    1 (about its centroid) for the solve and restored afterwards, so weights compare between
    meshes. ``orth``, ``ratio``, ``planar``, ``congruent``, ``orient`` and ``slide`` are hard
    terms (they define convergence); ``close`` and ``fair`` are soft regularisers whose weights
    are multiplied by ``decay`` after every accepted step (and set to 0 once below 1e-4 of
    their initial value), so that they never stop the hard terms from converging. Without a
    reference surface and with ``decay < 1`` they are also set to 0 as soon as every hard
    figure is at most ``SOFT_RELEASE`` (1e-4): from there Gauss-Newton converges
    quadratically.

    The damped step solves ``(J^T J + diag(w_id) + mu D) dx = -g`` with Marquardt scaling ``D``
    (see :mod:`checker_cad.solve.linsolve` for the Woodbury and Schur forms); a failed full
    step is retried at 1/2 and 1/4 of its length before ``mu`` is raised. With E_plan, a step
    that would raise the largest diagonal |cos| above ``max(0.9, current + 0.25)`` counts as
    failed (skew guard), and so does one that would make the bounding-box diagonal more than
    3x the input's (size guard). The orientation
    hinge (``orient``) is zero unless a quad shrinks below 3 % of its input vector area, so it
    only acts against folding. The diagonal guard (``min_diagonal``) is zero unless a diagonal
    gets shorter than ``min_diagonal`` times its input length, so it only acts against
    orthogonality being met by collapsing a diagonal.

    Parameters
    ----------
    mesh_or_V : QuadMesh or (n, 3) float64
        The control mesh, or its vertex coordinates (then ``F`` is required).
    F : (m, 4) int64, optional
        Quads, when ``mesh_or_V`` is an array.
    orth : float
        Weight of E_orth (Eq. 1): ``sum_k ((v_k1 - v_k3) . (v_k2 - v_k4))^2``.
    ratio : None, float, (m,) float64 or mapping
        Target ratio ``|v0 - v2| / |v1 - v3|`` of the diagonals per quad (= aspect ratio of the
        black rectangle) for E_ratio (Eq. 2): a number, an array, or a mapping
        ``type -> ratio`` with ``face_types``. See :func:`random_ratios` for Fig. 23(c).
    planar : float
        Weight of E_plan (Eq. 3) on the 4-corner white faces (interior vertices with four
        quads), with their normals as extra unknowns and the unit-length term; other white
        faces are exempt. With ``planar > 0`` both E_orth and E_plan use scale-invariant
        residuals (the cosine of the diagonal angle; ``(v_j - v_k) . n_i / |v_j - v_k|``):
        the raw forms are also minimised by shrinking quads to nothing.
    fair : float
        Initial weight of the fairness term: squared second differences along the polylines
        of the diagonal meshes (Fig. 5c).
    close : float, optional
        Initial weight of closeness. With ``reference=None`` it pulls every vertex to its input
        position (``|v_i - v_i^0|^2``); with a reference it is the point-to-plane distance to
        the foot point on the reference surface (point-to-point on boundary vertices),
        refreshed at every accepted step. Default: 1e-2, or 1.0 with ``planar > 0`` (E_plan is
        strongly non-linear; the weaker pull let the first steps throw quads into a fold on a
        70 x 70 freeform grid: 40+ iterations instead of 10).
    reference : None, "input", callable or mesh
        Reference surface: ``"input"`` (the input mesh, triangulated), any mesh with
        ``V``/``F`` or ``vertices``/``faces``, or a projector callable
        ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` in the input's units.
    fixed : (k,) int or (n,) bool, optional
        Vertices that must not move.
    method : {"lm", "sobolev"}
        ``"lm"``: damped Gauss-Newton with Marquardt scaling. ``"sobolev"``: the paper's
        extension, the gradient ``g`` replaced by ``d`` with ``(L + 0.01 I) d = g`` (graph
        Laplacian of the control mesh) while ``max |cos| > 0.05``, then plain LM steps
        (smoother results from inputs far from orthogonal; many more iterations, as in the
        paper).
    max_iter : int
        Maximum number of LM steps (accepted or rejected).
    tol_cos : float
        Convergence of E_orth: ``max_k |cos angle(d1_k, d2_k)| <= tol_cos``.
    callback : callable, optional
        ``callback(info: IterationInfo)`` after every step; raising ``StopIteration`` or
        returning ``True`` stops the run with status -1 (``Status.CALLBACK``).
    verbose : bool
        Log every iteration at INFO level on ``checker_cad.solve.api``.
    face_types : (m,) array, optional
        Rectangle type per quad, for a ratio mapping and for ``congruent``.
    ratio_weight : float
        Weight of E_ratio.
    congruent : float
        Weight of the congruence term: every rectangle of one type (``face_types``, or all
        quads) keeps the same diagonal lengths (developable patterns, Fig. 5).
    boundary : {"free", "slide", "fixed"}
        Boundary vertices move freely, slide along the input boundary polyline (a hard
        point-to-polyline term, refreshed each step; corners where the boundary turns by more
        than 30 degrees stay fixed), or are fixed.
    orient : float
        Weight of a hinge on the signed area ratio of every quad (zero unless a quad shrinks
        below 3 % of its input vector area or flips); 0 disables it.
    planar_boundary : bool
        Also make planar the 4-corner white faces of boundary vertices in two quads
        (``[v_i, p(i,x), p(i,mid), p(i,y)]``). Off by default: like the paper (Sec. 3.3) only
        the white quads of interior vertices are constrained; boundary ones are reported in
        ``extra["max_planarity_boundary"]``. Often over-constrains the boundary.
    min_diagonal : float
        Diagonal guard: every diagonal of every quad keeps at least this fraction of its
        input length, through the hard log-hinge ``min(0, ln(|d|^2 / (t^2 |d^0|^2)))`` (zero
        above the limit, unbounded as a diagonal collapses). Default 0.1; 0 disables it.
        The result reports ``extra["max_diagonal_ratio"]`` (long / short diagonal, max over
        the quads), ``extra["min_diagonal_fraction"]`` and ``extra["n_diagonal_guard"]``
        (quads pressing against the guard).
    time_limit : float, optional
        Stop after this many seconds of LM steps (status -5, best iterate returned).
    tol_planarity : float
        Convergence of E_plan: max white-face planarity ``<= tol_planarity`` (distance of the
        corners from the best-fit plane / mean edge length of the control mesh).
    tol_ratio : float
        Convergence of E_ratio and congruence: max relative error ``<= tol_ratio``.
    decay : float, optional
        Factor applied to the soft weights after every accepted step, in (0, 1]. Default
        (None): :data:`DECAY_PLANAR` (0.1) with ``planar > 0``, :data:`DECAY` (0.03) without.

    Returns
    -------
    OptimizeResult
        ``status``: 1 converged, 0 ``max_iter`` reached, -1 stopped by the callback,
        -2 stalled, -3 diverged, -4 stationary with residual (targets conflict), -5 time
        limit. On every
        status other than 1 the best iterate (lowest hard energy) is returned; the geometry is
        never NaN. A planar run that failed also reports how far the input's diagonals are
        from the principal curvature directions of the input mesh
        (``extra["diagonal_principal_angle_median_deg"]``, ``..._p90_deg``, see
        :func:`checker_cad.mesh.curvature.diagonal_principal_angle`), and says so in its
        message above 5 degrees: planar white faces need the diagonals along the curvature
        lines (Sec. 3.3).

    Notes
    -----
    Stopping tests, checked once before the first step (zero iterations if the input already
    meets the targets) and after every step:

    1. converged (status 1): ``max |cos| <= tol_cos`` and, when enabled, max planarity
       ``<= tol_planarity``, max ratio error ``<= tol_ratio``, congruence error
       ``<= tol_ratio``;
    2. the callback returned True or raised StopIteration (status -1);
    3. stalled (status -2): the damping ``mu`` exceeds 1e16, or 40 steps in a row were
       rejected (no step reduces the energy), while a soft weight is still active; with
       every soft weight at 0 the same test gives status -4 (conflict);
    4. diverged (status -3): the energy of an accepted iterate is not finite;
    5. conflict (status -4): every soft weight is 0 and the hard energy decreased by less than
       1 % over the last 10 accepted steps (a stationary point with residual, or progress so
       slow that the targets conflict in practice);
    6. ``max_iter`` steps taken (status 0);
    7. ``time_limit`` seconds spent in the LM loop (status -5).

    Raises
    ------
    EmptyMeshError, NonQuadFaceError, IndexOutOfRangeError, NonFiniteError
        Invalid input arrays.
    DegenerateFaceError
        A quad with a zero-length diagonal.
    TargetError
        An unreachable target (a ratio <= 0 or non-finite, bad face types).
    SolverError
        Invalid option values.

    Examples
    --------
    >>> res = optimize(V, F, planar=1.0)            # doctest: +SKIP
    >>> res.success, res.max_abs_cos, res.max_planarity  # doctest: +SKIP
    """
    t_start = time.perf_counter()
    V_in, F, mesh = as_arrays(mesh_or_V, F)
    m, n = F.shape[0], V_in.shape[0]
    if method not in _METHODS:
        raise SolverError(f"unknown method {method!r}: expected one of {_METHODS}")
    if boundary not in _BOUNDARY:
        raise SolverError(f"unknown boundary mode {boundary!r}: expected one of {_BOUNDARY}")
    if close is None:
        close = 1.0 if planar > 0 else 1e-2
    orth, planar, fair, close = (_weight(k, w) for k, w in
                                 (("orth", orth), ("planar", planar), ("fair", fair),
                                  ("close", close)))
    ratio_weight, congruent, orient = (_weight(k, w) for k, w in
                                       (("ratio_weight", ratio_weight), ("congruent", congruent),
                                        ("orient", orient)))
    min_diagonal = float(min_diagonal)
    if not (math.isfinite(min_diagonal) and 0.0 <= min_diagonal < 1.0):
        raise SolverError(f"min_diagonal={min_diagonal!r} must be in [0, 1) (0 disables the "
                          "diagonal guard)")
    if int(max_iter) < 0:
        raise SolverError(f"max_iter={max_iter} must be >= 0")
    if decay is None:
        decay = DECAY_PLANAR if planar > 0 else DECAY
    if not 0 < decay <= 1:
        raise SolverError(f"decay={decay} must be in (0, 1]")
    if tol_cos < 0 or tol_planarity < 0 or tol_ratio < 0:
        raise SolverError("tolerances must be >= 0")
    target_ratio = resolve_ratio(ratio, face_types, m)
    check_diagonals(V_in, F)
    projector = resolve_reference(reference, V_in, F)

    center = V_in.mean(axis=0)
    scale = mean_edge_length(V_in, F)
    X0 = (V_in - center) / scale

    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    b_edges, b_mask = boundary_edges(F)
    b_mask = np.pad(b_mask, (0, n - b_mask.shape[0]))
    fixed_v = fixed_mask(fixed, n)
    if boundary == "fixed":
        fixed_v |= b_mask
    elif boundary == "slide":
        fixed_v[boundary_corners(V_in, F)] = True  # corners cannot slide along one line
    stars = regular_stars(F, n) if (planar > 0 or fair > 0) else None
    wq = white_quads(F, n, stars, boundary=planar_boundary) if planar > 0 else None
    n_normals = wq.center.shape[0] if wq is not None else 0
    layout = Layout(n, wq.center if n_normals else np.zeros(0, dtype=np.int64))
    free = np.concatenate([np.repeat(~fixed_v & used, 3), np.ones(3 * n_normals, dtype=bool)])

    # With planarity the raw Eq. 1 / Eq. 3 residuals are minimised by shrinking quads; the
    # scale-invariant forms (cosine, sine of edge-plane angle) remove that collapse.
    invariant = n_normals > 0
    terms: list[Term] = [OrthTerm(F, normalized=invariant)]
    weights: dict[str, float] = {"orth": orth}
    soft: dict[str, float] = {}
    if orient > 0:
        terms.append(OrientTerm(X0, F, tau=0.03))
        weights["orient"] = orient
    guard = DiagonalGuardTerm(X0, F, tau=min_diagonal) if min_diagonal > 0 else None
    if guard is not None:
        terms.append(guard)
        weights["diagonal"] = 1.0
    if target_ratio is not None and ratio_weight > 0:
        terms.append(RatioTerm(F, target_ratio))
        weights["ratio"] = ratio_weight
    cong = None
    if congruent > 0:
        types = np.zeros(m, dtype=np.int64) if face_types is None else np.asarray(face_types)
        if types.shape[0] != m:
            raise SolverError(f"face_types has {types.shape[0]} entries, expected {m}")
        cong = CongruenceTerm(F, types)
        terms.append(cong)
        weights["congruent"] = congruent
    if n_normals:
        terms.append(PlanarTerm(wq, n, normalized=invariant))
        terms.append(UnitNormalTerm(n_normals, n))
        weights["planar"] = planar
        weights["unit"] = planar
    moving = np.flatnonzero(used & ~fixed_v)
    if boundary == "slide" and b_edges.shape[0]:
        slide_v = np.flatnonzero(b_mask & ~fixed_v)
        poly = PolylineProjector(X0, b_edges)
        terms.append(SlideTerm(poly, slide_v))
        weights["slide"] = 1.0
    if close > 0:
        if projector is None:
            terms.append(AnchorTerm(X0[moving], moving, name="close"))
        else:
            def scaled(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                foot, nrm = projector(P * scale + center)
                return (np.asarray(foot) - center) / scale, np.asarray(nrm)

            terms.append(ReferenceTerm(scaled, moving, point_rows=b_mask[moving], name="close"))
        soft["close"] = close
    if fair > 0 and stars.center.shape[0]:
        terms.append(FairTerm(stars))
        soft["fair"] = fair
    problem = Problem(layout, terms, {**weights, **soft}, free)
    hard_names = list(weights)
    names = [t.name for t in terms]
    ring = wq.poly if n_normals else np.zeros((0, 4), dtype=np.int64)

    n0 = quad_normals(X0, F)  # flips are counted as in the report's flipped_faces
    orient_term = next((t for t in terms if isinstance(t, OrientTerm)), None)

    current = {"cos": math.inf}
    bbox0 = float(np.linalg.norm(np.ptp(X0[used], axis=0))) if used.any() else 0.0

    def skew_guard(x: np.ndarray) -> bool:
        # a step may not make any quad much more skewed than the worst one so far: on a 100k
        # freeform grid single GN steps threw a few quads from |cos| 0.57 to 0.99, after which
        # LM crawled (58 steps in 300 s); such steps are shortened (the 1/2, 1/4 retries) or
        # damped instead
        Vx, _ = layout.split(x)
        c = float(np.max(np.abs(diagonal_cos(Vx, F)), initial=0.0))
        if c > max(SKEW_GUARD_COS, current["cos"] + SKEW_GUARD_STEP):
            return False
        # nor grow the mesh without bound: E_orth and E_plan are scale-invariant here, and
        # once the pull has decayed nothing else holds the size (the torus with
        # method="sobolev" grew 94x while its energy fell, and that was the "best iterate")
        return float(np.linalg.norm(np.ptp(Vx[used], axis=0))) <= SIZE_GUARD * bbox0

    def measure(x: np.ndarray) -> dict[str, float]:
        Vx, _ = layout.split(x)
        c = np.abs(diagonal_cos(Vx, F))
        current["cos"] = float(np.max(c, initial=0.0)) if np.all(np.isfinite(c)) else math.inf
        en = problem.energies(x)
        figs = {k: en[k] for k in names}
        if orient_term is not None:
            # s_k <= 0 (a flip against the input) <=> the hinge residual s_k - tau <= -tau: the
            # same sign test as quad_normals . n0, read off the evaluated residuals
            r_or = problem.term_residual(orient_term, x)
            figs["n_flipped"] = float(np.count_nonzero(r_or <= -orient_term.tau))
        else:
            figs["n_flipped"] = float(np.count_nonzero(
                np.einsum("ij,ij->i", quad_normals(Vx, F), n0) <= 0.0))
        figs["max_abs_cos"] = float(np.max(c)) if np.all(np.isfinite(c)) else math.inf
        if n_normals:
            figs["max_planarity"] = max_ring_planarity(Vx, ring)  # scaled: / mean edge
        if target_ratio is not None:
            figs["max_ratio_error"] = float(
                np.max(np.abs(diagonal_ratio(Vx, F) - target_ratio) / target_ratio)
            )
        if cong is not None:
            figs["max_congruence_error"] = cong.max_error(Vx)
        figs["merit"] = sum(weights[k] * en[k] for k in hard_names)
        figs["total"] = sum(problem.weights[k] * en[k] for k in names)
        if not all(math.isfinite(v) for v in figs.values()):
            figs["merit"] = math.inf
        return figs

    def converged(figs: dict[str, float]) -> bool:
        ok = figs["max_abs_cos"] <= tol_cos
        ok &= figs.get("max_planarity", 0.0) <= tol_planarity
        ok &= figs.get("max_ratio_error", 0.0) <= tol_ratio
        ok &= figs.get("max_congruence_error", 0.0) <= tol_ratio
        return bool(ok)

    def near(figs: dict[str, float]) -> bool:
        # inside Gauss-Newton's quadratic basin: the soft regularisers are dropped (see
        # SOFT_RELEASE)
        return all(figs.get(k, 0.0) <= SOFT_RELEASE for k in
                   ("max_abs_cos", "max_planarity", "max_ratio_error", "max_congruence_error"))

    def _cb(info: IterationInfo) -> Any:
        if verbose:
            log.info("iter %d %s max|cos|=%.3e E=%.3e mu=%.1e", info.iteration,
                     "ok " if info.accepted else "rej", info.figures["max_abs_cos"],
                     info.figures["total"], info.figures["mu"])
        if callback is not None:
            return callback(info)
        return None

    lap = sobolev_matrix(F, n, free[: 3 * n]) if method == "sobolev" else None
    if lap is not None and n_normals:
        import scipy.sparse as sp

        lap = sp.block_diag([lap, sp.identity(3 * n_normals)], format="csr")
    settings = LMSettings(max_iter=int(max_iter), method=method, laplacian=lap, callback=_cb,
                          chord=CHORD_STEPS,
                          decay=float(decay), n_block=3 * n_normals,
                          mu_shrink=PLANAR_MU_SHRINK if n_normals else 1.0 / 3.0,
                          guard=skew_guard if n_normals else None,
                          release=near if (decay < 1.0 and projector is None) else None,
                          time_limit=None if time_limit is None else float(time_limit))
    x0 = X0.ravel()
    if n_normals:
        x0 = np.concatenate([x0, initial_normals(X0, ring).ravel()])
    cos0 = float(np.max(np.abs(diagonal_cos(X0, F))))
    out = run_lm(problem, x0, soft_weights=soft, measure=measure, converged=converged,
                 settings=settings)
    return _finish(out, layout, F, V_in, X0, scale, center, mesh, ring, target_ratio,
                   tol_cos, cos0, t_start, method, fixed_v, n_normals, m, stars, min_diagonal,
                   reference_used=projector is not None, decay=float(decay),
                   regularised=close > 0 or fair > 0, congruent=congruent > 0)


CHORD_STEPS = False
"""Chord steps (reuse of the last factorisation near convergence, ``extra["chord_steps"]``) are
off: since the E_plan factorisations are mixed-precision PARDISO (1.1 s at 100k quads) they no
longer pay for the weaker steps. Measured with them / without (before :data:`PLANAR_MU_SHRINK`):
10k quads 12 steps and 10 factorisations / 10 and 10 (2.3-2.6 s / 2.4-2.5 s), 100k 13 and 11 /
12 and 12 (30.1-31.3 s / 29.2-29.5 s), 1k 12 and 10 / 10 and 10 (0.19-0.21 s / 0.18 s)."""

DECAY = 0.03
"""Default decay of the soft weights without E_plan. Measured against 0.1 on the 1k and 10k
grids and the nine shared meshes (closeness to the input positions, weight 1e-2): E_orth 92 ->
75 steps in all (negshell 13 -> 8, bubble 14 -> 11, the grids 7 -> 6), the largest distance to
the input within +-0.4 % of the bounding-box diagonal of what it was (0.3-4.4 % with either);
with fairness 0.1, 70 -> 62 steps; with random ratios (1, sqrt 2, sqrt 3) 114 -> 113."""

DECAY_PLANAR = 0.1
"""Default decay with E_plan. 0.03 saves a step or two there too (10k grid 10 -> 9) but lets
the meshes that must change shape drift much further (planarizednormalized_six_quad 15 -> 29 %
of the bounding-box diagonal, the closed torus 15 -> 65 %)."""

PLANAR_MU_SHRINK = 0.1
"""With E_plan, an accepted step with gain ratio near 1 lowers the damping ``mu`` by up to 10x
(Nielsen's rule with floor 0.1 instead of 1/3). The E_plan systems are square-ish (vertices and
normals against orthogonality, planarity and unit rows); their smallest eigenvalues fall with
the mesh size, so at 100k quads a damping that falls only 3x per step held the last steps to
linear convergence (about 100x per step). Measured on the 100k freeform grid: 12 -> 10 steps
(32.1 -> 23.1 s); 1k and 10k grids unchanged (10 steps); tubemesh and
planarizednormalized_six_quad now converge (15 and 98 steps; 100 steps without reaching
the target before). E_orth runs keep 1/3: with 0.1 the 1k grid and the bubble mesh took one
step more."""

SOFT_RELEASE = 1e-4
"""The soft weights (closeness, fairness) drop to zero once every hard figure (max |cos|,
planarity, ratio and congruence errors) is at or below this: from there Gauss-Newton converges
quadratically and the remaining moves are of the residual's size, while a weight decaying by
``decay`` per step would hold the residual at its own size, one step per decade. Not with
``decay=1`` (constant weights, as asked), and not with a reference surface: there the pull
keeps the last Gauss-Newton steps on the surface (a box's flat faces: 0.02 mm off their planes
without it, 0 with it)."""

SIZE_GUARD = 3.0
"""With E_plan a step may not make the mesh's bounding-box diagonal more than this many times
the input's (the scale-invariant residuals do not hold the size once the pull has decayed)."""

SKEW_GUARD_COS = 0.9
"""Steps that leave every quad at |cos| <= this are never refused by the skew guard."""
SKEW_GUARD_STEP = 0.25
"""Otherwise a step may raise the largest |cos| of the diagonals by at most this much."""

DRIFT_WARNING_REL_BBOX = 0.01
"""Drift from the input surface (fraction of its bounding-box diagonal) above which the
result carries a warning (issue 3: a disk-like input with closeness stays within 1 %)."""


DRIFT_HINT_SURFACE = ("measure it to the input surface (reference='input' / --reference "
                      "surface)")
"""Part of the drift warning (the CLI replaces it when it tried this already)."""
DRIFT_HINT_SOBOLEV = ("on inputs far from orthogonal, a constant pull to the input surface with "
                      "the Laplacian-preconditioned method often converges on it (method="
                      "'sobolev', reference='input', decay=1, max_iter=400 / --method sobolev "
                      "--reference surface --decay 1 --max-iter 400)")
"""Part of the drift warning: measured on the botanic-garden bubble, 2.9 % -> 0.00 %."""


def _warnings(extra: dict[str, Any], reference_used: bool = False,
              sobolev_hint: bool = False, topology: SurfaceTopology | None = None
              ) -> list[str]:
    """Warnings about a result that met (or missed) its targets in an unwanted way.

    ``reference_used``: closeness was measured to a reference surface already, so the advice
    does not suggest it. ``sobolev_hint``: also suggest the constant pull to the surface with
    the Laplacian-preconditioned method (:data:`DRIFT_HINT_SOBOLEV`). ``topology``: given for
    runs with prescribed aspect ratios, whose shape change is forced by the topology unless
    the mesh is a disk or a sphere (paper Sec. 3.2 (5), Fig. 24).
    """
    out = []
    rel = extra["max_surface_distance_rel_bbox"]
    if rel > DRIFT_WARNING_REL_BBOX:
        how = ("raise the closeness weight (close / --close) or decay it more slowly (decay / "
               "--decay closer to 1)")
        if not reference_used:
            how += " or " + DRIFT_HINT_SURFACE
        if sobolev_hint:
            how += "; " + DRIFT_HINT_SOBOLEV
        out.append(
            f"the optimised mesh drifted from the input surface: max distance "
            f"{extra['max_surface_distance']:.4g} = {100 * rel:.2f}% of the input's bounding-box "
            f"diagonal (more than {100 * DRIFT_WARNING_REL_BBOX:g}%); to stay closer {how}"
            + ("; with planar white faces the surface may have to change shape"
               if extra.get("n_planar_faces") else "")
            + _alignment_clause(extra)
            + _topology_clause(topology)
        )
    return out


def _alignment_clause(extra: dict[str, Any]) -> str:
    """Why a planar run moved: how far the input's diagonals are from its principal
    directions (when measured and above :data:`ALIGN_NOTE_DEG`); empty otherwise."""
    med = extra.get("diagonal_principal_angle_median_deg")
    if not extra.get("n_planar_faces") or med is None or med <= ALIGN_NOTE_DEG:
        return ""
    return (f": the input's diagonals are a median {med:.0f} deg from its principal curvature "
            f"directions, and {ALIGN_REASON}")


def _topology_clause(topology: SurfaceTopology | None) -> str:
    """What the topology says about the shape change of a run with prescribed aspect ratios
    (paper Sec. 3.2 (5), Fig. 24); empty without one."""
    if topology is None:
        return ""
    if topology.disk_or_sphere:
        return ("; a disk or a sphere can keep its shape with prescribed aspect ratios (paper "
                "Sec. 3.2)")
    return (f"; with prescribed aspect ratios a mesh of this topology ({topology.describe()}) "
            "has to change shape in general: its combinatorics fixes the conformal class (paper "
            "Sec. 3.2, Fig. 24)")


#: a planar run that failed, or that met its targets more than 1 % of the bounding-box
#: diagonal off the input, says how far the input's diagonals are from the principal
#: directions when their median angle is above this (degrees). On the shared meshes (interior
#: quads): hypar 0.6 and knet1 0.02 (both converge with planarity and stay on the surface),
#: the seven others 33-43 (five fail; tubemesh and planarizednormalized_six_quad converge
#: after moving 15-16 % of the bounding-box diagonal)
ALIGN_NOTE_DEG = 5.0

#: why the principal directions matter, in the messages that report them
ALIGN_REASON = ("planar white faces with orthogonal diagonals need the diagonals along the "
                "curvature lines (paper Sec. 3.3)")


#: ... and only when at least this fraction of the quads considered has defined principal
#: directions (a sphere has none: its boundary quads' estimates are noise)
ALIGN_MIN_DEFINED = 0.25


def _principal_alignment(V: np.ndarray, F: np.ndarray) -> dict[str, float | int | None]:
    """Median and 90th percentile of :func:`diagonal_principal_angle` on ``(V, F)`` over the
    interior quads (no boundary vertex; all quads if there are none), and how many of them
    have defined principal directions; None where too few have (:data:`ALIGN_MIN_DEFINED`).
    The vertex normals of boundary vertices are one-sided, which biases their quads."""
    ang = diagonal_principal_angle(V, F)
    inner = ~boundary_edges(F)[1][F].any(axis=1)
    if inner.any():
        ang = ang[inner]
    n_used = ang.size
    ang = ang[np.isfinite(ang)]
    has = ang.size > 0 and ang.size >= ALIGN_MIN_DEFINED * n_used
    return {"diagonal_principal_angle_median_deg": float(np.median(ang)) if has else None,
            "diagonal_principal_angle_p90_deg": float(np.percentile(ang, 90)) if has else None,
            "n_principal_defined": int(ang.size)}


def _finish(out: Any, layout: Layout, F: np.ndarray, V_in: np.ndarray, X0: np.ndarray,
            scale: float, center: np.ndarray, mesh: Any, ring: np.ndarray,
            target_ratio: np.ndarray | None, tol_cos: float, cos0: float, t_start: float,
            method: str, fixed_v: np.ndarray, n_normals: int, m: int, stars: Any,
            min_diagonal: float = 0.0, reference_used: bool = False, decay: float = 0.1,
            regularised: bool = True, congruent: bool = False) -> OptimizeResult:
    """Restore the scale and collect the result figures."""
    Xs, _ = layout.split(out.x)
    V_out = Xs * scale + center
    still = np.ones(V_in.shape[0], dtype=bool)
    still[F.ravel()] = False  # vertices of no face
    still |= fixed_v
    V_out[still] = V_in[still]  # exactly, not through the scaling round trip
    L_in, L_out = diagonal_lengths(V_in, F), diagonal_lengths(V_out, F)
    frac = L_out / L_in
    n_guard = int(np.count_nonzero((frac < min_diagonal * (1 + 1e-9)).any(axis=1)))
    with np.errstate(divide="ignore", invalid="ignore"):
        diag_ratio = L_out.max(axis=1) / L_out.min(axis=1)
    flipped = int(np.count_nonzero(
        np.einsum("ij,ij->i", quad_normals(V_in, F), quad_normals(V_out, F)) <= 0))
    cos1 = float(np.max(np.abs(diagonal_cos(V_out, F))))
    status, message = int(out.status), out.message
    extra_align: dict[str, Any] = {}
    if n_normals:
        d, per_face = ring_planarity(Xs, ring)
        plan, plan_face = float(d.max()), float(per_face.max())
    else:
        plan = plan_face = 0.0
    ratio_err = 0.0
    if target_ratio is not None:
        ratio_err = float(np.max(np.abs(diagonal_ratio(V_out, F) - target_ratio) / target_ratio))
    if status != Status.CONVERGED:
        parts = []
        if cos1 > tol_cos:
            parts.append(f"max|cos| {cos1:.2e} > tol_cos {tol_cos:.0e}")
        if n_normals and out.figures.get("max_planarity", 0) > 0:
            parts.append(f"white-face planarity {plan:.2e} x mean edge")
        if parts:
            message += " (" + "; ".join(parts) + ")"
        hinge = out.figures.get("orient", 0.0)
        # without a soft regulariser the first, large steps can run into a fold or a
        # collapsed diagonal that the targets do not need (bubble mesh, close=0: stuck at
        # max|cos| 0.68 after 200 steps; 14 steps with the default close=1e-2)
        need = "need" if regularised else "may need"
        path = ("" if regularised else
                ", or the steps ran into it (this run had no regulariser, close=0 and fair=0: "
                "the default closeness weight keeps the first steps from folding quads)")
        if hinge > 0:
            Xo, _ = layout.split(out.x)
            s_area = OrientTerm(X0, F, tau=0.03).residual(Xo, Xo[:0])
            n_hinge = int(np.count_nonzero(s_area < 0))
            message += (f"; {n_hinge} quads press against the orientation limit (they would "
                        "have to shrink below 3% of their input area or flip): the targets "
                        f"{need} a fold here{path}; relax them, or pass orient=0 (--orient 0) "
                        "to allow it")
        if n_guard:
            message += (f"; {n_guard} quads press against the diagonal guard (a diagonal would "
                        f"have to shrink below {min_diagonal:g} of its input length): the "
                        f"targets {need} a collapsed quad here{path if not hinge > 0 else ''}; "
                        "relax them, or lower "
                        "min_diagonal / --min-diagonal (0 disables the guard)")
        if status == Status.CONFLICT and n_normals and cos1 <= 1e-8:
            message += (": orthogonality is met but planarity is not; the combinatorics of the "
                        "mesh may force a shape change (paper Fig. 24): lower 'close' or free "
                        "the boundary")
        if n_normals:
            align = _principal_alignment(V_in, F)
            extra_align.update(align)
            med = align["diagonal_principal_angle_median_deg"]
            if med is not None and med > ALIGN_NOTE_DEG:
                message += (f"; the input's diagonals are a median {med:.0f} deg (90 % of the "
                            "quads within "
                            f"{align['diagonal_principal_angle_p90_deg']:.0f} deg) from the "
                            f"principal curvature directions of the input surface: "
                            f"{ALIGN_REASON}, so here they need a large change of shape, or a "
                            "control mesh laid out along the curvature lines")
    extra_pl: dict[str, Any] = {}
    if n_normals:
        wq_all = white_quads(F, V_in.shape[0], boundary=True)
        nb = wq_all.center.shape[0] - stars.center.shape[0]
        exempt = wq_all.poly[stars.center.shape[0]:] if nb > 0 else wq_all.poly[:0]
        if n_normals < wq_all.center.shape[0] and exempt.shape[0]:
            d_b, pf_b = ring_planarity(Xs, exempt)
            extra_pl = {"n_exempt_boundary_white_quads": int(exempt.shape[0]),
                        "max_planarity_boundary": float(d_b.max()),
                        "max_planarity_boundary_face": float(pf_b.max())}
    surf = TriangleMeshProjector(V_in, F).max_distance(V_out)
    bbox = float(np.linalg.norm(V_in.max(axis=0) - V_in.min(axis=0)))
    out_mesh = mesh.copy(V=V_out) if (mesh is not None and hasattr(mesh, "copy")) else None
    extra = {
        "n_faces": int(m),
        "flipped_faces": flipped,
        "accepted_steps": int(out.accepted),
        "method": method,
        "scale": float(scale),
        "solve_s": float(out.solve_s),
        "factorizations": int(out.n_factor),
        "factorization_reuses": int(out.n_reused),
        "chord_steps": int(out.n_chord),
        "linear_solver": str(out.backend),
        "n_fixed": int(fixed_v.sum()),
        "n_planar_faces": int(n_normals),
        "max_surface_distance": surf,
        "max_surface_distance_rel_bbox": surf / bbox if bbox else 0.0,
        "max_displacement": float(np.linalg.norm(V_out - V_in, axis=1).max()),
        "max_diagonal_ratio": float(diag_ratio.max()) if m else 1.0,
        "min_diagonal_fraction": float(frac.min()) if m else 1.0,
        "min_diagonal_guard": float(min_diagonal),
        "n_diagonal_guard": n_guard,
    }
    extra.update(extra_pl)
    if (n_normals and not extra_align
            and extra["max_surface_distance_rel_bbox"] > DRIFT_WARNING_REL_BBOX):
        # a planar run that met its targets by moving far: its drift warning says why
        extra_align.update(_principal_alignment(V_in, F))
    extra.update(extra_align)
    # the Sobolev advice only where it applies: not with planar white faces (the surface
    # itself has to change there), not when it was this run
    tried = method == "sobolev" and decay == 1.0 and reference_used
    topology = None
    if target_ratio is not None or congruent:
        try:
            topology = surface_topology(F, V_in.shape[0])
        except (NonManifoldError, OrientationError):  # optimize takes such meshes; no genus
            extra["topology"] = None
        else:
            extra["topology"] = dataclasses.asdict(topology)
    extra["warnings"] = _warnings(extra, reference_used, sobolev_hint=not n_normals and not tried,
                                  topology=topology)
    if "max_congruence_error" in out.figures:
        extra["max_congruence_error"] = float(out.figures["max_congruence_error"])
    return OptimizeResult(
        V=V_out, mesh=out_mesh, status=status, message=message, success=status > 0,
        iterations=int(out.iterations), history=out.history, max_abs_cos=cos1,
        max_abs_cos_initial=cos0, max_planarity=plan, max_planarity_face=plan_face,
        max_ratio_error=ratio_err, wall_s=time.perf_counter() - t_start, extra=extra)

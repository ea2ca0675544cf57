"""Public interface of the Section 4 optimizer: :func:`optimize` and :func:`measure`.

``optimize`` is validate (:func:`checker_cad.solve.assemble.validate`, against the term
registry :data:`~checker_cad.solve.registry.TERMS`) -> assemble
(:func:`~checker_cad.solve.assemble.assemble`) -> :func:`~checker_cad.solve.lm.run_lm` ->
report (:func:`~checker_cad.solve.report.report`). The solver settings that depend on the
run (skew guard, damping floor, release of the soft weights) are made here.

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
only acts against folding; without E_plan a step that would take a quad below that limit,
or a diagonal below the guard's (by more than half, :data:`BARRIER_KEEP`), counts as failed
too (the limits as bounds of the step, :class:`_BarrierGuard`), and the damping also holds
the graph Laplacian (:data:`SMOOTH_WEIGHT`) until max |cos| falls to :data:`SMOOTH_UNTIL`
-- both for inputs with max |cos| above :data:`SMOOTH_FROM` only, and the step bounds only
where the damping is not smoothed (:data:`BARRIER_WITH_SMOOTH`). The diagonal guard
(``min_diagonal``) is zero unless a diagonal gets shorter than ``min_diagonal`` times its
input length, so it only acts against orthogonality being met by collapsing a diagonal.

Keywords of the built-in terms
------------------------------
The ``**terms`` of :func:`optimize` and :func:`measure` (from
:data:`~checker_cad.solve.registry.TERMS`):

orth : float
    Weight of E_orth (Eq. 1): ``sum_k ((v_k1 - v_k3) . (v_k2 - v_k4))^2``.
tol_cos : float
    Convergence of E_orth: ``max_k |cos angle(d1_k, d2_k)| <= tol_cos``.
ratio : None, float, (m,) float64 or mapping
    Target ratio ``|v0 - v2| / |v1 - v3|`` of the diagonals per quad (= aspect ratio of the
    black rectangle) for E_ratio (Eq. 2): a number, an array, or a mapping
    ``type -> ratio`` with ``face_types``. See :func:`random_ratios` for Fig. 23(c).
ratio_weight : float
    Weight of E_ratio.
face_types : (m,) array, optional
    Rectangle type per quad, for a ratio mapping and for ``congruent``.
tol_ratio : float
    Convergence of E_ratio and congruence: max relative error ``<= tol_ratio``.
congruent : float
    Weight of the congruence term: every rectangle of one type (``face_types``, or all
    quads) keeps the same diagonal lengths (developable patterns, Fig. 5).
planar : float
    Weight of E_plan (Eq. 3) on the 4-corner white faces (interior vertices with four
    quads), with their normals as extra unknowns and the unit-length term; other white
    faces are exempt. With ``planar > 0`` both E_orth and E_plan use scale-invariant
    residuals (the cosine of the diagonal angle; ``(v_j - v_k) . n_i / |v_j - v_k|``):
    the raw forms are also minimised by shrinking quads to nothing.
tol_planarity : float
    Convergence of E_plan: max white-face planarity ``<= tol_planarity`` (distance of the
    corners from the best-fit plane / mean edge length of the control mesh).
planar_boundary : bool or "chord"
    Also make planar the white faces of boundary vertices (True: the exact faces
    ``[v_i, p(i,x), p(i,mid), p(i,y)]`` closed through ``v_i``; ``"chord"``: the faces of the
    pattern's chord convention, edge points only away from the boundary's corners,
    :func:`checker_cad.mesh.pattern.checkerboard_pattern`). Off by default: like the paper
    (Sec. 3.3) only the white quads of interior vertices are constrained; boundary ones are
    reported in ``extra["max_planarity_boundary"]``. True often over-constrains the boundary.
planar_corners : (k,) int64 or (n,) bool, optional
    With ``planar_boundary="chord"``: the boundary vertices whose white face keeps the vertex
    (the boundary's corners; default :func:`checker_cad.mesh.topology.chord_keeps_vertex` of
    the input). Give the same to the pattern (``checkerboard_pattern(..., corners=)``): the
    turn angle at a vertex may cross the corner threshold while the mesh moves.
planar_ngons : bool
    Also make planar the n-gon white faces of interior vertices in five or more quads (each
    window of four consecutive ring neighbours gets a normal). Off by default (paper
    Sec. 3.3); the pipeline's ``--planar`` turns it and ``planar_boundary`` on.
planar_exempt : (k,) int64 or (n,) bool, optional
    Control vertices whose white faces E_plan leaves out (the pipeline exempts the white
    faces it found unreachable, to converge the others).
orient : float
    Weight of a hinge on the signed area ratio of every quad (zero unless a quad shrinks
    below 3 % of its input vector area or flips); 0 disables it.
min_diagonal : float
    Diagonal guard: every diagonal of every quad keeps at least this fraction of its
    input length, through the hard log-hinge ``min(0, ln(|d|^2 / (t^2 |d^0|^2)))`` (zero
    above the limit, unbounded as a diagonal collapses). Default 0.1; 0 disables it.
    The result reports ``extra["max_diagonal_ratio"]`` (long / short diagonal, max over
    the quads), ``extra["min_diagonal_fraction"]`` and ``extra["n_diagonal_guard"]``
    (quads held by the guard: a diagonal shorter than ``exp(BAND / 2)`` = 1.16 times the
    limit, where the diagonals it holds come to rest, see
    :attr:`~checker_cad.solve.residuals.orth.DiagonalGuardTerm.BAND`).
aspect_limit : float
    Aspect guard: every quad's longer diagonal stays at most this times its shorter one (the
    black rectangle's aspect once the diagonals are orthogonal), through the hard log-hinge
    ``min(0, 2 ln A - |ln(|d1|^2 / |d2|^2)|)``; converged needs the excess at most
    ``tol_aspect`` (1e-9). Default 0: off (the pipeline's all-faces planar rounds hold
    ``--max-aspect`` with it).
aspect_inset : float
    The joint gap ``g`` (a length, default 0) the aspect guard holds the plates with: each
    diagonal less ``2 g``, so the black plate as cut (every edge inset by ``g / 2``) stays
    within ``aspect_limit``.
close_midpoints : float
    With a reference and planar white faces: the row weight of the interior edges' midpoints
    (the pattern's vertices) in the closeness, point-to-plane to their own foot points
    (:class:`~checker_cad.solve.residuals.close.MidpointReferenceTerm`). Default 0: off (the
    pipeline's planar runs on a B-rep use 0.5).
close : float, optional
    Initial weight of closeness. With ``reference=None`` it pulls every vertex to its input
    position (``|v_i - v_i^0|^2``); with a reference it is the point-to-plane distance to
    the foot point on the reference surface (point-to-point on boundary vertices),
    refreshed at every accepted step. Default: 1e-2, or 1.0 with ``planar > 0`` (E_plan is
    strongly non-linear; the weaker pull let the first steps throw quads into a fold on a
    70 x 70 freeform grid: 40+ iterations instead of 10).
fair : float
    Initial weight of the fairness term: squared second differences along the polylines
    of the diagonal meshes (Fig. 5c).

Terms and stopping tests
------------------------
The energy terms come from :data:`checker_cad.solve.registry.TERMS`: a term class that
declares a ``key``, a weight keyword, a figure and a tolerance is one line in that table,
and ``optimize(..., key=weight)`` then adds it, measures its figure every step and needs
``figure <= tolerance`` to converge.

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
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any, Callable

import numpy as np

from checker_cad.errors import SolverError
from checker_cad.solve.assemble import Assembly, Below, Figures, assemble, validate
from checker_cad.solve.inputs import as_arrays, quad_normals, sobolev_matrix
from checker_cad.solve.lm import IterationInfo, LMSettings, run_lm
from checker_cad.solve.registry import TERMS, UnknownTermError, register_term
from checker_cad.solve.report import (  # noqa: F401  (re-exported: the CLI and tests use them)
    ALIGN_MIN_DEFINED,
    ALIGN_NOTE_DEG,
    ALIGN_REASON,
    DRIFT_HINT_SOBOLEV,
    DRIFT_HINT_SURFACE,
    DRIFT_WARNING_REL_BBOX,
    report,
)
from checker_cad.solve.report import principal_alignment as _principal_alignment  # noqa: F401
from checker_cad.solve.residuals.orth import diagonal_cos
from checker_cad.solve.result import OptimizeResult

__all__ = ["optimize", "measure", "IterationInfo", "TERMS", "register_term", "UnknownTermError"]

log = logging.getLogger("checker_cad.solve.api")

_METHODS = ("lm", "sobolev", "smooth")


def optimize(
    mesh_or_V: Any,
    F: np.ndarray | None = None,
    *,
    reference: Any = None,
    fixed: Any = None,
    boundary: str = "free",
    method: str = "lm",
    max_iter: int = 100,
    decay: float | None = None,
    time_limit: float | None = None,
    callback: Callable[[IterationInfo], Any] | None = None,
    verbose: bool = False,
    **terms: Any,
) -> OptimizeResult:
    """Optimise a quad control mesh for a checkerboard pattern with black rectangles (Sec. 4).


    Minimises the weighted sum of the registered energy terms (E_orth, E_ratio, E_plan,
    congruence, the orientation hinge, the diagonal guard, sliding, closeness, fairness) by
    damped Levenberg-Marquardt on an analytic sparse Jacobian, in the units of the mesh
    scaled to mean edge length 1. The method, the term keywords and the stopping tests are
    described in the module docstring (``help(checker_cad.solve.api)``).

    Parameters
    ----------
    mesh_or_V : QuadMesh or (n, 3) float64
        The control mesh, or its vertex coordinates (then ``F`` is required).
    F : (m, 4) int64, optional
        Quads, when ``mesh_or_V`` is an array.
    reference : None, "input", callable or mesh
        Reference surface: ``"input"`` (the input mesh, triangulated), any mesh with
        ``V``/``F`` or ``vertices``/``faces``, or a projector callable
        ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` in the input's units.
    fixed : (k,) int or (n,) bool, optional
        Vertices that must not move.
    boundary : {"free", "slide", "fixed"}
        Boundary vertices move freely, slide along the input boundary polyline (a hard
        point-to-polyline term, refreshed each step; corners where the boundary turns by more
        than 30 degrees stay fixed), or are fixed.
    method : {"lm", "sobolev", "smooth"}
        ``"lm"``: damped Gauss-Newton with Marquardt scaling. ``"sobolev"``: the paper's
        extension, the gradient ``g`` replaced by ``d`` with ``(L + 0.01 I) d = g`` (graph
        Laplacian of the control mesh) while ``max |cos| > 0.05``, then plain LM steps
        (smoother results from inputs far from orthogonal; many more iterations, as in the
        paper). ``"smooth"``: LM whose damping also holds the graph Laplacian,
        ``mu (D + 100 mean(D) L)``, while any hard figure is above :data:`SMOOTH_METHOD_UNTIL`
        (neighbours move alike: the shape change of planar white faces, ``--free-shape``;
        factorised in normal-equation form, so slower per step than ``"lm"``).
    max_iter : int
        Maximum number of LM steps (accepted or rejected).
    decay : float, optional
        Factor applied to the soft weights after every accepted step, in (0, 1]. Default
        (None): :data:`DECAY_PLANAR` (0.1) with ``planar > 0``, :data:`DECAY` (0.03) without.
    time_limit : float, optional
        Stop after this many seconds of LM steps (status -5, best iterate returned).
    callback : callable, optional
        ``callback(info: IterationInfo)`` after every step; raising ``StopIteration`` or
        returning ``True`` stops the run with status -1 (``Status.CALLBACK``).
    verbose : bool
        Log every iteration at INFO level on ``checker_cad.solve.api``.
    **terms
        The weights, tolerances and options of the registered energy terms
        (:data:`checker_cad.solve.registry.TERMS`): ``orth``, ``tol_cos``, ``ratio``,
        ``ratio_weight``, ``face_types``, ``tol_ratio``, ``congruent``, ``planar``,
        ``tol_planarity``, ``planar_boundary``, ``orient``, ``min_diagonal``, ``close``,
        ``fair``, and those of any term registered since; see the module docstring. A
        keyword that no registered term declares raises :class:`UnknownTermError`.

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

    Raises
    ------
    EmptyMeshError, NonQuadFaceError, IndexOutOfRangeError, NonFiniteError
        Invalid input arrays.
    DegenerateFaceError
        A quad with a zero-length diagonal.
    TargetError
        An unreachable target (a ratio <= 0 or non-finite, bad face types).
    UnknownTermError
        A keyword that no registered term declares (a :class:`SolverError`).
    SolverError
        Invalid option values.

    Examples
    --------
    >>> res = optimize(V, F, planar=1.0)            # doctest: +SKIP
    >>> res.success, res.max_abs_cos, res.max_planarity  # doctest: +SKIP
    """

    t_start = time.perf_counter()
    V_in, F, mesh = as_arrays(mesh_or_V, F)
    if method not in _METHODS:
        raise SolverError(f"unknown method {method!r}: expected one of {_METHODS}")
    choice = validate(terms, F.shape[0])
    if int(max_iter) < 0:
        raise SolverError(f"max_iter={max_iter} must be >= 0")
    if decay is None:
        decay = DECAY_PLANAR if choice.weights["planar"] > 0 else DECAY
    if not 0 < decay <= 1:
        raise SolverError(f"decay={decay} must be in (0, 1]")
    asm = assemble(V_in, F, mesh, choice, reference=reference, fixed=fixed, boundary=boundary)
    return _run(asm, t_start, method=method, max_iter=int(max_iter), decay=float(decay),
                time_limit=time_limit, callback=_Progress(verbose, callback))


def measure(mesh_or_V: Any, F: np.ndarray | None = None, **terms: Any) -> OptimizeResult:
    """The figures of a mesh as :func:`optimize` would report them after zero steps.

    The same validation, assembly and report as ``optimize(mesh_or_V, F, max_iter=0,
    close=0, reference=None, **terms)``, which callers used as a measuring tool: max |cos|,
    the white-face planarity (with ``planar > 0``), the ratio and congruence errors, and the
    further figures of ``extra``. ``status`` says whether the mesh already meets the targets
    (1) or not (0); the geometry is the input's.

    Parameters
    ----------
    mesh_or_V : QuadMesh or (n, 3) float64
    F : (m, 4) int64, optional
    **terms
        Weights, tolerances and options of the registered terms, as for :func:`optimize`
        (a positive weight switches a term's figure on, e.g. ``planar=1``).

    Returns
    -------
    OptimizeResult
    """
    t_start = time.perf_counter()
    V_in, F, mesh = as_arrays(mesh_or_V, F)
    choice = validate({"close": 0.0, **terms}, F.shape[0])
    asm = assemble(V_in, F, mesh, choice)
    decay = DECAY_PLANAR if choice.weights["planar"] > 0 else DECAY
    return _run(asm, t_start, method="lm", max_iter=0, decay=decay, time_limit=None,
                callback=None)


def _run(asm: Assembly, t_start: float, *, method: str, max_iter: int, decay: float,
         time_limit: float | None, callback: Callable[[IterationInfo], Any] | None
         ) -> OptimizeResult:
    """run_lm -> report."""
    settings = _settings(asm, method=method, max_iter=max_iter, decay=decay,
                         time_limit=time_limit, callback=callback)
    figures = Figures(asm)
    if settings.guard is not None:
        settings.guard.figures = figures  # type: ignore[attr-defined]
    cos0 = float(np.max(np.abs(diagonal_cos(asm.ctx.X0, asm.F))))
    out = run_lm(asm.problem, asm.x0, soft_weights=asm.soft, measure=figures,
                 converged=Below(asm.limits), settings=settings)
    return report(out, asm, t_start=t_start, method=method, decay=decay, cos0=cos0)


def _settings(asm: Assembly, *, method: str, max_iter: int, decay: float,
              time_limit: float | None, callback: Callable[[IterationInfo], Any] | None
              ) -> LMSettings:
    """The LM settings of a run: the Sobolev metric, and with E_plan the Schur block, the
    faster damping decrease and the skew / size guard."""
    n_normals = asm.n_normals
    lap = None
    if method == "sobolev":
        n = asm.ctx.n_vertices
        lap = sobolev_matrix(asm.F, n, asm.free[: 3 * n])
        if n_normals:
            import scipy.sparse as sp

            lap = sp.block_diag([lap, sp.identity(3 * n_normals)], format="csr")
    smooth = None
    smooth_until, smooth_figures = SMOOTH_UNTIL, ("max_abs_cos",)
    # an input far from orthogonal: smoothed damping and step bounds (issue 21)
    far = method == "lm" and not n_normals and float(
        np.max(np.abs(diagonal_cos(asm.ctx.X0, asm.F)), initial=0.0)) > SMOOTH_FROM
    if (far and SMOOTH_WEIGHT > 0 and asm.F.shape[0] <= SMOOTH_MAX_FACES) or method == "smooth":
        n = asm.ctx.n_vertices
        smooth = sobolev_matrix(asm.F, n, asm.free[: 3 * n], eps=0.0)
        if n_normals:  # the normals are not smoothed
            import scipy.sparse as sp

            smooth = sp.block_diag([smooth, sp.csr_matrix((3 * n_normals, 3 * n_normals))],
                                   format="csr")
    if method == "smooth":
        smooth_until = SMOOTH_METHOD_UNTIL
        smooth_figures = tuple(cls.figure for cls in asm.figure_terms)  # type: ignore[misc]
    # a far input held on its reference surface without the smoothed damping (above
    # SMOOTH_MAX_FACES): damped first steps and a faster-falling damping (SURFACE_MU0)
    plain_surface = far and smooth is None and asm.ctx.projector is not None
    # inside Gauss-Newton's quadratic basin the soft regularisers are dropped (SOFT_RELEASE)
    near = Below({cls.figure: SOFT_RELEASE for cls in asm.figure_terms})  # type: ignore[misc]
    # with a reference surface the pull is never released, but fades faster once close
    near_from = SURFACE_NEAR_FROM if plain_surface else NEAR_SURFACE_FROM
    near_surface = Below({cls.figure: near_from  # type: ignore[misc]
                          for cls in asm.figure_terms})
    return LMSettings(max_iter=max_iter, method="lm" if method == "smooth" else method,
                      laplacian=lap, callback=callback,
                      chord=CHORD_STEPS, decay=decay, n_block=3 * n_normals,
                      mu0=SURFACE_MU0 if plain_surface else LMSettings.mu0,
                      mu_shrink=(PLANAR_MU_SHRINK if n_normals else SURFACE_MU_SHRINK
                                 if plain_surface else 1.0 / 3.0),
                      mu_shrink_hard=(PLANAR_MU_SHRINK if n_normals else HARD_MU_SHRINK
                                      if asm.ctx.projector is None else None),
                      guard=(_SkewGuard(asm) if n_normals
                             else _barrier_guard(asm) if far and (
                                 smooth is None or BARRIER_WITH_SMOOTH) else None),
                      smooth=smooth, smooth_weight=SMOOTH_WEIGHT, smooth_until=smooth_until,
                      smooth_figures=smooth_figures,
                      smooth_cg=SMOOTH_CG,
                      smooth_guard=(_sliver_guard(asm) if smooth is not None
                                    and method != "smooth" else None),
                      smooth_floor=SLIVER_FLOOR,
                      release=near if (decay < 1.0 and asm.ctx.projector is None) else None,
                      near=near_surface if (far and asm.ctx.projector is not None) else None,
                      near_decay=NEAR_SURFACE_DECAY,
                      time_limit=None if time_limit is None else float(time_limit))


class _SkewGuard:
    """``x -> bool``: whether a trial step is admissible (see :data:`SKEW_GUARD_COS`,
    :data:`SKEW_GUARD_STEP` and :data:`SIZE_GUARD`).

    A step may not make any quad much more skewed than the worst one so far: on a 100k
    freeform grid single GN steps threw a few quads from |cos| 0.57 to 0.99, after which LM
    crawled (58 steps in 300 s); such steps are shortened (the 1/2, 1/4 retries) or damped
    instead. Nor may it grow the mesh without bound: E_orth and E_plan are scale-invariant
    here, and once the pull has decayed nothing else holds the size (the torus with
    ``method="sobolev"`` grew 94x while its energy fell, and that was the "best iterate").
    """

    def __init__(self, asm: Assembly) -> None:
        self.layout, self.F, self.used = asm.layout, asm.F, asm.ctx.used
        X0 = asm.ctx.X0
        self.bbox0 = (float(np.linalg.norm(np.ptp(X0[self.used], axis=0)))
                      if self.used.any() else 0.0)
        self.figures: Figures | None = None  # the run's figures: the last max |cos|
        self.n_now = quad_normals(X0, self.F)  # the quads' normals at the current iterate

    def _flipped(self, Vx: np.ndarray) -> int:
        """Quads a trial step turns over: normal against the current iterate's."""
        return int(np.count_nonzero(np.einsum("ij,ij->i", quad_normals(Vx, self.F),
                                              self.n_now) <= 0.0))

    def update(self, x: np.ndarray) -> None:
        """After an accepted step: its quad normals are the reference of the next."""
        self.n_now = quad_normals(self.layout.split(x)[0], self.F)

    def __call__(self, x: np.ndarray) -> bool:
        Vx, _ = self.layout.split(x)
        c = float(np.max(np.abs(diagonal_cos(Vx, self.F)), initial=0.0))
        current = self.figures.last_cos if self.figures is not None else math.inf
        if c > max(SKEW_GUARD_COS, current + SKEW_GUARD_STEP):
            return False
        if self._flipped(Vx):
            # one step that turns a quad over (a fold, not the gradual turn of a changing
            # shape) is refused: the fold would rank every later iterate below the input and
            # the run would hand back its input unchanged after all its accepted steps
            # (issue 15: --planar a silent no-op)
            return False
        return float(np.linalg.norm(np.ptp(Vx[self.used], axis=0))) <= SIZE_GUARD * self.bbox0


def _sliver_guard(asm: Assembly) -> "_SliverGuard | None":
    """The :data:`SLIVER_GUARD` of the smoothed runs (None without the diagonal guard)."""
    if not SLIVER_GUARD:
        return None
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm

    orient = next((t for t in asm.terms if isinstance(t, OrientTerm)), None)
    diag = next((t for t in asm.terms if isinstance(t, DiagonalGuardTerm)), None)
    return None if diag is None else _SliverGuard(asm, orient, diag)


def _barrier_guard(asm: Assembly) -> "_BarrierGuard | None":
    """The step bound of an E_orth run (None without the orientation hinge and the
    diagonal guard, or with ``BARRIER_GUARD`` off)."""
    if not BARRIER_GUARD:
        return None
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm

    orient = next((t for t in asm.terms if isinstance(t, OrientTerm)), None)
    diag = next((t for t in asm.terms if isinstance(t, DiagonalGuardTerm)), None)
    if orient is None and diag is None:
        return None
    return _BarrierGuard(asm, orient, diag)


class _BarrierGuard:
    """``x -> bool``: the orientation limit and the diagonal guard as bounds of the step.

    A trial step is inadmissible when it takes a quad's signed area ratio ``s`` (see
    :class:`~checker_cad.solve.residuals.orth.OrientTerm`) below ``min(tau, s_now) *
    BARRIER_KEEP``, or a diagonal's length fraction below ``min(t, f_now) * BARRIER_KEEP``:
    the hinges then only see quads that are already at their limit, and a step that would
    throw a quad over (a fold) is shortened (the 1/2, 1/4 retries) or damped, like a
    trust region, instead of being accepted and undone by the hinge over many steps.
    """

    def __init__(self, asm: Assembly, orient: Any, diag: Any, keep: float | None = None
                 ) -> None:
        self.layout, self.orient, self.diag = asm.layout, orient, diag
        self.keep = BARRIER_KEEP if keep is None else float(keep)
        self.s_min: np.ndarray | None = None
        self.f_min: np.ndarray | None = None
        self._last: tuple[np.ndarray, Any, Any] | None = None
        self.update(asm.x0)

    def _state(self, x: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``s`` and ``ln(q / t^2)`` at ``x``; the last point's are kept (the accepted
        iterate's bounds are those of its trial, 2 of 3 such evaluations per step at 100k
        quads), and both terms share one gather of the diagonals."""
        last = self._last
        if last is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            return last[1], last[2]
        Vx, _ = self.layout.split(x)
        shared: dict = {}
        s = self.orient._s(Vx, shared)[0] if self.orient is not None else None
        f = self.diag._q(Vx, shared)[0] if self.diag is not None else None  # ln(q / t^2)
        self._last = (x.copy(), s, f)
        return s, f

    def update(self, x: np.ndarray) -> None:
        """The accepted iterate ``x``: the bounds of the next step."""
        s, f = self._state(x)
        if s is not None:
            self.s_min = np.minimum(s, self.orient.tau) * self.keep
        if f is not None:
            # in log terms: ln(q / t^2) >= min(0, now) + 2 ln(keep)
            self.f_min = np.minimum(f, 0.0) + 2.0 * math.log(self.keep)

    def __call__(self, x: np.ndarray) -> bool:
        s, f = self._state(x)
        if s is not None and bool(np.any(s < self.s_min)):
            return False
        return not (f is not None and bool(np.any(f < self.f_min)))


class _SliverGuard(_BarrierGuard):
    """``x -> bool``: :data:`SLIVER_GUARD`. The bounds of :class:`_BarrierGuard` with
    ``keep`` :data:`SLIVER_KEEP`, and the black aspect: no quad's long / short diagonal may
    pass ``max(SLIVER_ASPECT, SLIVER_GROW x its current one)`` in one step."""

    def __init__(self, asm: Assembly, orient: Any, diag: Any) -> None:
        self.a_max: np.ndarray | None = None
        super().__init__(asm, orient, diag, keep=SLIVER_KEEP)

    def _aspect(self, x: np.ndarray) -> np.ndarray:
        """``|ln(|d1|^2 / |d2|^2)|`` per quad ``(m,)``, from the last gather of the
        diagonals (``_state``)."""
        self._state(x)
        assert self._last is not None
        f = self._last[2]  # ln(q / t^2) = ln |d|^2 - ln(t^2 |d0|^2)
        return np.abs(f[:, 0] - f[:, 1] + self.diag.log_t[:, 0] - self.diag.log_t[:, 1])

    def update(self, x: np.ndarray) -> None:
        super().update(x)
        if self.a_max is None or SLIVER_FROM_NOW:
            self.a_max = np.maximum(self._aspect(x) + 2.0 * math.log(SLIVER_GROW),
                                    2.0 * math.log(SLIVER_ASPECT))

    def __call__(self, x: np.ndarray) -> bool:
        if not super().__call__(x):
            return False
        return not bool(np.any(self._aspect(x) > self.a_max))


class _Progress:
    """The callback of :func:`run_lm`: logs every step with ``verbose``, then calls the
    user's callback."""

    def __init__(self, verbose: bool, callback: Callable[[IterationInfo], Any] | None) -> None:
        self.verbose, self.callback = bool(verbose), callback

    def __call__(self, info: IterationInfo) -> Any:
        if self.verbose:
            log.info("iter %d %s max|cos|=%.3e E=%.3e mu=%.1e", info.iteration,
                     "ok " if info.accepted else "rej", info.figures["max_abs_cos"],
                     info.figures["total"], info.figures["mu"])
        if self.callback is not None:
            return self.callback(info)
        return None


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

HARD_MU_SHRINK = 0.1
"""E_orth runs without a reference surface lower the damping by up to 10x per well-predicted step
(instead of 3x) once every soft weight is 0 (released at :data:`SOFT_RELEASE` or decayed below
its cutoff): the last steps are then Gauss-Newton's, not held to about one decade of max |cos| per step by the damping. Issue 21,
100k-quad saddle, 20 % jitter, library defaults: 13 -> 10 steps (the tail 2.6e-5, 3.7e-6,
3.9e-7, 1.9e-8, 8.4e-10, 1.3e-11 -> 2.3e-5, 2.2e-8, 2.1e-11). From the first step on the 1k
grid and the bubble mesh took one step more; once the decayed surface pull reached 0, the grid
sheared by 1 of tests/solve took 37 steps instead of 29."""

SURFACE_MU0 = 0.1
SURFACE_MU_SHRINK = 0.1
SURFACE_NEAR_FROM = 1e-2
"""E_orth runs from inputs far from orthogonal (max |cos| > :data:`SMOOTH_FROM`) held on a
reference surface without the smoothed damping (more than :data:`SMOOTH_MAX_FACES` quads: the
command's default path at 100k quads) start with the damping ``mu = SURFACE_MU0`` instead of
1e-4, lower it by up to SURFACE_MU_SHRINK per well-predicted step (instead of 1/3), and fade
the pull by :data:`NEAR_SURFACE_DECAY` per step from max |cos| SURFACE_NEAR_FROM on (instead
of :data:`NEAR_SURFACE_FROM`). The point-to-plane pull damps only the normal moves: from
``mu = 1e-4`` the first Gauss-Newton step moved every vertex along the surface at once,
thousands of quads met the orientation limit, and the step that was accepted left a quad with
parallel diagonals pressed against the barrier. Issue 21, 316 x 316 saddle, 20 % jitter,
surface closeness 1 decaying by 0.5: stalled at its input after 29 steps (max |cos| 0.73,
``mu`` 1e5) -> 15 steps to max |cos| 8e-13, no flip, drift 3e-4 x bbox. The same path on the
50 x 50 and 70 x 70 grids of tests/solve (``SMOOTH_MAX_FACES`` set to 0): 20, 38, 24 -> 10,
7, 9 steps (mu0 0.1 alone: 17 on the 100 x 100 one; mu0 1 at 100k: no fewer steps; the
near-surface fading from 1e-4 on the 70 x 70 one: 22 steps; from 1e-2 on the smoothed runs too,
the closed torus of tests/test_pipeline.py left its surface by 2.5e-3 x bbox). The isotropic
pull of ``optimize()``'s default closeness (to the input positions) damps every move: its runs
keep 1e-4."""

SOFT_RELEASE = 1e-4
"""The soft weights (closeness, fairness) drop to zero once every hard figure (max |cos|,
planarity, ratio and congruence errors) is at or below this: from there Gauss-Newton converges
quadratically and the remaining moves are of the residual's size, while a weight decaying by
``decay`` per step would hold the residual at its own size, one step per decade. Not with
``decay=1`` (constant weights, as asked), and not with a reference surface: there the pull
keeps the last Gauss-Newton steps on the surface (a box's flat faces: 0.02 mm off their planes
without it, 0 with it)."""

NEAR_SURFACE_FROM = 1e-4
NEAR_SURFACE_DECAY = 0.01
"""With a reference surface (the command's default closeness) the soft weights decay by at
most NEAR_SURFACE_DECAY per step (instead of ``decay``, 0.5 by default) once every hard figure
is at or below NEAR_SURFACE_FROM, on inputs far from orthogonal (max |cos| >
:data:`SMOOTH_FROM`). The pull is not released there (see :data:`SOFT_RELEASE`), but at 0.5 per
step it held the last steps to about one decade of max |cos| each. Issue 21, 10k-quad saddle,
20 % jitter, seeds 0-1, 30 % seed 0, to max |cos| 1e-10: 10, 10, 10 steps -> 7, 7, 8; drift
1e-11 -> <= 6e-7 x bbox (the 30 % one 3.5e-4 either way). From 1e-2 at 0.1 per step the
closed torus of tests/test_pipeline.py drifted 2.3e-3 x bbox (now 3.3e-5, 21 steps instead
of 23). Not for near-orthogonal inputs: two faces of a box (3 x 3 quads, sliding boundary,
tests/pipeline/test_regions.py) stalled at max |cos| 3e-7. With a free boundary it helped the
wave facade (``--planar --free-shape``: 275 -> 135 steps, every interior white face flat)
but took the torus off its surface, so that case is left out. The test is made on the
iterate a step reaches (it was on the one the step left, a step late): the 10k-quad saddle,
20 % jitter, seeds 0-2, to max |cos| 1e-10: 7, 7, 7 -> 6, 6, 6 steps, drift <= 2e-6 x bbox."""

SMOOTH_WEIGHT = 100.0
"""E_orth runs with ``method="lm"`` from an input with max |cos| > :data:`SMOOTH_UNTIL` damp
their first steps with the graph Laplacian too: ``(J^T J + mu (D + SMOOTH_WEIGHT mean(D) L))
dx = -g`` (``D`` Marquardt's diagonal, ``L`` the graph Laplacian of the edges, kron I_3), so
that a step moves neighbours alike instead of collapsing single quads. Issue 21, a 10k-quad
saddle grid with 20 % in-plane jitter, surface closeness (the CLI's first attempt), three
seeds: 22, 20, 28 steps with 96, 9, 83 quads at the diagonal guard, long / short diagonal up to
35 and 0.6 % drift from the surface without it; 10-11 steps to max |cos| 1e-12, none at the
guard, ratio 3.8, drift < 1e-11 with it (weight 10: ratio 8-12; 1000: ratio 3.6, but the tube
of tests/solve 17 steps and 1.2 % drift against 8 and 0 %). The smoothed system is factorised
in normal-equation form (about 2.5x the cost of the Woodbury form at 10k quads), so it is
used only while max |cos| > SMOOTH_UNTIL."""

SMOOTH_UNTIL = 0.2
"""The smoothed damping stops at this max |cos| (0.05 measured the same step counts)."""

SMOOTH_METHOD_UNTIL = 1e-3
"""With ``method="smooth"`` the damping holds the Laplacian (weight :data:`SMOOTH_WEIGHT`)
while any hard figure (max |cos|, planarity, ...) is above this; then plain LM steps converge
quadratically. Issue 21, the 50 x 50 parallelogram facade on a wave (diagonals 33 deg off the
principal directions), interior white faces planar, closeness to the positions decaying by
0.1: ``"lm"`` 100 steps without converging (max |cos| 9e-5, planarity 3e-5), ``"sobolev"``
64 steps; ``"smooth"`` 22 steps smoothed throughout, 14 with this switch (weights 1, 10, 300,
1000: 100+, 74, 57, 27 steps). Not the default for planar runs: the 100 x 100 freeform grid
drifted 1.1 % of its bounding-box diagonal instead of 0.3 % (and factorised without PARDISO,
10 s instead of 6.3 s); the 656-quad planarizednormalized_six_quad took 121 steps against
98, the closed torus 18 against 33 (drift 16 % against 69 %)."""

BARRIER_WITH_SMOOTH = False
"""The step bounds (:class:`_BarrierGuard`) are used only without the smoothed damping (above
:data:`SMOOTH_MAX_FACES` quads, or with ``SMOOTH_WEIGHT`` 0). Issue 21, 100 x 100 sheared
saddle grids (10 % jitter), the command's first attempt: with the bounds the grid sheared by 1
stalled at its input (seeds 0, 1; on seed 0 the bounds refused 40 of 60 trial steps and
the damping only made them smaller), the one sheared by 0.5 took 21 steps; without them 24,
23 and 14, 16 steps (with the guard's :attr:`~checker_cad.solve.residuals.orth.DiagonalGuardTerm.BAND`),
no flipped quad. The jittered saddles (20 % seeds 0-2, 30 % seed 0): 6, 6, 6, 7 steps
without them, no flipped quad (seed 0 6 steps with them too)."""

SMOOTH_CG = 0
"""With ``n > 0`` the smoothed steps are solved inexactly: at most ``n`` conjugate-gradient
steps on the smoothed system, preconditioned by the plain system's factorisation (the Woodbury
form) and started from the plain step (factorised after a rejected one). Off: jittered
10k-quad saddle, two seeds, surface closeness: 10 and 10 steps, 2.7 and 2.1 s of linear solves
factorised; 9 and 9 steps, 0.95 and 1.13 s with 10 CG steps (5: 0.86-0.97 s; 20 and 30:
1.2-1.6 s); but with 10 spot_quadrangulated (closeness to positions) stalled at max |cos| 0.39
(12 steps to the target factorised, 15 with 20 CG steps) and the grid sheared by 1 of
tests/solve took 43 steps instead of 29."""

SMOOTH_MAX_FACES = 50000
"""No smoothed damping above this many quads: on the 100k-quad jittered saddle (the library
defaults) the smoothed steps cost 49 s of linear solves factorised (13 steps; 12 s without
them, also 13 steps and no flip) and 37 steps with the CG solves."""

SMOOTH_FROM = 0.3
"""Only inputs with max |cos| above this get the smoothed damping: near-rectangular small
meshes (a 3 x 3 rectangle grid of 1000 x 800 with sliding boundary, max |cos| 0.22, in
tests/pipeline/test_regions.py) were led into a stall by it (weights 30 and 100; 10 was
fine)."""

BARRIER_GUARD = True
"""E_orth runs treat the orientation limit and the diagonal guard as bounds of the step
(:class:`_BarrierGuard`). On the jittered saddle with plain damping the first accepted step
flipped 75 quads (the hinges' energy was smaller than E_orth's gain), and the next 12 steps
undid the folds; with the bound no quad flipped (28, 24, 12 steps for the three seeds against
22, 20, 28; drift 0.03 % against 0.6 %). With the smoothed damping it rarely acts, and is
not used there (:data:`BARRIER_WITH_SMOOTH`). Used for inputs with max |cos| >
:data:`SMOOTH_FROM` only: on the 24 x 10 tube of tests/solve (max |cos| 0.26) it raised the
drift from 0.7 % to 1.3 %."""

BARRIER_KEEP = 0.5

SLIVER_GUARD = False
"""Off by default (see the trade-off at the end). E_orth runs with the smoothed damping (:data:`SMOOTH_WEIGHT`) refuse steps that make
slivers (:class:`_SliverGuard`): a diagonal through the diagonal guard, a quad through the
orientation limit, or a quad's long / short diagonal past ``max(SLIVER_ASPECT, SLIVER_GROW x
its current one)``. A refused smoothed step raises a floor under the smoothing's share of the
damping (:data:`SLIVER_FLOOR`, then x3 per refusal) that does not fall with ``mu``
(:attr:`~checker_cad.solve.lm.LMSettings.smooth_guard`); a refused plain step is shortened or
damped. Without it the smoothing faded with ``mu`` (1e-4 at the start): the first steps were
nearly plain Gauss-Newton steps that slid the interior of a parallelogram grid along the
surface (up to 9 edge lengths) and left strips of slivers along its sheared sides, pinned by
the guard to the end. Issue 21, 100 x 100 grids, the command's first attempt (surface
closeness 1 decaying by 0.5), before -> after: shear 0.6 (no jitter) 18 -> 26 steps, 319 -> 0
quads at the guard, long / short diagonal max 27.1 -> 6.3 (p99 25 -> 3.3), drift 1.3e-3 ->
8.8e-3 x bbox; shear 1 (10 % jitter) 24 -> 41 steps, 1,015 -> 0 at the guard, max 41 -> 8.8
(p99 34 -> 4.9), drift 4.9e-3 -> 2.4e-2; the jittered saddle (20 %, seed 0) 6 -> 8 steps.
Growth bounds 1.05 and 1.1, the floor on the whole damping, or a fixed cap of the aspect
(relative to the input) stalled the shear-1 grid (status -4 at max |cos| 0.6-0.7).

Why it is off: the CLI path, median of 3, load 5-6.6, against ``least_squares`` with the
decaying closeness in the same run (``bench_optimize.py --hard``), off -> on: shear 0.6 0.76
-> 0.74 of scipy's time; shear 1 0.78 -> 2.94 (its 2.4 % drift sends the command to its drift
retry, 27 s; the solver's own time is the same, 0.71 -> 0.74); the jittered saddles (20 %,
seeds 0-2) 0.34, 0.24, 0.27 -> 0.28, 0.56, 0.22 (seed 1: 6 -> 14 steps). The sliver-free
shape of a strongly sheared grid needs more than ``retry.DRIFT_LIMIT`` of shape change."""

SLIVER_KEEP = 1.0
"""See :data:`SLIVER_GUARD`."""

SLIVER_FLOOR = 1e-2
"""See :data:`SLIVER_GUARD`."""

SLIVER_ASPECT = 4.0
SLIVER_GROW = 1.25
SLIVER_FROM_NOW = True
"""See :class:`_SliverGuard`."""
"""A step may take a quad at most this far (as a fraction) below the limit or its current
value, whichever is lower."""

SIZE_GUARD = 3.0
"""With E_plan a step may not make the mesh's bounding-box diagonal more than this many times
the input's (the scale-invariant residuals do not hold the size once the pull has decayed)."""

SKEW_GUARD_COS = 0.9
"""Steps that leave every quad at |cos| <= this are never refused by the skew guard."""
SKEW_GUARD_STEP = 0.25
"""Otherwise a step may raise the largest |cos| of the diagonals by at most this much."""


"""Stage 2 of the pipeline: the optimizer kept on the input surface.

:func:`optimise` runs :func:`checker_cad.solve.optimize` (E_orth, optional E_plan / E_ratio)
on a :class:`~checker_cad.pipeline.remeshing.ControlMesh` through its closeness term with our
projector, then snaps the curve vertices onto their curves and re-converges the rest (the snap
round, :data:`SNAP_MAX_ITER`), polishing a stalled result (:func:`_polish`,
:data:`POLISH_COS`). The result is an :class:`OptimiseStage`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from checker_cad.pipeline.remeshing import ControlMesh
from checker_cad.projection import BrepSurfaceProjector, SurfaceProjector

__all__ = ["BAND_FRACTION", "DEFAULT_TOLERANCE", "FLAT_FACE", "NEAR_SURFACE", "ORTH_TARGET",
           "POLISH_COS", "SNAP_MAX_ITER", "OptimiseStage", "polish_orthogonality",
           "special_white_planarity",
           "OptimizerOptions", "optimise"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")

#: default distance tolerance of :func:`optimise` with planar white faces, as a fraction of the
#: surface's bounding-box diagonal (issue 5)
DEFAULT_TOLERANCE = 1e-3

#: with planar white faces on a B-rep: row weight of the interior edges' midpoints (the
#: pattern's vertices) in the closeness term (the solver's ``close_midpoints``, issue 14)
MIDPOINT_ROW_WEIGHT = 0.5


@dataclass(frozen=True)
class OptimiseStage:
    """Result of :func:`optimise`.

    Attributes
    ----------
    mesh : QuadMesh
        The optimised control mesh.
    result : OptimizeResult
        The optimizer's own result (status, message, figures).
    max_distance, max_distance_rel : float
        Largest distance of a control vertex to the input surface, absolute and divided by
        the surface's bounding-box diagonal.
    mean_distance : float
    rounds : int
        Optimizer runs: 2 when curve vertices were snapped and the rest re-converged.
    first : OptimizeResult or None
        The first run's result when there were two (``result`` is the last one).
    schedule : dict
        How closeness was handled (:func:`_run_within_tolerance`): ``"mode"`` is
        ``"decaying pull"`` or ``"tolerance band"``, with the runs' iterations, why each
        stopped, the band and the drift at the hand-over; ``"planarity_blocked"`` is true
        when planar white faces were not reachable within the distance tolerance.
    """

    mesh: Any
    result: Any
    max_distance: float
    max_distance_rel: float
    mean_distance: float
    rounds: int = 1
    first: Any = None
    schedule: dict[str, Any] = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        """LM steps over all runs."""
        extra = int(self.schedule.get("iterations_before", 0))
        return int(self.result.iterations + (self.first.iterations if self.first is not None else 0) + extra)

    @property
    def max_abs_cos_initial(self) -> float:
        """Max |cos| of the input control mesh (before the first run)."""
        if "max_abs_cos_initial" in self.schedule:  # several runs in the tolerance band
            return float(self.schedule["max_abs_cos_initial"])
        return float((self.first or self.result).max_abs_cos_initial)


# ---------------------------------------------------------------------------- options
@dataclass(frozen=True)
class OptimizerOptions:
    """The keyword arguments of :func:`checker_cad.solve.optimize` that the runs of one
    :func:`optimise` call share, built in one place (:func:`_setup`).

    Each run varies them with :meth:`with_` / :meth:`without` and calls :meth:`run`, the one
    place that calls the optimizer; :meth:`measure` gives a mesh's figures.
    """

    kwargs: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, kw: "OptimizerOptions | Mapping[str, Any] | None") -> "OptimizerOptions":
        return kw if isinstance(kw, OptimizerOptions) else cls(dict(kw or {}))

    def __contains__(self, name: str) -> bool:
        return name in self.kwargs

    def get(self, name: str, default: Any = None) -> Any:
        return self.kwargs.get(name, default)

    def with_(self, **changes: Any) -> "OptimizerOptions":
        return OptimizerOptions({**self.kwargs, **changes})

    def without(self, *names: str) -> "OptimizerOptions":
        return OptimizerOptions({k: v for k, v in self.kwargs.items() if k not in names})

    def run(self, mesh: Any, *, reference: Any, close: float, max_iter: int, **more: Any) -> Any:
        """:func:`checker_cad.solve.optimize` with these options (``more`` overrides them)."""
        from checker_cad.solve import optimize

        return optimize(mesh, reference=reference, close=close, max_iter=int(max_iter),
                        **{**self.kwargs, **more})

    def measure(self, mesh: Any) -> Any:
        """The figures of ``mesh`` under these options' term settings
        (:func:`checker_cad.solve.measure`; the solver settings are left out)."""
        from checker_cad.solve import measure
        from checker_cad.solve.registry import term_keywords

        terms = term_keywords()
        return measure(mesh, **{k: v for k, v in self.kwargs.items()
                                if k in terms and k != "close"})


@dataclass
class _Setup:
    """What :func:`optimise` derives from its arguments before the first run."""

    opts: OptimizerOptions
    fixed: np.ndarray | None  # vertices that never move (boundary with fix_boundary, corners)
    reference: Any  # the closeness reference for the first run
    on_curve: np.ndarray | None  # vertices that belong on boundary / feature curves
    sharp: np.ndarray  # of those, the ones on sharp edges inside the mesh
    callback: Any  # the user's optimizer callback
    tol_abs: float | None  # the distance tolerance in model units (planar only)


# ---------------------------------------------------------------------------- stage 2
def optimise(
    control: ControlMesh,
    *,
    planar: bool | float = False,
    ratio: Any = None,
    close: float = 1.0,
    fix_boundary: bool = False,
    boundary: str = "slide",
    max_iter: int = 200,
    snap: bool = True,
    tolerance: float | None = None,
    free_shape: bool = False,
    orthogonality_first: bool = True,
    **optimizer_kwargs: Any,
) -> OptimiseStage:
    """Optimise the control mesh for orthogonal diagonals, staying on the input surface.

    Parameters
    ----------
    control : ControlMesh
    planar : bool or float
        Planar white quads (E_plan); a float is its weight (``True`` is 1).
    ratio : float or (m,) float64, optional
        Target diagonal ratio per quad (E_ratio).
    close : float
        Weight of the closeness-to-surface term.
    fix_boundary : bool
        Keep the boundary vertices where they are (they already lie on the boundary curves).
    boundary : {"slide", "free", "fixed"}
        How the optimizer treats boundary vertices (``"slide"``: along the input boundary;
        they are also pulled onto the surface's boundary curves by the projector).
    max_iter : int
    snap : bool
        After convergence, put the vertices that started on boundary or sharp feature curves
        exactly onto those curves, hold them and re-converge the rest (a second, short run).
    tolerance : float or None
        With planar white faces: the largest distance from the surface allowed, as a fraction
        of its bounding-box diagonal (issue 5: 1e-3). The closeness pull decays as usual; if
        the mesh drifts past ``BAND_FRACTION x tolerance`` it is held within that band instead
        (a dead-band pull at constant weight) and planarity is converged there, or, when the
        band makes planarity unreachable, the result says so (``schedule["planarity_blocked"]``,
        not converged). None (default): the decaying pull alone (the mesh may drift; coarse
        meshes need to, e.g. a 63-quad hypar). Issue 5's figure is :data:`DEFAULT_TOLERANCE`.
        A planar run that would end more than :data:`NEAR_SURFACE` x bbox off the surface
        without a tolerance is run again held within that band (planarity first would leave
        the design); ``free_shape`` allows the shape change.
    orthogonality_first : bool
        With ``planar``: polish a result that misses max |cos| <= :data:`ORTH_TARGET`
        (False: a caller that retries does it at the end, :func:`polish_orthogonality`).
    free_shape : bool
        With ``planar``: the closeness pull decays to zero and the mesh may leave the surface
        as far as planar white faces need (paper Fig. 24); ``tolerance`` is ignored and the
        drift is reported (``max_distance_rel``).
    **optimizer_kwargs
        Passed on to :func:`checker_cad.solve.optimize`.

    Returns
    -------
    OptimiseStage
        With ``planar``, every white face is constrained (``planar_boundary`` and
        ``planar_ngons`` default to True): the interior ones first, then all of them from the
        converged state (:func:`_all_faces`); boundary / n-gon white faces that cannot be made
        flat are left out and named (``schedule["exempt_white"]``; the report fails them). Orthogonal diagonals come first: a planar run that misses
        planarity still ends with max |cos| <= :data:`ORTH_TARGET` when it can
        (``schedule["orthogonality_first"]``).
    """
    check_tolerance(tolerance)
    args = dict(planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary,
                boundary=boundary, max_iter=max_iter, snap=snap)
    if not planar:
        return _optimise_core(control, tolerance=tolerance, **args, **optimizer_kwargs)
    return _optimise_planar(control, tolerance, free_shape, orthogonality_first, args,
                            dict(optimizer_kwargs))


def _optimise_planar(control: ControlMesh, tolerance: float | None, free_shape: bool,
                     orthogonality_first: bool, args: dict[str, Any],
                     kw: dict[str, Any]) -> OptimiseStage:
    """:func:`optimise` with planar white faces: staged, held near the surface, polished.

    Every white face is constrained (``planar_boundary`` and ``planar_ngons`` default to
    True in ``kw``); a run that ends planar only by leaving the surface farther than
    :data:`NEAR_SURFACE` without a tolerance is re-run held near it; then orthogonality is
    polished unless ``orthogonality_first`` is False.

    Parameters
    ----------
    control : ControlMesh
        The control mesh and its projector.
    tolerance : float or None
        As in :func:`optimise` (ignored with ``free_shape``).
    free_shape : bool
        Let the mesh leave the surface as far as planarity needs.
    orthogonality_first : bool
        Polish orthogonality at the end.
    args : dict
        :func:`optimise`'s term and boundary arguments (``planar``, ``ratio``, ``close``, ...).
    kw : dict
        A copy of the optimizer keywords, updated here.

    Returns
    -------
    OptimiseStage
    """
    # --planar means every white panel is flat (issue 14): the boundary and n-gon ones too,
    # the boundary ones as the chord convention makes them (flat by construction at
    # valence 3; ``planar_boundary=True``: the exact boundary)
    kw.setdefault("planar_boundary", "chord")
    kw.setdefault("planar_ngons", True)
    if isinstance(control.projector, BrepSurfaceProjector):
        # the pattern's vertices (the edge midpoints) held on the B-rep too (issue 14)
        kw.setdefault("close_midpoints", MIDPOINT_ROW_WEIGHT)
    _chord_corners(control.mesh, kw)
    if free_shape:
        tolerance = None  # the pull decays to zero: the shape may change (paper Fig. 24)
    stage = _staged(control, tolerance, args, kw,
                    drift_target=None if free_shape else DEFAULT_TOLERANCE)
    limit = None if free_shape or tolerance is not None else NEAR_SURFACE
    if limit is not None and stage.result.success and stage.max_distance_rel > limit:
        # planar only by leaving the surface: the best planar state near it instead
        stage = _near_surface(control, stage, limit, args, kw)
    if not orthogonality_first:
        return _with_corners(stage, kw)
    return _with_corners(
        _orthogonality_first(control, stage, {**args, "free_shape": bool(free_shape)}, kw), kw)


def _chord_corners(mesh: Any, kw: dict[str, Any]) -> None:
    """Under the chord convention (``planar_boundary="chord"``): decide once, on ``mesh``, which
    boundary vertices keep their vertex (``planar_corners``,
    :func:`checker_cad.mesh.topology.chord_keeps_vertex`), so that every round's E_plan and the
    pattern (``schedule["chord_corners"]``) use the same white faces."""
    pb = kw.get("planar_boundary")
    if isinstance(pb, str) and pb == "chord" and kw.get("planar_corners") is None:
        from checker_cad.mesh.topology import chord_keeps_vertex

        kw["planar_corners"] = np.flatnonzero(chord_keeps_vertex(mesh.V, mesh.F))


def _with_corners(stage: OptimiseStage, kw: dict[str, Any]) -> OptimiseStage:
    """``stage`` with ``schedule["chord_corners"]``: the corners E_plan used (chord runs)."""
    from dataclasses import replace

    co = kw.get("planar_corners")
    pb = kw.get("planar_boundary")
    if stage.schedule.get("boundary_rounds") == "curve":
        return stage  # the curve round's own corners (:func:`_curve_round`)
    if co is None or not (isinstance(pb, str) and pb == "chord"):
        return stage
    return replace(stage, schedule={**stage.schedule,
                                    "chord_corners": np.asarray(co, dtype=np.int64).tolist()})


def polish_orthogonality(control: ControlMesh, stage: OptimiseStage, *,
                         planar: bool | float = False, ratio: Any = None, close: float = 1.0,
                         fix_boundary: bool = False, boundary: str = "slide",
                         max_iter: int = 200, snap: bool = True,
                         tolerance: float | None = None, free_shape: bool = False,
                         **optimizer_kwargs: Any) -> OptimiseStage:
    """The E_orth polish of :func:`optimise` (``orthogonality_first``) on ``stage``, with
    :func:`optimise`'s arguments; a non-planar stage is returned as it is."""
    if not planar:
        return stage
    kw = dict(optimizer_kwargs)
    kw.setdefault("planar_boundary", "chord")
    kw.setdefault("planar_ngons", True)
    if stage.schedule.get("chord_corners") is not None:
        kw.setdefault("planar_corners", np.asarray(stage.schedule["chord_corners"], dtype=np.int64))
    _chord_corners(stage.mesh, kw)
    args = dict(planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary,
                boundary=boundary, max_iter=max_iter, snap=snap, free_shape=bool(free_shape))
    return _with_corners(_orthogonality_first(control, stage, args, kw), kw)


#: the keywords of one optimise round and their defaults (those of :func:`optimise`)
ROUND_DEFAULTS: dict[str, Any] = {"planar": False, "ratio": None, "close": 1.0,
                                  "fix_boundary": False, "boundary": "slide", "max_iter": 200,
                                  "snap": True, "tolerance": None}


def _optimise_core(control: ControlMesh, **kwargs: Any) -> OptimiseStage:
    """One :func:`optimise` round for the white faces its keywords name: the
    :data:`ROUND_DEFAULTS` keywords, the rest go to :func:`checker_cad.solve.optimize`."""
    a = {k: kwargs.pop(k, v) for k, v in ROUND_DEFAULTS.items()}
    planar, ratio, close, max_iter = a["planar"], a["ratio"], a["close"], a["max_iter"]
    setup = _setup(control, planar, ratio, a["fix_boundary"], a["boundary"], a["tolerance"],
                   kwargs)
    res, schedule = _first_round(control, setup, close, max_iter)
    if setup.callback is not None:
        setup.opts = setup.opts.with_(callback=setup.callback)
    banded = schedule.get("mode") == "tolerance band"
    on_curve = setup.on_curve
    n_rounds, first = 1, None
    if a["snap"] and res.success and on_curve is not None and np.any(on_curve):
        snapped = _snap_round(control, setup, res, close, max_iter, banded,
                              planar=bool(planar), ratio=ratio)
        if snapped is not None:
            first, res, n_rounds = res, snapped, 2
    res, out, d = _final_mesh(control, setup, res, schedule)
    return OptimiseStage(
        mesh=out,
        result=res,
        max_distance=float(d.max()),
        max_distance_rel=float(d.max() / control.bbox_diagonal),
        mean_distance=float(d.mean()),
        rounds=n_rounds,
        first=first,
        schedule=schedule,
    )


def _final_mesh(control: ControlMesh, setup: _Setup, res: Any,
                schedule: dict[str, Any]) -> tuple[Any, Any, np.ndarray]:
    """The result, its mesh and its vertices' distances to the surface; a result blocked by
    the tolerance gets its curve vertices back on their curves and its message."""
    proj, on_curve, tol_abs = control.projector, setup.on_curve, setup.tol_abs
    out = res.mesh if res.mesh is not None else control.mesh.copy(V=res.V)
    d = proj.distance(out.V)
    if tol_abs is not None and schedule.get("planarity_blocked"):
        if float(d.max()) > tol_abs and on_curve is not None and np.any(on_curve):
            # the band run is not snapped: vertices that belong on the boundary / feature
            # curves may have slid past them; put them back (the targets are unmet anyway, the
            # tolerance was asked for) and re-measure the figures of the snapped mesh
            res, out, d = _snap_blocked(res, out, on_curve, proj, setup.opts, schedule)
        res = _blocked_message(res, float(d.max()), tol_abs, float(control.bbox_diagonal))
    return res, out, d


def _setup(control: ControlMesh, planar: bool | float, ratio: Any, fix_boundary: bool,
           boundary: str, tolerance: float | None, optimizer_kwargs: dict[str, Any]) -> _Setup:
    """The optimizer options, the held vertices and the reference of :func:`optimise`."""
    mesh, proj = control.mesh, control.projector
    bmask = mesh.boundary_vertex_mask
    kw: dict[str, Any] = dict(optimizer_kwargs)
    user_cb = kw.pop("callback", None)
    if planar:
        kw["planar"] = 1.0 if planar is True else float(planar)
    if ratio is not None:
        kw["ratio"] = ratio
    fixed = bmask.copy() if fix_boundary else np.zeros(mesh.n_vertices, dtype=bool)
    corners = proj.corners if isinstance(proj, BrepSurfaceProjector) else None
    if corners is not None and len(corners):
        # vertices at the shape's corners (ends of boundary / sharp edges) do not move
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(corners).query(mesh.V)
        fixed |= dist <= 1e-6 * control.bbox_diagonal
    if np.any(fixed):
        kw["fixed"] = fixed
    if "boundary" not in kw and np.any(bmask):
        kw["boundary"] = "fixed" if fix_boundary else boundary
    # a slower decay of the closeness term keeps the mesh on the surface while the hard terms
    # converge (measured: facade 7e-3 -> 4e-3, torus 8e-3 -> 4e-7 x bbox)
    kw.setdefault("decay", 0.6)
    reference = proj.reference_for(bmask, mesh.V) if isinstance(proj, SurfaceProjector) else proj
    on_curve = getattr(reference, "on_curve", None)
    if on_curve is not None and len(on_curve) != mesh.n_vertices:
        on_curve = None  # a shape without boundary / feature curves (a closed mesh): none
    if on_curve is not None:
        # vertices on sharp feature edges inside the mesh (a cylinder's rims, a box's edges)
        # have no hard sliding constraint: they keep their place, the others move around them
        sharp = on_curve & ~bmask
    else:
        sharp = np.zeros(mesh.n_vertices, dtype=bool)
    tol_abs = None
    if planar and tolerance is not None and isinstance(proj, SurfaceProjector):
        tol_abs = float(tolerance) * float(control.bbox_diagonal)
    return _Setup(OptimizerOptions(kw), fixed if np.any(fixed) else None, reference, on_curve,
                  sharp, user_cb, tol_abs)


def _first_round(control: ControlMesh, setup: _Setup, close: float,
                 max_iter: int) -> tuple[Any, dict[str, Any]]:
    """The first run (:func:`_run_within_tolerance`), with the sharp-edge vertices held when
    there are any and that converges (``setup`` keeps them held then)."""
    mesh, proj = control.mesh, control.projector

    def first_run(ref: Any, opts: OptimizerOptions) -> tuple[Any, dict[str, Any]]:
        return _run_within_tolerance(mesh, ref, close=close, max_iter=max_iter, kw=opts,
                                     tol_abs=setup.tol_abs, user_callback=setup.callback,
                                     distance=proj.distance,
                                     bbox_diagonal=float(control.bbox_diagonal))

    if not np.any(setup.sharp):
        return first_run(setup.reference, setup.opts)
    held = setup.sharp if setup.fixed is None else (setup.fixed | setup.sharp)
    res, schedule = first_run(setup.reference, setup.opts.with_(fixed=held))
    if res.success:
        setup.fixed, setup.opts = held, setup.opts.with_(fixed=held)
        return res, schedule
    # e.g. a quad with all four corners on sharp edges: let them move after all
    log.info("with the sharp-edge vertices held: %s; optimising with them free", res.message)
    return first_run(proj.reference_for(mesh.boundary_vertex_mask, mesh.V), setup.opts)


def _snap_round(control: ControlMesh, setup: _Setup, res: Any, close: float, max_iter: int,
                banded: bool, *, planar: bool, ratio: Any) -> Any:
    """Put the curve vertices onto their curves, hold them and re-converge the rest.

    The closeness pull is soft: the vertices that belong on boundary / feature curves are put
    exactly onto them. Returns the re-converged (and maybe polished) result, or None when it
    failed (the first result stands).
    """
    mesh, proj = control.mesh, control.projector
    bmask = mesh.boundary_vertex_mask
    on_curve, fixed, opts = setup.on_curve, setup.fixed, setup.opts
    cur = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
    V = cur.V.copy()
    V[on_curve] = proj.project_to_boundary(V[on_curve]).foot
    hold = on_curve | (fixed if fixed is not None else False)
    # converged means |cos| <= 1e-8 here (a corner-angle error below 6e-7 degrees): with the
    # curve vertices held, the last digits of 1e-12 are not always reachable
    opts2 = opts.with_(fixed=hold, tol_cos=max(float(opts.get("tol_cos", 1e-12)), 1e-8))
    if "boundary" in opts2:
        opts2 = opts2.with_(boundary="free")
    ref2, close2 = proj.reference_for(None, V), close
    if banded:
        # held within the band: no pull back to the surface (it would undo the planarity that
        # the band allowed), the hard terms alone re-converge after the snap
        ref2, close2, opts2 = None, 0.0, opts2.without("decay")
    # the snap round starts converged up to the snap: when it needs more than SNAP_MAX_ITER
    # steps it is stalling against the held curve vertices (measured on the 5k facade with
    # E_plan: -4 after 151 and 161 steps, 60 s, both discarded), so it is cut short
    snap_iter = min(int(max_iter), SNAP_MAX_ITER)
    res2 = opts2.run(cur.copy(V=V), reference=ref2, close=close2, max_iter=snap_iter)
    if not res2.success and "boundary" in opts and np.any(bmask):
        # too stiff with every curve vertex held: let the mesh-boundary ones slide along the
        # snapped boundary (chords of the curves) and snap them once more at the end
        hold2 = (fixed if fixed is not None else np.zeros(mesh.n_vertices, bool)) | (on_curve & ~bmask)
        res3 = opts2.with_(fixed=hold2, boundary="slide").run(
            cur.copy(V=V), reference=proj.reference_for(None, V), close=close, max_iter=snap_iter)
        if res3.success:
            res2 = res3
    # accepted when converged, or stalled this close to it: |cos| 1e-8 is a corner-angle
    # error of 6e-7 degrees
    near = (res2.max_abs_cos <= 1e-8 and (not planar or res2.max_planarity <= 1e-7)
            and (ratio is None or res2.max_ratio_error <= 1e-7))
    if not (res2.success or near):
        log.info("re-convergence with snapped curve vertices failed (%s); keeping the first "
                 "result", res2.message)
        return None
    log.info("curve vertices snapped; re-converged: %s", res2.message)
    if res2.max_abs_cos > POLISH_COS:
        # with the band the snap round already was the held, pull-free variant
        return _polish(res2, cur, hold, opts2, max_iter, held=not banded)
    return res2


def check_tolerance(tolerance: float | None) -> None:
    """Refuse a distance tolerance that is not None or a fraction in (0, 1).

    Raises
    ------
    ValueError
        ``tolerance`` is <= 0, >= 1 or not finite.
    """
    if tolerance is not None and not (np.isfinite(tolerance) and 0.0 < float(tolerance) < 1.0):
        raise ValueError(f"tolerance={tolerance!r}: a distance tolerance is a fraction of the "
                         "bounding-box diagonal in (0, 1), e.g. 1e-3, or None for none")


#: LM steps allowed to the curve-snapping round (successful ones took 3-52 steps on the
#: facade, dome, torus and hypar examples)
SNAP_MAX_ITER = 70

#: after the curve-snapping round, meshes left above this max |cos| get a few pure hard-term
#: LM steps (no closeness pull): |cos| 1e-11 is a corner-angle error of 6e-10 degrees
POLISH_COS = 1e-11


def _polish(res: Any, like: Any, hold: np.ndarray, kw: OptimizerOptions | Mapping[str, Any],
            max_iter: int, held: bool = True) -> Any:
    """Finish a run that stalled near orthogonality under the soft closeness pull.

    A few LM steps on the hard terms alone, with the curve vertices still held, move the mesh by
    a tiny amount (it is already within ~1e-8 in |cos|) and bring the diagonals to
    ``|cos| <= 1e-12``; the polished result is kept only if it is better. ``held=False`` skips
    the variant with every curve vertex held (when the caller's run was exactly that).
    """
    opts = OptimizerOptions.of(kw)
    cur = res.mesh if res.mesh is not None else like.copy(V=res.V)
    base = opts.without("decay", "tol_cos", "fixed", "boundary")
    best = res
    # 1: curve vertices held; 2: mesh-boundary vertices sliding along the boundary polyline
    # (a quad with all four corners held cannot change: seen on remeshed triangle inputs)
    bmask = np.asarray(cur.boundary_vertex_mask)
    variants = ((hold, "free"), (hold & ~bmask, "slide"))
    for fixed, boundary in variants if held else variants[1:]:
        try:
            pol = base.run(cur, reference=None, close=0.0, max_iter=min(int(max_iter), 30),
                           tol_cos=1e-12, fixed=fixed, boundary=boundary)
        except Exception as err:  # noqa: BLE001 - a polish must never lose a good result
            log.info("polish step failed (%s); keeping the result", err)
            continue
        if np.isfinite(pol.max_abs_cos) and pol.max_abs_cos < best.max_abs_cos and (
            not opts.get("planar") or pol.max_planarity <= max(res.max_planarity, 1e-7)
        ):
            log.info("polished: max |cos| %.2e -> %.2e", best.max_abs_cos, pol.max_abs_cos)
            best = pol
        if best.max_abs_cos <= POLISH_COS:
            break
    return best


# ------------------------------------------------------------------- closeness schedule
#: half-width of the dead band as a fraction of the tolerance: the rest is margin for the final
#: run on the hard terms alone, which moves vertices a little past the band
BAND_FRACTION = 0.8

#: the decaying pull hands over to the dead band when the drift passes this fraction of the
#: tolerance (5k facade, steps in the band run / after it: handover at 0.8: 15 / 7, at 0.5:
#: 16 / 8, at 0.3: 179 / 8 -- an early handover leaves the band run crawling)
HANDOVER_FRACTION = 0.8

#: the banded run gets at most this many LM steps (beyond, it is reported as not converged)
BAND_MAX_ITER = 60

#: the banded run stops once max |cos| and the white-face planarity are below these; a run on
#: the hard terms alone (no pull) finishes from there (5k facade: 9 steps, the mesh moved from
#: 8.0e-4 to 8.2e-4 x bbox)
NEAR_COS = 1e-4
NEAR_PLANARITY = 1e-5

#: the banded run counts as blocked (planarity not reachable within the band) when its hard
#: energy fell by less than 1 % over BAND_STALL_WINDOW accepted steps (the optimizer's own test;
#: a 10 % test stopped a run in its plateau before planarity converged)
BAND_STALL_WINDOW = 10
BAND_STALL_FACTOR = 0.99


#: weight of E_plan (relative) while the black rectangles are finished in a blocked case
BLOCKED_PLANAR_WEIGHT = 1e-2


def _chain(*callbacks: Any) -> Any:
    """One optimizer callback calling several (None entries skipped); True from any stops."""
    cbs = [c for c in callbacks if c is not None]

    def cb(info: Any) -> bool:
        stop = False
        for c in cbs:
            try:
                stop = bool(c(info)) or stop
            except StopIteration:
                stop = True
        return stop

    return cb


def _summary(res: Any, reason: str | None, drift: float | None, diag: float) -> dict[str, Any]:
    return {
        "iterations": int(res.iterations),
        "status": int(res.status),
        "message": str(res.message),
        "stopped": reason,
        "max_abs_cos": float(res.max_abs_cos),
        "max_planarity": float(res.max_planarity),
        "max_distance_rel": None if drift is None else float(drift / diag),
    }


def _run_within_tolerance(
    mesh0: Any,
    reference: Any,
    *,
    close: float,
    max_iter: int,
    kw: OptimizerOptions | Mapping[str, Any],
    tol_abs: float | None,
    user_callback: Any,
    distance: Any = None,
    bbox_diagonal: float = 1.0,
) -> tuple[Any, dict[str, Any]]:
    """The first optimizer round, kept within ``tol_abs`` of the surface when it is given.

    1. The usual run with the decaying pull, stopped as soon as the mesh drifts past
       ``HANDOVER_FRACTION x tol_abs`` (nothing changes for shapes that do not drift).
    2. Otherwise, from there: the dead-band pull (:class:`TrackedReference`) at constant weight,
       stopped when the hard targets are nearly met (:data:`NEAR_COS`, :data:`NEAR_PLANARITY`)
       or when they stall (planarity and the tolerance conflict: ``planarity_blocked``).
    3. When nearly met: the hard terms alone converge the rest (the mesh moves very little).

    Returns the last run's result (never reported converged unless it is) and the schedule.
    """
    from checker_cad.pipeline.closeness import ProgressStop, TrackedReference

    opts = OptimizerOptions.of(kw)
    if tol_abs is None:
        res = opts.run(mesh0, reference=reference, close=close, max_iter=max_iter,
                       callback=user_callback)
        return res, {"mode": "decaying pull"}
    sched: dict[str, Any] = {"mode": "decaying pull", "tolerance_abs": float(tol_abs),
                             "band_abs": float(BAND_FRACTION * tol_abs), "runs": []}
    tracked = TrackedReference(reference)
    stop = ProgressStop(reference=tracked, drift_limit=HANDOVER_FRACTION * tol_abs)
    res = opts.run(mesh0, reference=tracked, close=close, max_iter=max_iter,
                   callback=_chain(stop, user_callback))
    sched["runs"].append(_summary(res, stop.reason, tracked.max_distance, bbox_diagonal))
    sched["max_abs_cos_initial"] = float(res.max_abs_cos_initial)  # of the input mesh
    if stop.reason != "drift":
        return res, sched
    band = _Band(opts, tracked, sched, close, max_iter, tol_abs, user_callback, distance,
                 bbox_diagonal)
    return band.run(res, mesh0), sched


@dataclass
class _Band:
    """Steps 2 and 3 of :func:`_run_within_tolerance`: the run held within the dead band, then
    the hard terms alone; the schedule ``sched`` records them."""

    opts: OptimizerOptions
    tracked: Any
    sched: dict[str, Any]
    close: float
    max_iter: int
    tol_abs: float
    user_callback: Any
    distance: Any
    diag: float

    def blocked(self, res: Any, before: int, reason: str | None) -> Any:
        return _blocked(res, self.sched, before, reason, self.tol_abs, self.diag,
                        tracked=self.tracked, close=self.close, kw=self.opts,
                        user_callback=self.user_callback)

    def run(self, res: Any, mesh0: Any) -> Any:
        from checker_cad.pipeline.closeness import ProgressStop

        sched, tracked = self.sched, self.tracked
        sched["mode"] = "tolerance band"
        sched["drift_at_handover_rel"] = float(tracked.max_distance / self.diag)
        tracked.band = BAND_FRACTION * self.tol_abs
        done = int(res.iterations)
        cur = res.mesh if res.mesh is not None else mesh0.copy(V=res.V)
        stop1 = ProgressStop(near_cos=NEAR_COS, near_planarity=NEAR_PLANARITY,
                             stall_window=BAND_STALL_WINDOW, stall_factor=BAND_STALL_FACTOR,
                             stall_soft=True)
        res1 = self.opts.run(cur, reference=tracked, close=self.close,
                             max_iter=max(min(int(self.max_iter) - done, BAND_MAX_ITER), 1),
                             callback=_chain(stop1, self.user_callback), decay=1.0)
        sched["runs"].append(_summary(res1, stop1.reason, tracked.max_distance, self.diag))
        if not (res1.success or stop1.reason == "near"):
            return self.blocked(res1, done, stop1.reason)
        if res1.success:
            sched["iterations_before"] = done
            sched["planarity_blocked"] = False
            return res1
        # 3: the hard terms alone
        done += int(res1.iterations)
        cur1 = res1.mesh if res1.mesh is not None else cur.copy(V=res1.V)
        res2 = self.opts.without("decay").run(cur1, reference=None, close=0.0,
                                              max_iter=max(int(self.max_iter) - done, 1),
                                              callback=self.user_callback)
        d2 = float(np.max(self.distance(res2.V))) if self.distance is not None else None
        sched["runs"].append(_summary(res2, None, d2, self.diag))
        if res2.success and (d2 is None or d2 <= self.tol_abs):
            sched["iterations_before"] = done
            sched["planarity_blocked"] = False
            return res2
        return self.blocked(res1, done - int(res1.iterations), "finish")


def _blocked(res: Any, sched: dict[str, Any], before: int, reason: str | None, tol_abs: float,
             diag: float, *, tracked: Any = None, close: float = 1.0,
             kw: OptimizerOptions | Mapping[str, Any] | None = None,
             user_callback: Any = None) -> Any:
    """Planarity conflicts with the tolerance: the banded result, never reported converged.

    With ``tracked`` (the band) the black rectangles are finished first: E_orth alone with the
    band held (orthogonality needs no shape change), then the white-face planarity of that mesh
    is measured (:meth:`OptimizerOptions.measure`, with E_plan).
    """
    import dataclasses

    from checker_cad.solve.result import Status

    sched["iterations_before"] = int(before)
    sched["planarity_blocked"] = True
    if tracked is not None and kw is not None:
        from checker_cad.pipeline.closeness import ProgressStop

        opts = OptimizerOptions.of(kw)
        # E_plan kept at a small weight so that the planarity reached is not thrown away
        opts_o = opts.without("decay").with_(
            planar=BLOCKED_PLANAR_WEIGHT * float(opts.get("planar", 1.0)))
        stop = ProgressStop(near_cos=1e-8)
        orth = opts_o.run(res.mesh, reference=tracked, close=close, max_iter=30, decay=1.0,
                          callback=_chain(stop, user_callback))
        sched["runs"].append(_summary(orth, "orthogonality with the band", tracked.max_distance, diag))
        sched["iterations_before"] += int(res.iterations)
        res = opts.measure(orth.mesh)
        res = dataclasses.replace(res, iterations=int(orth.iterations), history=orth.history,
                                  extra={**orth.extra, "measured_by": "solve.measure with E_plan"})
    why = {"stall": "its progress stalled", "finish": "the finishing run left the tolerance or "
           "did not converge"}.get(str(reason), "it ran out of iterations")
    msg = (f"planar white faces conflict with the distance tolerance: held within "
           f"{BAND_FRACTION * tol_abs / diag:.2e} x bbox of the surface, {why}; result: max |cos| "
           f"{res.max_abs_cos:.2e}, white-face planarity {res.max_planarity:.2e} x mean edge "
           f"(the surface's principal directions do not follow the control mesh's diagonals; "
           f"see distance.alignment in the report)")
    return dataclasses.replace(res, status=int(Status.CONFLICT), success=False, message=msg)


def _snap_blocked(res: Any, out: Any, on_curve: np.ndarray, proj: Any,
                  kw: OptimizerOptions | Mapping[str, Any],
                  schedule: dict[str, Any]) -> tuple[Any, Any, np.ndarray]:
    """A blocked result with its curve vertices put back onto their curves, kept when that
    brings it closer to the surface; its figures are measured by solve.measure."""
    import dataclasses

    V = out.V.copy()
    V[on_curve] = proj.project_to_boundary(V[on_curve]).foot
    snapped = out.copy(V=V)
    d_old, d_new = proj.distance(out.V), proj.distance(V)
    if not float(d_new.max()) < float(d_old.max()):
        return res, out, d_old
    m = OptimizerOptions.of(kw).measure(snapped)
    schedule["snapped_after_block"] = int(np.count_nonzero(on_curve))
    res = dataclasses.replace(res, V=m.V, mesh=m.mesh, max_abs_cos=m.max_abs_cos,
                              max_planarity=m.max_planarity,
                              max_planarity_face=m.max_planarity_face,
                              max_ratio_error=m.max_ratio_error)
    return res, (m.mesh if m.mesh is not None else snapped), d_new


def _blocked_message(res: Any, dist: float, tol_abs: float, diag: float) -> Any:
    """The blocked result's message from what was measured on the final mesh: which targets are
    unmet, and the true largest distance to the surface (also when it left the tolerance)."""
    import dataclasses

    unmet = []
    if res.max_abs_cos > 1e-8:
        unmet.append(f"orthogonal diagonals (max |cos| {res.max_abs_cos:.2e})")
    if res.max_planarity > 1e-6:
        unmet.append(f"planar white faces (planarity {res.max_planarity:.2e} x mean edge)")
    what = " and ".join(unmet) if unmet else "the hard targets"
    where = (f"the mesh is within {dist / diag:.2e} x bbox of the surface"
             if dist <= tol_abs else
             f"the mesh LEFT the tolerance: {dist / diag:.2e} x bbox from the surface (tolerance "
             f"{tol_abs / diag:.2e})")
    msg = (f"{what} could not be reached within the distance tolerance; {where}"
           + ("; the surface's principal directions do not follow the control mesh's diagonals "
              "(see distance.alignment in the report): a larger --tolerance, a finer mesh, or "
              "none (planarity first) may reach them" if res.max_planarity > 1e-6 else
              "; a larger --tolerance or a finer mesh may reach them"))
    return dataclasses.replace(res, message=msg)


# ------------------------------------------------------- every white face, orthogonality first
#: the all-faces rounds of a planar run (from the converged interior-only result) stop when
#: their hard energy fell by less than 10 % over ALL_FACES_STALL_WINDOW accepted steps with no
#: pull left (saddle, 50 boundary white faces that cannot be flat: the energy creeps down 4 %
#: per 10 steps), and after at most ALL_FACES_MAX_ITER steps (wave facade: 9 steps; the demo
#: facade's cone mesh at edge 350 with the aspect held at 4: 169 steps, every white face flat;
#: capped at 60 none of its 34 boundary / n-gon ones was)
ALL_FACES_STALL_WINDOW = 10
ALL_FACES_STALL_FACTOR = 0.9
ALL_FACES_MAX_ITER = 200

#: a white face is flat when its corners lie within this times its own mean edge length of
#: their best-fit plane (issue 14's target)
FLAT_FACE = 1e-6

#: max |cos| every planar run ends with when it can (black corners within 6e-9 deg of 90):
#: orthogonal diagonals are hard targets, planarity gives way (issue 21)
ORTH_TARGET = 1e-10

#: the E_orth polish ends with pure hard-term steps once max |cos| is below this (they move
#: the mesh by about that much)
POLISH_FROM = 1e-5

#: E_plan's relative weight in the successive runs of the E_orth polish (each at most
#: POLISH_STEPS steps, stopped once max |cos| <= ORTH_TARGET / 10): the planarity reached is
#: given up gradually (hypar roof at --tolerance 0.001: E_orth alone took its planarity from
#: 2.4e-7 to 8.9e-3 in 4 steps)
POLISH_PLANAR_WEIGHTS = (1e-2, 1e-4, 1e-6, 0.0)
POLISH_STEPS = 25

#: without a tolerance (and without ``free_shape``) a planar run that converged only by moving
#: further than this x bbox from the surface is run again held within it: the kit's own drift
#: limit (:data:`checker_cad.pipeline.saving.MAX_DRIFT_REL`)
NEAR_SURFACE = 0.01


def special_white_planarity(V: np.ndarray, F: np.ndarray, boundary: bool | str = True,
                            corners: np.ndarray | None = None) -> dict[int, float]:
    """Planarity (per-face, / its mean edge) of the white faces that the paper exempts: those
    of boundary vertices and the n-gons of interior vertices in five or more quads.

    ``boundary``: the boundary white faces' convention (``"chord"``: as
    :func:`checker_cad.mesh.checkerboard_pattern` makes them with ``boundary="chord"``, the
    corners ``corners``, default decided on ``V``; True: closed through the vertex).

    Returns
    -------
    dict of int to float
        Control vertex -> the largest planarity of its white face's 4-point windows.
    """
    from checker_cad.mesh.topology import chord_keeps_vertex
    from checker_cad.solve.residuals.planar import ring_planarity
    from checker_cad.solve.residuals.stars import regular_stars, white_quads

    n = int(V.shape[0])
    stars = regular_stars(F, n)
    chord = isinstance(boundary, str) and boundary == "chord"
    keep = None
    if chord:
        keep = chord_keeps_vertex(V, F)
        if corners is not None:
            keep = np.zeros(n, dtype=bool)
            keep[np.asarray(corners, dtype=np.int64)] = True
    wq = white_quads(F, n, stars, boundary="chord" if chord else True, ngons=True, keep=keep)
    k = stars.center.shape[0]
    if wq.center.shape[0] == k:
        return {}
    _, per = ring_planarity(V, wq.poly[k:])
    worst = np.zeros(n)
    np.maximum.at(worst, wq.center[k:], per)
    owners = np.unique(wq.center[k:])
    return {int(v): float(worst[v]) for v in owners}


def _staged(control: ControlMesh, tolerance: float | None, args: dict[str, Any],
            kw: dict[str, Any], drift_target: float | None = None) -> OptimiseStage:
    """Interior white faces first (the paper's E_plan), then every white face from there
    (:func:`_all_faces`, held within ``drift_target`` x bbox of the surface when there is no
    ``tolerance``; None: free): from the input at once the boundary rows can hold LM (wave
    facade, free shape: 100 steps, max |cos| 0.13; staged: 41 + 9 steps, both targets)."""
    if "planar_exempt" in kw or not (kw["planar_boundary"] or kw["planar_ngons"]):
        return _optimise_core(control, tolerance=tolerance, **args, **kw)
    inner = {**kw, "planar_boundary": False, "planar_ngons": False}
    stage = _optimise_core(control, tolerance=tolerance, **args, **inner)
    if stage.result.success:
        stage = _all_faces(control, stage, tolerance, args, kw, drift_target)
    return stage


def _nonflat_special(mesh: Any, boundary: bool | str = True,
                     corners: np.ndarray | None = None) -> np.ndarray:
    """Control vertices whose boundary / n-gon white face (``boundary``: the convention,
    :func:`special_white_planarity`) is above :data:`FLAT_FACE`."""
    special = special_white_planarity(mesh.V, mesh.F, boundary, corners)
    return np.array(sorted(v for v, p in special.items() if p > FLAT_FACE), dtype=np.int64)


def _all_faces(control: ControlMesh, inner: OptimiseStage, tolerance: float | None,
               args: dict[str, Any], kw: dict[str, Any],
               drift_target: float | None = None) -> OptimiseStage:
    """From the converged interior-only result: every white face, per face.

    Each round starts again from ``inner`` with the black rectangles held within the aspect
    target (:func:`aspect_target`, the solver's aspect guard) and the mesh within the distance
    target (``tolerance``, else ``drift_target`` x bbox or the interior-only result's own
    drift if larger, as a tolerance band; None: the decaying pull), so that no round buys flat
    white faces with slivers or by leaving the surface, and is cut short once it stalls
    (:data:`ALL_FACES_MAX_ITER`). A round
    that does not converge drops from E_plan only the boundary / n-gon white faces it left
    most bent (:func:`_most_bent`), and the next round re-solves without them, at most
    :data:`ALL_FACES_ROUNDS` rounds; the last tries with every non-flat one left out. The
    first round that converges stands, and the faces it left out that are not flat are named
    (``schedule["exempt_white"]``, the report fails them); if none converges, the
    interior-only result stands with its non-flat boundary / n-gon white faces named.
    """
    from dataclasses import replace

    from checker_cad.solve.residuals.shape import cut_diagonal_ratio

    pb = kw.get("planar_boundary", True)
    corners = kw.get("planar_corners")
    bad1 = _nonflat_special(inner.mesh, pb, corners)
    limit = aspect_target(kw)
    inset = kit_gap_bound(inner.mesh, kw)
    over = float(cut_diagonal_ratio(inner.mesh.V, inner.mesh.F, inset).max()) > limit * (1 + 1e-9)
    if bad1.size == 0 and not over:
        return inner
    log.info("%d boundary / n-gon white faces are not flat: every white face from here, the "
             "black aspect held within %g as cut with a joint gap of %.4g", bad1.size, limit,
             inset)
    tol_inner = tolerance
    if tolerance is None and drift_target is not None:
        tolerance = max(float(drift_target), float(inner.max_distance_rel))
    # no midpoint rows in the curve round nor the per-face rounds (issue 14): with them the
    # two-cone facade kept 11-13 bent white faces, without 9 (10 with no midpoint rows
    # anywhere); the rounds start from their result
    kw_r = {**kw, "aspect_limit": limit * (1.0 - ASPECT_MARGIN), "aspect_inset": inset,
            "close_midpoints": 0.0}
    slid, near = _curve_round(replace(control, mesh=inner.mesh), tolerance, args, kw_r, limit,
                              pb, corners)
    if slid is None and near and float(kw.get("close_midpoints") or 0.0) > 0.0:
        slid = _curve_round_unheld(control, tol_inner, tolerance, args, kw, kw_r, limit, pb,
                                   corners)
    if slid is not None:
        return slid
    rounds = _AllFacesRounds(replace(control, mesh=inner.mesh), tolerance,
                             {**args, "max_iter": min(int(args["max_iter"]), ALL_FACES_MAX_ITER),
                              "fix_boundary": True}, kw_r)
    st = per_face_rounds(bad1, rounds.run, lambda st: rounds.good(st, limit),
                         lambda st, ex: _most_bent(st.mesh, pb, corners, ex),
                         lambda st: rounds.off_curve_faces(st, pb, corners))
    if st is not None:
        named = _nonflat_special(st.mesh, pb, corners)  # those left out, bent
        return rounds.done_with(st, named, int(inner.iterations) + rounds.steps
                                - int(st.iterations))
    return rounds.done_with(inner, bad1, rounds.steps)


#: LM steps of :func:`_curve_round` (the saddle 4 x 3 m of issue 14 took 89 at edge 200,
#: 270 at edge 120, from the interior-only result)
CURVE_ROUND_MAX_ITER = 400

#: :func:`_curve_round` stops when its hard energy fell by less than 1 % over
#: :data:`ALL_FACES_STALL_WINDOW` accepted steps (at 10 %, the saddle's was stopped at max |cos|
#: 2.3e-8, planarity 4.1e-7, still converging)
CURVE_ROUND_STALL_FACTOR = 0.99

#: a :func:`_curve_round` run that stopped with max |cos| at most this starts once more from
#: where it stopped, at most this many times (the saddle at edge 200 stalled at 2.2e-8 with the
#: aspect guard at its limit; the elliptic bump 3 x 1.8 m at edge 100 converged on its sixth)
CURVE_ROUND_NEAR = 1e-5
CURVE_ROUND_RESTARTS = 6

#: :func:`_curve_round` converges at max |cos| 1e-8 (a corner-angle error below 6e-7 degrees,
#: as the snap round; the orthogonality polish takes it further) with the black aspect at most
#: 1e-7 over the guard's limit, which lies ASPECT_MARGIN inside the target, and the white faces
#: within a quarter of FLAT_FACE (issue 14's flatness target): with the guard's rows at their
#: limit the last digits crawl (the saddle at edge 200 stalled at |cos| 8e-9, then at
#: planarity 1.5e-7)
CURVE_ROUND_TOLERANCES = {"tol_cos": 1e-8, "tol_aspect": 1e-7, "tol_planarity": 2.5e-7}


def _curve_round_unheld(control: ControlMesh, tol_inner: float | None, tolerance: float | None,
                        args: dict[str, Any], kw: dict[str, Any], kw_r: dict[str, Any],
                        limit: float, pb: bool | str, corners: np.ndarray | None
                        ) -> OptimiseStage | None:
    """:func:`_curve_round` once more, from an interior-only result without the midpoint rows
    (``close_midpoints`` 0), after the round from the one with them stalled just short of its
    tolerances. Measured on the saddle 4 x 3 m (m, edge 0.2): from the interior-only result
    that held the edge midpoints too, the round crawls at max |cos| 5e-8, planarity 7e-7 x edge
    with the aspect guard at its limit (20 restarts did not help); from the one without them it
    converges, every white face flat."""
    inner_kw = {**kw, "planar_boundary": False, "planar_ngons": False, "close_midpoints": 0.0}
    plain = _optimise_core(control, tolerance=tol_inner, **args, **inner_kw)
    if not plain.result.success:
        return None
    log.info("every white face with the boundary sliding: once more from the interior-only "
             "result without the midpoint rows")
    from dataclasses import replace

    slid, _ = _curve_round(replace(control, mesh=plain.mesh), tolerance, args, kw_r, limit, pb,
                           corners)
    return slid


def _curve_round(control: ControlMesh, tolerance: float | None, args: dict[str, Any],
                 kw: dict[str, Any], limit: float, pb: bool | str,
                 corners: np.ndarray | None) -> tuple[OptimiseStage | None, bool]:
    """Every white face flat with the boundary vertices sliding along the exact boundary
    curves (:class:`checker_cad.solve.residuals.curve.CurveSlideTerm`), the hard terms and
    the guards alone, from the interior-only result in ``control``; None unless it converges
    with every white face flat, the black aspect within ``limit`` as cut, the boundary
    vertices on the curves and the mesh within ``tolerance`` x bbox of the surface; and
    whether it stalled near its tolerances (max |cos| at most :data:`CURVE_ROUND_NEAR`, within
    ``tolerance``): ``(stage or None, near)``.

    Held where the interior-only result put them, the boundary vertices leave no room: the
    saddle 4 x 3 m at edge 200 kept 38 boundary white faces bent after 200 steps even without
    closeness or guards (the spacing of the curvature lines along a side is fixed then).
    Sliding, and with the corners cut like any boundary vertex (here only), all
    were flat in 89 steps, 4.1e-4 x bbox off the surface. A closeness pull in a tolerance
    band stalled it (800 steps, 39 bent), hence none here; the distance is checked instead,
    and a result with every white face flat but too far runs once more with a decaying pull
    (:func:`_pulled_curve_round`).
    No snap round: the term keeps the vertices on the curves (its polish, at tol_cos 1e-12,
    turned the bump's converged round into an unconverged one).
    """
    from dataclasses import replace

    proj = control.projector
    if not (isinstance(proj, SurfaceProjector) and getattr(proj, "curves", None)):
        return None, False
    from checker_cad.projection import boundary_curve_slide

    # the face's corners in two quads are cut like any boundary vertex: their white faces are
    # flat by construction then (kept, the saddle's four were its worst, 2e-3 to 5e-3 x edge;
    # for the held rounds they stay kept: the two-cone facade's bent whites went 15 -> 33)
    if corners is not None:
        val = np.bincount(np.asarray(control.mesh.F).ravel(), minlength=control.mesh.n_vertices)
        corners = np.asarray(corners, dtype=np.int64)
        corners = corners[val[corners] == 1]
    r = _AllFacesRounds(control, None,
                        {**args, "close": 0.0, "fix_boundary": False, "boundary": "free",
                         "max_iter": CURVE_ROUND_MAX_ITER, "snap": False},
                        {**kw, "boundary_curve": boundary_curve_slide(proj),
                         **({} if corners is None else {"planar_corners": corners}),
                         **CURVE_ROUND_TOLERANCES})
    r.stall_factor = CURVE_ROUND_STALL_FACTOR
    st = _converged_curve_round(r, control, limit)
    far = tolerance is not None and st.max_distance_rel > float(tolerance)
    if far and r.good(st, limit) and not _nonflat_special(st.mesh, pb, corners).size:
        st = _pulled_curve_round(r, control, st, limit)
        far = st.max_distance_rel > float(tolerance)
    if far or not r.good(st, limit) or _nonflat_special(st.mesh, pb, corners).size:
        log.info("every white face with the boundary sliding on its curves: not reached (%s, "
                 "%.2e x bbox off the surface); the boundary held instead", st.result.message,
                 st.max_distance_rel)
        return None, not far and bool(st.result.max_abs_cos <= CURVE_ROUND_NEAR)
    out = r.done_with(st, np.zeros(0, np.int64), 0)
    sched = {**out.schedule, "boundary_rounds": "curve"}
    if corners is not None:
        sched["chord_corners"] = corners.tolist()
    return replace(out, schedule=sched), False


def _converged_curve_round(r: "_AllFacesRounds", control: ControlMesh,
                           limit: float) -> OptimiseStage:
    """``r``'s round from ``control``'s mesh, once more from where it stopped while it stalls
    near its tolerances (max |cos| at most :data:`CURVE_ROUND_NEAR`, the aspect guard's rows
    at their limit), at most :data:`CURVE_ROUND_RESTARTS` times."""
    from dataclasses import replace

    r.control = control
    st = r.run(np.zeros(0, np.int64))
    for _ in range(CURVE_ROUND_RESTARTS):
        if r.good(st, limit) or not st.result.max_abs_cos <= CURVE_ROUND_NEAR:
            break
        r.control = replace(control, mesh=st.mesh)
        st = r.run(np.zeros(0, np.int64))
    return st


#: the closeness pull of :func:`_pulled_curve_round`: its weight at the start and its decay
#: per accepted step. Measured (issue 14), every white face flat in both: the demo facade
#: 12 x 6 m at edge 350 ends 7.4e-4 x bbox off the surface (1.7e-3 without the pull); the
#: 4 x 2 m one at edge 250 6.7e-3 (1.0e-2; decay 0.6: 8.6e-3, weight 10 / decay 0.95:
#: 6.9e-3; a tolerance band instead, dead band 0.8 x tolerance at 1e-3 / 3e-3 / 6e-3 x bbox,
#: stalled there with 13 white faces bent, as on the saddle)
CURVE_PULL_WEIGHT = 1.0
CURVE_PULL_DECAY = 0.9


def _pulled_curve_round(r: "_AllFacesRounds", control: ControlMesh, flat: OptimiseStage,
                        limit: float) -> OptimiseStage:
    """The curve round once more from the interior-only result in ``control``, now with a
    closeness pull that decays (:data:`CURVE_PULL_WEIGHT`, :data:`CURVE_PULL_DECAY`), after
    the round without it (``flat``, its result) made every white face flat but ended off the
    surface by more than the tolerance; the nearer of the two that is :meth:`good
    <_AllFacesRounds.good>` (``flat`` if neither is nearer)."""
    log.info("every white face flat with the boundary sliding, but %.2e x bbox off the "
             "surface: once more with a decaying closeness pull", flat.max_distance_rel)
    args, kw = r.args, r.kw
    r.args = {**args, "close": CURVE_PULL_WEIGHT}
    r.kw = {**kw, "decay": CURVE_PULL_DECAY}
    try:
        st = _converged_curve_round(r, control, limit)
    finally:
        r.args, r.kw = args, kw
    if r.good(st, limit) and st.max_distance_rel < flat.max_distance_rel:
        return st
    return flat


def per_face_rounds(bad1: np.ndarray, run: Callable[[np.ndarray], Any],
                    good: Callable[[Any], bool],
                    most_bent: Callable[[Any, np.ndarray], np.ndarray],
                    off_curve: Callable[[Any], np.ndarray] | None = None,
                    bent: Callable[[Any], float] | None = None) -> Any:
    """The per-face schedule of the all-faces planar rounds (panelize's :func:`_all_faces`
    and ``optimize --planar``'s, :mod:`checker_cad.pipeline.planar_mesh`).

    ``run(exempt)`` runs one round with the control vertices ``exempt (k,) int64``'s white
    faces out of E_plan; ``good(state)`` says whether it stands; ``most_bent(state, exempt)``
    gives the white faces to leave out next (:func:`_most_bent`); ``off_curve(state)`` those
    to blame when a round left none bent (boundary vertices off the boundary curves). At most
    :data:`ALL_FACES_ROUNDS` rounds, the last with every face of ``bad1 (b,) int64`` (the
    non-flat boundary / n-gon white faces of the start) out too. ``bent(state)`` (optional):
    the largest planarity left in E_plan; the rounds stop when a round leaves more than
    :data:`ROUNDS_STALL` of the previous round's. Returns the first round's state that is
    good, else None.
    """
    exempt, k, last = np.zeros(0, np.int64), 0, np.inf
    while k < ALL_FACES_ROUNDS:
        if k == ALL_FACES_ROUNDS - 1:  # every boundary / n-gon white face not flat is out
            exempt = np.union1d(exempt, bad1)
        st = run(exempt)
        if good(st):
            return st
        if bent is not None:
            now = float(bent(st))
            if now > ROUNDS_STALL * last:
                return None
            last = now
        drop = most_bent(st, exempt)
        if drop.size == 0 and off_curve is not None:  # converged, boundary vertices off
            drop = np.setdiff1d(off_curve(st), exempt)
        exempt = np.union1d(exempt, drop)
        # no white face left to blame: straight to the last round
        k = k + 1 if drop.size else max(k + 1, ALL_FACES_ROUNDS - 1)
    return None


#: the all-faces rounds hold the black aspect this fraction inside the target (the report's
#: test is strict: 4.000000000000018 held at 4 failed it)
ASPECT_MARGIN = 1e-6

#: an all-faces round keeps the boundary vertices within this x bbox of the boundary curves
#: (or as close as the interior-only result had them): the saddle at edge 200 with every
#: white face flat had them 4.8e-5 off, the chords of the curves
ON_CURVE = 1e-5

#: :func:`per_face_rounds` with a ``bent`` figure stops when a round leaves more than this
#: fraction of the previous round's planarity (the wave facade within the drift band:
#: 8.5e-3, 2.4e-3, 2.2e-3, no round converging; the 6 m facade's control mesh: 5.0e-3,
#: 1.1e-3, 7.8e-4, then converged)
ROUNDS_STALL = 0.8

#: rounds of :func:`_all_faces` (the last with every non-flat boundary / n-gon white face out)
ALL_FACES_ROUNDS = 6

#: a round that does not converge drops the white faces bent at least this fraction of the
#: most bent one; the others stay for the next round (the facade in m at edge 0.35, 34
#: boundary / n-gon white faces not flat: 25 left bent with 0.1, 4 with 0.5)
MOST_BENT_FRACTION = 0.5


def aspect_target(kw: dict[str, Any]) -> float:
    """The black aspect the all-faces rounds hold (the solver's ``aspect_limit`` when the
    caller set one, else :data:`~checker_cad.pipeline.quality.DEFAULT_MAX_ASPECT`)."""
    from checker_cad.pipeline.quality import DEFAULT_MAX_ASPECT

    given = float(kw.get("aspect_limit") or 0.0)
    return given if given > 1.0 else DEFAULT_MAX_ASPECT


#: the joint gap the all-faces rounds hold the plates with is this fraction over the kit's
#: largest automatic one at their start (the mean edge it is a fraction of moves a little)
GAP_MARGIN = 0.02


def kit_gap_bound(mesh: Any, kw: dict[str, Any]) -> float:
    """The joint gap the all-faces rounds hold the black plates as cut with (the solver's
    ``aspect_inset``): the caller's (``panelize --gap``), else the largest the kit's
    automatic gap can become once tilted panels raise it
    (:data:`~checker_cad.fabrication.panels.MAX_AUTO_GAP_FRACTION` x the mean black edge,
    whose sides at ``lam = 0.5`` are the half diagonals), :data:`GAP_MARGIN` over. The kit
    decides its gap only after the optimisation, from the panels' tilt: the small facade's
    reached that cap (11.5 at a mean black edge of 229)."""
    from checker_cad.fabrication.panels import MAX_AUTO_GAP_FRACTION

    given = kw.get("aspect_inset")
    if given is not None:
        return float(given)
    V, F = np.asarray(mesh.V), np.asarray(mesh.F, dtype=np.int64)
    if F.shape[0] == 0:
        return 0.0
    half = 0.25 * (np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1)
                   + np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1))
    return (1.0 + GAP_MARGIN) * MAX_AUTO_GAP_FRACTION * float(half.mean())


def _most_bent(mesh: Any, boundary: bool | str, corners: np.ndarray | None,
               exempt: np.ndarray) -> np.ndarray:
    """Control vertices ``(k,) int64`` of the boundary / n-gon white faces still in E_plan
    (not in ``exempt``) that are not flat and bent at least :data:`MOST_BENT_FRACTION` of the
    most bent of them."""
    special = special_white_planarity(mesh.V, mesh.F, boundary, corners)
    ex = set(np.asarray(exempt, dtype=np.int64).tolist())
    left = {v: p for v, p in special.items() if p > FLAT_FACE and v not in ex}
    if not left:
        return np.zeros(0, np.int64)
    worst = max(left.values())
    return np.array(sorted(v for v, p in left.items() if p >= MOST_BENT_FRACTION * worst),
                    dtype=np.int64)


class _AllFacesRounds:
    """The optimiser rounds of :func:`_all_faces` from one interior-only result (``control``
    holds its mesh): each with its exempt white faces, recorded in ``tried``."""

    def __init__(self, control: ControlMesh, tolerance: float | None, args: dict[str, Any],
                 kw: dict[str, Any]) -> None:
        self.control, self.tolerance, self.args, self.kw = control, tolerance, args, kw
        self.tried: list[dict[str, Any]] = []
        self.steps = 0
        self.stall_factor = ALL_FACES_STALL_FACTOR
        # the boundary vertices stay on the boundary curves: as close as the interior-only
        # result holds them, or within ON_CURVE x bbox
        d0 = self.off_curve(control.mesh)
        self.on_curve = max(1.01 * float(d0.max()) if d0.size else 0.0,
                            ON_CURVE * float(control.bbox_diagonal))

    def off_curve(self, mesh: Any) -> np.ndarray:
        """Distances ``(b,)`` of ``mesh``'s boundary vertices to the surface's boundary curves
        (none for a projector without them)."""
        proj = self.control.projector
        b = np.asarray(mesh.boundary_vertex_mask)
        if not b.any() or not hasattr(proj, "project_to_boundary"):
            return np.zeros(0)
        P = mesh.V[b]
        return np.linalg.norm(proj.project_to_boundary(P).foot - P, axis=1)

    def off_curve_faces(self, st: OptimiseStage, boundary: bool | str,
                        corners: np.ndarray | None) -> np.ndarray:
        """The boundary / n-gon white faces (control vertices) of ``st``'s boundary vertices
        off the boundary curves (farther than ``on_curve``) and of their neighbours."""
        mesh = st.mesh
        far = np.zeros(mesh.n_vertices, dtype=bool)
        d = self.off_curve(mesh)
        if d.size:
            far[np.flatnonzero(np.asarray(mesh.boundary_vertex_mask))[d > self.on_curve]] = True
        E = np.asarray(mesh.edges, dtype=np.int64)
        near = far.copy()
        near[E[far[E[:, 0]], 1]] = True
        near[E[far[E[:, 1]], 0]] = True
        special = special_white_planarity(mesh.V, mesh.F, boundary, corners)
        return np.array(sorted(v for v in special if near[v]), dtype=np.int64)

    def run(self, exempt: np.ndarray) -> OptimiseStage:
        from checker_cad.mesh.boundary_layer import diagonal_ratio
        from checker_cad.pipeline.closeness import ProgressStop
        from checker_cad.solve.residuals.shape import cut_diagonal_ratio

        stall = ProgressStop(stall_window=ALL_FACES_STALL_WINDOW,
                             stall_factor=self.stall_factor, per_run=True)
        extra = {"planar_exempt": exempt} if exempt.size else {}
        out = _optimise_core(self.control, tolerance=self.tolerance, **self.args,
                             **{**self.kw, **extra,
                                "callback": _chain(stall, self.kw.get("callback"))})
        self.steps += int(out.iterations)
        self.tried.append({"status": int(out.result.status), "iterations": int(out.iterations),
                           "stopped": stall.reason, "max_abs_cos": float(out.result.max_abs_cos),
                           "max_planarity": float(out.result.max_planarity),
                           "n_exempt": int(exempt.size),
                           "max_aspect": float(diagonal_ratio(out.mesh.V, out.mesh.F).max()),
                           "max_aspect_cut": float(cut_diagonal_ratio(
                               out.mesh.V, out.mesh.F, self.kw.get("aspect_inset", 0.0)).max()),
                           "max_distance_rel": float(out.max_distance_rel),
                           "max_off_boundary": float(np.max(self.off_curve(out.mesh),
                                                            initial=0.0))})
        return out

    def good(self, st: OptimiseStage, limit: float) -> bool:
        """Converged, with no black rectangle over the aspect ``limit`` and the boundary
        vertices on the boundary curves (within ``on_curve``); the aspect is the plates' as cut
        with the rounds' joint gap (``aspect_inset``)."""
        from checker_cad.solve.residuals.shape import cut_diagonal_ratio

        res = st.result
        # converged, or as near as the orthogonality polish and the flatness test ask
        near = (res.max_abs_cos <= ORTH_TARGET
                and res.max_planarity <= float(self.kw.get("tol_planarity", 1e-8)))
        cut = cut_diagonal_ratio(st.mesh.V, st.mesh.F, self.kw.get("aspect_inset", 0.0))
        if not (res.success or near) or float(cut.max()) > limit * (1 + 1e-6):
            return False
        d = self.off_curve(st.mesh)
        return not d.size or float(d.max()) <= self.on_curve

    def done_with(self, st: OptimiseStage, exempt: np.ndarray, before: int) -> OptimiseStage:
        """``st`` with the rounds on record, ``exempt`` named and ``before`` more steps taken
        before it."""
        import dataclasses
        from dataclasses import replace

        sched = {**st.schedule, "all_faces_rounds": self.tried,
                 "iterations_before": int(st.schedule.get("iterations_before", 0)) + before}
        if exempt.size:
            sched["exempt_white"] = np.asarray(exempt, dtype=np.int64).tolist()
            note = (f"; {exempt.size} boundary / n-gon white faces could not be made flat and "
                    "were left out of E_plan (report: flatness)")
            st = replace(st, result=dataclasses.replace(st.result,
                                                        message=st.result.message + note))
        return replace(st, schedule=sched)


def _near_surface(control: ControlMesh, stage: OptimiseStage, limit: float,
                  args: dict[str, Any], kw: dict[str, Any]) -> OptimiseStage:
    """A planar run that converged only by leaving the surface: again, held within ``limit``
    x bbox of it (the tolerance band); the free shape's drift is kept on record."""
    from dataclasses import replace

    log.info("planar white faces need %.2e x bbox of shape change (more than %.0e): "
             "again within that band", stage.max_distance_rel, limit)
    near = _staged(control, limit, args, kw, drift_target=limit)
    sched = {**near.schedule,
             "free_shape": {"max_distance_rel": float(stage.max_distance_rel),
                            "iterations": int(stage.iterations),
                            "max_abs_cos": float(stage.result.max_abs_cos),
                            "max_planarity": float(stage.result.max_planarity)},
             "iterations_before": int(near.schedule.get("iterations_before", 0))
             + int(stage.iterations)}
    return replace(near, schedule=sched)


def _orthogonality_first(control: ControlMesh, stage: OptimiseStage, args: dict[str, Any],
                         kw: dict[str, Any]) -> OptimiseStage:
    """A planar result above :data:`ORTH_TARGET`: E_orth from it with E_plan fading out
    (:data:`POLISH_PLANAR_WEIGHTS`) in a dead band round the surface, then pure hard-term
    steps; kept when it is better. The white-face planarity of the polished mesh is measured
    and the result says what it reached and why."""
    res = stage.result
    if not res.max_abs_cos > ORTH_TARGET:
        return stage
    ex = stage.schedule.get("exempt_white")
    kw2 = {**kw, **({"planar_exempt": np.asarray(ex, dtype=np.int64)} if ex else {})}
    if stage.schedule.get("boundary_rounds") == "curve":
        kw2["planar_corners"] = np.asarray(stage.schedule["chord_corners"], dtype=np.int64)
        # measured against the curve round's planarity and this polish's own target (the bump's
        # polish ended at max |cos| 9.1e-12, planarity 2.1e-7: issue 14's 1e-6 x edge is met)
        kw2.setdefault("tol_planarity", CURVE_ROUND_TOLERANCES["tol_planarity"])
        kw2.setdefault("tol_cos", ORTH_TARGET)
    setup = _setup(control, args["planar"], args["ratio"], args["fix_boundary"],
                   args["boundary"], None, kw2)
    cur = stage.mesh
    bmask = np.asarray(cur.boundary_vertex_mask)
    fixed = setup.fixed if setup.fixed is not None else np.zeros(cur.n_vertices, dtype=bool)
    oc = setup.on_curve  # empty on a closed surface (no boundary or feature curve)
    hold = fixed | (oc if oc is not None and len(oc) == cur.n_vertices else False)
    base = setup.opts.with_(planar=0.0, tol_cos=1e-12).without("decay")
    steps, best = 0, None

    def pure(start: Any) -> None:
        """Hard-term steps (they move the mesh about as much as |cos|): curve vertices held,
        then the boundary ones sliding."""
        nonlocal steps, best
        for var in (dict(fixed=hold, boundary="free"), dict(fixed=hold & ~bmask, boundary="slide")):
            if (not np.any(bmask) and var["boundary"] == "slide") or (
                    best is not None and best.max_abs_cos <= ORTH_TARGET):
                continue
            try:
                pol = base.run(start, reference=None, close=0.0, max_iter=30,
                               **{k: v for k, v in var.items() if k != "fixed" or np.any(v)})
            except Exception as err:  # noqa: BLE001 - a polish must never lose the result
                log.info("orthogonality polish failed (%s)", err)
                continue
            steps += int(pol.iterations)
            if best is None or pol.max_abs_cos < best.max_abs_cos:
                best = pol

    # E_orth with E_plan fading out (POLISH_PLANAR_WEIGHTS), in a dead band round the surface
    # (the tolerance band, or 0.8 x the kit's drift limit; free shape: as far as the planar
    # state went): the planarity reached is given up as little as the black rectangles need
    from checker_cad.pipeline.closeness import ProgressStop, TrackedReference

    diag = float(control.bbox_diagonal)
    tol = stage.schedule.get("tolerance_abs")
    # as far from the surface as the planar state is (at least the issue-5 band, at most the
    # tolerance band or the kit's drift limit; free shape: no upper limit)
    width = max(float(stage.max_distance), BAND_FRACTION * DEFAULT_TOLERANCE * diag)
    if not args.get("free_shape"):
        width = min(width, BAND_FRACTION * (float(tol) if tol else NEAR_SURFACE * diag))
    band = TrackedReference(setup.reference, band=width)
    w0 = float(setup.opts.get("planar", 1.0))
    start = cur
    for w in POLISH_PLANAR_WEIGHTS:
        stop = ProgressStop(near_cos=0.1 * ORTH_TARGET)
        try:
            pol = setup.opts.with_(planar=w * w0, tol_cos=1e-12).run(
                start, reference=band, close=args["close"], decay=1.0,
                max_iter=POLISH_STEPS if w > 0 else int(args["max_iter"]),
                callback=_chain(stop, setup.callback))
        except Exception as err:  # noqa: BLE001 - a polish must never lose the result
            log.info("orthogonality polish failed (%s)", err)
            break
        steps += int(pol.iterations)
        start = pol.mesh if pol.mesh is not None else start.copy(V=pol.V)
        if best is None or pol.max_abs_cos < best.max_abs_cos:
            best = pol
        if best.max_abs_cos <= ORTH_TARGET:
            break
    if best is not None and ORTH_TARGET < best.max_abs_cos <= POLISH_FROM:
        pure(best.mesh if best.mesh is not None else cur.copy(V=best.V))
    if best is None or not best.max_abs_cos < res.max_abs_cos:
        return stage
    return _polished_stage(control, stage, best, steps, setup)


def _polished_stage(control: ControlMesh, stage: OptimiseStage, pol: Any, steps: int,
                    setup: _Setup) -> OptimiseStage:
    """The stage of the orthogonality polish ``pol``: planarity measured with E_plan on, the
    message says what was reached and why."""
    import dataclasses

    from checker_cad.solve.result import Status

    res = stage.result
    mesh = pol.mesh if pol.mesh is not None else stage.mesh.copy(V=pol.V)
    m = setup.opts.measure(mesh)
    d = control.projector.distance(mesh.V)
    why = res.message
    msg = (f"orthogonal diagonals first: max |cos| {res.max_abs_cos:.2e} -> {m.max_abs_cos:.2e} "
           f"by {steps} E_orth steps from the best planar state; white-face planarity "
           f"{res.max_planarity:.2e} -> {m.max_planarity:.2e} x mean edge, not reached "
           f"because: {why}")
    ok = m.success
    out = dataclasses.replace(
        m, status=int(Status.CONVERGED) if ok else int(Status.CONFLICT), success=ok,
        message=msg if not ok else m.message, iterations=int(res.iterations) + steps,
        history=res.history, max_abs_cos_initial=res.max_abs_cos_initial,
        extra={**res.extra, **m.extra, "measured_by": "solve.measure with E_plan"})
    sched = {**stage.schedule, "orthogonality_first": {
        "steps": int(steps), "max_abs_cos_before": float(res.max_abs_cos),
        "max_planarity_before": float(res.max_planarity),
        "max_abs_cos": float(m.max_abs_cos), "max_planarity": float(m.max_planarity)}}
    return dataclasses.replace(stage, mesh=mesh, result=out, max_distance=float(d.max()),
                               max_distance_rel=float(d.max() / control.bbox_diagonal),
                               mean_distance=float(d.mean()), schedule=sched)

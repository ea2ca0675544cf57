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
from typing import Any

import numpy as np

from checker_cad.pipeline.remeshing import ControlMesh

__all__ = ["BAND_FRACTION", "DEFAULT_TOLERANCE", "POLISH_COS", "SNAP_MAX_ITER", "OptimiseStage", "optimise"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")

#: default distance tolerance of :func:`optimise` with planar white faces, as a fraction of the
#: surface's bounding-box diagonal (issue 5)
DEFAULT_TOLERANCE = 1e-3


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


# ---------------------------------------------------------------------------- stage 2
def _measure(mesh: Any, kw: dict[str, Any]) -> Any:
    """The figures of ``mesh`` as a zero-step run of the optimizer with the term options of
    ``kw`` (:func:`checker_cad.solve.measure`; the solver settings in ``kw`` are left out)."""
    from checker_cad.solve import measure
    from checker_cad.solve.registry import term_keywords

    terms = term_keywords()
    return measure(mesh, **{k: v for k, v in kw.items() if k in terms and k != "close"})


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
    **optimizer_kwargs
        Passed on to :func:`checker_cad.solve.optimize`.

    Returns
    -------
    OptimiseStage
    """
    from checker_cad.solve import optimize

    check_tolerance(tolerance)
    mesh = control.mesh
    proj = control.projector
    kw: dict[str, Any] = dict(optimizer_kwargs)
    if planar:
        kw["planar"] = 1.0 if planar is True else float(planar)
    if ratio is not None:
        kw["ratio"] = ratio
    fixed = mesh.boundary_vertex_mask.copy() if fix_boundary else np.zeros(mesh.n_vertices, dtype=bool)
    corners = getattr(proj, "corners", None)
    if corners is not None and len(corners):
        # vertices at the shape's corners (ends of boundary / sharp edges) do not move
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(corners).query(mesh.V)
        fixed |= dist <= 1e-6 * control.bbox_diagonal
    if np.any(fixed):
        kw["fixed"] = fixed
    else:
        fixed = None
    if "boundary" not in kw and np.any(mesh.boundary_vertex_mask):
        kw["boundary"] = "fixed" if fix_boundary else boundary
    if "decay" not in kw:
        # a slower decay of the closeness term keeps the mesh on the surface while the
        # hard terms converge (measured: facade 7e-3 -> 4e-3, torus 8e-3 -> 4e-7 x bbox)
        kw["decay"] = 0.6
    reference = proj.reference_for(mesh.boundary_vertex_mask, mesh.V) if hasattr(proj, "reference_for") else proj
    on_curve = getattr(reference, "on_curve", None)
    if on_curve is not None and len(on_curve) == mesh.n_vertices:
        # vertices on sharp feature edges inside the mesh (a cylinder's rims, a box's edges) have
        # no hard sliding constraint: they keep their place, the others move around them
        sharp = on_curve & ~mesh.boundary_vertex_mask
    else:
        sharp = np.zeros(mesh.n_vertices, dtype=bool)
    n_rounds = 1
    first = None
    user_cb = kw.pop("callback", None)
    tol_abs = None
    if planar and tolerance is not None and hasattr(proj, "distance"):
        tol_abs = float(tolerance) * float(control.bbox_diagonal)

    def first_run(mesh0: Any, ref: Any, kw_run: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        return _run_within_tolerance(mesh0, ref, close=close, max_iter=max_iter, kw=kw_run,
                                     tol_abs=tol_abs, user_callback=user_cb, distance=proj.distance,
                                     bbox_diagonal=float(control.bbox_diagonal))

    if np.any(sharp):
        kw_sharp = {**kw, "fixed": sharp if fixed is None else (fixed | sharp)}
        res, schedule = first_run(mesh, reference, kw_sharp)
        if res.success:
            fixed, kw = kw_sharp["fixed"], kw_sharp
        else:  # e.g. a quad with all four corners on sharp edges: let them move after all
            log.info("with the sharp-edge vertices held: %s; optimising with them free", res.message)
            res, schedule = first_run(mesh, proj.reference_for(mesh.boundary_vertex_mask, mesh.V), kw)
    else:
        res, schedule = first_run(mesh, reference, kw)
    if user_cb is not None:
        kw["callback"] = user_cb
    banded = schedule.get("mode") == "tolerance band"
    if snap and res.success and on_curve is not None and np.any(on_curve):
        # the closeness pull is soft: put the vertices that belong on boundary / feature
        # curves exactly onto them, hold them there and let the rest re-converge
        cur = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
        V = cur.V.copy()
        V[on_curve] = proj.project_to_boundary(V[on_curve]).foot
        hold = on_curve | (fixed if fixed is not None else False)
        # converged means |cos| <= 1e-8 here (a corner-angle error below 6e-7 degrees): with the
        # curve vertices held, the last digits of 1e-12 are not always reachable
        kw2 = {**kw, "fixed": hold, "tol_cos": max(float(kw.get("tol_cos", 1e-12)), 1e-8)}
        if "boundary" in kw2:
            kw2["boundary"] = "free"
        ref2 = proj.reference_for(None, V)
        close2 = close
        if banded:
            # held within the band: no pull back to the surface (it would undo the planarity
            # that the band allowed), the hard terms alone re-converge after the snap
            ref2, close2 = None, 0.0
            kw2.pop("decay", None)
        # the snap round starts converged up to the snap: when it needs more than SNAP_MAX_ITER
        # steps it is stalling against the held curve vertices (measured on the 5k facade
        # with E_plan: -4 after 151 and 161 steps, 60 s, both discarded), so it is cut short
        snap_iter = min(int(max_iter), SNAP_MAX_ITER)
        res2 = optimize(cur.copy(V=V), reference=ref2, close=close2, max_iter=snap_iter, **kw2)
        if not res2.success and "boundary" in kw and np.any(mesh.boundary_vertex_mask):
            # too stiff with every curve vertex held: let the mesh-boundary ones slide along
            # the snapped boundary (chords of the curves) and snap them once more at the end
            hold2 = (fixed if fixed is not None else np.zeros(mesh.n_vertices, bool)) | (on_curve & ~mesh.boundary_vertex_mask)
            kw3 = {**kw2, "fixed": hold2, "boundary": "slide"}
            res3 = optimize(cur.copy(V=V), reference=proj.reference_for(None, V), close=close,
                            max_iter=snap_iter, **kw3)
            if res3.success:
                res2 = res3
        # accepted when converged, or stalled this close to it: |cos| 1e-8 is a corner-angle
        # error of 6e-7 degrees
        near = (
            res2.max_abs_cos <= 1e-8
            and (not planar or res2.max_planarity <= 1e-7)
            and (ratio is None or res2.max_ratio_error <= 1e-7)
        )
        if res2.success or near:
            first, res, n_rounds = res, res2, 2
            log.info("curve vertices snapped; re-converged: %s", res2.message)
            if res2.max_abs_cos > POLISH_COS:
                # with the band the snap round already was the held, pull-free variant
                res = _polish(res2, cur, hold, kw2, max_iter, held=not banded)
        else:
            log.info("re-convergence with snapped curve vertices failed (%s); keeping the first result", res2.message)
    assert res is not None
    out = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
    d = proj.distance(out.V)
    if tol_abs is not None and schedule.get("planarity_blocked"):
        if float(d.max()) > tol_abs and on_curve is not None and np.any(on_curve):
            # the band run is not snapped: vertices that belong on the boundary / feature
            # curves may have slid past them; put them back (the targets are unmet anyway, the
            # tolerance was asked for) and re-measure the figures of the snapped mesh
            res, out, d = _snap_blocked(res, out, on_curve, proj, kw, schedule)
        res = _blocked_message(res, float(d.max()), tol_abs, float(control.bbox_diagonal))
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


def _polish(res: Any, like: Any, hold: np.ndarray, kw: dict[str, Any], max_iter: int,
            held: bool = True) -> Any:
    """Finish a run that stalled near orthogonality under the soft closeness pull.

    A few LM steps on the hard terms alone, with the curve vertices still held, move the mesh by
    a tiny amount (it is already within ~1e-8 in |cos|) and bring the diagonals to
    ``|cos| <= 1e-12``; the polished result is kept only if it is better. ``held=False`` skips
    the variant with every curve vertex held (when the caller's run was exactly that).
    """
    from checker_cad.solve import optimize

    cur = res.mesh if res.mesh is not None else like.copy(V=res.V)
    base = {k: v for k, v in kw.items() if k not in ("decay", "tol_cos", "fixed", "boundary")}
    best = res
    # 1: curve vertices held; 2: mesh-boundary vertices sliding along the boundary polyline
    # (a quad with all four corners held cannot change: seen on remeshed triangle inputs)
    bmask = np.asarray(cur.boundary_vertex_mask)
    variants = ((hold, "free"), (hold & ~bmask, "slide"))
    for fixed, boundary in variants if held else variants[1:]:
        try:
            pol = optimize(cur, close=0.0, reference=None, max_iter=min(int(max_iter), 30),
                           tol_cos=1e-12, fixed=fixed, boundary=boundary, **base)
        except Exception as err:  # noqa: BLE001 - a polish must never lose a good result
            log.info("polish step failed (%s); keeping the result", err)
            continue
        if np.isfinite(pol.max_abs_cos) and pol.max_abs_cos < best.max_abs_cos and (
            not kw.get("planar") or pol.max_planarity <= max(res.max_planarity, 1e-7)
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
    kw: dict[str, Any],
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
    from checker_cad.solve import optimize

    if tol_abs is None:
        res = optimize(mesh0, reference=reference, close=close, max_iter=max_iter,
                       callback=user_callback, **kw)
        return res, {"mode": "decaying pull"}
    sched: dict[str, Any] = {"mode": "decaying pull", "tolerance_abs": float(tol_abs),
                             "band_abs": float(BAND_FRACTION * tol_abs), "runs": []}
    tracked = TrackedReference(reference)
    stop = ProgressStop(reference=tracked, drift_limit=HANDOVER_FRACTION * tol_abs)
    res = optimize(mesh0, reference=tracked, close=close, max_iter=max_iter,
                   callback=_chain(stop, user_callback), **kw)
    sched["runs"].append(_summary(res, stop.reason, tracked.max_distance, bbox_diagonal))
    sched["max_abs_cos_initial"] = float(res.max_abs_cos_initial)  # of the input mesh
    if stop.reason != "drift":
        return res, sched
    # 2: held within the band
    sched["mode"] = "tolerance band"
    sched["drift_at_handover_rel"] = float(tracked.max_distance / bbox_diagonal)
    tracked.band = BAND_FRACTION * tol_abs
    done = int(res.iterations)
    cur = res.mesh if res.mesh is not None else mesh0.copy(V=res.V)
    stop1 = ProgressStop(near_cos=NEAR_COS, near_planarity=NEAR_PLANARITY,
                         stall_window=BAND_STALL_WINDOW, stall_factor=BAND_STALL_FACTOR, stall_soft=True)
    res1 = optimize(cur, reference=tracked, close=close,
                    max_iter=max(min(int(max_iter) - done, BAND_MAX_ITER), 1),
                    callback=_chain(stop1, user_callback), **{**kw, "decay": 1.0})
    sched["runs"].append(_summary(res1, stop1.reason, tracked.max_distance, bbox_diagonal))
    if not (res1.success or stop1.reason == "near"):
        return _blocked(res1, sched, done, stop1.reason, tol_abs, bbox_diagonal, tracked=tracked,
                        close=close, kw=kw, user_callback=user_callback), sched
    if res1.success:
        sched["iterations_before"] = done
        sched["planarity_blocked"] = False
        return res1, sched
    # 3: the hard terms alone
    done += int(res1.iterations)
    cur1 = res1.mesh if res1.mesh is not None else cur.copy(V=res1.V)
    kw2 = {k: v for k, v in kw.items() if k != "decay"}
    res2 = optimize(cur1, reference=None, close=0.0, max_iter=max(int(max_iter) - done, 1),
                    callback=user_callback, **kw2)
    d2 = float(np.max(distance(res2.V))) if distance is not None else None
    sched["runs"].append(_summary(res2, None, d2, bbox_diagonal))
    if res2.success and (d2 is None or d2 <= tol_abs):
        sched["iterations_before"] = done
        sched["planarity_blocked"] = False
        return res2, sched
    return _blocked(res1, sched, done - int(res1.iterations), "finish", tol_abs, bbox_diagonal,
                    tracked=tracked, close=close, kw=kw, user_callback=user_callback), sched


def _blocked(res: Any, sched: dict[str, Any], before: int, reason: str | None, tol_abs: float,
             diag: float, *, tracked: Any = None, close: float = 1.0, kw: dict[str, Any] | None = None,
             user_callback: Any = None) -> Any:
    """Planarity conflicts with the tolerance: the banded result, never reported converged.

    With ``tracked`` (the band) the black rectangles are finished first: E_orth alone with the
    band held (orthogonality needs no shape change), then the white-face planarity of that mesh
    is measured by a zero-step optimizer run with E_plan.
    """
    import dataclasses

    from checker_cad.solve import optimize
    from checker_cad.solve.result import Status

    sched["iterations_before"] = int(before)
    sched["planarity_blocked"] = True
    if tracked is not None and kw is not None:
        cur = res.mesh
        from checker_cad.pipeline.closeness import ProgressStop

        # E_plan kept at a small weight so that the planarity reached is not thrown away
        kw_o = {**{k: v for k, v in kw.items() if k != "decay"},
                "planar": BLOCKED_PLANAR_WEIGHT * float(kw.get("planar", 1.0))}
        stop = ProgressStop(near_cos=1e-8)
        orth = optimize(cur, reference=tracked, close=close, decay=1.0, max_iter=30,
                        callback=_chain(stop, user_callback), **kw_o)
        sched["runs"].append(_summary(orth, "orthogonality with the band", tracked.max_distance, diag))
        sched["iterations_before"] += int(res.iterations)
        res = _measure(orth.mesh, kw)
        res = dataclasses.replace(res, iterations=int(orth.iterations), history=orth.history,
                                  extra={**orth.extra, "measured_by": "zero-step E_plan run"})
    why = {"stall": "its progress stalled", "finish": "the finishing run left the tolerance or "
           "did not converge"}.get(str(reason), "it ran out of iterations")
    msg = (f"planar white faces conflict with the distance tolerance: held within "
           f"{BAND_FRACTION * tol_abs / diag:.2e} x bbox of the surface, {why}; result: max |cos| "
           f"{res.max_abs_cos:.2e}, white-face planarity {res.max_planarity:.2e} x mean edge "
           f"(the surface's principal directions do not follow the control mesh's diagonals; "
           f"see distance.alignment in the report)")
    return dataclasses.replace(res, status=int(Status.CONFLICT), success=False, message=msg)


def _snap_blocked(res: Any, out: Any, on_curve: np.ndarray, proj: Any, kw: dict[str, Any],
                  schedule: dict[str, Any]) -> tuple[Any, Any, np.ndarray]:
    """A blocked result with its curve vertices put back onto their curves, kept when that
    brings it closer to the surface; its figures are measured by a zero-step optimizer run."""
    import dataclasses

    from checker_cad.solve import optimize

    V = out.V.copy()
    V[on_curve] = proj.project_to_boundary(V[on_curve]).foot
    snapped = out.copy(V=V)
    d_old, d_new = proj.distance(out.V), proj.distance(V)
    if not float(d_new.max()) < float(d_old.max()):
        return res, out, d_old
    m = _measure(snapped, kw)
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

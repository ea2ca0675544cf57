"""Priorities of ``checker-cad optimize --planar`` (issue 21): orthogonal diagonals first.

:func:`finish_planar` takes the outcome of the retry ladder of
:func:`~checker_cad.pipeline.optimize_mesh.optimize_mesh` and, with planar white faces:

1. when not every white face could be made flat, runs panelize's per-face rounds
   (:func:`~checker_cad.pipeline.optimising.per_face_rounds`: the most bent boundary / n-gon
   white faces left out round by round, the black aspect guarded) and names those that stay
   non-flat;
2. without ``free_shape``, when planarity was only reached by moving the mesh further than
   :data:`~checker_cad.pipeline.retry.DRIFT_LIMIT` x bbox from the input surface, runs again
   held within that band of it (:func:`~checker_cad.pipeline.optimising._run_within_tolerance`),
   the per-face rounds too, and records what the free shape needed;
3. brings a result above :data:`~checker_cad.pipeline.optimising.ORTH_TARGET` to it with
   E_orth alone, and measures the white-face planarity it leaves (never reported converged
   unless every target is met).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np

from checker_cad.pipeline.optimising import (FLAT_FACE, ORTH_TARGET, OptimizerOptions,
                                             _run_within_tolerance, special_white_planarity)
from checker_cad.pipeline.retry import DRIFT_LIMIT, Attempts, LadderOutcome, drift
from checker_cad.solve.report import DRIFT_WARNING_REL_BBOX

__all__ = ["finish_planar"]

log = logging.getLogger("checker_cad.pipeline")

#: the E_orth polish ends with pure hard-term steps once max |cos| is below this (they move
#: the mesh by about that much)
POLISH_FROM = 1e-5

#: decay of the pull to the input surface in the near-surface run (as optimise's)
NEAR_DECAY = 0.6

#: the figures of the polished mesh taken from solve.measure (the others are the run's)
_MEASURED = ("n_planar_faces", "max_planarity_boundary", "max_planarity_boundary_face",
             "n_exempt_boundary_white_quads", "flipped_faces", "max_diagonal_ratio",
             "min_diagonal_fraction", "n_diagonal_guard")

#: the run's solver options that are not term options (measure leaves them out)
_RUN_ONLY = ("fixed", "boundary")


def finish_planar(outcome: LadderOutcome, attempts: Attempts, all_kwargs: dict[str, Any], *,
                  free_shape: bool) -> tuple[LadderOutcome, dict[str, Any]]:
    """Steps 1-3 of the module docstring, after a ladder run on the interior white faces
    (``attempts``); ``all_kwargs`` constrain every white face. Returns the outcome that
    stands and what was done (report.json's ``planar_priorities``)."""
    kw = dict(attempts.solver_kwargs)
    mesh = attempts.mesh
    res = outcome.result
    info: dict[str, Any] = {"free_shape": bool(free_shape)}
    if res.success and (all_kwargs.get("planar_boundary") or all_kwargs.get("planar_ngons")):
        res = _all_faces(res, outcome, attempts, all_kwargs, info)
    if not free_shape and res.success and drift(res) > DRIFT_LIMIT:
        res = _near_surface(res, outcome, mesh, kw, info, all_kwargs)
    if res.max_abs_cos > ORTH_TARGET:
        res = _orthogonality_first(res, mesh, kw, info)
    # the later rounds start from intermediate states: the "before" figure is the input's
    from checker_cad.mesh.geometry import diagonal_abs_cos

    cos_in = np.nan_to_num(diagonal_abs_cos(mesh.V, mesh.F), nan=1.0)  # NaN: a 0-length diagonal
    res = dataclasses.replace(res, max_abs_cos_initial=float(cos_in.max()) if cos_in.size else 0.0)
    return dataclasses.replace(outcome, result=res), info


def _nonflat(res: Any, F: np.ndarray) -> np.ndarray:
    special = special_white_planarity(res.V, F)
    return np.array(sorted(v for v, p in special.items() if p > FLAT_FACE), dtype=np.int64)


def _all_faces(res: Any, outcome: LadderOutcome, attempts: Attempts, kw: dict[str, Any],
               info: dict[str, Any]) -> Any:
    """From the converged interior-only result: every white face, per face, as panelize's
    rounds (:func:`~checker_cad.pipeline.optimising.per_face_rounds`): a round that does not
    converge leaves out the most bent boundary / n-gon white faces and the next re-solves
    without them; the black rectangles are held within the aspect target (the solver's
    aspect guard; an input already beyond it is held where the interior-only result has it).
    The first round that converges stands with the faces it left bent named; if none does,
    the interior-only result with its non-flat ones named."""
    from checker_cad.mesh.boundary_layer import diagonal_ratio
    from checker_cad.pipeline.closeness import ProgressStop
    from checker_cad.pipeline.optimising import (ALL_FACES_MAX_ITER, ALL_FACES_STALL_FACTOR,
                                                 ALL_FACES_STALL_WINDOW, ASPECT_MARGIN,
                                                 _most_bent, aspect_target, per_face_rounds)
    from checker_cad.solve.projector import TriangleMeshProjector

    mesh = attempts.mesh
    bad1 = _nonflat(res, mesh.F)
    if bad1.size == 0:
        return res
    cur = _mesh_of(res, mesh)
    rung = dataclasses.replace(outcome.rung, max_iter=min(int(outcome.rung.max_iter),
                                                          ALL_FACES_MAX_ITER))
    tried: list[dict[str, Any]] = []
    proj = TriangleMeshProjector(mesh.V, mesh.F)
    bbox = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
    limit = max(aspect_target(kw), float(diagonal_ratio(cur.V, cur.F).max()) * (1 + 1e-9))
    guard = {"aspect_limit": limit * (1.0 - ASPECT_MARGIN)}
    steps = [int(res.iterations)]

    def run(exempt: np.ndarray) -> Any:
        stall = ProgressStop(stall_window=ALL_FACES_STALL_WINDOW,
                             stall_factor=ALL_FACES_STALL_FACTOR)
        extra = {**guard, **({"planar_exempt": exempt} if exempt.size else {})}
        out = Attempts(cur, {**kw, **extra}, attempts.remaining(), None).run(
            rung, watch=stall, label="all faces")
        steps.append(int(out.iterations))
        tried.append({**_record(out), "stopped": stall.reason, "n_exempt": int(exempt.size),
                      "max_aspect": float(diagonal_ratio(out.V, mesh.F).max())})
        # the drift is the input's, not the interior-only result's
        d = proj.max_distance(out.V)
        return dataclasses.replace(out, max_abs_cos_initial=res.max_abs_cos_initial,
                                   extra={**out.extra, "max_surface_distance": d,
                                          "max_surface_distance_rel_bbox": d / bbox})

    def good(out: Any) -> bool:
        near = (out.max_abs_cos <= ORTH_TARGET
                and out.max_planarity <= float(kw.get("tol_planarity", 1e-8)))
        return bool((out.success or near)
                    and float(diagonal_ratio(out.V, mesh.F).max()) <= limit * (1 + 1e-6))

    st = per_face_rounds(bad1, run, good,
                         lambda out, ex: _most_bent(_mesh_of(out, mesh), True, None, ex))
    info["all_faces_rounds"] = tried
    if st is None:
        info["exempt_white"] = bad1.tolist()
        return _noted(dataclasses.replace(res, iterations=sum(steps)), bad1.size)
    named = _nonflat(st, mesh.F)
    st = dataclasses.replace(st, iterations=sum(steps))
    if named.size:
        info["exempt_white"] = named.tolist()
        st = _noted(st, named.size)
    return st


def _mesh_of(res: Any, mesh: Any) -> Any:
    """The result's mesh (``mesh`` at the result's positions when it has none)."""
    return res.mesh if res.mesh is not None else mesh.copy(V=res.V)


def _noted(res: Any, n: int) -> Any:
    return dataclasses.replace(res, message=res.message + (
        f"; {n} boundary / n-gon white faces could not be made flat and were left out of E_plan "
        "(report: flatness)"))


def _near_surface(res: Any, outcome: LadderOutcome, mesh: Any, kw: dict[str, Any],
                  info: dict[str, Any], all_kwargs: dict[str, Any]) -> Any:
    from checker_cad.solve.projector import TriangleMeshProjector

    proj = TriangleMeshProjector(mesh.V, mesh.F)
    bbox = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))

    def distance(P: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.asarray(P) - proj(np.asarray(P))[0], axis=1)

    log.info("planar white faces needed %.2e x bbox of shape change: again held within %.0e",
             drift(res), DRIFT_LIMIT)
    info["free_shape_needed"] = {**_record(res), "max_distance_rel": drift(res)}
    opts = OptimizerOptions({**kw, "decay": NEAR_DECAY, "method": outcome.rung.method})
    near, sched = _run_within_tolerance(mesh, proj, close=max(float(outcome.rung.close), 1.0),
                                        max_iter=int(outcome.rung.max_iter), kw=opts,
                                        tol_abs=DRIFT_LIMIT * bbox, user_callback=None,
                                        distance=distance, bbox_diagonal=bbox)
    info["near_surface"] = sched
    it = int(sched.get("iterations_before", 0)) + int(near.iterations) + int(res.iterations)
    if near.success and (all_kwargs.get("planar_boundary") or all_kwargs.get("planar_ngons")):
        near, it = _near_all_faces(near, mesh, proj, distance, bbox, outcome, all_kwargs,
                                   info, it)
    why = (f"; planar white faces need the surface to change shape by {drift(res):.2%} of the "
           f"bounding-box diagonal (more than {DRIFT_LIMIT:.0%}): --free-shape allows it")
    if near.success and not info.get("exempt_white"):
        return dataclasses.replace(near, iterations=it)
    return dataclasses.replace(near, iterations=it, message=near.message + why)


def _near_all_faces(near: Any, mesh: Any, proj: Any, distance: Any, bbox: float,
                    outcome: LadderOutcome, all_kwargs: dict[str, Any], info: dict[str, Any],
                    it: int) -> tuple[Any, int]:
    """Every white face from the near-surface result, per face and within the drift band
    (:func:`~checker_cad.pipeline.optimising.per_face_rounds`, the black aspect guarded as in
    :func:`_all_faces`). Returns the result that stands and the steps so far."""
    from checker_cad.mesh.boundary_layer import diagonal_ratio
    from checker_cad.pipeline.optimising import (ALL_FACES_MAX_ITER, ASPECT_MARGIN, _most_bent,
                                                 aspect_target, per_face_rounds)

    bad = _nonflat(near, mesh.F)
    if not bad.size:
        return near, it
    start = _mesh_of(near, mesh)
    limit = max(aspect_target(all_kwargs), float(diagonal_ratio(start.V, start.F).max())
                * (1 + 1e-9))
    scheds: list[dict[str, Any]] = []

    def run(exempt: np.ndarray) -> Any:
        extra = {"aspect_limit": limit * (1.0 - ASPECT_MARGIN),
                 **({"planar_exempt": exempt} if exempt.size else {})}
        more, sched = _run_within_tolerance(
            start, proj, close=max(float(outcome.rung.close), 1.0),
            max_iter=min(int(outcome.rung.max_iter), ALL_FACES_MAX_ITER),
            kw=OptimizerOptions({**all_kwargs, **extra, "decay": NEAR_DECAY,
                                 "method": outcome.rung.method}),
            tol_abs=DRIFT_LIMIT * bbox, user_callback=None, distance=distance,
            bbox_diagonal=bbox)
        scheds.append({**sched, "n_exempt": int(exempt.size), "iterations": int(more.iterations),
                       "status": int(more.status),
                       "max_planarity": float(more.max_planarity)})
        return more

    def good(out: Any) -> bool:
        return bool(out.success and float(diagonal_ratio(out.V, mesh.F).max())
                    <= limit * (1 + 1e-6))

    # within the band the rounds stop once they stall (each costs the band's pull steps too)
    st = per_face_rounds(bad, run, good,
                         lambda out, ex: _most_bent(_mesh_of(out, mesh), True, None, ex),
                         bent=lambda out: float(out.max_planarity))
    info["near_surface_all_faces"] = scheds
    it += sum(int(s.get("iterations_before", 0)) + s["iterations"] for s in scheds)
    if st is None:
        info["exempt_white"] = bad.tolist()
        return _noted(near, bad.size), it
    named = _nonflat(st, mesh.F)
    if named.size:
        info["exempt_white"] = named.tolist()
        return _noted(st, named.size), it
    info.pop("exempt_white", None)
    return st, it


def _orthogonality_first(res: Any, mesh: Any, kw: dict[str, Any], info: dict[str, Any]) -> Any:
    """E_orth alone from the best planar state: pure hard terms, then with the pull to the
    input surface; the planarity of the result is measured with E_plan."""
    from checker_cad.pipeline.closeness import TrackedReference
    from checker_cad.pipeline.optimising import POLISH_PLANAR_WEIGHTS, POLISH_STEPS
    from checker_cad.solve.projector import TriangleMeshProjector

    cur = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
    orth_kw = {**kw, "planar": 0.0, "tol_cos": min(float(kw.get("tol_cos", 1e-12)), 1e-12)}
    proj = TriangleMeshProjector(mesh.V, mesh.F)
    bbox = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
    here = float(np.linalg.norm(cur.V - proj(cur.V)[0], axis=1).max())
    # the dead band round the input surface: 0.8 x the drift limit (free shape: as far as
    # the planar state went)
    width = 0.8 * DRIFT_LIMIT * bbox
    band = TrackedReference(proj, band=max(here, width) if info.get("free_shape") else width)
    w0 = float(kw.get("planar", 1.0))
    # E_plan fading out in the dead band, then pure hard-term steps once nearly orthogonal
    runs = [({**kw, "planar": w * w0, "tol_cos": orth_kw["tol_cos"]},
             {"reference": band, "close": 1.0, "decay": 1.0,
              "max_iter": POLISH_STEPS if w > 0 else 100})
            for w in POLISH_PLANAR_WEIGHTS]
    runs.append((orth_kw, {"reference": None, "close": 0.0, "max_iter": 30}))
    best, steps = _polish_runs(cur, runs)
    origin = "the best planar state"
    if best is None or best.max_abs_cos > ORTH_TARGET:
        # the best planar state can be a trap for E_orth (a shared mesh: 0.55 after 175
        # steps): the non-planar route from the input, as the ladder's last rung
        before = best
        best, steps = _orthogonal_from_input(mesh, orth_kw, band, best, steps)
        if best is not before:
            origin = "the input (E_orth stalled from the best planar state)"
        if best is not None and ORTH_TARGET < best.max_abs_cos <= POLISH_FROM:
            more, n = _polish_runs(best.mesh, runs[-1:])  # the pure hard-term steps
            steps += n
            best = more if more is not None and more.max_abs_cos < best.max_abs_cos else best
    if best is None or not best.max_abs_cos < res.max_abs_cos:
        return res
    return _polished(res, best, mesh, kw, info, steps, origin)


def _polish_runs(start: Any, runs: list[tuple[dict[str, Any], dict[str, Any]]]
                 ) -> tuple[Any, int]:
    """Run ``runs`` (solver keywords, closeness keywords) one after the other from ``start``,
    each from the last one's mesh; the last run only once max |cos| <= :data:`POLISH_FROM`
    (when there is more than one). Returns the best result (None if none ran) and the steps."""
    from checker_cad.pipeline.closeness import ProgressStop
    from checker_cad.solve import optimize

    steps, best = 0, None
    for i, (kwi, extra) in enumerate(runs):
        if len(runs) > 1 and i == len(runs) - 1 and not (
                best is not None and best.max_abs_cos <= POLISH_FROM):
            break
        stop = ProgressStop(near_cos=0.1 * ORTH_TARGET)
        try:
            pol = optimize(start, **extra, **kwi, callback=stop)
        except Exception as err:  # noqa: BLE001 - a polish must never lose the result
            log.info("orthogonality polish failed (%s)", err)
            break
        steps += int(pol.iterations)
        start = pol.mesh if pol.mesh is not None else start.copy(V=pol.V)
        if best is None or pol.max_abs_cos < best.max_abs_cos:
            best = pol
        if best.max_abs_cos <= ORTH_TARGET:
            break
    return best, steps


def _polished(res: Any, best: Any, mesh: Any, kw: dict[str, Any], info: dict[str, Any],
              steps: int, origin: str) -> Any:
    """The polished result ``best`` measured with E_plan, re-measured against the input surface
    (drift warnings of the planar state that no longer hold are dropped), with the message
    and ``info["orthogonality_first"]``."""
    from checker_cad.solve import measure
    from checker_cad.solve.projector import TriangleMeshProjector
    from checker_cad.solve.registry import term_keywords

    terms = term_keywords()
    m = measure(best.mesh, **{k: v for k, v in kw.items() if k in terms and k not in _RUN_ONLY})
    info["orthogonality_first"] = {"steps": steps, "max_abs_cos_before": float(res.max_abs_cos),
                                   "max_planarity_before": float(res.max_planarity),
                                   "max_abs_cos": float(m.max_abs_cos),
                                   "max_planarity": float(m.max_planarity), "from": origin}
    surf = TriangleMeshProjector(mesh.V, mesh.F).max_distance(m.V)
    bbox = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
    rel = surf / bbox if bbox else 0.0
    # res.message measured the planar state; the polished mesh's own distance is said last
    msg = (f"orthogonal diagonals first: max |cos| {res.max_abs_cos:.2e} -> {m.max_abs_cos:.2e} "
           f"by {steps} E_orth steps from {origin}; white-face planarity "
           f"{res.max_planarity:.2e} -> {m.max_planarity:.2e} x mean edge, not reached because: "
           f"{res.message}; the polished mesh ends {rel:.2e} x bbox from the input mesh")
    warnings = [w for w in res.extra.get("warnings", [])
                if rel > DRIFT_WARNING_REL_BBOX or not w.startswith("the optimised mesh drifted")]
    extra = {**res.extra, **{k: v for k, v in m.extra.items() if k in _MEASURED},
             **_against_input(mesh, m.V, kw),
             "max_surface_distance": surf, "warnings": warnings,
             "max_surface_distance_rel_bbox": rel,
             "max_displacement": float(np.linalg.norm(m.V - mesh.V, axis=1).max()),
             "measured_by": "solve.measure with E_plan"}
    return dataclasses.replace(m, status=m.status if m.success else -4, success=m.success,
                               message=m.message if m.success else msg,
                               iterations=int(res.iterations) + steps, history=res.history,
                               max_abs_cos_initial=res.max_abs_cos_initial, extra=extra)


def _against_input(mesh: Any, V: np.ndarray, kw: dict[str, Any]) -> dict[str, Any]:
    """The diagonal and flip figures of the polished vertices ``V (n, 3)`` against the
    command's input ``mesh`` (``solve.measure`` measures a mesh against itself: a shortest
    diagonal of 1 x its input length and no flips, whatever the run did)."""
    from checker_cad.solve.report import diagonal_change
    from checker_cad.solve.residuals.orth import DiagonalGuardTerm

    t = float(kw.get("min_diagonal", DiagonalGuardTerm.options["min_diagonal"]))
    frac, _, n_guard, flipped = diagonal_change(np.asarray(mesh.V), np.asarray(V),
                                                np.asarray(mesh.F), t)
    return {"min_diagonal_fraction": float(frac.min()) if frac.size else 1.0,
            "n_diagonal_guard": n_guard, "flipped_faces": flipped}


#: steps of the E_orth run from the input when the polish from the planar state is stuck
FROM_INPUT_STEPS = 400


def _orthogonal_from_input(mesh: Any, orth_kw: dict[str, Any], band: Any, best: Any,
                           steps: int) -> tuple[Any, int]:
    """E_orth from the input mesh with the Laplacian-preconditioned method and a constant pull
    into the dead band round the input surface; returns the better of it and ``best``, and the
    steps taken so far."""
    from checker_cad.solve import optimize

    kw = {k: v for k, v in orth_kw.items() if k != "method"}
    try:
        pol = optimize(mesh, **kw, method="sobolev", reference=band, close=1.0, decay=1.0,
                       max_iter=FROM_INPUT_STEPS)
    except Exception as err:  # noqa: BLE001 - a polish must never lose the result
        log.info("orthogonality from the input failed (%s)", err)
        return best, steps
    steps += int(pol.iterations)
    return (pol if best is None or pol.max_abs_cos < best.max_abs_cos else best), steps


def _record(res: Any) -> dict[str, Any]:
    return {"status": int(res.status), "iterations": int(res.iterations),
            "max_abs_cos": float(res.max_abs_cos), "max_planarity": float(res.max_planarity),
            "message": str(res.message)}

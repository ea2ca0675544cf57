"""Stage 2 of the pipeline: the optimizer kept on the input surface.

:func:`optimise` runs :func:`checker_cad.solve.optimize` (E_orth, optional E_plan / E_ratio)
on a :class:`~checker_cad.pipeline.remeshing.ControlMesh` through its closeness term with our
projector, then snaps the curve vertices onto their curves and re-converges the rest (the snap
round, :data:`SNAP_MAX_ITER`), polishing a stalled result (:func:`_polish`,
:data:`POLISH_COS`). The result is an :class:`OptimiseStage`.
"""

from __future__ import annotations

import inspect
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from checker_cad.pipeline.remeshing import ControlMesh

__all__ = ["POLISH_COS", "SNAP_MAX_ITER", "OptimiseStage", "optimise"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")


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
    """

    mesh: Any
    result: Any
    max_distance: float
    max_distance_rel: float
    mean_distance: float
    rounds: int = 1
    first: Any = None

    @property
    def iterations(self) -> int:
        """LM steps over all runs."""
        return int(self.result.iterations + (self.first.iterations if self.first is not None else 0))

    @property
    def max_abs_cos_initial(self) -> float:
        """Max |cos| of the input control mesh (before the first run)."""
        return float((self.first or self.result).max_abs_cos_initial)


# ---------------------------------------------------------------------------- stage 2
def _optimizer_takes(name: str) -> bool:
    from checker_cad.solve import optimize

    return name in inspect.signature(optimize).parameters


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
    **optimizer_kwargs
        Passed on to :func:`checker_cad.solve.optimize`.

    Returns
    -------
    OptimiseStage
    """
    from checker_cad.solve import optimize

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
    if _optimizer_takes("boundary") and "boundary" not in kw and np.any(mesh.boundary_vertex_mask):
        kw["boundary"] = "fixed" if fix_boundary else boundary
    if _optimizer_takes("decay") and "decay" not in kw:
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
    if np.any(sharp):
        kw_sharp = {**kw, "fixed": sharp if fixed is None else (fixed | sharp)}
        res = optimize(mesh, reference=reference, close=close, max_iter=max_iter, **kw_sharp)
        if res.success:
            fixed, kw = kw_sharp["fixed"], kw_sharp
        else:  # e.g. a quad with all four corners on sharp edges: let them move after all
            log.info("with the sharp-edge vertices held: %s; optimising with them free", res.message)
            res = optimize(mesh, reference=proj.reference_for(mesh.boundary_vertex_mask, mesh.V),
                           close=close, max_iter=max_iter, **kw)
    else:
        res = optimize(mesh, reference=reference, close=close, max_iter=max_iter, **kw)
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
        # the snap round starts converged up to the snap: when it needs more than SNAP_MAX_ITER
        # steps it is stalling against the held curve vertices (measured on the 5k facade
        # with E_plan: -4 after 151 and 161 steps, 60 s, both discarded), so it is cut short
        snap_iter = min(int(max_iter), SNAP_MAX_ITER)
        res2 = optimize(cur.copy(V=V), reference=ref2, close=close, max_iter=snap_iter, **kw2)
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
                res = _polish(res2, cur, hold, kw2, max_iter)
        else:
            log.info("re-convergence with snapped curve vertices failed (%s); keeping the first result", res2.message)
    assert res is not None
    out = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
    d = proj.distance(out.V)
    return OptimiseStage(
        mesh=out,
        result=res,
        max_distance=float(d.max()),
        max_distance_rel=float(d.max() / control.bbox_diagonal),
        mean_distance=float(d.mean()),
        rounds=n_rounds,
        first=first,
    )


#: LM steps allowed to the curve-snapping round (successful ones took 3-52 steps on the
#: facade, dome, torus and hypar examples)
SNAP_MAX_ITER = 70

#: after the curve-snapping round, meshes left above this max |cos| get a few pure hard-term
#: LM steps (no closeness pull): |cos| 1e-11 is a corner-angle error of 6e-10 degrees
POLISH_COS = 1e-11


def _polish(res: Any, like: Any, hold: np.ndarray, kw: dict[str, Any], max_iter: int) -> Any:
    """Finish a run that stalled near orthogonality under the soft closeness pull.

    A few LM steps on the hard terms alone, with the curve vertices still held, move the mesh by
    a tiny amount (it is already within ~1e-8 in |cos|) and bring the diagonals to
    ``|cos| <= 1e-12``; the polished result is kept only if it is better.
    """
    from checker_cad.solve import optimize

    cur = res.mesh if res.mesh is not None else like.copy(V=res.V)
    base = {k: v for k, v in kw.items() if k not in ("decay", "tol_cos", "fixed", "boundary")}
    best = res
    # 1: curve vertices held; 2: mesh-boundary vertices sliding along the boundary polyline
    # (a quad with all four corners held cannot change: seen on remeshed triangle inputs)
    bmask = np.asarray(cur.boundary_vertex_mask)
    for fixed, boundary in ((hold, "free"), (hold & ~bmask, "slide")):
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

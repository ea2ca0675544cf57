"""The one-call pipeline: :func:`checkerboard`.

:func:`~checker_cad.pipeline.single.remesh_and_optimise` chains stages 1 and 2 with one
quality fallback (gmsh meshed again with its deterministic algorithms); :func:`checkerboard`
adds the pattern and, with a thickness, the panels; :func:`~checker_cad.pipeline.saving.save`
writes a result to a directory.

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Any

from checker_cad.io.jsonsafe import json_safe
from checker_cad.pipeline.panels import timed_panels
from checker_cad.pipeline.pattern import make_pattern, white_boundary
from checker_cad.pipeline.quality import DEFAULT_MAX_ASPECT
from checker_cad.pipeline.remeshing import DEFAULT_MAX_FACES, Method
from checker_cad.pipeline.single import CheckerboardResult, remesh_and_optimise

__all__ = ["CheckerboardResult", "checkerboard", "remesh_and_optimise"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")


# ---------------------------------------------------------------------------- one call
def checkerboard(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    planar: bool | float = False,
    thickness: float | None = None,
    ratio: Any = None,
    lam: float = 0.5,
    method: Method = "auto",
    closed: bool | None = None,
    close: float = 1.0,
    fix_boundary: bool = False,
    max_iter: int = 200,
    tolerance: float | None = None,
    max_faces: int | None = DEFAULT_MAX_FACES,
    max_aspect: float = DEFAULT_MAX_ASPECT,
    **optimizer_kwargs: Any,
) -> Any:
    """From a surface (or a mesh file) to a checkerboard pattern, and panels if asked.

    Parameters
    ----------
    shape_or_path : build123d/cadquery/OCP shape, STEP/BREP/IGES/OBJ/STL/PLY/OFF path
    edge_length, n_faces : control-mesh density (see :func:`remesh`)
    planar : bool or float
        Planar white quads.
    thickness : float, optional
        Panel thickness; panels are made only when it is given.
    ratio : float or (m,) array, optional
        Diagonal ratio target(s) = black rectangle aspect ratio(s).
    lam : float
        Pattern parameter (0.5: midpoints).
    method, closed : see :func:`remesh`
    tolerance : float, optional
        With ``planar``: keep the control mesh within ``tolerance`` x the surface's bounding-box
        diagonal of the surface (e.g. 1e-3); planarity is then converged inside that band, or
        the result says it was blocked (``opt.schedule["planarity_blocked"]``). Default None:
        planarity first, the drift is reported.
    max_faces : int, optional
        Refuse, before meshing, a density estimated to give more control quads than this.
    max_aspect : float
        With ``planar``: black rectangles longer than this times their width fail the run
        (:func:`~checker_cad.pipeline.quality.aspect_failure`; the report's ``aspect`` section
        names them).
    close, fix_boundary, max_iter, **optimizer_kwargs : see :func:`optimise`

    Returns
    -------
    CheckerboardResult or RegionsResult
        A shape whose faces meet at sharp edges (a box, a capped cylinder) is done one
        smooth region at a time and merged (:func:`~checker_cad.pipeline.regions.checkerboard_regions`),
        so that no quad or panel straddles a sharp edge; a smooth shape is one region.
    """
    from checker_cad.deadline import stage
    from checker_cad.pipeline.regions import split_regions

    t0 = time.perf_counter()
    check_ratios(ratio)
    optimizer_kwargs["callback"] = _until_deadline(optimizer_kwargs.get("callback"))
    _hold_aspect(planar, max_aspect, optimizer_kwargs)
    stage("read input")
    settings = _settings(shape_or_path, planar, lam, tolerance, max_aspect, optimizer_kwargs)
    regions = split_regions(shape_or_path, method)
    if regions is not None:
        return _by_regions(
            shape_or_path, regions, settings, edge_length=edge_length, n_faces=n_faces,
            method=method, closed=closed, max_faces=max_faces, lam=lam, thickness=thickness,
            planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary,
            max_iter=max_iter, tolerance=tolerance, **optimizer_kwargs,
        )
    stage("remesh and optimise")
    control, opt = remesh_and_optimise(
        shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
        max_faces=max_faces, planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary,
        max_iter=max_iter, tolerance=tolerance, **optimizer_kwargs,
    )
    res = _pattern_and_panels(control, opt, lam, thickness, settings, t0)
    log.info("%s", res.summary())
    return res


def _hold_aspect(planar: Any, max_aspect: float, optimizer_kwargs: dict[str, Any]) -> None:
    """A planar run asked for a black aspect other than the default: the optimiser holds it
    too (its aspect guard, ``aspect_limit``; at the default the per-face planar rounds hold
    :data:`~checker_cad.pipeline.quality.DEFAULT_MAX_ASPECT` on their own), unless the caller
    set ``aspect_limit`` itself.

    Raises
    ------
    ParameterError
        ``max_aspect`` is not a number above 1.
    """
    from checker_cad.errors import ParameterError

    try:
        a = float(max_aspect)
    except (TypeError, ValueError):
        a = float("nan")
    if not a > 1.0:
        raise ParameterError(f"max_aspect = {max_aspect!r} must be a number above 1")
    if planar and a != DEFAULT_MAX_ASPECT:
        optimizer_kwargs.setdefault("aspect_limit", a)


def _by_regions(shape_or_path: Any, regions: Any, settings: dict[str, Any], **kwargs: Any) -> Any:
    """:func:`checkerboard` on a shape with sharp edges, one smooth region at a time.

    Parameters
    ----------
    shape_or_path : CAD object or path
        The input.
    regions : list
        Its smooth regions, from :func:`~checker_cad.pipeline.regions.split_regions`.
    settings : dict
        The call's settings (:func:`_settings`); with ``planar`` and ``fold_boundary`` the
        merged pattern's boundary is folded (:func:`_fold_regions`).
    **kwargs
        :func:`~checker_cad.pipeline.regions.checkerboard_regions`'s keywords (``planar``
        among them).

    Returns
    -------
    RegionsResult
        Carrying ``settings``.
    """
    from checker_cad.pipeline.regions import checkerboard_regions

    res = checkerboard_regions(shape_or_path, regions, **kwargs,
                               white_boundary=settings["white_boundary"])
    if kwargs["planar"] and settings["fold_boundary"]:
        return _fold_regions(res, settings)
    return dataclasses.replace(res, settings=settings)


def _settings(shape_or_path: Any, planar: Any, lam: float, tolerance: float | None,
              max_aspect: float, optimizer_kwargs: dict[str, Any]) -> dict[str, Any]:
    """What :func:`~checker_cad.pipeline.saving.save` needs to know of the call (the result's
    ``settings``); ``fold_boundary`` and ``white_boundary`` are taken out of
    ``optimizer_kwargs`` (``white_boundary``: "projected" (default), "chord" or "exact",
    :func:`~checker_cad.pipeline.pattern.white_boundary`; "exact" sets
    ``planar_boundary=True``)."""
    wb = white_boundary(planar, optimizer_kwargs.pop("white_boundary", "projected"),
                        optimizer_kwargs)
    return {"source": _source(shape_or_path), "planar": bool(planar), "lam": float(lam),
            "fold_boundary": bool(optimizer_kwargs.pop("fold_boundary", False)),
            "white_boundary": wb,
            "tolerance": tolerance, "max_aspect": float(max_aspect),
            "free_shape": bool(optimizer_kwargs.get("free_shape", False))}


def check_ratios(ratio: Any) -> None:
    """Refuse, before any work, a ratio target outside the one bound of ``--ratio``
    (:func:`checker_cad.limits.ratio_problem`): a number, an array or a mapping's values.

    Raises
    ------
    TargetError
    """
    import numpy as np

    from checker_cad.errors import TargetError
    from checker_cad.limits import ratio_problem

    if ratio is None:
        return
    values = list(ratio.values()) if isinstance(ratio, dict) else ratio
    try:
        flat = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise TargetError(f"ratio {ratio!r} is not a number, an array or a mapping of "
                          "numbers") from None
    for v in flat:
        problem = ratio_problem(float(v))
        if problem:
            raise TargetError(f"ratio: {problem}")


def _until_deadline(callback: Any) -> Any:
    """The optimizer callback, returning True (stop) once the run's time limit has passed
    (:mod:`checker_cad.deadline`); the user's callback is still called first."""
    from checker_cad.deadline import expired

    def wrapped(info: Any) -> Any:
        stop = callback(info) if callback is not None else None
        return True if expired() else stop

    return wrapped


def _pattern_and_panels(control: Any, opt: Any, lam: float, thickness: float | None,
                        settings: dict[str, Any], t0: float) -> CheckerboardResult:
    """Stages 3 and 4 after :func:`remesh_and_optimise` (started at ``t0``): the pattern and,
    with a thickness, the panels, with the stages' seconds."""
    t = {"remesh": control.seconds, "optimise": time.perf_counter() - t0 - control.seconds}
    t2 = time.perf_counter()
    pattern, metrics, normals = make_pattern(opt.mesh, lam=lam, projector=control.projector,
                                             boundary=settings.get("white_boundary", "vertex"),
                                             corners=opt.schedule.get("chord_corners"))
    if settings.get("planar") and settings.get("fold_boundary"):
        pattern, metrics, settings = _fold(pattern, opt.mesh, opt.schedule, settings)
    if settings.get("planar"):
        from checker_cad.pipeline.flatness import boundary_gap

        settings = {**settings, "boundary_gap": boundary_gap(pattern, control.projector)}
    t["pattern"] = time.perf_counter() - t2
    panels = timed_panels(pattern, normals, thickness, t)
    t["total"] = time.perf_counter() - t0
    return CheckerboardResult(control, opt, pattern, metrics, normals, panels, thickness, t,
                              settings)


def _fold(pattern: Any, mesh: Any, schedule: dict[str, Any] | None, settings: dict[str, Any]
          ) -> tuple[Any, Any, dict[str, Any]]:
    """``fold_boundary``: the boundary white panels that are not flat, cut as flat triangles
    (:func:`~checker_cad.pipeline.flatness.fold_boundary`); the pattern's metrics re-measured,
    the ``folded`` section in ``settings`` (None when every boundary panel was flat)."""
    from checker_cad.mesh import pattern_metrics
    from checker_cad.pipeline.flatness import flatness_section, fold_boundary

    section = flatness_section(pattern, mesh, schedule=schedule)
    folded_pattern, folded = fold_boundary(pattern, mesh, section)
    if not folded["n_folded"]:
        return pattern, pattern_metrics(pattern, mesh), {**settings, "folded": None}
    return folded_pattern, pattern_metrics(folded_pattern, mesh), {**settings, "folded": folded}


def _fold_regions(res: Any, settings: dict[str, Any]) -> Any:
    """:func:`_fold` on the merged pattern of a :class:`RegionsResult` (its panels re-made
    when it has them)."""
    pattern, metrics, settings = _fold(res.pattern, res.mesh, None, settings)
    panels = res.panels
    if panels is not None and settings.get("folded"):
        panels = timed_panels(pattern, res.normals, res.thickness, dict(res.timings))
    return dataclasses.replace(res, pattern=pattern, metrics=metrics, panels=panels,
                               settings=settings)


def _source(shape_or_path: Any) -> str | None:
    """The input file's path as given, None for a shape."""
    import os

    return str(shape_or_path) if isinstance(shape_or_path, (str, os.PathLike)) else None


# ---------------------------------------------------------------------------- output
# :func:`save` lives in :mod:`checker_cad.pipeline.saving`; the one JSON conversion in
# :mod:`checker_cad.io.jsonsafe` (its old private name stays importable)
_json_safe = json_safe

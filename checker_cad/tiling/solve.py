"""The public rhombic tiler: :func:`tile` and :func:`tile_solutions`.

Pipeline (paper Section 5, Fig. 11): resolve the symmetry on the exact lattice, enumerate
placements (P^2, or 4D when a 60/120/30 degree symmetry needs it), build the CP-SAT model
of Eq. 11, solve, lift a P^2 solution to 4D and verify it exactly (:func:`check_cover`).

Search strategy
---------------
1. *Warm start*: when the boundary is a zonogon (12-gons, hexagons, circles, ellipses...)
   a de Bruijn tiling (symmetric if asked) is built in closed form. With the triangle
   objective only it is returned at once: 0 triangles is the lower bound, so it is proven
   optimal (``stats.method == "constructive"``).
2. *Triangles without a warm start*: the rhombi-only model first (a solution is optimal;
   INFEASIBLE proves triangles are needed), then a first tiling with triangles as warm start.
3. *Global CP-SAT* with the full objective and the complete hint (fixed bottom-up or
   outside-in search without a hint), for the whole time limit when no warm start exists,
   else for part of it.
4. *LNS* (:mod:`~checker_cad.tiling.model_lns`) on the rest of the time when an objective
   (style, weights, triangles) is left unproven, and directly for models above
   ``TilingParams.lns_threshold`` placements.

The returned tiling is always complete and exactly verified; ``stats.proven`` tells whether
its objective is proven optimal.

Layout: the problem set-up (symmetry, placement space, placements), the P^2 lift and the
verified result live in :mod:`checker_cad.tiling._solve_problem`, the search strategy
above in :mod:`checker_cad.tiling._solve_search`; this module holds the public entry
points and the P^2 -> 4D fallback and re-exports the private helpers.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ProjectionError, TilingInfeasibleError, TilingTimeoutError

# problem set-up, P^2 lift and result assembly (_solve_problem); search strategy: warm start,
# CP-SAT, LNS (_solve_search). Every helper is re-exported (noqa: F401 for the ones no code here
# uses), so all names of this module before the split stay importable from it
from checker_cad.tiling._solve_problem import (  # noqa: F401
    check_size,
    _SD,
    _lift_p2,
    _necessary_conditions,
    _p2_ok,
    _prepare,
    _Problem,
    _result,
    _tile_ids,
)
from checker_cad.tiling._solve_search import (  # noqa: F401
    _global_solve,
    _hint_ids,
    _lns_objective,
    _satisfies,
    _solve_once,
)
from checker_cad.errors import TilingError
from checker_cad.tiling.constraints import TilingSpec
from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.result import TilingResult

__all__ = ["tile", "tile_solutions", "as_boundary", "check_size", "TilingParams", "TilingSpec"]

log = logging.getLogger("checker_cad.tiling.solve")


def as_boundary(boundary: Any) -> Any:
    """A :class:`~checker_cad.tiling.boundary.Boundary` from a Boundary, DIRS text or list."""
    from checker_cad.tiling.boundary import Boundary

    if isinstance(boundary, Boundary):
        return boundary
    if hasattr(boundary, "dirs") and hasattr(boundary, "holes"):
        return boundary
    return Boundary(boundary)


def tile_solutions(
    boundary: Any,
    k: int = 1,
    *,
    params: TilingParams | None = None,
    on_solution: Callable[[float, float], None] | None = None,
    spec: TilingSpec | None = None,
    on_progress: Callable[[str, dict], None] | None = None,
    **request: Any,
) -> list[TilingResult]:
    """Up to ``k`` distinct tilings, each solve banning all previous solutions.

    Parameters are those of :func:`tile`; ``request`` holds its :class:`TilingSpec` keywords
    (``triangles``, ``symmetry``, ``style``, ``style_weight``, ``enforce``, ``forbid``,
    ``weights``, ``space``). Fewer than ``k`` results are returned when the domain has fewer
    tilings (the next solve is INFEASIBLE).
    """
    from checker_cad.tiling.cover import warm_up

    warm_up()  # the first tiling's compiled kernel, while the placements are enumerated
    params = params or TilingParams()
    b = as_boundary(boundary)
    try:
        keywords = TilingSpec(**request)
    except TypeError as err:
        raise TilingError(f"tile_solutions: {err}") from err
    spec = _spec(spec, keywords)
    try:
        return _tile_solutions(b, k, spec, params, on_solution, on_progress)
    except ProjectionError as err:
        if spec.space != "auto":
            raise
        # P^2 cannot represent this domain (e.g. a hole lifts to the wrong place): 4D can
        log.warning("%s; switching to the 4D placement space", err)
        return _tile_solutions(b, k, replace(spec, space="4d"), params, on_solution, on_progress)


def _spec(spec: TilingSpec | None, from_keywords: TilingSpec) -> TilingSpec:
    """``spec``, or the keywords' spec; not both."""
    if spec is None:
        return from_keywords
    if from_keywords != TilingSpec():
        raise TilingError("give the tiling request either as spec=TilingSpec(...) or as "
                          "keywords, not both")
    return spec


def _tile_solutions(b: Any, k: int, spec: TilingSpec, params: TilingParams,
                    on_solution: Callable[[float, float], None] | None,
                    on_progress: Callable[[str, dict], None] | None = None) -> list[TilingResult]:
    """The solves of :func:`tile_solutions` under one time limit: ``params.time_limit``
    counts from ``params.started`` (or now) and covers the enumeration and every solve;
    the time left is shared evenly by the solutions still to find."""
    t0 = params.started if params.started is not None else time.perf_counter()
    deadline = t0 + params.time_limit - params.reserve
    if on_progress is not None:
        on_progress("enumerating placements", {"elapsed": time.perf_counter() - t0})
    prob = _prepare(b, spec)
    out: list[TilingResult] = []
    bans: list[NDArray[np.int64]] = []
    for i in range(int(k)):
        ti = t0 if i == 0 else time.perf_counter()
        share = (deadline - ti) / (int(k) - i) if i else deadline - t0
        if i and share < 0.2:
            break
        p_i = replace(params, time_limit=max(share, 0.05), reserve=0.0)
        try:
            res, ids = _solve_once(prob, p_i, bans, params.seed + i, ti, on_solution, on_progress,
                                   params.time_limit)
        except TilingInfeasibleError:
            if i == 0:
                raise
            break
        except TilingTimeoutError:
            if i == 0:
                raise
            break
        out.append(res)
        bans.append(ids)
    return out


def tile(
    boundary: Any,
    *,
    triangles: bool = False,
    symmetry: "str | Sequence[str] | None" = None,
    style: str | None = None,
    style_weight: int = 1,
    enforce: Sequence[Any] = (),
    forbid: Sequence[Any] = (),
    weights: Sequence[tuple[Any, float]] | None = None,
    params: TilingParams | None = None,
    space: str = "auto",
    on_solution: Callable[[float, float], None] | None = None,
    spec: TilingSpec | None = None,
    on_progress: Callable[[str, dict], None] | None = None,
) -> TilingResult:
    """Tile a boundary with the three rhombi (and optionally triangles), paper Eq. 11.

    Parameters
    ----------
    boundary : Boundary or str or sequence of int
        The domain (a :class:`~checker_cad.tiling.boundary.Boundary` with holes, or its
        DIRS text such as ``"0x4,1x4,..."``).
    triangles : bool
        Allow equilateral triangles; their number is minimised first (Eq. 8).
    symmetry : str or sequence of str
        ``rot2|rot3|rot4|rot6|rot12|mirror-x|mirror-y|mirror-d|mirror-a|mirror@DEG``,
        comma-separated to combine (see :mod:`~checker_cad.tiling.symmetry`).
    style : {"smooth", "fractured"} or None
        Global style term (Eq. 10), weighted by ``style_weight``.
    enforce, forbid : sequence of (c, 4) int
        Tiles (their 3 or 4 corners as 4D points, CCW) that must / must not appear.
    weights : sequence of (tile, weight)
        Soft local control: positive integer weights reward a tile, negative ones penalise it.
    params : TilingParams
        Time limit, seed, workers, search strategy, warm start.
    space : {"auto", "p2", "4d"}
        Placement space (auto: P^2 unless the symmetry needs 4D).
    on_solution : callable(objective, seconds), optional
        Called on every improving CP-SAT solution.
    spec : TilingSpec, optional
        The request (``triangles`` ... ``space``) as one object, instead of the keywords.
    on_progress : callable(phase, figures), optional
        Called at every phase and improvement; ``figures`` holds ``placements``,
        ``triangles``, ``lower_bound`` and ``elapsed`` (seconds) where known.

    Returns
    -------
    TilingResult
        ``stats.status`` is ``OPTIMAL`` or ``FEASIBLE`` (time limit hit: best solution,
        ``stats.proven`` False). The tiling always passes the exact cover check.

    Raises
    ------
    TilingInfeasibleError
        No tiling exists (the message suggests ``--triangles``).
    TilingTimeoutError
        The time limit ran out before any complete tiling was found.
    SymmetryError, BoundaryError
        Unknown symmetry, or a boundary without it; inadmissible boundary.

    Examples
    --------
    >>> from checker_cad.tiling.shapes import shape_boundary
    >>> r = tile(shape_boundary("12gon:2"))              # doctest: +SKIP
    >>> r.stats.tiles, r.stats.triangles
    (60, 0)
    """
    keywords = TilingSpec(triangles=triangles, symmetry=symmetry, style=style,
                          style_weight=style_weight, enforce=enforce, forbid=forbid,
                          weights=weights, space=space)
    return tile_solutions(boundary, 1, params=params, on_solution=on_solution,
                          spec=_spec(spec, keywords), on_progress=on_progress)[0]

"""The CP-SAT model of the rhombic tiling (paper Eq. 7-11).

:func:`build_model` turns :class:`~checker_cad.tiling.placements.Placements` into a
``CpModel`` with one Boolean ``T_i`` per placement (proto indices ``0 .. T-1``) and

* the slice exact cover (Eq. 7): for every point and every slice inside the domain,
  exactly one placement covers it. In P^2 (``coverage="full"``) tiles cover the slices of
  the lattice points on their edges (6 slices) and inside them (12); in 4D
  (``coverage="corner"``) every non-loop point ``p`` has a corner indicator ``X_p`` and the
  row reads ``exactly_one(tiles at p covering the slice, not X_p)``;
* triangle minimisation (Eq. 8) with a weight that dominates every other term;
* symmetry as equalities ``T_x = T_R(x)`` (placements without an image are fixed to 0);
* the smooth / fractured style pairs (Eq. 10, one-sided as each direction needs);
* hard local control (enforced / forbidden placements) and soft weights;
* bans of earlier solutions (``sum_{i in S} T_i <= |S| - 1``);
* an optional complete solution hint and a fixed bottom-to-top search strategy.

Every constraint but the exact cover is a :class:`~checker_cad.tiling.constraints.Constraint`
of the registry :data:`~checker_cad.tiling.constraints.CONSTRAINTS`, which adds its own rows.
OR-Tools is imported inside the functions only; rows go through ``model.add_exactly_one`` and
friends on the placement literals (``~T`` for a negation), except the exact cover's many rows,
which are literal lists appended to the proto (vectorised, quick at 10^5 placements).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import TilingInfeasibleError
from checker_cad.tiling.constraints import Constraint, ConstraintInput, Symmetry, constraints_for
from checker_cad.tiling.placements import Placements

__all__ = ["TilingParams", "TilingModel", "ModelSolution", "build_model", "solve_model", "run_solver"]

log = logging.getLogger("checker_cad.tiling.model")


@dataclass(frozen=True)
class TilingParams:
    """Solver parameters (never hard-coded in the model).

    Attributes
    ----------
    time_limit : float
        Seconds for the whole run (enumeration, model building, every phase), counted from
        ``started``.
    started : float or None
        ``time.perf_counter()`` at the start of the run (default: when ``tile`` is called),
        so that a caller's own preparation counts too.
    reserve : float
        Seconds of ``time_limit`` kept for the caller after the search (writing files).
    seed : int
        CP-SAT ``random_seed`` and the seed of the constructive warm start.
    workers : int
        CP-SAT ``num_workers``.
    search : {"auto", "fixed", "portfolio"}
        ``"fixed"``: bottom-to-top decision strategy (``FIXED_SEARCH``); ``"portfolio"``:
        CP-SAT's default; ``"auto"``: portfolio when a warm start hint exists, else fixed.
    warm_start : bool
        Use the constructive zonogon tiling (hint, and direct answer when it is optimal).
    log_search : bool
        Let CP-SAT log its search to stdout.
    area_rows : bool
        With triangles, add the exact area rows (see :func:`build_model` ``twice_area``);
        measured: the facade outline with 2 holes, 7 triangles proven optimal in 12 s instead
        of unproven after 30 s. (Rhombi-only feasibility is slower with them - 12-gon of side 3:
        2 s -> time-out - so they are not used there.)
    lns_threshold : int
        Models with more placements are solved by a first solution (warm start or CP-SAT
        stopped at its first solution) followed by large-neighbourhood search
        (:mod:`checker_cad.tiling.model_lns`) for the objective.
    lns_window : int
        Tiles freed per LNS step.
    lns_step : float
        Seconds per LNS sub-solve.
    deterministic_time : float or None
        CP-SAT ``max_deterministic_time`` of every global solve (None: wall clock only). With
        ``workers=1`` such a solve does the same search on any machine load (tests).
    """

    time_limit: float = 60.0
    started: float | None = None
    reserve: float = 0.0
    seed: int = 0
    workers: int = 2
    search: str = "auto"
    warm_start: bool = True
    log_search: bool = False
    area_rows: bool = True
    lns_threshold: int = 20000
    lns_window: int = 25
    lns_step: float = 0.3
    deterministic_time: float | None = None


@dataclass
class TilingModel:
    """A built CP-SAT model and the meaning of its variables.

    Attributes
    ----------
    model : ortools CpModel
    placements : Placements
    n_t : int
        Placement variables are proto indices ``0 .. n_t - 1``.
    x_index : (N,) int64
        Proto index of the corner indicator of each point (``-1``: none / fixed).
    pair_left, pair_right : (k,) int64
        Style pairs; their variables are ``pair_start .. pair_start + k - 1``.
    pair_start : int
    objective_terms : dict
        Names of the objective's parts and their weights.
    """

    model: Any
    placements: Placements
    n_t: int
    x_index: NDArray[np.int64]
    pair_left: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    pair_right: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    pair_start: int = 0
    has_objective: bool = False
    objective_terms: dict[str, int] = field(default_factory=dict)
    _lits: dict[int, Any] = field(default_factory=dict, repr=False)

    @property
    def n_vars(self) -> int:
        return len(self.model.proto.variables)

    def lit(self, i: int) -> Any:
        """The Boolean variable of proto index ``i`` (placement ``i`` for ``i < n_t``)."""
        v = self._lits.get(i)
        if v is None:
            v = self._lits[i] = self.model.get_bool_var_from_proto_index(int(i))
        return v

    def new_vars(self, n: int) -> int:
        """Add ``n`` Boolean variables; returns the proto index of the first. (On the proto:
        ``new_bool_var`` takes twice as long, 1.8 s for the 300k of a 4D 12-gon of side 6.)"""
        proto = self.model.proto
        first = len(proto.variables)
        for _ in range(n):
            proto.variables.add().domain.extend([0, 1])
        return first


@dataclass(frozen=True)
class ModelSolution:
    """Raw outcome of :func:`solve_model`."""

    status: str
    chosen: NDArray[np.int64] | None
    objective: float | None
    bound: float | None
    wall_s: float
    first_solution_s: float | None


def build_model(
    pl: Placements,
    constraints: Sequence[Constraint] | None = None,
    *,
    style: str | None = None,
    style_weight: int = 1,
    weights: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    style_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    hint: NDArray[np.int64] | None = None,
    fixed_search: bool = False,
    search_order: str = "auto",
    sym_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None" = None,
    enforce: Sequence[int] = (),
    forbid: Sequence[int] = (),
    bans: Sequence[NDArray[np.int64]] = (),
    edge_matching: bool = False,
    point_rows: bool = False,
    twice_area: "tuple[int, int] | None" = None,
) -> TilingModel:
    """Build the CP-SAT model of Eq. 11 (see the module docstring).

    Parameters
    ----------
    pl : Placements
    constraints : sequence of Constraint, optional
        The constraints besides the exact cover, in row order. Default: those that the
        keywords ``sym_pairs`` ... ``twice_area`` ask for, from the registry
        (:func:`~checker_cad.tiling.constraints.constraints_for`).
    style : {"smooth", "fractured"} or None
    style_weight : int
        Weight ``W_s`` of the style sum.
    weights : ((w,) int64 ids, (w,) int64 weights) or None
        Soft local control: a positive weight rewards the placement, a negative one
        penalises it (objective ``-sum w_i T_i``).
    style_pairs : optional precomputed smooth pairs ``(left, right)``.
    hint : (h,) int64 or None
        Placement ids of a complete tiling, given as a full CP-SAT hint.
    fixed_search : bool
        Add a fixed decision strategy: placements bottom-to-top (anchor y, then x), or
        outside-in (decreasing distance from the centre) for symmetric models.
    search_order : {"auto", "bottom", "radial"}
    sym_pairs : ((s,) int64, (s,) int64) or None
        ``T_a = T_b``; ``b = -1`` fixes ``T_a = 0`` (``a`` is ``0 .. T-1`` once per
        symmetry generator, :class:`~checker_cad.tiling.constraints.Symmetry`).
    enforce, forbid : sequence of int
        Placement ids fixed to 1 / 0.
    bans : sequence of (s,) int64
        Placement sets of earlier solutions; each is forbidden as a whole.
    edge_matching : bool
        Add the redundant edge-matching rows: for every potential interior edge, the tiles
        using it on its left and on its right are equally many (0 or 1).
    point_rows : bool
        4D (corner) model: add ``2 X_p + 2 sum(tiles containing p) + sum(tiles with p on an
        edge) = 2`` per candidate point.
    twice_area : (int, int) or None
        Exact twice area ``p + q sqrt3`` of the domain: adds the area rows
        ``8 n_square + 4 n_30 = p`` and ``4 n_60 + 2 n_triangle = q`` (tile twice areas), which
        give CP-SAT e.g. the parity of the number of triangles.

    Raises
    ------
    TilingInfeasibleError
        A slice inside the domain has no placement at all (the message gives the point).
    """
    if constraints is None:
        constraints = _default_constraints(pl, sym_pairs, enforce, forbid, bans, twice_area,
                                           edge_matching, point_rows)
    tm = _covered_model(pl, constraints)
    if style is not None:
        _add_style_pairs(tm, style, style_pairs)
    _add_objective(tm, style, style_weight, weights)
    if hint is not None:
        _add_hint(tm, np.asarray(hint, dtype=np.int64))
    if fixed_search:
        symmetric = any(isinstance(c, Symmetry) for c in constraints)
        _add_search(tm, radial=symmetric and search_order != "bottom")
    log.info("model: %d placements, %d constraints, %d style pairs, objective %s", tm.n_t,
             len(tm.model.proto.constraints), len(tm.pair_left), tm.objective_terms)
    return tm


def _default_constraints(pl: Placements,
                         sym_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None",
                         enforce: Sequence[int], forbid: Sequence[int],
                         bans: Sequence[NDArray[np.int64]], twice_area: "tuple[int, int] | None",
                         edge_matching: bool, point_rows: bool) -> Sequence[Constraint]:
    """The registry's constraints that :func:`build_model`'s keywords ask for, in row order.

    Parameters
    ----------
    pl : Placements
        The candidate placements.
    sym_pairs, enforce, forbid, bans, twice_area, edge_matching, point_rows
        As in :func:`build_model`.

    Returns
    -------
    sequence of Constraint
        From :func:`~checker_cad.tiling.constraints.constraints_for`.
    """
    return constraints_for(ConstraintInput(
        pl, sym_images=_images(sym_pairs, pl.n_placements),
        enforce=np.asarray(enforce, dtype=np.int64), forbid=np.asarray(forbid, dtype=np.int64),
        bans=tuple(np.asarray(S, dtype=np.int64) for S in bans), twice_area=twice_area,
        edge_matching=edge_matching, point_rows=point_rows))


def _covered_model(pl: Placements, constraints: Sequence[Constraint]) -> TilingModel:
    """A new model with the exact-cover rows and then each constraint's rows.

    Parameters
    ----------
    pl : Placements
        The candidate placements (one boolean ``T_i`` each).
    constraints : sequence of Constraint
        Added in order after the cover.

    Returns
    -------
    TilingModel
        ``pair_start`` set to the first variable after them (the style pairs come next).

    Raises
    ------
    TilingInfeasibleError
        A slice inside the domain has no placement at all.
    """
    tm = _new_model(pl)
    _add_cover(tm)
    for c in constraints:
        c.add_to(tm)
    tm.pair_start = tm.n_vars
    return tm


def _images(sym_pairs: "tuple[NDArray[np.int64], NDArray[np.int64]] | None", n: int
            ) -> tuple[NDArray[np.int64], ...]:
    """The per-generator images of ``sym_pairs`` (``a`` is ``0 .. n-1`` per generator)."""
    if sym_pairs is None:
        return ()
    b = np.asarray(sym_pairs[1], dtype=np.int64)
    return tuple(b[k * n:(k + 1) * n] for k in range(len(b) // max(n, 1)))


def _new_model(pl: Placements) -> TilingModel:
    """The model with one variable per placement and, in 4D, one corner indicator ``X_p``
    per point that is no loop vertex."""
    from ortools.sat.python import cp_model

    nT, N = pl.n_placements, pl.n_points
    tm = TilingModel(cp_model.CpModel(), pl, nT, np.full(N, -1, dtype=np.int64))
    tm.new_vars(nT)
    if pl.coverage == "corner":
        inner = np.flatnonzero(~pl.loop_vertex)
        tm.x_index[inner] = tm.new_vars(len(inner)) + np.arange(len(inner))
    return tm


def _has_triangles(pl: Placements) -> bool:
    """Whether the placements include triangles (``--triangles`` was given: no hint for it)."""
    from checker_cad.tiling._placements_shapes import N_RHOMBUS_SHAPES

    return bool(np.any(np.asarray(pl.shape) >= N_RHOMBUS_SHAPES))


def _add_cover(tm: TilingModel) -> None:
    """The slice exact cover (Eq. 7): every slice inside the domain is covered exactly once
    (in 4D: once by a tile at the point, or its point is a corner, ``not X_p``)."""
    pl, x_index = tm.placements, tm.x_index
    N = pl.n_points
    rows, cols = pl.cover_rows, pl.cover_cols
    order = np.argsort(rows, kind="stable")
    rows, cols = rows[order], cols[order]
    counts = np.bincount(rows, minlength=12 * N)
    start = np.concatenate([[0], np.cumsum(counts)])
    pts = np.repeat(np.arange(N), 12)
    sl = np.tile(np.arange(12), N)
    need = ((pl.allowed[pts] >> sl) & 1).astype(bool)
    corner = pl.coverage == "corner"
    empty = need & (counts == 0)
    if corner:
        empty &= pl.loop_vertex[pts]
    if empty.any():
        r = int(np.flatnonzero(empty)[0])
        p = pl.points[r // 12]
        raise TilingInfeasibleError(
            f"slice {r % 12} at the {'loop vertex' if pl.loop_vertex[r // 12] else 'point'} "
            f"{p.tolist()} ({pl.space}) cannot be covered by any tile of the set: the domain "
            "cannot be tiled; " + ("change the boundary" if _has_triangles(pl)
                                   else "try --triangles, or change the boundary")
        )
    # the hot loop of the model (10^5 - 10^6 rows): literal lists straight into the proto,
    # 2x quicker than add_exactly_one on BoolVar lists; "not X_p" is the literal index of
    # ~X_p as the API encodes it
    not_x = np.full(N, 0, dtype=np.int64)
    has_x = x_index >= 0
    for p in np.flatnonzero(has_x).tolist():
        not_x[p] = (~tm.lit(int(x_index[p]))).index
    proto = tm.model.proto
    for r in np.flatnonzero(need).tolist():
        lits = cols[start[r]: start[r + 1]].tolist()
        if corner and has_x[r // 12]:
            lits.append(int(not_x[r // 12]))
        proto.constraints.add().exactly_one.literals.extend(lits)


def _add_style_pairs(tm: TilingModel, style: str, style_pairs: Any) -> None:
    """One variable per smooth pair (Eq. 10, one-sided): smooth ``v -> (p and q)``,
    fractured ``(p and q) -> v``."""
    if style_pairs is None:
        from checker_cad.tiling.style import smooth_pairs

        pL, pR = smooth_pairs(tm.placements.shape.astype(np.int64), tm.placements.corners)
    else:
        pL, pR = style_pairs
    tm.pair_start = tm.new_vars(len(pL))
    tm.pair_left, tm.pair_right = pL, pR
    lit, cp = tm.lit, tm.model
    for k, (p, q) in enumerate(zip(pL.tolist(), pR.tolist())):
        v = lit(tm.pair_start + k)
        if style == "smooth":
            cp.add_bool_and([lit(p), lit(q)]).only_enforce_if(v)
        else:
            cp.add_bool_or([~lit(p), ~lit(q), v])


def _add_objective(tm: TilingModel, style: str | None, style_weight: int, weights: Any) -> None:
    """Triangles (Eq. 8, a weight above every other term), the style sum and the soft local
    weights."""
    pl, pL = tm.placements, tm.pair_left
    obj_vars: list[int] = []
    obj_coef: list[int] = []
    terms: dict[str, int] = {}
    w_ids = np.zeros(0, np.int64)
    w_val = np.zeros(0, np.int64)
    if weights is not None:
        w_ids = np.asarray(weights[0], dtype=np.int64)
        w_val = np.asarray(weights[1], dtype=np.int64)
    tri = np.flatnonzero(pl.is_triangle)
    W_t = 1 + (len(pL) * abs(int(style_weight)) if style else 0) + int(np.abs(w_val).sum())
    if len(tri):
        obj_vars += tri.tolist()
        obj_coef += [W_t] * len(tri)
        terms["triangles"] = W_t
    if style is not None and len(pL):
        sgn = -1 if style == "smooth" else 1
        obj_vars += list(range(tm.pair_start, tm.pair_start + len(pL)))
        obj_coef += [sgn * int(style_weight)] * len(pL)
        terms[style] = sgn * int(style_weight)
    if len(w_ids):
        obj_vars += w_ids.tolist()
        obj_coef += (-w_val).tolist()
        terms["local"] = 1
    tm.has_objective = bool(obj_vars)
    tm.objective_terms = terms
    if tm.has_objective:
        proto = tm.model.proto
        proto.objective.vars.extend(obj_vars)
        proto.objective.coeffs.extend(obj_coef)


def _add_hint(tm: TilingModel, hint: NDArray[np.int64]) -> None:
    """A complete solution hint: the tiles, their corners in 4D and their pairs."""
    pl, x_index, pL, pR = tm.placements, tm.x_index, tm.pair_left, tm.pair_right
    val = np.zeros(tm.n_vars, dtype=np.int64)
    val[hint] = 1
    if (x_index >= 0).any():
        used = np.unique(pl.corners[hint][pl.corners[hint] >= 0])
        xi = x_index[used]
        val[xi[xi >= 0]] = 1
    if len(pL):
        val[tm.pair_start: tm.pair_start + len(pL)] = val[pL] & val[pR]
    proto = tm.model.proto
    proto.solution_hint.vars.extend(range(len(val)))
    proto.solution_hint.values.extend(val.tolist())


def _add_search(tm: TilingModel, radial: bool) -> None:
    """A fixed decision strategy: placements bottom-to-top (anchor y, then x), or outside-in
    (``radial``: decreasing distance from the centre, all symmetric copies together)."""
    from ortools.sat.python import cp_model

    pl = tm.placements
    P = pl.points[pl.corners[:, 0]]
    y = P[:, 2] * 2.0 + P[:, 3] * 3.4641016151377544
    x = P[:, 0] * 1.0 + P[:, 1] * 1.7320508075688772
    if radial:
        cx, cy = x.mean(), y.mean()
        r = np.round(np.hypot(x - cx, y - cy), 6)
        ordr = np.lexsort((pl.shape, np.arctan2(y - cy, x - cx), -r))
    else:
        ordr = np.lexsort((pl.shape, x, y))
    ds = tm.model.proto.search_strategy.add()
    ds.variables.extend(ordr.tolist())
    ds.variable_selection_strategy = cp_model.CHOOSE_FIRST
    ds.domain_reduction_strategy = cp_model.SELECT_MAX_VALUE


def run_solver(solver: Any, model: Any, callback: Any = None) -> str:
    """``solver.solve(model, callback)`` in a worker thread; returns the status name.

    CP-SAT's own SIGINT handler is switched off and the main thread waits in short joins, so
    Ctrl-C reaches Python at once: the search is stopped (``stop_search``), the thread
    joined and :class:`KeyboardInterrupt` re-raised for the caller to save what it has.
    """
    import threading

    solver.parameters.catch_sigint_signal = False
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["status"] = solver.solve(model, callback) if callback is not None else solver.solve(model)
        except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = err

    th = threading.Thread(target=work, name="cp-sat", daemon=True)
    th.start()
    try:
        while th.is_alive():
            th.join(0.05)
    except KeyboardInterrupt:
        solver.stop_search()
        while th.is_alive():  # a second Ctrl-C must not leave the search running
            try:
                th.join(0.05)
            except KeyboardInterrupt:
                solver.stop_search()
        raise
    if "error" in box:
        raise box["error"]
    return solver.status_name(box["status"])


def solve_model(
    tm: TilingModel,
    *,
    time_limit: float,
    seed: int = 0,
    workers: int = 2,
    fixed_search: bool = False,
    log_search: bool = False,
    on_solution: Callable[[float, float], None] | None = None,
    first_only: bool = False,
    deterministic_time: float | None = None,
) -> ModelSolution:
    """Solve a :class:`TilingModel` with CP-SAT; statuses are compared by name.

    Returns
    -------
    ModelSolution
        ``chosen`` holds the selected placement ids when a solution exists (never a partial
        cover: CP-SAT only reports complete assignments), else ``None``.
    """
    from ortools.sat.python import cp_model

    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.max_time_in_seconds = float(time_limit)
    prm.num_workers = int(workers)
    prm.random_seed = int(seed)
    prm.log_search_progress = bool(log_search)
    if fixed_search:
        prm.search_branching = cp_model.FIXED_SEARCH
    if first_only:
        prm.stop_after_first_solution = True
    if deterministic_time is not None:
        prm.max_deterministic_time = float(deterministic_time)

    t0 = time.perf_counter()
    first: list[float] = []

    class _Progress(cp_model.CpSolverSolutionCallback):
        def on_solution_callback(self) -> None:
            now = time.perf_counter() - t0
            if not first:
                first.append(now)
            if on_solution is not None:
                on_solution(self.objective_value if tm.has_objective else 0.0, now)

    name = run_solver(solver, tm.model, _Progress())
    wall = time.perf_counter() - t0
    chosen = None
    obj = bound = None
    if name in ("OPTIMAL", "FEASIBLE"):
        sol = np.asarray(solver.response_proto.solution, dtype=np.int64)
        chosen = np.flatnonzero(sol[: tm.n_t])
        if tm.has_objective:
            obj = float(solver.objective_value)
            bound = float(solver.best_objective_bound)
    log.info("CP-SAT %s in %.2fs (objective %s, bound %s)", name, wall, obj, bound)
    return ModelSolution(name, chosen, obj, bound, wall, first[0] if first else None)

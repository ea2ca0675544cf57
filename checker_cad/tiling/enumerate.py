"""Enumerate many tilings of one model with a CP-SAT solution callback.

:func:`tile_solutions` bans each solution and re-solves (works with objectives). For a pure
feasibility model, :func:`enumerate_tilings` instead lets CP-SAT enumerate all solutions
of one search (``enumerate_all_solutions``), collecting placement sets through a
``CpSolverSolutionCallback`` until ``limit`` is reached (``stop_search``).
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.model import TilingModel

__all__ = ["enumerate_tilings"]

log = logging.getLogger("checker_cad.tiling.enumerate")


def enumerate_tilings(
    tm: TilingModel, *, limit: int = 10, time_limit: float = 60.0, seed: int = 0
) -> tuple[str, list[NDArray[np.int64]]]:
    """Up to ``limit`` distinct placement sets of a feasibility :class:`TilingModel`.

    Returns
    -------
    status : str
        CP-SAT status name of the enumeration.
    solutions : list of (t,) int64
        Chosen placement ids of each solution (all distinct).
    """
    from ortools.sat.python import cp_model

    if tm.has_objective:
        raise ValueError("enumerate_tilings needs a model without objective; use tile_solutions")

    class _Collector(cp_model.CpSolverSolutionCallback):
        def __init__(self) -> None:
            super().__init__()
            self.found: list[NDArray[np.int64]] = []
            self.seen: set[bytes] = set()

        def on_solution_callback(self) -> None:
            sol = np.asarray(self.response_proto.solution, dtype=np.int64)[: tm.n_t]
            ids = np.flatnonzero(sol)
            key = ids.tobytes()
            if key not in self.seen:
                self.seen.add(key)
                self.found.append(ids)
            if len(self.found) >= limit:
                self.stop_search()

    solver = cp_model.CpSolver()
    solver.parameters.enumerate_all_solutions = True
    solver.parameters.max_time_in_seconds = float(time_limit)
    solver.parameters.random_seed = int(seed)
    solver.parameters.num_workers = 1
    cb = _Collector()
    status = solver.solve(tm.model, cb)
    name = solver.status_name(status)
    log.info("enumeration: %s, %d solutions", name, len(cb.found))
    return name, cb.found

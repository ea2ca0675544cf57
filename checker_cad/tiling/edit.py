"""Boundary editing that keeps a boundary admissible (paper Additional Materials 7.1, Eq. 12).

An edit replaces a stretch of half-edges ``start..stop`` (inclusive, indices into
``boundary.dirs``; ``stop < start`` wraps around the end) by a run of a convex loop. With
``d0 = dirs[start]``, ``d1 = dirs[stop]`` and the signed magnitude ``x``, the new run starts
in direction ``D0 = (d0 - x) mod 12`` and ends in ``D1 = (d1 + x) mod 12``; ``x > 0`` turns
the ends outwards (expansion), ``x < 0`` inwards (subtraction).

Which way the run turns is decided on *unwrapped* angles, which generalises the paper's
``D0 <= D1`` test to runs that cross direction 0: if the old stretch turns by ``T`` steps of
30 degrees (each turn between consecutive half-edges is in ``-5..5``), the new one turns by
``T' = T + 2x``. For ``T' >= 0`` the run uses directions ``D0, D0 + 1, ..., D0 + T'`` in
counter-clockwise order, else ``D0, D0 - 1, ..., D0 + T'`` (clockwise). ``|T'| <= 11``.

The lengths ``X_i >= 0`` (``>= 1`` with ``circular=True``; the first and last are always
``>= 1`` so that the run really starts in ``D0`` and ends in ``D1``) of the run's directions solve
Eq. 12 exactly, ``sum_i X_i E_i = Z`` (four integer equations; ``Z`` is the stretch's 4D
offset), with OR-Tools CP-SAT (imported lazily). Among the solutions we prefer the most
even run (least ``sum |X_i - X_{i+1}|``, then fewest half-edges); when the best one makes the
boundary non-simple, it is banned and the next one is tried.

If the stretch wraps past index 0, the old origin disappears from the boundary: the new
boundary then starts at the old vertex ``start`` and holes are shifted to stay in place.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from checker_cad.errors import BoundaryError
from checker_cad.tiling.boundary import Boundary, Hole, format_dirs
from checker_cad.tiling.lattice import DIRECTIONS_4D

__all__ = ["edit_boundary", "run_directions", "boundary_runs", "Run"]

log = logging.getLogger("checker_cad.tiling.edit")

_MAX_TRIES = 25


@dataclass(frozen=True)
class Run:
    """A maximal run of equal directions: ``start`` index, ``direction``, ``length``."""

    start: int
    direction: int
    length: int

    @property
    def stop(self) -> int:
        """Index of the run's last half-edge (may exceed the loop length for a wrap)."""
        return self.start + self.length - 1


def boundary_runs(boundary: Boundary) -> list[Run]:
    """Maximal runs of equal directions of the outer loop (runs do not wrap past index 0).

    Handy for choosing edit ranges: ``edit_boundary(b, r.start, r.stop, 1)``.
    """
    d = boundary.dirs
    out: list[Run] = []
    i = 0
    while i < len(d):
        j = i
        while j + 1 < len(d) and d[j + 1] == d[i]:
            j += 1
        out.append(Run(i, d[i], j - i + 1))
        i = j + 1
    return out


def _turn(a: int, b: int) -> int:
    """Signed turn from direction a to b in -6..5 (6 = doubling back)."""
    return ((b - a + 6) % 12) - 6


def run_directions(stretch: tuple[int, ...], magnitude: int) -> list[int]:
    """Directions (in order) of the replacement run of ``stretch`` for ``magnitude``.

    Parameters
    ----------
    stretch : tuple of int
        The half-edge directions being replaced.
    magnitude : int
        Signed non-zero magnitude ``x``.

    Returns
    -------
    dirs : list of int
        ``D0, D0 +- 1, ..., D1`` (see the module docstring).

    Raises
    ------
    BoundaryError
        If the run would turn by more than 11 steps (330 degrees).
    """
    T = sum(_turn(stretch[i], stretch[i + 1]) for i in range(len(stretch) - 1))
    Tn = T + 2 * magnitude
    if abs(Tn) > 11:
        raise BoundaryError(
            f"magnitude {magnitude} makes the replacement run turn by {Tn * 30} degrees "
            "(more than 330): use a smaller |magnitude| or a shorter stretch",
            magnitude=magnitude,
        )
    d0 = (stretch[0] - magnitude) % 12
    step = 1 if Tn >= 0 else -1
    return [(d0 + step * i) % 12 for i in range(abs(Tn) + 1)]


def _solutions(dirs: list[int], Z: np.ndarray, lo: int, hi: int, banned: list[list[int]]):
    from ortools.sat.python import cp_model

    model = cp_model.CpModel()
    # the run's first and last directions are D0 and D1: they are used at least once
    X = [
        model.new_int_var(max(lo, 1) if i in (0, len(dirs) - 1) else lo, hi, f"x{i}")
        for i in range(len(dirs))
    ]
    E = DIRECTIONS_4D[np.asarray(dirs)]
    for c in range(4):
        model.add(sum(int(E[i, c]) * X[i] for i in range(len(X))) == int(Z[c]))
    diffs = []
    for i in range(len(X) - 1):
        t = model.new_int_var(0, hi, f"t{i}")
        model.add_abs_equality(t, X[i] - X[i + 1])
        diffs.append(t)
    for sol in banned:  # forbid an exact previous assignment
        eq = []
        for i, v in enumerate(sol):
            b = model.new_bool_var("")
            model.add(X[i] == v).only_enforce_if(b)
            model.add(X[i] != v).only_enforce_if(~b)
            eq.append(b)
        model.add_bool_or([~b for b in eq])
    model.minimize(1000 * sum(diffs) + sum(X))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = 10.0
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = 0
    status = solver.solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None, solver.status_name(status)
    return [int(solver.value(x)) for x in X], solver.status_name(status)


def edit_boundary(
    boundary: Boundary, start: int, stop: int, magnitude: int, circular: bool = False
) -> Boundary:
    """Replace half-edges ``start..stop`` by a convex run (Eq. 12), keeping admissibility.

    Parameters
    ----------
    boundary : Boundary
        The boundary to edit (holes are kept, shifted when the origin moves).
    start, stop : int
        Inclusive half-edge indices into ``boundary.dirs`` (negative indices count from the
        end); ``stop < start`` selects a stretch that wraps past the last half-edge.
    magnitude : int
        Signed non-zero integer: > 0 expands (ends turned outwards), < 0 subtracts.
    circular : bool
        Require every direction of the run to be used at least once (paper's "circular").

    Returns
    -------
    Boundary
        The edited, re-validated boundary.

    Notes
    -----
    Eq. 12 is four integer equations, so some magnitudes have no solution: on a straight run
    of direction 0, 3, 6 or 9, magnitude +-1 would need the irrational directions on both
    sides of it to cancel (use +-2, or a stretch that turns).

    Raises
    ------
    BoundaryError
        Bad indices or magnitude, no integer solution of Eq. 12, or every solution tried
        makes the boundary non-simple (or cuts a hole); the message says which.

    Examples
    --------
    >>> from checker_cad.tiling.shapes import rectangle
    >>> b = edit_boundary(rectangle(6, 4), 0, 5, 2)   # bulge out the bottom side
    >>> format_dirs(b.dirs)
    '10,0x5,2,3x4,6x6,9x4'
    >>> b.twice_area()  # was (192, 0): the bulge adds 22*sqrt3
    (192, 22)
    """
    k = boundary.n_edges
    if int(magnitude) != magnitude or magnitude == 0:
        raise BoundaryError(f"magnitude must be a non-zero integer, got {magnitude!r}", magnitude=magnitude)
    magnitude = int(magnitude)
    for name, v in (("start", start), ("stop", stop)):
        if not -k <= int(v) < k:
            raise BoundaryError(f"{name} index {v} is out of range for a boundary of {k} half-edges", index=int(v))
    s, e = int(start) % k, int(stop) % k
    wraps = e < s
    idx = list(range(s, k)) + list(range(0, e + 1)) if wraps else list(range(s, e + 1))
    if len(idx) >= k:
        raise BoundaryError("the stretch to replace must leave at least one half-edge of the boundary", index=s)
    d = boundary.dirs
    stretch = tuple(d[i] for i in idx)
    run = run_directions(stretch, magnitude)
    Z = DIRECTIONS_4D[np.asarray(stretch)].sum(axis=0)
    lo = 1 if circular else 0
    hi = 4 * len(stretch) + 8
    V = boundary.vertices4d()
    if wraps:
        rest = [d[i] for i in range(e + 1, s)]
        shift = V[s]
    else:
        rest_before, rest_after = list(d[:s]), list(d[e + 1 :])
        shift = np.zeros(4, dtype=np.int64)
    banned: list[list[int]] = []
    last_err: BoundaryError | None = None
    for _ in range(_MAX_TRIES):
        X, status = _solutions(run, Z, lo, hi, banned)
        if X is None:
            if not banned:
                raise BoundaryError(
                    f"no convex run with directions {format_dirs(run)} "
                    f"{'(each used at least once) ' if circular else ''}replaces half-edges "
                    f"{s}..{e} (4D offset {tuple(int(z) for z in Z)}), solver status {status}: "
                    "try another magnitude or stretch"
                    + (", or circular=False" if circular else ""),
                    index=s,
                    magnitude=magnitude,
                )
            break
        banned.append(X)
        new_run = [dd for dd, n in zip(run, X) for _ in range(n)]
        if wraps:
            new_dirs = new_run + rest
        else:
            new_dirs = rest_before + new_run + rest_after
        holes = tuple(Hole(tuple(int(c) for c in np.asarray(h.start) - shift), h.dirs) for h in boundary.holes)
        try:
            out = Boundary(tuple(new_dirs), holes)
        except BoundaryError as err:
            last_err = err
            log.debug("edit candidate %s rejected: %s", X, err)
            continue
        log.info("edit %d..%d magnitude %+d: run %s -> %s", s, e, magnitude, format_dirs(run), X)
        return out
    raise BoundaryError(
        f"every convex run tried for half-edges {s}..{e} with magnitude {magnitude} makes the "
        f"boundary inadmissible (last problem: {last_err}); try a smaller |magnitude| or a "
        "shorter stretch",
        index=s,
        magnitude=magnitude,
    )

"""The tiler's constraints: each one adds its rows, checks a tiling and fixes the LNS neighbourhood.

A :class:`Constraint` is written once:

* :meth:`Constraint.add_to` adds its rows to the CP-SAT model of
  :func:`~checker_cad.tiling.model.build_model` (through ``model.add_exactly_one``,
  ``add_bool_and``, ``add_bool_or`` and negated literals ``~T``; linear rows keep their
  term order, see :func:`_linear_eq`);
* :meth:`Constraint.holds` checks a complete tiling (a warm start, an LNS result);
* :meth:`Constraint.lns_fixings` says what a large-neighbourhood step
  (:func:`~checker_cad.tiling.model_lns.lns_improve`) must keep: placements that stay
  selected or unselected, and the symmetry images its windows are closed under.

:data:`CONSTRAINTS` is the registry: name -> class, whose ``from_input`` returns the
constraints a :class:`ConstraintInput` asks for (none when it asks for nothing). A new tiler
constraint is one class and one line in that table; the order of the table is the order of
the model's rows. :class:`TilingSpec` is what a caller of :func:`~checker_cad.tiling.tile`
asks for (the keywords of ``tile`` and ``tile_solutions`` in one dataclass).
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from checker_cad.tiling.placements import Placements

class TilingModel(Protocol):
    """What a constraint sees of :class:`checker_cad.tiling.model.TilingModel` (a Protocol,
    so that this module does not import the model module, which imports it)."""

    model: Any  # the CP-SAT CpModel
    placements: Placements
    x_index: NDArray[np.int64]  # (N,) proto index of each point's auxiliary variable

    def lit(self, i: int) -> Any: ...

    def new_vars(self, n: int) -> int: ...

__all__ = [
    "CONSTRAINTS",
    "AreaRows",
    "Ban",
    "Constraint",
    "ConstraintInput",
    "EdgeMatching",
    "Enforce",
    "Forbid",
    "LnsFixings",
    "PointRows",
    "Symmetry",
    "TilingSpec",
    "constraints_for",
]

_NONE = np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class TilingSpec:
    """What a tiling must satisfy and optimise (the keywords of :func:`~checker_cad.tiling.tile`).

    Attributes
    ----------
    triangles : bool
        Allow equilateral triangles; their number is minimised first (Eq. 8).
    symmetry : str, sequence of str or None
        Symmetries of the tiling (see :mod:`~checker_cad.tiling.symmetry`).
    style : {"smooth", "fractured"} or None
        Global style term (Eq. 10), weighted by ``style_weight``.
    style_weight : int
    enforce, forbid : sequence of (c, 4) int
        Tiles (3 or 4 corners as 4D points, CCW) that must / must not appear.
    weights : sequence of (tile, weight) or None
        Soft local control: positive weights reward a tile, negative ones penalise it.
    space : {"auto", "p2", "4d"}
        Placement space.
    """

    triangles: bool = False
    symmetry: str | Sequence[str] | None = None
    style: str | None = None
    style_weight: int = 1
    enforce: Sequence[Any] = ()
    forbid: Sequence[Any] = ()
    weights: Sequence[tuple[Any, float]] | None = None
    space: str = "auto"


@dataclass(frozen=True)
class ConstraintInput:
    """The constraints of one model, as placement ids (the input of ``from_input``).

    Attributes
    ----------
    pl : Placements
    sym_images : tuple of (T,) int64
        Placement image under each symmetry generator (``-1``: none).
    enforce, forbid : (k,) int64
        Placements fixed to 1 / 0.
    bans : tuple of (s,) int64
        Placement sets of earlier solutions, each forbidden as a whole.
    twice_area : (int, int) or None
        Exact twice area ``p + q sqrt3`` of the domain, for the area rows.
    edge_matching, point_rows : bool
        The redundant rows of :class:`EdgeMatching` and :class:`PointRows`.
    options : dict
        Room for the input of further constraints.
    """

    pl: Placements
    sym_images: tuple[NDArray[np.int64], ...] = ()
    enforce: NDArray[np.int64] = field(default_factory=lambda: _NONE)
    forbid: NDArray[np.int64] = field(default_factory=lambda: _NONE)
    bans: tuple[NDArray[np.int64], ...] = ()
    twice_area: tuple[int, int] | None = None
    edge_matching: bool = False
    point_rows: bool = False
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LnsFixings:
    """What an LNS step must keep.

    Attributes
    ----------
    on, off : (k,) int64
        Placements that stay selected / are never candidates.
    images : tuple of (T,) int64
        Symmetry images: windows are closed under them, and the sub-model keeps
        ``T_x = T_image(x)``.
    """

    on: NDArray[np.int64] = field(default_factory=lambda: _NONE)
    off: NDArray[np.int64] = field(default_factory=lambda: _NONE)
    images: tuple[NDArray[np.int64], ...] = ()

    @staticmethod
    def merge(parts: Sequence[LnsFixings]) -> LnsFixings:
        """The fixings of several constraints together."""
        on = [p.on for p in parts if len(p.on)]
        off = [p.off for p in parts if len(p.off)]
        return LnsFixings(np.concatenate(on).astype(np.int64) if on else _NONE,
                          np.concatenate(off).astype(np.int64) if off else _NONE,
                          tuple(im for p in parts for im in p.images))


class Constraint(abc.ABC):
    """A constraint of the tiler, written once (see the module docstring)."""

    name: ClassVar[str] = "constraint"

    @classmethod
    @abc.abstractmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        """The constraints of this class that ``spec`` asks for (often none or one)."""

    @abc.abstractmethod
    def add_to(self, model: TilingModel) -> None:
        """Add the rows to ``model.model`` (placement ``i`` is ``model.lit(i)``)."""

    def holds(self, tiling: NDArray[np.bool_]) -> bool:
        """Whether a complete tiling, ``(T,) bool`` selected placements, satisfies it
        (default True: rows that every exact cover meets)."""
        return True

    def lns_fixings(self) -> LnsFixings:
        """What an LNS step must keep for the constraint to hold (default: nothing; a
        constraint that LNS cannot keep is checked by :meth:`holds` afterwards)."""
        return LnsFixings()


def _linear_eq(model: TilingModel, ids: list[int], coeffs: list[int], target: int) -> None:
    """``sum coeffs_i T_i == target`` over variables by proto index, in the order given.

    Written to the proto: ``add_linear_constraint`` sorts the terms of its expression, which
    would change the model CP-SAT searches (and with it the tilings of a seed).
    """
    c = model.model.proto.constraints.add()
    c.linear.vars.extend(ids)
    c.linear.coeffs.extend(coeffs)
    c.linear.domain.extend([target, target])


class PointRows(Constraint):
    """4D (corner) model: ``2 X_p + 2 sum(tiles containing p) + sum(tiles with p on an edge)
    = 2`` per candidate point (exact: a point of the domain is a vertex, inside one tile, or
    on the common edge of two)."""

    name = "point_rows"

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        pl = spec.pl
        ok = spec.point_rows and pl.coverage == "corner" and pl.inner_tile is not None
        return [cls()] if ok else []

    def add_to(self, model: TilingModel) -> None:
        pl = model.placements
        it, ip, ie = pl.inner_tile, pl.inner_point, pl.inner_edge
        o = np.argsort(ip, kind="stable")
        it, ip, ie = it[o], ip[o], ie[o]
        cuts = np.searchsorted(ip, np.arange(pl.n_points + 1))
        for p in np.flatnonzero(~pl.loop_vertex).tolist():
            a, b = int(cuts[p]), int(cuts[p + 1])
            _linear_eq(model, [int(model.x_index[p])] + it[a:b].tolist(),
                       [2] + np.where(ie[a:b], 1, 2).tolist(), 2)


class EdgeMatching(Constraint):
    """Redundant rows: for every potential interior edge, the tiles using it on its left and
    on its right are equally many (0 or 1)."""

    name = "edge_matching"

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        return [cls()] if spec.edge_matching else []

    def add_to(self, model: TilingModel) -> None:
        from checker_cad.tiling.style import _DIRS

        pl = model.placements
        shape = pl.shape.astype(np.int64)
        C = pl.corners
        nc = np.where(C[:, 3] >= 0, 4, 3)
        tid, key, left = [], [], []
        for c in range(4):
            has = np.flatnonzero(nc > c)
            nxt = np.where(c + 1 < nc[has], c + 1, 0)
            d = _DIRS[shape[has], c]
            a, b = C[has, c], C[has, nxt]
            lf = d < 6
            tid.append(has)
            key.append(np.where(lf, a * 6 + d % 6, b * 6 + (d - 6) % 6))
            left.append(lf)
        tid_a, key_a, left_a = np.concatenate(tid), np.concatenate(key), np.concatenate(left)
        order = np.lexsort((tid_a, key_a))
        tid_a, key_a, left_a = tid_a[order], key_a[order], left_a[order]
        _, start, cnt = np.unique(key_a, return_index=True, return_counts=True)
        nl = np.add.reduceat(left_a.astype(np.int64), start)
        for i in np.flatnonzero((nl > 0) & (cnt - nl > 0)).tolist():
            s0, s1 = int(start[i]), int(start[i] + cnt[i])
            _linear_eq(model, tid_a[s0:s1].tolist(), np.where(left_a[s0:s1], 1, -1).tolist(), 0)


#: twice areas of the tiles by kind (square, 30 and 60 degree rhombus, triangle): the
#: rational part ``p`` and the ``sqrt3`` part ``q``
AREA_COEFFS = ((8, 0, 4, 0), (0, 4, 0, 2))


class AreaRows(Constraint):
    """The exact area rows ``8 n_square + 4 n_30 = p`` and ``4 n_60 + 2 n_triangle = q``
    (tile twice areas against the domain's ``p + q sqrt3``), which give CP-SAT e.g. the
    parity of the number of triangles. (LNS keeps the area of its window in any case.)"""

    name = "area"

    def __init__(self, twice_area: tuple[int, int]) -> None:
        self.twice_area = (int(twice_area[0]), int(twice_area[1]))

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        return [cls(spec.twice_area)] if spec.twice_area is not None else []

    def add_to(self, model: TilingModel) -> None:
        kind = model.placements.kind
        for coef, target in zip(AREA_COEFFS, self.twice_area):
            cf = np.asarray(coef, dtype=np.int64)[kind]
            nz = np.flatnonzero(cf)
            _linear_eq(model, nz.tolist(), cf[nz].tolist(), target)


class Symmetry(Constraint):
    """``T_x = T_R(x)`` for every symmetry generator ``R``; placements without an image are
    fixed to 0.

    Parameters
    ----------
    images : sequence of (T,) int64
        The image of every placement under each generator (``-1``: none).
    """

    name = "symmetry"

    def __init__(self, images: Sequence[NDArray[np.int64]]) -> None:
        self.images = tuple(np.asarray(im, dtype=np.int64) for im in images)

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        return [cls(spec.sym_images)] if spec.sym_images else []

    @property
    def pairs(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``(a, b)``: ``T_a = T_b``, ``b = -1`` fixes ``T_a = 0``."""
        n = len(self.images[0])
        return np.tile(np.arange(n, dtype=np.int64), len(self.images)), np.concatenate(self.images)

    def add_to(self, model: TilingModel) -> None:
        a, b = self.pairs
        for i in np.flatnonzero(b < 0).tolist():
            model.model.add_bool_and([~model.lit(int(a[i]))])
        for ai, bi in zip(a[b >= 0].tolist(), b[b >= 0].tolist()):
            if ai != bi:
                _linear_eq(model, [ai, bi], [1, -1], 0)  # T_a = T_b, in this order

    def holds(self, tiling: NDArray[np.bool_]) -> bool:
        a, b = self.pairs
        return not (((b < 0) & tiling[a]).any() or (tiling[a[b >= 0]] != tiling[b[b >= 0]]).any())

    def lns_fixings(self) -> LnsFixings:
        return LnsFixings(images=self.images)


class _PlacementSet(Constraint):
    """Placements that must (``present``) or must not be in the tiling (hard local control),
    read from the request's attribute ``source``."""

    present: ClassVar[bool]
    source: ClassVar[str]

    def __init__(self, ids: NDArray[np.int64]) -> None:
        self.ids = np.asarray(ids, dtype=np.int64)

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        ids = getattr(spec, cls.source)
        return [cls(ids)] if len(ids) else []

    def add_to(self, model: TilingModel) -> None:
        for i in self.ids.tolist():
            lit = model.lit(i)
            model.model.add_bool_and([lit if self.present else ~lit])

    def holds(self, tiling: NDArray[np.bool_]) -> bool:
        chosen = tiling[self.ids]
        return bool(chosen.all()) if self.present else not bool(chosen.any())

    def lns_fixings(self) -> LnsFixings:
        return LnsFixings(on=self.ids) if self.present else LnsFixings(off=self.ids)


class Enforce(_PlacementSet):
    """Placements that must be in the tiling (hard local control)."""

    name = "enforce"
    present, source = True, "enforce"


class Forbid(_PlacementSet):
    """Placements that must not be in the tiling (hard local control)."""

    name = "forbid"
    present, source = False, "forbid"


class Ban(Constraint):
    """An earlier solution, forbidden as a whole: ``sum_{i in S} T_i <= |S| - 1``. LNS does
    not keep it; its result is checked with :meth:`holds`."""

    name = "ban"

    def __init__(self, ids: NDArray[np.int64]) -> None:
        self.ids = np.asarray(ids, dtype=np.int64)

    @classmethod
    def from_input(cls, spec: ConstraintInput) -> list[Constraint]:
        return [cls(S) for S in spec.bans]

    def add_to(self, model: TilingModel) -> None:
        model.model.add_bool_or([~model.lit(i) for i in self.ids.tolist()])

    def holds(self, tiling: NDArray[np.bool_]) -> bool:
        return not bool(tiling[self.ids].all())


#: the registered constraints, in the order of the model's rows
CONSTRAINTS: dict[str, type[Constraint]] = {
    cls.name: cls
    for cls in (PointRows, EdgeMatching, AreaRows, Symmetry, Enforce, Forbid, Ban)
}


def constraints_for(spec: ConstraintInput) -> list[Constraint]:
    """Every registered constraint that ``spec`` asks for, in registry order."""
    return [c for cls in CONSTRAINTS.values() for c in cls.from_input(spec)]


def satisfied(constraints: Sequence[Constraint], chosen: NDArray[np.int64], n: int) -> bool:
    """Whether the tiling ``chosen`` (placement ids of ``n``) meets every constraint."""
    x = np.zeros(n, dtype=bool)
    x[np.asarray(chosen, dtype=np.int64)] = True
    return all(c.holds(x) for c in constraints)

"""Exact symmetries of a tiling domain, imposed directly as ``T_x = T_R(x)`` (paper 5.2 a).

A rotation by ``m * 30`` degrees maps half-edge direction ``k`` to ``k + m`` and is an exact
integer linear map on the 4D lattice (:func:`~checker_cad.tiling.lattice.linear_map_4d`);
a reflection maps ``k`` to ``c - k``. Together with the translation that maps the boundary
onto itself, every symmetry of the domain acts on the exact lattice and therefore on tile
placements. The constraint of the paper's Eq. 9 is then added for *every* symmetry, not
only those that act on a scalar field in P^2: no advancing front is needed.

Names (``--symmetry``, comma-separated to combine)
--------------------------------------------------
``rot2, rot3, rot4, rot6, rot12``
    rotation of that order about the domain's centre;
``mirror-x``
    up-down symmetry, reflection in a horizontal axis, ``(x, y) -> (x, -y)``;
``mirror-y``
    left-right symmetry, reflection in a vertical axis, ``(x, y) -> (-x, y)``;
``mirror-d`` / ``mirror-a``
    reflection in a 45 degree (diagonal) / 135 degree (anti-diagonal) axis;
``mirror@DEG``
    reflection in an axis at ``DEG`` degrees, a multiple of 15.

The rotations of order 2 and 4 and the mirrors at 0, 45, 90 and 135 degrees commute with
the projection to P^2; the others need the 4D placement space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import SymmetryError
from checker_cad.tiling.lattice import linear_map_4d, loop_vertices

__all__ = [
    "Isometry",
    "SYMMETRY_NAMES",
    "parse_symmetry",
    "resolve_symmetry",
    "group_closure",
    "placement_images",
]

#: name -> (rotation in units of 30 degrees, mirror first)
SYMMETRY_NAMES: dict[str, tuple[int, bool]] = {
    "rot2": (6, False),
    "rot3": (4, False),
    "rot4": (3, False),
    "rot6": (2, False),
    "rot12": (1, False),
    "mirror-x": (0, True),
    "mirror-y": (6, True),
    "mirror-d": (3, True),
    "mirror-a": (9, True),
}


@dataclass(frozen=True)
class Isometry:
    """An exact lattice isometry ``p -> M p / den + t``.

    Attributes
    ----------
    name : str
    rotation : int
        Rotation part in units of 30 degrees (applied after the mirror).
    mirror : bool
        Reflection ``(x, y) -> (x, -y)`` applied first.
    M : (4, 4) int64
    den : int
    t : (4,) int64
        Translation that maps the domain onto itself.
    """

    name: str
    rotation: int
    mirror: bool
    M: NDArray[np.int64]
    den: int
    t: NDArray[np.int64]

    @property
    def acts_on_p2(self) -> bool:
        """True when the map commutes with the projection to P^2 (Eq. 6)."""
        return self.rotation % 3 == 0

    def apply_dirs(self, d: NDArray[np.int64]) -> NDArray[np.int64]:
        """Image of half-edge directions."""
        d = np.asarray(d, dtype=np.int64)
        return (self.rotation + (-d if self.mirror else d)) % 12

    def apply4d(self, P: NDArray[np.int64]) -> NDArray[np.int64]:
        """Image of 4D lattice points ``(..., 4)`` (exact)."""
        P = np.asarray(P, dtype=np.int64)
        Q = P @ self.M.T
        if self.den != 1:
            if (Q % self.den).any():
                raise SymmetryError(f"{self.name}: a point is not on the lattice")
            Q = Q // self.den
        return Q + self.t

    def apply_embedded(self, P: NDArray[np.int64], space: str) -> NDArray[np.int64]:
        """Image of embedded points of a placement space (``"4d"`` or ``"p2"``)."""
        if space == "4d":
            return self.apply4d(P)
        if not self.acts_on_p2:
            raise SymmetryError(f"{self.name} does not act on P^2; use the 4D space")
        P = np.asarray(P, dtype=np.int64)
        x, y = P[..., 0], P[..., 2]
        if self.mirror:
            y = -y
        for _ in range(self.rotation // 3):
            x, y = -y, x
        tx = self.t[0] + 2 * self.t[1]
        ty = self.t[2] + 2 * self.t[3]
        out = np.zeros(P.shape, dtype=np.int64)
        out[..., 0] = x + tx
        out[..., 2] = y + ty
        return out


def parse_symmetry(spec: "str | None | list[str] | tuple[str, ...]") -> tuple[tuple[str, int, bool], ...]:
    """Parse ``"rot4"``, ``"mirror-x,mirror-y"``, ``"mirror@30"`` into generators.

    Returns
    -------
    gens : tuple of (name, rotation, mirror)

    Raises
    ------
    SymmetryError
        Unknown name; the message lists the valid ones.
    """
    if spec is None:
        return ()
    items = spec if isinstance(spec, (list, tuple)) else str(spec).replace("+", ",").split(",")
    out = []
    for raw in items:
        name = str(raw).strip().lower()
        if not name or name == "none":
            continue
        if name in SYMMETRY_NAMES:
            r, m = SYMMETRY_NAMES[name]
            out.append((name, r, m))
            continue
        if name.startswith("mirror@"):
            try:
                deg = int(name[7:])
            except ValueError:
                deg = -1
            if deg % 15 == 0 and deg >= 0:
                out.append((name, (deg // 15) % 12, True))
                continue
        raise SymmetryError(
            f"unknown symmetry {raw!r}: valid names are {', '.join(SYMMETRY_NAMES)} and "
            "mirror@DEG (axis at DEG degrees, a multiple of 15); combine with commas"
        )
    return tuple(out)


def _sorted_rows(P: NDArray[np.int64]) -> NDArray[np.int64]:
    return P[np.lexsort(P.T[::-1])]


def _loops4d(boundary: Any) -> tuple[NDArray[np.int64], list[NDArray[np.int64]]]:
    outer = loop_vertices(boundary.dirs)[:-1]
    holes = [loop_vertices(h.dirs, h.start)[:-1] for h in boundary.holes]
    return outer, holes


def resolve_symmetry(boundary: Any, spec: Any) -> tuple[Isometry, ...]:
    """The isometries named by ``spec``, with the translations that fix ``boundary``.

    Raises
    ------
    SymmetryError
        Unknown name, or the boundary (with its holes) does not have that symmetry.
    """
    gens = parse_symmetry(spec)
    outer, holes = _loops4d(boundary)
    out = []
    for name, rot, mir in gens:
        M, den = linear_map_4d(rot, mir)
        Q = outer @ M.T
        ok = not (Q % den).any()
        if ok:
            Q //= den
            diff = outer.sum(axis=0) - Q.sum(axis=0)
            ok = not (diff % len(outer)).any()
        if ok:
            t = diff // len(outer)
            ok = np.array_equal(_sorted_rows(Q + t), _sorted_rows(outer))
            if ok and holes:
                H = np.vstack(holes)
                HQ = H @ M.T
                ok = not (HQ % den).any() and np.array_equal(
                    _sorted_rows(HQ // den + t), _sorted_rows(H)
                )
        if not ok:
            raise SymmetryError(
                f"the boundary does not have the symmetry {name!r}: its image under the "
                "rotation/reflection is no translate of it (with its holes); choose a symmetric "
                "boundary, e.g. --shape 12gon:4 for rot2/rot3/rot4/rot6/rot12 and all mirrors"
            )
        out.append(Isometry(name, rot, mir, M, den, t.astype(np.int64)))
    return tuple(out)


def group_closure(gens: tuple[Isometry, ...]) -> list[tuple[int, bool]]:
    """All (rotation, mirror) linear parts of the group generated by ``gens``."""
    elems = {(0, False)}
    frontier = [(0, False)]
    while frontier:
        r, m = frontier.pop()
        for g in gens:
            # (g o h)(d) = g.rot + s_g * (h.rot + s_h d)
            sg = -1 if g.mirror else 1
            nr = (g.rotation + sg * r) % 12
            nm = m != g.mirror
            if (nr, nm) not in elems:
                elems.add((nr, nm))
                frontier.append((nr, nm))
    return sorted(elems)


def placement_images(pl: Any, iso: Isometry) -> NDArray[np.int64]:
    """Placement id of the image of every placement under ``iso`` (``-1``: outside).

    Parameters
    ----------
    pl : Placements
    iso : Isometry

    Returns
    -------
    img : (T,) int64
    """
    from checker_cad.tiling.placements import find_placements

    tri = pl.corners[:, 3] < 0
    img = np.full(pl.n_placements, -1, dtype=np.int64)
    for mask, c in ((~tri, 4), (tri, 3)):
        sel = np.flatnonzero(mask)
        if len(sel) == 0:
            continue
        C = pl.points[pl.corners[sel, :c]]  # (s, c, 4)
        Q = iso.apply_embedded(C, pl.space)
        if iso.mirror:
            Q = Q[:, ::-1]
        img[sel] = find_placements(pl, Q)
    return img

"""Admissible boundaries and holes of a rhombic tiling (paper Section 5.1 and 5.2 e).

A boundary is a counter-clockwise loop of half-edge directions ``0..11`` (direction ``k``
points at ``30*k`` degrees, edges have length 2). Its first vertex is the 4D origin
``(0, 0, 0, 0)``. A hole is a clockwise loop whose first vertex sits at a given 4D point
relative to that origin. Everything is checked exactly (integer arithmetic in Z[sqrt 3]):
closure, simplicity, orientation, holes strictly inside the outer loop and disjoint.

The text syntax of a loop (CLI ``--boundary``) is comma-separated directions with a
run-length shorthand ``DxN``: ``"0x4,1x4,3"`` is ``0,0,0,0,1,1,1,1,3``. A hole is written
``"A,B,C,D:DIRS"`` (CLI ``--hole``).

Examples
--------
>>> b = Boundary(parse_dirs("0x2,3x2,6x2,9x2"))      # a 4 x 4 square (two edges per side)
>>> b.twice_area()
(32, 0)
>>> format_dirs(b.dirs)
'0x2,3x2,6x2,9x2'
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Literal, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from checker_cad.errors import BoundaryError
from checker_cad.tiling.geometry2d import (
    is_lattice_point,
    loop_self_intersections,
    loops_intersections,
    points_in_polygon,
)
from checker_cad.tiling.lattice import loop_vertices, sign_z3, to_xy, twice_area_z3

__all__ = [
    "Boundary",
    "Hole",
    "parse_dirs",
    "format_dirs",
    "validate_loop",
    "parse_hole",
    "reverse_dirs",
    "rotate_dirs",
    "closing_dirs",
]

_TOKEN = re.compile(r"^\s*(-?\d+)\s*(?:[xX*]\s*(-?\d+))?\s*$")


def parse_dirs(text: str | Iterable[int]) -> tuple[int, ...]:
    """Parse a loop of directions, ``"0x4,1x4,3"`` -> ``(0, 0, 0, 0, 1, 1, 1, 1, 3)``.

    Parameters
    ----------
    text : str or iterable of int
        Comma-separated directions ``0..11``; ``DxN`` repeats direction ``D`` ``N >= 1`` times.
        Whitespace is ignored. A sequence of integers is checked and returned as a tuple.

    Returns
    -------
    dirs : tuple of int

    Raises
    ------
    BoundaryError
        On bad syntax, a direction out of ``0..11`` or a repeat count < 1; the message names
        the token and ``index`` is its 0-based position in the comma-separated list.
    """
    if not isinstance(text, str):
        out = []
        for i, d in enumerate(text):
            if isinstance(d, (bool, np.bool_)) or int(d) != d:
                raise BoundaryError(f"direction #{i} is {d!r}, expected an integer 0..11", index=i)
            if not 0 <= int(d) <= 11:
                raise BoundaryError(f"direction #{i} is {int(d)}, expected 0..11", index=i)
            out.append(int(d))
        if not out:
            raise BoundaryError("empty loop: give at least three directions, e.g. '0,4,8'")
        return tuple(out)
    if not text.strip():
        raise BoundaryError("empty loop: give directions such as '0x2,4x2,8x2'")
    out = []
    for i, tok in enumerate(text.split(",")):
        m = _TOKEN.match(tok)
        if m is None:
            raise BoundaryError(
                f"bad direction token #{i} {tok.strip()!r}: expected D or DxN with D in 0..11 "
                "and N >= 1, e.g. '0x4,1x4,3'",
                index=i,
                token=tok.strip(),
            )
        d = int(m.group(1))
        n = int(m.group(2)) if m.group(2) is not None else 1
        if not 0 <= d <= 11:
            raise BoundaryError(
                f"direction token #{i} {tok.strip()!r}: direction {d} is out of range 0..11",
                index=i,
                token=tok.strip(),
            )
        if n < 1:
            raise BoundaryError(
                f"direction token #{i} {tok.strip()!r}: repeat count {n} must be >= 1",
                index=i,
                token=tok.strip(),
            )
        out.extend([d] * n)
    return tuple(out)


def format_dirs(dirs: Iterable[int]) -> str:
    """Compact run-length text of a loop: ``(0, 0, 0, 1)`` -> ``"0x3,1"``."""
    d = [int(x) for x in dirs]
    parts: list[str] = []
    i = 0
    while i < len(d):
        j = i
        while j + 1 < len(d) and d[j + 1] == d[i]:
            j += 1
        n = j - i + 1
        parts.append(f"{d[i]}x{n}" if n > 1 else f"{d[i]}")
        i = j + 1
    return ",".join(parts)


def reverse_dirs(dirs: Iterable[int]) -> tuple[int, ...]:
    """The same loop traversed the other way (orientation flips), starting at the same vertex."""
    return tuple((int(d) + 6) % 12 for d in reversed(list(dirs)))


def rotate_dirs(dirs: Iterable[int], m: int) -> tuple[int, ...]:
    """The loop rotated by ``m * 30`` degrees about its first vertex."""
    return tuple((int(d) + m) % 12 for d in dirs)


def closing_dirs(gap: ArrayLike) -> tuple[int, ...]:
    """Fewest half-edges whose 4D sum is ``-gap`` (they close a loop that ends at ``gap``).

    Net direction counts ``nu`` (``nu_k`` half-edges of direction ``k``, or ``-nu_k`` of
    ``k + 6``) with ``sum nu_k E_k = -gap`` form a particular solution plus the 2D kernel
    ``a (1,0,-1,0,1,0) + b (0,1,0,-1,0,1)``; the kernel offset of least ``sum |nu_k|`` is found
    by a small search. Returns an empty tuple when the gap is not a lattice vector.
    """
    g = -np.asarray(gap, dtype=np.int64).reshape(4)
    if (g[0] + g[3]) % 2 or (g[1] + g[2]) % 2:
        return ()
    nu0 = np.array([(g[0] - g[3]) // 2, g[1], g[3], (g[2] - g[1]) // 2, 0, 0], dtype=np.int64)
    R = int(np.abs(nu0).sum()) + 1
    a, b = np.meshgrid(np.arange(-R, R + 1), np.arange(-R, R + 1), indexing="ij")
    k1 = np.array([1, 0, -1, 0, 1, 0])
    k2 = np.array([0, 1, 0, -1, 0, 1])
    nus = nu0[None] + a.reshape(-1, 1) * k1[None] + b.reshape(-1, 1) * k2[None]
    nu = nus[int(np.argmin(np.abs(nus).sum(axis=1)))]
    out: list[int] = []
    for k in range(6):
        out += [k] * int(nu[k]) if nu[k] > 0 else [k + 6] * int(-nu[k])
    # order them counter-clockwise by angle so the completion is convex
    return tuple(sorted(out))


def validate_loop(
    dirs: Sequence[int] | ArrayLike,
    start: ArrayLike = (0, 0, 0, 0),
    orientation: Literal["ccw", "cw"] = "ccw",
    *,
    what: str = "loop",
) -> NDArray[np.int64]:
    """Check a loop of directions exactly: closure, simplicity and orientation.

    Parameters
    ----------
    dirs : (k,) int
        Half-edge directions ``0..11``.
    start : (4,) int
        4D coordinate of the first vertex.
    orientation : {"ccw", "cw"}
        Required orientation: outer boundaries are counter-clockwise, holes clockwise.
    what : str
        Name used in error messages ("boundary", "hole 2", ...).

    Returns
    -------
    verts : (k, 4) int64
        The loop's vertices, ``verts[0] == start``, no repeat at the end.

    Raises
    ------
    BoundaryError
        * fewer than 3 half-edges;
        * not closed: the message gives the 4D gap from the end back to the start
          (``evidence["gap"]``), ``index`` is the last half-edge;
        * not simple: names the two offending half-edge indices (``index`` is the first,
          ``evidence["pair"]`` both);
        * wrong orientation: says which it is and how to reverse it.
    """
    d = np.asarray(dirs, dtype=np.int64).reshape(-1)
    k = len(d)
    if k < 3:
        raise BoundaryError(f"{what} has {k} half-edge(s); a closed loop needs at least 3", index=None)
    if d.min() < 0 or d.max() > 11:
        i = int(np.flatnonzero((d < 0) | (d > 11))[0])
        raise BoundaryError(f"{what}: direction #{i} is {int(d[i])}, expected 0..11", index=i)
    start4 = np.asarray(start, dtype=np.int64).reshape(4)
    verts = loop_vertices(d, start4)
    gap = verts[-1] - verts[0]
    if np.any(gap != 0):
        raise _not_closed(what, k, gap)
    verts = verts[:-1]
    bad = loop_self_intersections(verts)
    if len(bad):
        i, j = int(bad[0, 0]), int(bad[0, 1])
        kind = "double back on" if (j - i == 1 or (i == 0 and j == k - 1)) else "intersect or touch"
        raise BoundaryError(
            f"{what} is not simple: half-edges {i} (direction {int(d[i])}) and {j} "
            f"(direction {int(d[j])}) {kind} each other"
            + (f" ({len(bad)} offending pairs in total)" if len(bad) > 1 else ""),
            index=i,
            pair=(i, j),
            n_pairs=int(len(bad)),
        )
    p, q = twice_area_z3(verts)
    s = int(sign_z3(p, q))
    want = 1 if orientation == "ccw" else -1
    if orientation not in ("ccw", "cw"):
        raise ValueError(f"orientation must be 'ccw' or 'cw', got {orientation!r}")
    if s != want:
        is_ = "counter-clockwise" if s > 0 else "clockwise"
        need = "counter-clockwise" if want > 0 else "clockwise"
        raise BoundaryError(
            f"{what} is {is_} (twice signed area {p}{q:+d}*sqrt3) but must be {need}; "
            f"reverse it: '{format_dirs(reverse_dirs(d.tolist()))}'",
            index=0,
            twice_area=(p, q),
        )
    return verts


def _not_closed(what: str, k: int, gap: NDArray[np.int64]) -> BoundaryError:
    """The error for a loop whose end misses its start, with the gap and a closing hint.

    Parameters
    ----------
    what : str
        The loop's name in the message.
    k : int
        Its number of half-edges.
    gap : (4,) int64
        4D offset from the start to the end, not all zero.

    Returns
    -------
    BoundaryError
        ``index`` the last half-edge, ``evidence["gap"]`` and ``evidence["closing"]`` (the
        directions that would close it, if any).
    """
    g = tuple(int(x) for x in gap)
    gx, gy = to_xy(gap)
    fix = closing_dirs(gap)
    hint = f"; appending '{format_dirs(fix)}' would close it" if fix else ""
    return BoundaryError(
        f"{what} does not close: after {k} half-edges the end is at 4D offset "
        f"(A,B,C,D)={g} from the start (x={gx:+.4f}, y={gy:+.4f}); the direction counts must "
        f"balance exactly (e.g. as many 0 as 6 steps, or 0 + 4 = 2 steps){hint}",
        index=k - 1,
        gap=g,
        closing=fix,
    )


def _dirs_tuple(dirs: Any) -> tuple[int, ...]:
    return parse_dirs(dirs)


@dataclass(frozen=True)
class Hole:
    """A clockwise hole loop whose first vertex is at 4D ``start`` (boundary origin = 0).

    Parameters
    ----------
    start : (4,) int
        4D coordinate ``(A, B, C, D)`` of the hole's first vertex; must be a lattice vertex
        (``A + D`` and ``B + C`` even).
    dirs : sequence of int or str
        Clockwise loop of directions (text syntax accepted).

    Raises
    ------
    BoundaryError
        If the start is not a lattice vertex, or the loop is not closed, simple and clockwise.
    """

    start: tuple[int, int, int, int]
    dirs: tuple[int, ...]

    def __post_init__(self) -> None:
        st = tuple(int(x) for x in np.asarray(self.start).reshape(-1))
        if len(st) != 4:
            raise BoundaryError(f"hole start must have 4 integers (A,B,C,D), got {self.start!r}")
        if not bool(is_lattice_point(st)):
            raise BoundaryError(
                f"hole start {st} is not a lattice vertex: A+D and B+C must both be even "
                "(it must be reachable from the origin by unit half-edges)",
                start=st,
            )
        object.__setattr__(self, "start", st)
        object.__setattr__(self, "dirs", _dirs_tuple(self.dirs))
        validate_loop(self.dirs, st, "cw", what=f"hole at {st}")

    def vertices4d(self) -> NDArray[np.int64]:
        """(k, 4) int64 vertices, the first at ``start``, no repeat at the end."""
        return loop_vertices(self.dirs, self.start)[:-1]

    def vertices_xy(self) -> NDArray[np.float64]:
        """(k, 2) float64 hole vertices in the Euclidean plane (drawing only)."""
        return to_xy(self.vertices4d())

    def twice_area(self) -> tuple[int, int]:
        """Exact twice the hole's (positive) area, ``p + q*sqrt3``."""
        p, q = twice_area_z3(self.vertices4d())
        return -p, -q

    def to_dict(self) -> dict[str, list[int]]:
        """``{"start": [A, B, C, D], "dirs": [...]}``."""
        return {"start": list(self.start), "dirs": list(self.dirs)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Hole":
        """Inverse of :meth:`to_dict`."""
        return cls(tuple(data["start"]), tuple(data["dirs"]))

    def __str__(self) -> str:
        return f"{','.join(map(str, self.start))}:{format_dirs(self.dirs)}"


def parse_hole(text: str) -> Hole:
    """Parse ``"A,B,C,D:DIRS"`` (CLI ``--hole``) into a :class:`Hole`.

    Raises
    ------
    BoundaryError
        On bad syntax (no ``:``, not four integers) or an invalid loop.
    """
    if ":" not in text:
        raise BoundaryError(
            f"bad hole {text!r}: expected 'A,B,C,D:DIRS', e.g. '4,0,2,0:9x2,6x2,3x2,0x2'"
        )
    head, _, tail = text.partition(":")
    try:
        start = tuple(int(x) for x in head.split(","))
    except ValueError:
        raise BoundaryError(f"bad hole start {head!r}: expected four integers A,B,C,D") from None
    if len(start) != 4:
        raise BoundaryError(f"bad hole start {head!r}: expected four integers A,B,C,D, got {len(start)}")
    return Hole(start, parse_dirs(tail))  # type: ignore[arg-type]


@dataclass(frozen=True)
class Boundary:
    """An admissible domain: a counter-clockwise outer loop from the origin, and holes.

    Parameters
    ----------
    dirs : sequence of int or str
        Counter-clockwise loop of half-edge directions ``0..11`` (text syntax accepted).
    holes : sequence of Hole (or ``"A,B,C,D:DIRS"`` strings)
        Clockwise hole loops, strictly inside the outer loop and pairwise disjoint.

    Raises
    ------
    BoundaryError
        If the outer loop is not closed / simple / counter-clockwise (``index`` names the
        half-edge), or a hole lies (partly) outside, touches or crosses the outer loop or
        another hole (``evidence["hole"]`` is the hole index).
    """

    dirs: tuple[int, ...]
    holes: tuple[Hole, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "dirs", _dirs_tuple(self.dirs))
        holes = tuple(h if isinstance(h, Hole) else parse_hole(str(h)) for h in self.holes)
        object.__setattr__(self, "holes", holes)
        outer = validate_loop(self.dirs, (0, 0, 0, 0), "ccw", what="boundary")
        hv = [h.vertices4d() for h in holes]
        for i, H in enumerate(hv):
            hit = loops_intersections(H, outer)
            if len(hit):
                raise BoundaryError(
                    f"hole {i} ({holes[i]}) crosses or touches the boundary: its half-edge "
                    f"{int(hit[0, 0])} meets boundary half-edge {int(hit[0, 1])}",
                    index=int(hit[0, 1]),
                    hole=i,
                )
            where = points_in_polygon(H[:1], outer)
            if where[0] != 1:
                raise BoundaryError(
                    f"hole {i} ({holes[i]}) lies outside the boundary: its start "
                    f"{holes[i].start} is not inside the outer loop",
                    hole=i,
                )
        for i in range(len(hv)):
            for j in range(i + 1, len(hv)):
                hit = loops_intersections(hv[i], hv[j])
                if len(hit):
                    raise BoundaryError(
                        f"holes {i} and {j} cross or touch: half-edge {int(hit[0, 0])} of hole "
                        f"{i} meets half-edge {int(hit[0, 1])} of hole {j}",
                        hole=j,
                        holes=(i, j),
                    )
                if points_in_polygon(hv[j][:1], hv[i])[0] == 1 or points_in_polygon(
                    hv[i][:1], hv[j]
                )[0] == 1:
                    raise BoundaryError(f"holes {i} and {j} are nested: one lies inside the other", hole=j, holes=(i, j))

    # ------------------------------------------------------------------ geometry
    @property
    def n_edges(self) -> int:
        """Number of half-edges of the outer loop."""
        return len(self.dirs)

    def direction_counts(self) -> NDArray[np.int64]:
        """(12,) int64: half-edges per direction over the outer loop and all holes."""
        c = np.bincount(np.asarray(self.dirs, dtype=np.int64), minlength=12)
        for h in self.holes:
            c = c + np.bincount(np.asarray(h.dirs, dtype=np.int64), minlength=12)
        return c.astype(np.int64)

    def is_balanced(self) -> bool:
        """Is every direction used as often as its opposite (over outer loop and holes)?

        Necessary for a tiling with rhombi only: every strip of rhombi crossing edges of one
        direction class runs from a boundary edge of direction ``k`` to one of ``k + 6``.
        A boundary that is not balanced needs triangles.
        """
        c = self.direction_counts()
        return bool(np.all(c[:6] == c[6:]))

    def vertices4d(self) -> NDArray[np.int64]:
        """(k, 4) int64 outer-loop vertices; the first is the origin, no repeat at the end."""
        return loop_vertices(self.dirs)[:-1]

    def vertices_xy(self) -> NDArray[np.float64]:
        """(k, 2) float64 outer-loop vertices in the Euclidean plane (drawing only)."""
        return to_xy(self.vertices4d())

    def hole_vertices4d(self) -> list[NDArray[np.int64]]:
        """List of (k_i, 4) int64 vertex arrays of the holes."""
        return [h.vertices4d() for h in self.holes]

    def twice_area(self) -> tuple[int, int]:
        """Exact twice the domain's area (outer minus holes) as ``(p, q)``: ``p + q*sqrt3``."""
        p, q = twice_area_z3(self.vertices4d())
        for h in self.holes:
            hp, hq = h.twice_area()
            p, q = p - hp, q - hq
        return int(p), int(q)

    def area(self) -> float:
        """The domain's area as a float (display only; use :meth:`twice_area` for exactness)."""
        p, q = self.twice_area()
        return 0.5 * (p + q * np.sqrt(3.0))

    def contains(self, points4d: ArrayLike) -> NDArray[np.int8]:
        """Exact location of 4D points: 1 inside the domain, 0 on a loop, -1 outside/in a hole."""
        P = np.asarray(points4d, dtype=np.int64).reshape(-1, 4)
        res = points_in_polygon(P, self.vertices4d())
        for H in self.hole_vertices4d():
            w = points_in_polygon(P, H)
            res = np.where(w == 0, 0, np.where((w == 1) & (res == 1), -1, res)).astype(np.int8)
        return res

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """``{"boundary": [dirs...], "holes": [{"start": [A,B,C,D], "dirs": [...]}, ...]}``."""
        return {"boundary": list(self.dirs), "holes": [h.to_dict() for h in self.holes]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Boundary":
        """Inverse of :meth:`to_dict`."""
        return cls(tuple(data["boundary"]), tuple(Hole.from_dict(h) for h in data.get("holes", ())))

    def with_holes(self, *holes: Hole | str) -> "Boundary":
        """A new boundary with extra holes (validated)."""
        return Boundary(self.dirs, self.holes + tuple(holes))  # type: ignore[arg-type]

    def __str__(self) -> str:
        s = format_dirs(self.dirs)
        return s + "".join(f" --hole {h}" for h in self.holes)

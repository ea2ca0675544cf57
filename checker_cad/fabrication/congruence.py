"""Congruence classes of a panel kit: panels a fabricator can make from one template.

Two panels are in one class when one moves onto the other by a rigid motion (and, with
``mirror=True``, a reflection) with every corner within ``tol`` (model units):

* **black panels** (rectangles) group by their cut width x height (both within ``tol``);
* **white panels** group by their corner rings: a cheap, sound pre-filter first (a few
  order statistics of the sorted pairwise corner distances; congruent panels within ``tol``
  differ by at most ``2 tol`` in each, found with a k-d tree in the L-infinity norm), then the
  exact check: the best rigid fit (Kabsch, batched SVD) over every cyclic relabelling of the
  corners, reversed and top/bottom swapped, must leave every corner within ``tol``.

Classes are greedy (the first unassigned panel in id order founds a class and takes every
unassigned panel congruent to it), named ``B1, B2, ...`` and ``W1, W2, ...`` by decreasing
count, so the same kit always gives the same names.

>>> result = congruence_classes(panels, tol=0.01)  # doctest: +SKIP
>>> result.n_classes, result.classes[0].name, result.classes[0].count  # doctest: +SKIP
(5, 'B1', 120)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["PanelClass", "CongruenceResult", "congruence_classes", "black_dimensions",
           "corner_rings", "kit_classes", "DEFAULT_TOL_FRACTION"]

#: default tolerance as a fraction of the median panel edge
DEFAULT_TOL_FRACTION = 1e-4
#: order statistics of the sorted corner distances used by the pre-filter
_N_KEYS = 8


@dataclass(frozen=True)
class PanelClass:
    """One congruence class.

    Attributes
    ----------
    name : str
        ``"B<k>"`` (black) or ``"W<k>"`` (white), 1-based by decreasing count.
    kind : {"black", "white"}
    members : (c,) int64
        Panel ids, ascending; ``members[0]`` is the template.
    n_corners : int
    width, height : float or None
        Cut outline of a black class (``width >= height``, the bottom face); None for white.
    area : float
        Mid-surface area of the template.
    extent : (3,) float64
        Template's smallest cut rectangle in its plane (long, short side) and its depth along
        the plane normal (the thickness for flat plates), model units.
    """

    name: str
    kind: str
    members: NDArray[np.int64] = field(repr=False)
    n_corners: int
    width: float | None
    height: float | None
    area: float
    extent: NDArray[np.float64] = field(repr=False)

    @property
    def count(self) -> int:
        return int(len(self.members))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready entry (``count``, dimensions and member ids)."""
        return {"name": self.name, "kind": self.kind, "count": self.count,
                "n_corners": self.n_corners, "width": self.width, "height": self.height,
                "area": float(self.area), "extent": [float(x) for x in self.extent],
                "members": [int(i) for i in self.members]}


@dataclass(frozen=True)
class CongruenceResult:
    """Congruence classes of a kit.

    Attributes
    ----------
    panel_class : (n,) int64
        Index into ``classes`` of every panel (in the order of the panels given).
    classes : list of PanelClass
        Black classes first, then white ones, each by decreasing count.
    tol : float
    mirror : bool
    """

    panel_class: NDArray[np.int64] = field(repr=False)
    classes: list[PanelClass]
    tol: float
    mirror: bool

    @property
    def n_classes(self) -> int:
        return len(self.classes)

    def n_kind(self, kind: str) -> int:
        """Number of classes of ``kind`` (``"black"`` or ``"white"``)."""
        return sum(c.kind == kind for c in self.classes)

    def names(self) -> list[str]:
        """Class name of every panel."""
        return [self.classes[int(i)].name for i in self.panel_class]

    def to_json(self) -> dict[str, Any]:
        return {"n_classes": self.n_classes, "n_black_classes": self.n_kind("black"),
                "n_white_classes": self.n_kind("white"), "tol": float(self.tol),
                "mirror": bool(self.mirror), "classes": [c.to_dict() for c in self.classes]}


def corner_rings(panels: Sequence[Any]) -> list[NDArray[np.float64]]:
    """Bottom and top corner rings of every panel, ``(2, k, 3)`` each (bottom first)."""
    out = []
    for p in panels:
        k = len(p.pattern_face)
        out.append(np.asarray(p.V[: 2 * k], dtype=np.float64).reshape(2, k, 3))
    return out


def black_dimensions(R: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Width and height (``width >= height``) of rectangular bottom rings.

    R : (g, 2, 4, 3) corner rings.  Opposite sides are averaged.
    """
    B = R[:, 0]
    e = np.linalg.norm(np.roll(B, -1, axis=1) - B, axis=-1)  # (g, 4)
    a = 0.5 * (e[:, 0] + e[:, 2])
    b = 0.5 * (e[:, 1] + e[:, 3])
    return np.maximum(a, b), np.minimum(a, b)


def _extents(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cut extents ``(g, 3)`` of panels ``(g, 2, k, 3)``: the smallest-area rectangle around
    each bottom ring in its best-fit plane (long side first), then the depth along the normal."""
    c = R[:, 0].mean(axis=1, keepdims=True)
    B = R[:, 0] - c
    _, _, vt = np.linalg.svd(B, full_matrices=False)  # (g, 3, 3)
    xy = np.einsum("gki,gji->gkj", B, vt[:, :2])
    e = np.roll(xy, -1, axis=1) - xy
    ang = np.arctan2(e[..., 1], e[..., 0])  # (g, k)
    cs, sn = np.cos(ang), np.sin(ang)
    u = np.einsum("gkd,gjd->gjk", xy, np.stack([cs, sn], axis=-1))
    v = np.einsum("gkd,gjd->gjk", xy, np.stack([-sn, cs], axis=-1))
    w, h = np.ptp(u, axis=2), np.ptp(v, axis=2)
    best = np.argmin(w * h, axis=1)
    r = np.arange(len(R))
    a, b = w[r, best], h[r, best]
    depth = np.ptp(np.einsum("gni,gi->gn", R.reshape(len(R), -1, 3) - c, vt[:, 2]), axis=1)
    return np.stack([np.maximum(a, b), np.minimum(a, b), depth], axis=1)


def _distance_keys(R: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pre-filter keys: the sorted pairwise corner distances ``(g, m)`` and a few of their
    order statistics ``(g, _N_KEYS)`` (for the k-d tree).

    Rigid motions and reflections keep them; moving every corner by at most ``tol`` changes
    each by at most ``2 tol``.
    """
    g = len(R)
    X = R.reshape(g, -1, 3)
    i, j = np.triu_indices(X.shape[1], 1)
    d = np.sort(np.linalg.norm(X[:, i] - X[:, j], axis=-1), axis=1)
    pick = np.unique(np.linspace(0, d.shape[1] - 1, _N_KEYS).round().astype(int))
    return d, d[:, pick]


def _relabellings(k: int) -> NDArray[np.int64]:
    """Every corner relabelling of a ``(2, k)`` ring pair kept by a congruence: cyclic shifts,
    reversal and top/bottom swap, as flat indices into ``2 k`` corners, ``(4 k, 2 k)``."""
    ring = np.arange(k)
    perms = []
    for swap in (False, True):
        for rev in (False, True):
            for s in range(k):
                r = np.roll(ring[::-1] if rev else ring, -s)
                bottom, top = (r + k, r) if swap else (r, r + k)
                perms.append(np.concatenate([bottom, top]))
    return np.asarray(perms, dtype=np.int64)


def _fit_error(A: NDArray[np.float64], B: NDArray[np.float64], mirror: bool) -> NDArray[np.float64]:
    """Largest corner distance after the best rigid fit of each ``B[i]`` onto each ``A[i]``.

    A, B : (q, m, 3) corresponding points.  Returns (q,) float64.  Without ``mirror`` the fit
    is a proper rotation (Kabsch with the determinant fixed); with it, also reflections.
    """
    a = A - A.mean(axis=1, keepdims=True)
    b = B - B.mean(axis=1, keepdims=True)
    H = np.einsum("qmi,qmj->qij", b, a)
    U, _, Vt = np.linalg.svd(H)
    if not mirror:
        d = np.sign(np.linalg.det(np.einsum("qij,qjk->qik", U, Vt)))
        d[d == 0] = 1.0
        U = U.copy()
        U[:, :, 2] *= d[:, None]
    Rot = np.einsum("qij,qjk->qik", U, Vt)
    moved = np.einsum("qmi,qij->qmj", b, Rot)
    return np.linalg.norm(moved - a, axis=-1).max(axis=1)


def _group(keys: NDArray[np.float64], radius: float, exact: Any) -> NDArray[np.int64]:
    """Greedy classes of ``g`` items: item ``i`` (ascending) founds a class of every unassigned
    item within ``radius`` of its key (L-infinity) for which ``exact(i, cand)`` holds."""
    from scipy.spatial import cKDTree

    g = len(keys)
    label = np.full(g, -1, dtype=np.int64)
    if g == 0:
        return label
    tree = cKDTree(keys)
    n = 0
    for i in range(g):
        if label[i] >= 0:
            continue
        cand = np.asarray(tree.query_ball_point(keys[i], radius, p=np.inf), dtype=np.int64)
        cand = cand[(label[cand] < 0) & (cand != i)]
        label[i] = n
        if len(cand):
            ok = exact(i, cand)
            label[cand[ok]] = n
        n += 1
    return label


def congruence_classes(
    panels: Sequence[Any], *, tol: float | None = None, mirror: bool = False
) -> CongruenceResult:
    """Group the panels of a kit into congruence classes.

    Parameters
    ----------
    panels : sequence of Panel
        ``V`` (bottom ring, top ring first), ``pattern_face``, ``kind``, ``area``.
    tol : float, optional
        Largest corner deviation inside a class, model units (default
        :data:`DEFAULT_TOL_FRACTION` x the median bottom edge).
    mirror : bool
        Also group panels that are mirror images of each other (black rectangles and flat
        white plates are their own mirror images up to a rigid flip, so this only matters
        for curved white panels).

    Returns
    -------
    CongruenceResult
    """
    rings = corner_rings(panels)
    kinds = np.array([p.kind for p in panels])
    sizes = np.array([r.shape[1] for r in rings], dtype=np.int64)
    if tol is None:
        edges = np.concatenate([np.linalg.norm(np.roll(r[0], -1, 0) - r[0], axis=1)
                                for r in rings]) if rings else np.ones(1)
        tol = DEFAULT_TOL_FRACTION * float(np.median(edges))
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"congruence tolerance must be > 0, got {tol!r}")
    raw: list[tuple[str, NDArray[np.int64]]] = []  # (kind, members)
    for kind in ("black", "white"):
        for k in np.unique(sizes[kinds == kind]):
            sel = np.flatnonzero((kinds == kind) & (sizes == k))
            R = np.stack([rings[i] for i in sel])
            label = _black_labels(R, tol) if kind == "black" else _white_labels(R, tol, mirror)
            for lab in range(int(label.max()) + 1 if len(label) else 0):
                raw.append((kind, sel[label == lab]))
    raw.sort(key=lambda t: (t[0] != "black", -len(t[1]), int(t[1][0])))
    classes: list[PanelClass] = []
    panel_class = np.full(len(panels), -1, dtype=np.int64)
    counter = {"black": 0, "white": 0}
    firsts = np.array([int(m[0]) for _, m in raw], dtype=np.int64)
    extent = np.zeros((len(raw), 3))
    for k in np.unique(sizes[firsts]) if len(raw) else []:
        sel = np.flatnonzero(sizes[firsts] == k)
        extent[sel] = _extents(np.stack([rings[int(firsts[j])] for j in sel]))
    for j, (kind, members) in enumerate(raw):
        counter[kind] += 1
        first = rings[int(members[0])]
        w = h = None
        if kind == "black" and first.shape[1] == 4:
            wa, ha = black_dimensions(first[None])
            w, h = float(wa[0]), float(ha[0])
        ids = np.array([panels[int(m)].id for m in members], dtype=np.int64)
        panel_class[members] = len(classes)
        classes.append(PanelClass(name=f"{kind[0].upper()}{counter[kind]}", kind=kind,
                                  members=ids, n_corners=int(first.shape[1]), width=w, height=h,
                                  area=float(panels[int(members[0])].area), extent=extent[j]))
    return CongruenceResult(panel_class=panel_class, classes=classes, tol=float(tol),
                            mirror=bool(mirror))


def _black_labels(R: NDArray[np.float64], tol: float) -> NDArray[np.int64]:
    """Classes of rectangles ``(g, 2, 4, 3)`` by width x height within ``tol``."""
    w, h = black_dimensions(R)
    thick = np.linalg.norm(R[:, 1] - R[:, 0], axis=-1).mean(axis=1)
    keys = np.stack([w, h, thick], axis=1)

    def exact(i: int, cand: NDArray[np.int64]) -> NDArray[np.bool_]:
        return np.all(np.abs(keys[cand] - keys[i]) <= tol, axis=1)

    return _group(keys, tol, exact)


def _white_labels(R: NDArray[np.float64], tol: float, mirror: bool) -> NDArray[np.int64]:
    """Classes of panels ``(g, 2, k, 3)`` congruent within ``tol`` (see the module docstring)."""
    g, _, k, _ = R.shape
    X = R.reshape(g, 2 * k, 3)
    full, keys = _distance_keys(R)
    perms = _relabellings(k)
    D = np.linalg.norm(X[:, :, None] - X[:, None], axis=-1)  # (g, 2k, 2k) corner distances

    def exact(i: int, cand: NDArray[np.int64]) -> NDArray[np.bool_]:
        ok = np.zeros(len(cand), dtype=bool)
        near = np.flatnonzero(np.abs(full[cand] - full[i]).max(axis=1) <= 2.0 * tol)
        if len(near) == 0:
            return ok
        # relabellings under which every corner distance matches within 2 tol (necessary)
        Dp = D[cand[near]][:, perms[:, :, None], perms[:, None, :]]  # (c, q, 2k, 2k)
        fits = np.abs(Dp - D[i]).max(axis=(2, 3)) <= 2.0 * tol
        c_idx, p_idx = np.nonzero(fits)
        if len(c_idx) == 0:
            return ok
        B = X[cand[near][c_idx][:, None], perms[p_idx]]  # (r, 2k, 3)
        A = np.broadcast_to(X[i], B.shape)
        good = _fit_error(A, B, mirror) <= tol
        ok[near[np.unique(c_idx[good])]] = True
        return ok

    return _group(keys, 2.0 * tol, exact)


def kit_classes(ctx: Any) -> CongruenceResult:
    """The congruence classes of a kit (a :class:`~checker_cad.fabrication.kit_context.KitContext`),
    computed once per kit, and recorded in its manifest.

    Options: ``congruence_tol`` (model units, default see :func:`congruence_classes`) and
    ``mirror``.  The manifest gets ``classes`` (count, dimensions and members of each class,
    and ``n_classes``) and every panel entry its ``class`` name (manifest.csv's column).
    """
    def compute() -> CongruenceResult:
        result = congruence_classes(ctx.panels, tol=ctx.option("congruence_tol"),
                                    mirror=bool(ctx.option("mirror", False)))
        ctx.manifest["classes"] = result.to_json()
        for entry, name in zip(ctx.manifest.get("panels", []), result.names()):
            entry["class"] = name
        return result

    return ctx.cached("classes", compute)

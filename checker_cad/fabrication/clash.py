"""Clash check: no two neighbouring panels of a kit may overlap.

Neighbours are panels sharing a pattern vertex (edge and corner neighbours).  Every pair is
first tested for a **separating face plane** (vectorised over all pairs): a face plane of one
panel that has its own panel on the inner side and the other panel on the outer side (both
within ``tol`` model units) proves they are apart, for any shapes.  The pairs left are
intersected with manifold3d; overlaps larger than ``volume_tol`` are clashes.

>>> report = find_clashes(panels)  # doctest: +SKIP
>>> report.pairs  # doctest: +SKIP
[(3, 17, 0.0021)]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError

__all__ = ["CLASH_DROP_FRACTION", "ClashReport", "check_clashes", "drop_clashing",
           "find_clashes", "neighbour_pairs"]


@dataclass(frozen=True)
class ClashReport:
    """What :func:`find_clashes` found.

    Attributes
    ----------
    n_pairs : int
        Neighbouring pairs checked.
    n_boolean : int
        Pairs without a separating face plane, intersected with manifold3d.
    pairs : list of (int, int, float)
        ``(id_a, id_b, overlap volume)`` of every clash, largest first.
    max_overlap : float
        Largest intersection volume of any pair (0 when all were separated).
    tol, volume_tol : float
    """

    n_pairs: int
    n_boolean: int
    pairs: list = field(default_factory=list)
    max_overlap: float = 0.0
    tol: float = 0.0
    volume_tol: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.pairs

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "n_pairs": self.n_pairs, "n_boolean": self.n_boolean,
                "n_clashes": len(self.pairs), "max_overlap": self.max_overlap,
                "tol": self.tol, "volume_tol": self.volume_tol,
                "clashes": [[a, b, v] for a, b, v in self.pairs[:100]]}


def neighbour_pairs(panels: Sequence[Any]) -> NDArray[np.int64]:
    """Index pairs ``(q, 2)`` (``i < j``, positions in ``panels``) of panels sharing a pattern
    vertex."""
    vid = np.concatenate([np.asarray(p.pattern_face) for p in panels])
    own = np.repeat(np.arange(len(panels)), [len(p.pattern_face) for p in panels])
    order = np.lexsort((own, vid))
    vid, own = vid[order], own[order]
    out = []
    counts = np.bincount(vid) if len(vid) else np.zeros(0, int)
    for off in range(1, int(counts.max()) if len(counts) else 1):
        same = vid[off:] == vid[:-off]
        out.append(np.stack([own[:-off][same], own[off:][same]], axis=1))
    if not out:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(np.concatenate(out), axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0)


def _padded(panels: Sequence[Any]) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Vertices ``(n, vmax, 3)`` (padded by repeating the first), triangle planes
    ``(n, tmax, 4)`` (unit normal, offset; padding planes never separate) and masks."""
    n = len(panels)
    vmax = max(len(p.V) for p in panels)
    tmax = max(len(p.F) for p in panels)
    V = np.zeros((n, vmax, 3))
    planes = np.zeros((n, tmax, 4))
    planes[:, :, 3] = -np.inf  # n . x - d <= ... : padding rows separate nothing
    tvalid = np.zeros((n, tmax), dtype=bool)
    shapes: dict[tuple[int, int], list[int]] = {}
    for i, p in enumerate(panels):  # panels of one shape at once
        shapes.setdefault((len(p.V), len(p.F)), []).append(i)
    for (nv, nt), members in shapes.items():
        rows = np.asarray(members)
        Vg = np.stack([np.asarray(panels[i].V, dtype=np.float64) for i in members])  # (g,nv,3)
        Fg = np.stack([np.asarray(panels[i].F, dtype=np.int64) for i in members])    # (g, nt, 3)
        V[rows, :nv] = Vg
        V[rows, nv:] = Vg[:, :1]
        T = Vg[np.arange(len(members))[:, None, None], Fg]  # (g, nt, 3, 3)
        nrm = np.cross(T[:, :, 1] - T[:, :, 0], T[:, :, 2] - T[:, :, 0])
        nrm /= np.maximum(np.linalg.norm(nrm, axis=2, keepdims=True), 1e-300)
        planes[rows, :nt, :3] = nrm
        planes[rows, :nt, 3] = np.einsum("gti,gti->gt", nrm, T[:, :, 0])
        tvalid[rows, :nt] = True
    return V, planes, tvalid, np.array([len(p.V) for p in panels])


def _separated(V: NDArray, planes: NDArray, tvalid: NDArray, a: NDArray, b: NDArray,
               tol: float) -> NDArray[np.bool_]:
    """Whether a face plane of panel ``a[q]`` separates it from panel ``b[q]`` ``(q,)``."""
    out = np.zeros(len(a), dtype=bool)
    for lo in range(0, len(a), 4096):  # bounded memory: (chunk, tmax, vmax)
        A, B = a[lo:lo + 4096], b[lo:lo + 4096]
        pl = planes[A]
        own = np.einsum("qti,qvi->qtv", pl[..., :3], V[A]) - pl[..., 3:4]
        other = np.einsum("qti,qvi->qtv", pl[..., :3], V[B]) - pl[..., 3:4]
        supporting = own.max(axis=2) <= tol
        outside = other.min(axis=2) >= -tol
        out[lo:lo + 4096] = np.any(supporting & outside & tvalid[A], axis=1)
    return out


def find_clashes(panels: Sequence[Any], *, tol: float | None = None,
                 volume_tol: float | None = None) -> ClashReport:
    """Overlaps between neighbouring panels.

    Parameters
    ----------
    panels : sequence of Panel
    tol : float, optional
        Distance tolerance of the separating-plane test (default ``1e-9 x`` the kit size).
    volume_tol : float, optional
        Overlaps up to this volume are accepted (default ``1e-6 x`` the median panel volume).

    Returns
    -------
    ClashReport
    """
    import manifold3d

    if not panels:
        return ClashReport(0, 0)
    allV = np.concatenate([p.V for p in panels])
    size = float(np.ptp(allV, axis=0).max())
    tol = 1e-9 * size if tol is None else float(tol)
    if volume_tol is None:
        volume_tol = 1e-6 * float(np.median([p.volume for p in panels]))
    pairs = neighbour_pairs(panels)
    V, planes, tvalid, _ = _padded(panels)
    a, b = pairs[:, 0], pairs[:, 1]
    apart = _separated(V, planes, tvalid, a, b, tol)
    rest = np.flatnonzero(~apart)
    apart[rest] = _separated(V, planes, tvalid, b[rest], a[rest], tol)
    todo = pairs[~apart]
    centre = allV.mean(axis=0)
    solids: dict[int, Any] = {}

    def solid(i: int) -> Any:
        if i not in solids:
            p = panels[i]
            mesh = manifold3d.Mesh64(np.ascontiguousarray(p.V - centre, dtype=np.float64),
                                     np.ascontiguousarray(p.F, dtype=np.uint64))
            solids[i] = manifold3d.Manifold(mesh)
        return solids[i]

    found, worst = [], 0.0
    for i, j in todo.tolist():
        vol = float((solid(i) ^ solid(j)).volume())
        worst = max(worst, vol)
        if vol > volume_tol:
            found.append((int(panels[i].id), int(panels[j].id), vol))
    found.sort(key=lambda t: -t[2])
    return ClashReport(n_pairs=len(pairs), n_boolean=len(todo), pairs=found, max_overlap=worst,
                       tol=tol, volume_tol=float(volume_tol))


def check_clashes(panels: Sequence[Any], **kwargs: Any) -> ClashReport:
    """:func:`find_clashes`, raising when any pair overlaps.

    Raises
    ------
    ExportError
        Naming the clashing panel ids (``clashes`` attribute: the pairs).
    """
    report = find_clashes(panels, **kwargs)
    if not report.ok:
        shown = ", ".join(f"{a}-{b} ({v:.3g})" for a, b, v in report.pairs[:10])
        more = f" and {len(report.pairs) - 10} more" if len(report.pairs) > 10 else ""
        err = ExportError(
            f"{len(report.pairs)} pair(s) of neighbouring panels overlap: {shown}{more} "
            "(panel ids, overlap volume); use a larger --gap, thinner panels, --joint mitre, "
            "or a smoother control mesh")
        err.clashes = report.pairs  # type: ignore[attr-defined]
        raise err
    return report


#: a kit whose clashing pairs are at most this fraction of its panels (and at most
#: :data:`MAX_CLASH_DROPS`) is made without the smaller panel of each pair, named; more
#: clashes are an error (the pattern, not a few slivers, is at fault)
CLASH_DROP_FRACTION = 0.02
MAX_CLASH_DROPS = 50
#: rounds of dropping (a dropped panel's neighbours are checked again)
CLASH_DROP_ROUNDS = 3


def drop_clashing(panels: Sequence[Any], **kwargs: Any) -> tuple[list[Any], dict[str, Any]]:
    """The panels without the smaller panel of each clashing pair, when there are few.

    A sliver of a pattern that is not converged (a planar run stopped at its iteration limit
    on a filleted box) may overlap its neighbour by a fraction of a panel: the kit is then
    made without it, and it is named (``dropped``) rather than refusing the whole kit.

    Parameters
    ----------
    panels : sequence of Panel
    **kwargs
        :func:`find_clashes`'s ``tol`` and ``volume_tol``.

    Returns
    -------
    panels : list of Panel
        The kept panels (ids unchanged).
    info : dict
        The last clash report's JSON, with ``dropped``: ``{"id", "overlaps", "volume",
        "reason"}`` per panel left out.

    Raises
    ------
    ExportError
        More clashes than :data:`CLASH_DROP_FRACTION` of the panels, or clashes left after
        :data:`CLASH_DROP_ROUNDS` rounds (the panel ids named, as :func:`check_clashes`).
    """
    kept = list(panels)
    limit = min(MAX_CLASH_DROPS, max(1, int(CLASH_DROP_FRACTION * len(kept))))
    dropped: list[dict[str, Any]] = []
    for _ in range(CLASH_DROP_ROUNDS):
        report = find_clashes(kept, **kwargs)
        if report.ok or len(dropped) + len(report.pairs) > limit:
            break
        volume = {int(p.id): float(p.volume) for p in kept}
        gone: set[int] = set()
        for a, b, v in report.pairs:
            if a in gone or b in gone:
                continue
            victim, other = (a, b) if volume[a] <= volume[b] else (b, a)
            gone.add(victim)
            dropped.append({"id": victim, "overlaps": other, "volume": v,
                            "reason": f"overlaps panel {other} by {v:.3g} (cubed units)"})
        kept = [p for p in kept if int(p.id) not in gone]
    else:
        report = find_clashes(kept, **kwargs)
    if not report.ok:
        check_clashes(kept, **kwargs)  # raises, naming the pairs
    info = report.to_json()
    info["dropped"] = dropped
    return kept, info

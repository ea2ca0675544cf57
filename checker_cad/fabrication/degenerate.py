"""Degenerate pattern faces, found and cleaned before thickening (issue 15).

A boundary white face closes its fan of edge points through its control vertex. On a
straight stretch of the boundary that vertex lies on the segment between its two edge
points (a *collinear* corner), at a boundary vertex of valence 2 on a straight edge the
whole face is such a segment (zero area), and where the control quad at a 180-degree
surface corner turns reflex the face folds onto its black neighbour. Such faces give
panels of zero or negative volume, or panels that overlap their neighbours.

:func:`clean_faces` removes the coincident and collinear corners of the boundary white faces
(the polygon keeps its shape) and drops those left with fewer than three corners, no area,
or an area turned against the pattern's normals (folded), and those standing edge-on to the
surface (:data:`EDGE_ON_DEG`). Black faces and interior white
faces are left as they are (a degenerate one is a defect of the pattern: the kit names it). Panel ids stay those of the pattern (black ``0 .. m - 1``,
then white); the dropped ones are named in the manifest (``degenerate``).

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["COLLINEAR_TOL", "EDGE_ON_DEG", "MIN_AREA_FRACTION", "FaceCleanup", "clean_faces"]

#: a corner whose two edges turn by less than this sine (relative) is straight: removed
COLLINEAR_TOL = 1e-6
#: a face whose area along its normals is below this fraction of the mean black-face area
#: (or negative: folded) is dropped
MIN_AREA_FRACTION = 1e-6
#: a boundary white face whose plane stands more than this many degrees off the surface (its
#: area along the normals under cos of it times its own area) is dropped as edge-on: it covers
#: next to nothing of the surface, and thickened along the normals it gives a panel of no or
#: negative volume. Measured on a 3 x 2 m wave at edge 150: the white triangles of boundary
#: vertices in one quad on its sides stood 85-89 deg off (5 read inside out, 8 folded), every
#: other white face within 0.5 deg
EDGE_ON_DEG = 80.0


@dataclass(frozen=True)
class FaceCleanup:
    """What :func:`clean_faces` changed.

    Attributes
    ----------
    pattern : Pattern
        The pattern without the dropped faces and the removed corners.
    black_ids, white_ids : (m,) int64 and (w',) int64
        Panel id (in the input pattern's numbering) of every face kept.
    dropped : list of dict
        ``{"id", "kind", "reason", "area"}`` per dropped face.
    simplified : list of int
        Panel ids of the faces whose coincident / collinear corners were removed.
    """

    pattern: Any
    black_ids: NDArray[np.int64]
    white_ids: NDArray[np.int64]
    dropped: list[dict[str, Any]] = field(default_factory=list)
    simplified: list[int] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return bool(self.dropped or self.simplified)

    def to_json(self) -> dict[str, Any]:
        return {"n_dropped": len(self.dropped), "dropped": list(self.dropped),
                "n_simplified": len(self.simplified), "simplified": list(self.simplified)}

    def panel_id(self, is_black: bool, index: int) -> int:
        """The input pattern's panel id of face ``index`` of the cleaned pattern."""
        return int((self.black_ids if is_black else self.white_ids)[index])


def _essential_corners(Q: NDArray[np.float64], scale: float) -> NDArray[np.int64]:
    """Positions of the corners of polygon ``Q (k, 3)`` that are neither coincident with the
    previous kept corner nor on the straight segment between their neighbours."""
    keep = list(range(len(Q)))
    changed = True
    while changed and len(keep) >= 3:
        changed = False
        for pos in range(len(keep)):
            a, b, c = Q[keep[pos - 1]], Q[keep[pos]], Q[keep[(pos + 1) % len(keep)]]
            u, v = b - a, c - b
            lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
            coincident = lu <= COLLINEAR_TOL * scale
            straight = (lu > 0 and lv > 0 and float(u @ v) > 0
                        and float(np.linalg.norm(np.cross(u, v))) <= COLLINEAR_TOL * lu * lv)
            if coincident or straight:
                del keep[pos]
                changed = True
                break
    return np.asarray(keep, dtype=np.int64)


def _suspect_white(P: NDArray[np.float64], white: list[Any], scale: float) -> NDArray[np.bool_]:
    """(w,) bool: the white faces with a coincident or straight corner (vectorised by size;
    only these go through :func:`_essential_corners`)."""
    sizes = np.array([len(w) for w in white], dtype=np.int64)
    out = np.zeros(len(white), dtype=bool)
    for k in np.unique(sizes):
        sel = np.flatnonzero(sizes == k)
        Q = P[np.stack([np.asarray(white[i], dtype=np.int64) for i in sel])]  # (g, k, 3)
        u = Q - np.roll(Q, 1, axis=1)
        v = np.roll(Q, -1, axis=1) - Q
        lu, lv = np.linalg.norm(u, axis=2), np.linalg.norm(v, axis=2)
        sine = np.linalg.norm(np.cross(u, v), axis=2)
        bad = (lu <= COLLINEAR_TOL * scale) | ((np.einsum("gki,gki->gk", u, v) > 0)
                                                & (sine <= COLLINEAR_TOL * lu * lv))
        out[sel] = bad.any(axis=1) | (k < 3)
    return out


def _on_boundary(B: NDArray[np.int64], white: list[Any], n_p: int) -> NDArray[np.bool_]:
    """(w,) bool: the white faces with an edge no other face shares (on the boundary)."""
    faces = [*B, *[np.asarray(w, dtype=np.int64) for w in white]]
    a = np.concatenate(faces) if faces else np.zeros(0, np.int64)
    b = np.concatenate([np.roll(f, -1) for f in faces]) if faces else a
    keys = np.minimum(a, b) * n_p + np.maximum(a, b)
    uniq, inv, count = np.unique(keys, return_inverse=True, return_counts=True)
    free = count[inv] == 1
    owner = np.repeat(np.arange(len(faces)), [len(f) for f in faces])
    out = np.zeros(len(faces), dtype=bool)
    np.logical_or.at(out, owner, free)
    return out[len(B):]


_EDGE_ON_COS = float(np.cos(np.radians(EDGE_ON_DEG)))


def _vector_area(Q: NDArray[np.float64]) -> float:
    """The length of the polygon's vector area (its area when planar)."""
    return float(np.linalg.norm(0.5 * np.cross(Q, np.roll(Q, -1, axis=0)).sum(axis=0)))


def _oriented_area(Q: NDArray[np.float64], N: NDArray[np.float64]) -> float:
    """The polygon's vector area along the mean of its corner normals."""
    A = 0.5 * np.cross(Q, np.roll(Q, -1, axis=0)).sum(axis=0)
    n = N.sum(axis=0)
    return float(A @ (n / max(float(np.linalg.norm(n)), 1e-300)))


def clean_faces(pattern: Any, normals: NDArray[np.float64]) -> FaceCleanup:
    """Remove coincident / collinear corners of the boundary white faces, drop those with no
    or folded area.

    Parameters
    ----------
    pattern : Pattern
        ``vertices (p, 3)``, ``black (m, 4)``, ``white`` (list of ``(s,)``).
    normals : (p, 3) float64
        Unit normals at the pattern vertices (consistently oriented).

    Returns
    -------
    FaceCleanup
        The input pattern itself when nothing changed.
    """
    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    B = np.asarray(pattern.black, dtype=np.int64).reshape(-1, 4)
    n_black = len(B)
    if n_black:
        e = np.linalg.norm(P[np.roll(B, -1, axis=1)] - P[B], axis=2)
        scale = float(e.mean())
        bA = 0.5 * np.linalg.norm(np.cross(P[B[:, 1]] - P[B[:, 0]], P[B[:, 3]] - P[B[:, 0]]), axis=1)
        min_area = MIN_AREA_FRACTION * float(bA.mean())
    else:
        scale, min_area = float(np.ptp(P, axis=0).max() or 1.0), 0.0
    dropped: list[dict[str, Any]] = []
    simplified: list[int] = []
    boundary = _on_boundary(B, pattern.white, len(P))
    suspect = _suspect_white(P, pattern.white, scale)
    white, keep_white = [], []
    for i, f in enumerate(pattern.white):
        f = np.asarray(f, dtype=np.int64)
        pid = n_black + i
        if not boundary[i]:
            white.append(f)
            keep_white.append(i)
            continue
        g = f[_essential_corners(P[f], scale)] if suspect[i] else f
        area = _oriented_area(P[g], N[g]) if len(g) >= 3 else 0.0
        edge_on = len(g) >= 3 and area > min_area and area < _EDGE_ON_COS * _vector_area(P[g])
        if len(g) < 3 or area <= min_area or edge_on:
            why = "collinear corners" if len(g) < 3 else (
                "folded" if area < 0 else f"edge-on (over {EDGE_ON_DEG:g} deg off the surface)"
                if edge_on else "no area")
            dropped.append({"id": pid, "kind": "white", "area": float(area), "reason": why})
            continue
        if len(g) < len(f):
            simplified.append(pid)
        white.append(g)
        keep_white.append(i)
    kb = np.arange(n_black)
    kw = np.asarray(keep_white, dtype=np.int64)
    if not dropped and not simplified:
        return FaceCleanup(pattern, kb, n_black + np.arange(len(pattern.white)))
    wv = np.asarray(pattern.white_vertex, dtype=np.int64)
    cleaned = replace(pattern, white=white,
                      white_vertex=wv[kw] if len(wv) == len(pattern.white) else wv)
    return FaceCleanup(cleaned, kb, n_black + kw, dropped, simplified)

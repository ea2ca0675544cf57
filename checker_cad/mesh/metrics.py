"""Quality measures of control meshes and checkerboard patterns.

All measures are independent of how the pattern was made: they read only positions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.geometry import diagonal_abs_cos
from checker_cad.mesh.pattern import Pattern
from checker_cad.mesh.quadmesh import QuadMesh

__all__ = [
    "PatternMetrics",
    "pattern_metrics",
    "black_corner_angles",
    "black_angle_deviation",
    "black_aspect_ratio",
    "white_planarity",
    "diagonal_angle_error_deg",
    "diagonal_abs_cos",
]


def black_corner_angles(P: NDArray[np.float64], black: NDArray[np.int64]) -> NDArray[np.float64]:
    """Corner angles of quads, in degrees, computed as ``atan2(|u x w|, u . w)``.

    Parameters
    ----------
    P : (p, 3) float64
    black : (m, 4) int64

    Returns
    -------
    angles : (m, 4) float64
        Angle at corner ``k`` between the edges to corners ``k - 1`` and ``k + 1``.
    """
    Q = P[black]  # (m, 4, 3)
    u = np.roll(Q, 1, axis=1) - Q
    w = np.roll(Q, -1, axis=1) - Q
    cr = np.linalg.norm(np.cross(u, w), axis=2)
    dt = np.einsum("mkj,mkj->mk", u, w)
    return np.degrees(np.arctan2(cr, dt))


def black_angle_deviation(P: NDArray[np.float64], black: NDArray[np.int64]) -> NDArray[np.float64]:
    """(m,) float64 largest ``|angle - 90|`` over the four corners, in degrees."""
    return np.abs(black_corner_angles(P, black) - 90.0).max(axis=1)


def black_aspect_ratio(P: NDArray[np.float64], black: NDArray[np.int64]) -> NDArray[np.float64]:
    """(m,) float64 long side over short side (mean of opposite sides), ``>= 1``."""
    Q = P[black]
    s = np.linalg.norm(np.roll(Q, -1, axis=1) - Q, axis=2)  # (m, 4)
    a = 0.5 * (s[:, 0] + s[:, 2])
    b = 0.5 * (s[:, 1] + s[:, 3])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lo > 0, hi / lo, np.inf)


def white_planarity(
    P: NDArray[np.float64], faces: Sequence[NDArray[np.int64]], *, scale: float | None = None
) -> NDArray[np.float64]:
    """Planarity defect of polygons.

    The defect is the largest distance of a face's corners from their least-squares plane
    (through the centroid, normal = smallest singular vector), divided by ``scale`` if given,
    else by that face's mean edge length. Triangles have defect 0.

    Parameters
    ----------
    P : (p, 3) float64
    faces : sequence of (s,) int64
    scale : float, optional

    Returns
    -------
    d : (len(faces),) float64
    """
    out = np.zeros(len(faces), dtype=np.float64)
    if not len(faces):
        return out
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
    for s in np.unique(sizes):
        if s < 4:
            continue
        idx = np.flatnonzero(sizes == s)
        Fs = np.stack([faces[i] for i in idx])
        Q = P[Fs]  # (k, s, 3)
        C = Q - Q.mean(axis=1, keepdims=True)
        _, _, vt = np.linalg.svd(C, full_matrices=False)
        nrm = vt[:, -1, :]  # (k, 3)
        dist = np.abs(np.einsum("ksj,kj->ks", C, nrm)).max(axis=1)
        if scale is None:
            el = np.linalg.norm(np.roll(Q, -1, axis=1) - Q, axis=2).mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                out[idx] = np.where(el > 0, dist / el, 0.0)
        else:
            out[idx] = dist / scale
    return out


def diagonal_angle_error_deg(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """(m,) float64 ``90 - angle`` between the diagonals of each quad, in degrees."""
    return np.degrees(np.arcsin(np.clip(diagonal_abs_cos(V, F), 0.0, 1.0)))


@dataclass(frozen=True)
class PatternMetrics:
    """Summary of a pattern's quality.

    Attributes
    ----------
    n_black, n_white : int
    max_angle_dev_deg : float
        Largest deviation of a black corner angle from 90 degrees.
    mean_angle_dev_deg : float
    aspect_min, aspect_max : float
        Range of black aspect ratios (long / short side).
    max_white_planarity : float
        Largest white-face planarity defect (per-face mean edge length units), all faces.
    max_white_quad_planarity : float
        The same over white quads only (the faces a planarity constraint applies to).
    max_abs_cos : float or None
        Largest ``|cos|`` between control-quad diagonals, if the control mesh was given.
    max_diagonal_angle_error_deg : float or None
        The same as an angle, ``90 - angle``.
    """

    n_black: int
    n_white: int
    max_angle_dev_deg: float
    mean_angle_dev_deg: float
    aspect_min: float
    aspect_max: float
    max_white_planarity: float
    max_white_quad_planarity: float
    max_abs_cos: float | None = None
    max_diagonal_angle_error_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the figures."""
        return {k: (None if v is None else (int(v) if isinstance(v, (int, np.integer)) else float(v)))
                for k, v in asdict(self).items()}


def pattern_metrics(pattern: Pattern, mesh: QuadMesh | None = None) -> PatternMetrics:
    """Measure a pattern (and optionally its control mesh).

    Parameters
    ----------
    pattern : Pattern
    mesh : QuadMesh, optional
        The control mesh, for the diagonal ``|cos|``.

    Returns
    -------
    PatternMetrics
    """
    P = pattern.vertices
    dev = black_angle_deviation(P, pattern.black) if pattern.n_black else np.zeros(1)
    asp = black_aspect_ratio(P, pattern.black) if pattern.n_black else np.ones(1)
    pl = white_planarity(P, pattern.white)
    quad = np.fromiter((len(w) == 4 for w in pattern.white), dtype=bool, count=len(pattern.white))
    mac = None
    mae = None
    if mesh is not None:
        c = diagonal_abs_cos(mesh.V, mesh.F)
        mac = float(np.nanmax(c))
        mae = float(np.degrees(np.arcsin(min(mac, 1.0))))
    return PatternMetrics(
        n_black=pattern.n_black,
        n_white=pattern.n_white,
        max_angle_dev_deg=float(dev.max()),
        mean_angle_dev_deg=float(dev.mean()),
        aspect_min=float(asp.min()),
        aspect_max=float(asp.max()),
        max_white_planarity=float(pl.max()) if pl.size else 0.0,
        max_white_quad_planarity=float(pl[quad].max()) if np.any(quad) else 0.0,
        max_abs_cos=mac,
        max_diagonal_angle_error_deg=mae,
    )

"""Lift a planar checkerboard control mesh onto a surface, keeping rectangle shapes (Sec. 6.4).

The planar control mesh (a rhombic grid from :func:`rhombic_grid`, or the 2D tiler's
``TilingResult.control_mesh()``) is placed on an untrimmed face through its UV
parameterisation (arc-length scaled, so sizes are kept roughly along the iso-curves), and
then optimised with

* E_orth (black faces stay rectangles),
* E_ratio per quad, the target being the quad's own planar diagonal ratio: every rectangle
  *type* keeps its aspect ratio while its size (scale) is free -- a discrete conformal map
  (paper Sec. 3.2 a),
* closeness to the surface through the B-rep projector.

CAD libraries are imported lazily.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from checker_cad.errors import CadInputError

__all__ = ["LiftResult", "rhombic_grid", "planar_control_mesh", "diagonal_ratios", "place_on_face", "lift_pattern"]

log = logging.getLogger("checker_cad.adapters.lift")


@dataclass(frozen=True)
class LiftResult:
    """Outcome of :func:`lift_pattern`.

    Attributes
    ----------
    mesh : QuadMesh
        The lifted, optimised control mesh.
    initial : QuadMesh
        The control mesh as first placed on the surface (before optimisation).
    planar : QuadMesh
        The planar input control mesh.
    ratios : (m,) float64
        Target diagonal ratio per quad (from the planar mesh).
    types : (m,) int64
        Rectangle type of each quad (quads whose planar rectangles have the same shape,
        ratio ``r`` or ``1 / r``, share a type).
    result : OptimizeResult
    pattern : Pattern
    metrics : PatternMetrics
    max_ratio_error : float
        Largest relative error of a lifted quad's diagonal ratio.
    max_distance, max_distance_rel : float
        Largest distance of a control vertex to the surface (absolute; / bbox diagonal).
    scale_range : (float, float)
        Smallest and largest size change of a rectangle (lifted / planar diagonal length).
    seconds : float
    """

    mesh: Any
    initial: Any
    planar: Any
    ratios: np.ndarray
    types: np.ndarray
    result: Any
    pattern: Any
    metrics: Any
    max_ratio_error: float
    max_distance: float
    max_distance_rel: float
    scale_range: tuple[float, float]
    seconds: float

    def summary(self) -> str:
        return (
            f"lifted {self.mesh.n_faces} quads ({len(np.unique(self.types))} rectangle types): "
            f"{self.result.message}; max ratio error {self.max_ratio_error:.2e}, max black angle "
            f"error {self.metrics.max_angle_dev_deg:.2e} deg, distance {self.max_distance_rel:.2e} x bbox, "
            f"scales {self.scale_range[0]:.3g}..{self.scale_range[1]:.3g}"
        )


def rhombic_grid(
    n_u: int,
    n_v: int,
    *,
    angles_deg: Sequence[float] = (60.0, 90.0),
    row_angle_deg: float = 120.0,
    size: float = 1.0,
) -> Any:
    """A planar quad grid of rhombi with several rhombus types.

    Column ``i`` uses the edge direction at angle ``angles_deg[i % len(angles_deg)]`` and every
    row the direction at ``row_angle_deg``; all edges have length ``size``, so every quad is a
    rhombus (orthogonal diagonals) whose shape depends on its column's angle.

    Parameters
    ----------
    n_u, n_v : int
        Quads along the two directions (>= 1).
    angles_deg : sequence of float
        Column edge directions, measured from the x axis, cycled over the columns.
    row_angle_deg : float
        Direction of the row edges; each ``|row_angle - angle|`` must lie in (0, 180).
    size : float
        Edge length.

    Returns
    -------
    QuadMesh
        ``V ((n_u + 1) (n_v + 1), 3)`` with z = 0, counter-clockwise quads.
    """
    from checker_cad.mesh import QuadMesh

    if n_u < 1 or n_v < 1:
        raise ValueError(f"rhombic_grid needs n_u, n_v >= 1, got {n_u}, {n_v}")
    a = np.radians(np.asarray(angles_deg, dtype=float))[np.arange(n_u) % len(angles_deg)]
    b = np.radians(float(row_angle_deg))
    turn = np.degrees(b - a)
    if np.any((turn <= 0) | (turn >= 180)):
        raise ValueError("every row direction must turn counter-clockwise from the column directions by 0..180 deg")
    cols = size * np.stack([np.cos(a), np.sin(a)], axis=1)
    x = np.concatenate([[[0.0, 0.0]], np.cumsum(cols, axis=0)])  # (n_u + 1, 2)
    row = size * np.array([np.cos(b), np.sin(b)])
    P = x[:, None, :] + np.arange(n_v + 1)[None, :, None] * row[None, None, :]
    V = np.zeros(((n_u + 1) * (n_v + 1), 3))
    V[:, :2] = P.reshape(-1, 2)
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="ij")
    vid = lambda ii, jj: (ii * (n_v + 1) + jj).ravel()  # noqa: E731
    F = np.stack([vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)], axis=1)
    return QuadMesh(V, F)


def planar_control_mesh(source: Any) -> Any:
    """A planar :class:`QuadMesh` from a QuadMesh, ``(V, F)``, or a 2D ``TilingResult``.

    Triangle tiles of a tiling are dropped (they carry no rectangle), unused vertices too.
    """
    from checker_cad.mesh import QuadMesh

    if hasattr(source, "control_mesh"):
        V, F, _ = source.control_mesh()
    elif isinstance(source, tuple) and len(source) == 2:
        V, F = source
    else:
        V, F = source.V, source.F
    V = np.asarray(V, dtype=np.float64)
    if V.shape[1] == 2:
        V = np.column_stack([V, np.zeros(len(V))])
    F = np.asarray(F, dtype=np.int64)
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    V, F = V[used], remap[F]
    if np.ptp(V[:, 2]) > 1e-9 * max(np.ptp(V[:, :2]), 1e-300):
        raise CadInputError("the control mesh to lift is not planar (z varies): pass a 2D mesh in the xy plane")
    # counter-clockwise in the plane so that the lifted normals follow the surface's
    P = V[F]
    d1, d2 = P[:, 2, :2] - P[:, 0, :2], P[:, 3, :2] - P[:, 1, :2]
    area = 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    if area.sum() < 0:
        F = F[:, ::-1].copy()
    return QuadMesh(V, F)


def diagonal_ratios(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m,) ratios ``|v0 - v2| / |v1 - v3|`` of the quads' diagonals."""
    return np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1) / np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)


def _arc_table(face_model: Any, along_u: bool, n: int = 257) -> tuple[np.ndarray, np.ndarray]:
    u0, u1, v0, v1 = face_model.bounds
    t = np.linspace(u0, u1, n) if along_u else np.linspace(v0, v1, n)
    other = np.full(n, 0.5 * (v0 + v1) if along_u else 0.5 * (u0 + u1))
    P, _ = face_model.evaluate_exact(t, other, with_normal=False) if along_u else face_model.evaluate_exact(other, t, with_normal=False)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    return s, t


def place_on_face(planar: Any, face: Any, *, margin: float = 0.05, projector: Any = None) -> Any:
    """Map a planar control mesh onto an untrimmed face through arc-length scaled UV.

    The mesh's bounding box is scaled uniformly to fit the face's mid iso-curve lengths
    (less ``margin`` on each side) and centred; x follows u and y follows v.

    Returns
    -------
    QuadMesh
        Same topology, vertices on the face.
    """
    from checker_cad.adapters.projector import BrepProjector

    proj = projector if projector is not None else BrepProjector(face)
    if len(proj.faces) != 1:
        raise CadInputError(f"lifting needs one untrimmed face, the shape has {len(proj.faces)}")
    fm = proj.faces[0]
    su, tu = _arc_table(fm, True)
    sv, tv = _arc_table(fm, False)
    V = planar.V
    lo, hi = V[:, :2].min(axis=0), V[:, :2].max(axis=0)
    ext = np.maximum(hi - lo, 1e-300)
    scale = (1.0 - 2.0 * margin) * min(su[-1] / ext[0], sv[-1] / ext[1])
    xu = 0.5 * su[-1] + scale * (V[:, 0] - 0.5 * (lo[0] + hi[0]))
    yv = 0.5 * sv[-1] + scale * (V[:, 1] - 0.5 * (lo[1] + hi[1]))
    u = np.interp(xu, su, tu)
    v = np.interp(yv, sv, tv)
    X, _ = fm.evaluate_exact(u, v, with_normal=False)
    from checker_cad.mesh.cleanup import orient_like

    return orient_like(planar.copy(V=X), proj)


def lift_pattern(
    planar_source: Any,
    face: Any,
    *,
    margin: float = 0.05,
    ratio_weight: float = 1.0,
    close: float = 1.0,
    planar: float = 0.0,
    lam: float = 0.5,
    max_iter: int = 300,
    **optimizer_kwargs: Any,
) -> LiftResult:
    """Map a planar control mesh onto a surface keeping each rectangle type's aspect ratio.

    Parameters
    ----------
    planar_source : QuadMesh, (V, F) or TilingResult
        The 2D control mesh (e.g. :func:`rhombic_grid`, or a rhombic tiling).
    face : build123d / cadquery / OCP face (untrimmed)
    margin : float
        Fraction of the face left free on each side.
    ratio_weight : float
        Weight of E_ratio (a hard term).
    close : float
        Weight of closeness to the surface.
    planar : float
        Weight of E_plan (planar white quads) if wanted as well.
    lam : float
        Pattern parameter.
    max_iter : int
    **optimizer_kwargs
        Passed to :func:`checker_cad.solve.optimize`.

    Returns
    -------
    LiftResult
    """
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics
    from checker_cad.solve import optimize

    t0 = time.perf_counter()
    flat = planar_control_mesh(planar_source)
    ratios = diagonal_ratios(flat.V, flat.F)
    # a type is a rectangle shape: ratios r and 1/r are the same rectangle turned
    _, types = np.unique(np.round(np.maximum(ratios, 1.0 / ratios), 9), return_inverse=True)
    proj = BrepProjector(face)
    init = place_on_face(flat, face, margin=margin, projector=proj)
    kw = dict(optimizer_kwargs)
    if planar:
        kw["planar"] = float(planar)
    res = optimize(
        init, ratio=ratios, ratio_weight=ratio_weight, reference=proj, close=close,
        max_iter=max_iter, face_types=types, **kw,
    )
    mesh = res.mesh if res.mesh is not None else init.copy(V=res.V)
    got = diagonal_ratios(mesh.V, mesh.F)
    ratio_err = float(np.max(np.abs(got - ratios) / ratios))
    d = proj.distance(mesh.V)
    size0 = np.linalg.norm(flat.V[flat.F[:, 2]] - flat.V[flat.F[:, 0]], axis=1)
    size1 = np.linalg.norm(mesh.V[mesh.F[:, 2]] - mesh.V[mesh.F[:, 0]], axis=1)
    rel = size1 / size0
    rel = rel / np.median(rel)
    pattern = checkerboard_pattern(mesh, lam=lam)
    metrics = pattern_metrics(pattern, mesh)
    out = LiftResult(
        mesh=mesh, initial=init, planar=flat, ratios=ratios, types=types.astype(np.int64), result=res,
        pattern=pattern, metrics=metrics, max_ratio_error=ratio_err, max_distance=float(d.max()),
        max_distance_rel=float(d.max() / proj.bbox_diagonal), scale_range=(float(rel.min()), float(rel.max())),
        seconds=time.perf_counter() - t0,
    )
    log.info("%s", out.summary())
    return out

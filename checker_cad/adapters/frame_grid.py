"""Quad control meshes of trimmed planes and cylinders: a diamond lattice of the face's own frame.

A trimmed face (a plane with rounded corners, a plate with a notch) is refused by the UV grid,
whose rectangle would leave the face, and gmsh's quads of such a face could stall the
optimiser at its input (a rounded-rectangle plane at edge 300-400: max |cos| 0.99 -> 0.99,
issue 15). On a plane every orthogonal net is principal, and on a cylinder its iso-curves are:
both unroll isometrically onto their UV chart scaled by ``(|Su|, |Sv|)`` (constants). There
:func:`frame_grid_mesh` lays a lattice of rhombi whose diagonals follow the chart's axes (a
plane's axes turned to its boundary's dominant direction, a cylinder's axis and circles), so
every whole cell is orthogonal by construction; the lattice's spacings along the two axes are
the diamond UV grid's (:func:`~checker_cad.adapters.uvgrid.diamond_counts` over the face's
bounding rectangle), so the straight sides along the frame pass through lattice points. The
boundary layer is made like the whole-cell one of the direct principal route
(:mod:`checker_cad.mesh.regular_layer`, whose cell clean-up and ray sources it reuses): whole
cells up to the boundary, the boundary vertices moved onto the boundary exactly where their
lattice line from an interior neighbour leaves the face (no blending with even spacing: on a
straight side along the frame the moves follow a diagonal, so the cells stay orthogonal).
Only the cells at the trimmed curves are left for the optimiser (a 1200 x 800 plane with R60
corners: 8 of 93 quads at edge 100, max |cos| 0.135, the others below 1e-15).

OCP is imported lazily.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import CadInputError

__all__ = ["FrameGridInfo", "frame_angle", "frame_counts", "frame_grid_mesh"]

log = logging.getLogger("checker_cad.adapters.frame_grid")

#: boundary polyline samples per target edge length (the inside test and the rays' hits; the
#: boundary vertices are then projected onto the exact boundary curves)
SAMPLES_PER_EDGE = 4.0
#: fewest quads a frame grid must give (else the face goes to gmsh)
MIN_QUADS = 4


@dataclass(frozen=True)
class FrameGridInfo:
    """What :func:`frame_grid_mesh` chose and measured.

    Attributes
    ----------
    kind : str
        "plane" or "cylinder".
    n_u, n_v : int
        Grid steps of the lattice over the face's bounding rectangle in its frame (even).
    step_u, step_v : float
        The steps (model units); a rhombus spans two of each.
    angle_deg : float
        The frame's turn from the surface's u axis (0 on a cylinder).
    edge_length : float
    n_faces, n_boundary_vertices, n_dropped_cells : int
    face_area, mesh_area : float
    boundary_max_distance : float
        Largest distance of a boundary vertex from the face's boundary curves.
    """

    kind: str
    n_u: int
    n_v: int
    step_u: float
    step_v: float
    angle_deg: float
    edge_length: float
    n_faces: int
    n_boundary_vertices: int
    n_dropped_cells: int
    face_area: float
    mesh_area: float
    boundary_max_distance: float

    def to_dict(self) -> dict[str, Any]:
        return {"method": "frame-grid", **{k: getattr(self, k) for k in self.__dataclass_fields__},
                "coverage": self.mesh_area / self.face_area if self.face_area > 0 else None}


def frame_angle(loops: list[NDArray[np.float64]]) -> float:
    """The direction (radians, in ``[-pi/4, pi/4)``) of a polygon's sides modulo quarter turns:
    the length-weighted mean of ``4 phi`` over its segments, divided by 4. A rectangle's sides
    give its own axes; arcs (rounded corners) add every direction evenly and drop out.

    Parameters
    ----------
    loops : list of (k, 2) float64
        Closed polylines (the last point joins the first).
    """
    z = 0j
    for L in loops:
        d = np.roll(L, -1, axis=0) - L
        z += np.sum(np.hypot(d[:, 0], d[:, 1]) * np.exp(4j * np.arctan2(d[:, 1], d[:, 0])))
    return 0.0 if abs(z) < 1e-12 else float(np.angle(z) / 4.0)


def _kind(face: Any) -> str:
    """"plane" or "cylinder"; :class:`CadInputError` for any other surface."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Plane

    kind = {GeomAbs_Plane: "plane", GeomAbs_Cylinder: "cylinder"}.get(BRepAdaptor_Surface(face).GetType())
    if kind is None:
        raise CadInputError("the frame grid needs a plane or a cylinder")
    return kind


@dataclass(frozen=True)
class _Frame:
    """The lattice's frame in a face's chart: ``chart = (lo + (i du, j dv)) @ R.T``."""

    R: NDArray[np.float64]
    lo: NDArray[np.float64]
    n_u: int
    n_v: int
    du: float
    dv: float

    def chart(self, ij: NDArray[np.float64]) -> NDArray[np.float64]:
        """Chart points ``(k, 2)`` of grid coordinates ``(k, 2)``."""
        return (self.lo + ij * (self.du, self.dv)) @ self.R.T


def _frame(loops: list[NDArray[np.float64]], angle: float, edge_length: float) -> _Frame:
    """The turned bounding rectangle of the chart loops and its counts (:func:`frame_counts`,
    at ``edge_length`` over the rectangle: the face gets about ``area / edge_length^2``)."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    B = np.concatenate(loops) @ R
    lo, hi = B.min(axis=0), B.max(axis=0)
    lu, lv = (float(x) for x in hi - lo)
    n_u, n_v = frame_counts(lu, lv, lu * lv / edge_length ** 2)
    return _Frame(R, lo, n_u, n_v, lu / n_u, lv / n_v)


def frame_counts(length_u: float, length_v: float, target: float) -> tuple[int, int]:
    """Even grid counts ``(m, n)`` (at least 2) of the rhombi over a ``length_u x length_v``
    rectangle: within the density band of ``target`` quads
    (:data:`~checker_cad.adapters.uvgrid.DENSITY_BAND`, counted by
    :func:`~checker_cad.adapters.uvgrid.diamond_quads`) if a pair is, then the least sum of
    the count's and the cells' shape's log errors (the diamond UV grid's choice,
    :func:`~checker_cad.adapters.uvgrid.diamond_counts`, takes the count first, and gives a
    1200 x 800 face at edge 50 rhombi of 2 : 1; this one 1.03 : 1, 5 % over)."""
    from checker_cad.adapters.uvgrid import DENSITY_BAND, diamond_quads

    per = np.sqrt(2.0 * max(target, 0.5) / max(length_u * length_v, 1e-300))
    top = [max(4, 4 * int(np.ceil(x * per / 2.0)) + 2) for x in (length_u, length_v)]
    best: tuple[bool, float, int, int] | None = None
    for m in range(2, top[0] + 1, 2):
        for n in range(2, top[1] + 1, 2):
            ratio = diamond_quads(m, n, False, False) / target
            out = not 2.0 - DENSITY_BAND - 1e-9 <= ratio <= DENSITY_BAND + 1e-9
            err = abs(float(np.log(ratio))) + abs(float(np.log(length_u * n / (length_v * m))))
            key = (out, err, m, n)
            best = key if best is None or key < best else best
    assert best is not None
    return best[2], best[3]


def _rhombi(n_u: int, n_v: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The lattice points ``ij (k, 2)`` (``i + j`` even, one step beyond the rectangle
    ``[0, n_u] x [0, n_v]`` all round) and the rhombi ``(m, 4)`` around its odd points
    ``[0, n_u] x [0, n_v]``, counter-clockwise."""
    ii, jj = np.meshgrid(np.arange(-1, n_u + 2), np.arange(-1, n_v + 2), indexing="ij")
    even = (ii + jj) % 2 == 0
    index = np.full(ii.shape, -1, dtype=np.int64)
    index[even] = np.arange(int(even.sum()))
    ij = np.stack([ii[even], jj[even]], axis=1)
    ci, cj = ii[1:-1, 1:-1][~even[1:-1, 1:-1]] + 1, jj[1:-1, 1:-1][~even[1:-1, 1:-1]] + 1
    F = np.stack([index[ci, cj - 1], index[ci + 1, cj], index[ci, cj + 1], index[ci - 1, cj]], axis=1)
    return ij, F


def _polygon(loops: list[NDArray[np.float64]]) -> Any:
    """The chart loops as the whole-cell layer's boundary polyline
    (:class:`~checker_cad.mesh.principal_param._Boundary`) and its points ``(k, 2)``."""
    from checker_cad.mesh.principal_param import _Boundary

    P = np.concatenate(loops)
    base = np.cumsum([0] + [len(lp) for lp in loops[:-1]])
    edges = np.concatenate([np.stack([b + np.arange(len(lp)), b + (np.arange(len(lp)) + 1) % len(lp)], axis=1)
                            for b, lp in zip(base, loops)])
    return _Boundary(P, edges), P


def _inside(Q: NDArray[np.float64], loops: list[NDArray[np.float64]]) -> NDArray[np.bool_]:
    """``(k,)``: chart points inside the loops (even-odd rule)."""
    from matplotlib.path import Path as MplPath

    out = np.zeros(len(Q), dtype=bool)
    for lp in loops:
        out ^= MplPath(lp).contains_points(Q)
    return out


def _whole_cells(fr: _Frame, loops: list[NDArray[np.float64]]
                 ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_], int]:
    """The whole rhombi up to the face boundary, their boundary vertices moved onto it.

    Returns
    -------
    F : (m, 4) int64
        Counter-clockwise in the frame.
    X : (k, 2) float64
        The vertices in the chart.
    on_b : (k,) bool
        The vertices on the boundary (of the cells, so of the face).
    n_dropped : int
        Candidate cells the clean-up left out.
    """
    from checker_cad.mesh.principal_param import SNAP_DISTANCE
    from checker_cad.mesh.regular_layer import _clean_cells, _on_boundary

    ij, F = _rhombi(fr.n_u, fr.n_v)
    X = fr.chart(ij.astype(np.float64))
    bnd, _ = _polygon(loops)
    dist = bnd.closest(X)[0] / min(fr.du, fr.dv)  # in steps: a point a step inside is deep
    inside = _inside(X, loops) | (dist < 1e-9)
    cand = F[(inside & (dist > SNAP_DISTANCE))[F].any(axis=1)]
    n_cand = len(cand)
    F = _clean_cells(cand, inside)
    used, F = np.unique(F, return_inverse=True)
    F = F.reshape(-1, 4)
    X, dist = X[used], dist[used]
    on_b = _on_boundary(F, len(X)) if len(F) else np.zeros(len(X), dtype=bool)
    if len(F):
        _onto_boundary(F, X, on_b, dist, bnd)
    return F, X, on_b, n_cand - len(F)


def _onto_boundary(F: NDArray[np.int64], X: NDArray[np.float64], on_b: NDArray[np.bool_],
                   dist: NDArray[np.float64], bnd: Any) -> None:
    """Move the boundary vertices ``X[on_b]`` onto the face boundary (in place): those on it
    stay, the others follow their lattice line from an interior neighbour to where it leaves
    the face (:func:`~checker_cad.mesh.regular_layer._ray_sources`; a diagonal of the rhombi,
    so along the frame), or go to their closest boundary point where it has none."""
    from checker_cad.mesh.regular_layer import _ray_hits, _ray_sources

    U = np.flatnonzero(on_b & (dist >= 1e-9))
    if U.size == 0:
        return
    _, e, tau = bnd.closest(X[U])
    e, tau = _ray_hits(X, _ray_sources(F, on_b), U, bnd, e, tau)
    X[U] = bnd.a[e] + tau[:, None] * (bnd.b[e] - bnd.a[e])


def frame_grid_mesh(face: Any, *, edge_length: float) -> tuple[Any, FrameGridInfo]:
    """The rhombus lattice of a (trimmed) plane or cylinder face, up to its boundary.

    Parameters
    ----------
    face : build123d / cadquery / OCP face
        A plane or a cylinder, trimmed or not, with or without holes; not closed around a
        cylinder's axis.
    edge_length : float
        Target edge length (model units): about ``area / edge_length^2`` quads.

    Returns
    -------
    mesh : QuadMesh
        Interior vertices on the surface, boundary vertices on the boundary curves (orientation
        like the face's normal).
    info : FrameGridInfo

    Raises
    ------
    CadInputError
        Another surface, a closed cylinder band, a pole, or fewer than :data:`MIN_QUADS` quads.
    """
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.principal_remesh import _quad_area, _uv_scale, _wire_loops
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.adapters.uvgrid import _face_area
    from checker_cad.mesh import QuadMesh

    L = float(edge_length)
    if not (np.isfinite(L) and L > 0):
        raise CadInputError(f"edge_length must be a positive number, got {edge_length!r}")
    ev = SurfaceEvaluator(face)
    kind = _kind(ev.face)
    if kind == "cylinder" and ev.bounds[1] - ev.bounds[0] > 2.0 * np.pi - 1e-6:
        raise CadInputError("the cylinder face closes around its axis: the frame grid needs an open band")
    scale = np.array(_uv_scale(ev))
    loops = [lp * scale for lp in _wire_loops(ev.face, L / SAMPLES_PER_EDGE)[0]]
    angle = frame_angle(loops) if kind == "plane" else 0.0
    area = _face_area(ev.face)
    fr = _frame(loops, angle, L)
    F, X, on_b, n_dropped = _whole_cells(fr, loops)
    if len(F) < MIN_QUADS:
        raise CadInputError(f"edge length {L:g} gives {len(F)} frame-grid quad(s) on this face "
                            f"(at least {MIN_QUADS} are needed)")
    uv = X / scale
    V = ev.points(uv[:, 0], uv[:, 1])
    proj = BrepProjector(ev.face)
    bdist = 0.0
    if on_b.any() and proj.curves:
        V[on_b] = proj.project_to_boundary(V[on_b]).foot
        bdist = float(proj.project_to_boundary(V[on_b]).distance.max())
    F = F[:, ::-1].copy() if ev.reversed else F
    mesh = QuadMesh(V, F)
    info = FrameGridInfo(kind=kind, n_u=fr.n_u, n_v=fr.n_v, step_u=fr.du, step_v=fr.dv,
                         angle_deg=float(np.degrees(angle)), edge_length=L, n_faces=mesh.n_faces,
                         n_boundary_vertices=int(on_b.sum()), n_dropped_cells=n_dropped,
                         face_area=area, mesh_area=_quad_area(mesh.V, mesh.F),
                         boundary_max_distance=bdist)
    return mesh, info

"""Iso-parametric quad control meshes over the UV domain of one untrimmed face.

The spacing is arc-length aware: a fine UV grid is evaluated, the cumulative 3D arc length
along the iso-curves is averaged over all iso-curves of a direction and inverted, so the
grid lines are (on average) equally spaced in 3D and the quads are near-square in 3D rather
than in UV.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.adapters.remesh_info import RemeshInfo
from checker_cad.errors import CadInputError, FaceTooSmallError

__all__ = ["UVGridInfo", "arc_length_parameters", "diamond_counts", "diamond_quads",
           "is_plane_or_cylinder", "surface_normals", "uv_grid_mesh"]

log = logging.getLogger("checker_cad.adapters.uvgrid")

#: default number of quads when neither an edge length nor counts are given
DEFAULT_FACES = 600


@dataclass(frozen=True)
class UVGridInfo(RemeshInfo):
    """What :func:`uv_grid_mesh` chose and measured.

    Attributes
    ----------
    n_u, n_v : int
        Number of quads along u and v.
    edge_length : float
        Target edge length used (model units).
    mean_edge_length : float
        Mean 3D edge length of the resulting mesh.
    length_u, length_v : float
        Mean 3D length of the u- and v-iso-curves over the face.
    aspect_min, aspect_max : float
        Range of the per-quad ratio (mean u-edge length / mean v-edge length).
    closed_u, closed_v : bool
        The face closes on itself in that direction (seam vertices were merged).
    u : (n_u + 1,) float64
    v : (n_v + 1,) float64
        The chosen iso-parameters.
    uv : (n, 2) float64
        Parameters of every mesh vertex.
    diagonal : bool
        The quads are the diamonds of a ``n_u x n_v`` grid (:func:`uv_grid_mesh`'s
        ``diagonal``): ``n_u n_v / 2`` of them, with their diagonals along the iso-curves.
    """

    n_u: int
    n_v: int
    mean_edge_length: float
    length_u: float
    length_v: float
    aspect_min: float
    aspect_max: float
    closed_u: bool
    closed_v: bool
    u: NDArray[np.float64] = field(repr=False)
    v: NDArray[np.float64] = field(repr=False)
    uv: NDArray[np.float64] = field(repr=False)
    diagonal: bool = False

    @property
    def n_faces(self) -> int:
        """Number of quads."""
        if self.diagonal:
            return diamond_quads(self.n_u, self.n_v, self.closed_u, self.closed_v)
        return self.n_u * self.n_v

    def derived(self) -> dict[str, Any]:
        """``n_faces`` (the arrays stay out of the JSON)."""
        return {"n_faces": self.n_faces}


def arc_length_parameters(
    params: NDArray[np.float64], seg: NDArray[np.float64], n: int
) -> tuple[NDArray[np.float64], float]:
    """Invert the averaged cumulative arc length to ``n`` equal 3D steps.

    Parameters
    ----------
    params : (K,) float64
        Fine parameter samples along one direction.
    seg : (K - 1, M) float64
        3D length of each fine segment on each of ``M`` iso-curves.
    n : int
        Number of intervals wanted.

    Returns
    -------
    t : (n + 1,) float64
        Parameters with (on average) equal arc-length spacing; ``t[0] = params[0]``,
        ``t[-1] = params[-1]``.
    length : float
        Mean total length of the iso-curves.
    """
    cum = np.concatenate([np.zeros(1), np.cumsum(seg.mean(axis=1))])
    length = float(cum[-1])
    if length <= 0.0:
        return np.linspace(params[0], params[-1], n + 1), 0.0
    target = np.linspace(0.0, length, n + 1)
    t = np.interp(target, cum, params)
    t[0], t[-1] = params[0], params[-1]
    return t, length


def _fine_grid(evaluator: Any, k_u: int, k_v: int) -> tuple[NDArray, NDArray, NDArray]:
    u0, u1, v0, v1 = evaluator.bounds
    us = np.linspace(u0, u1, k_u)
    vs = np.linspace(v0, v1, k_v)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    P = evaluator.points(uu.ravel(), vv.ravel()).reshape(k_u, k_v, 3)
    return us, vs, P


def _grid_area(P: NDArray[np.float64]) -> float:
    """Area of a ``(a, b, 3)`` point grid, each cell split into two triangles."""
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    t1 = np.linalg.norm(np.cross(b - a, c - a), axis=-1)
    t2 = np.linalg.norm(np.cross(c - a, d - a), axis=-1)
    return 0.5 * float(t1.sum() + t2.sum())


def _face_area(face: Any) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, props)
    return float(props.Mass())


#: samples per side of the UV rectangle that :func:`_outside_rectangle` classifies
RECTANGLE_SAMPLES = 33
#: classifier tolerance, as a fraction of the larger UV range
RECTANGLE_TOL = 1e-4


def _outside_rectangle(face: Any) -> tuple[int, int]:
    """How many of the samples along the boundary of a face's UV rectangle lie outside the
    face (OCP's face classifier), and how many were classified: an untrimmed face has none
    outside. The area test misses trims that remove little area (a plane's rounded corners
    of radius 60 on a 1200 x 800 face: 0.3 % of its area, its grid corners 25 mm off)."""
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.BRepTools import BRepTools
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_OUT

    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    tol = RECTANGLE_TOL * max(u1 - u0, v1 - v0)
    t = np.linspace(0.0, 1.0, RECTANGLE_SAMPLES)
    us, vs = u0 + (u1 - u0) * t, v0 + (v1 - v0) * t
    pts = [(u, v) for u in us for v in (v0, v1)] + [(u, v) for v in vs for u in (u0, u1)]
    out = sum(BRepClass_FaceClassifier(face, gp_Pnt2d(u, v), tol).State() == TopAbs_OUT
              for u, v in pts)
    return int(out), len(pts)


def _count_wires(face: Any) -> int:
    from OCP.TopAbs import TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer

    explorer = TopExp_Explorer(face, TopAbs_WIRE)
    count = 0
    while explorer.More():
        count += 1
        explorer.Next()
    return count


def uv_grid_mesh(
    face: Any,
    *,
    edge_length: float | None = None,
    n_u: int | None = None,
    n_v: int | None = None,
    samples: int | None = None,
    diagonal: bool = False,
) -> tuple[Any, UVGridInfo]:
    """Sample an arc-length-spaced iso-parametric quad mesh on an untrimmed face.

    Parameters
    ----------
    face : build123d.Face, cadquery.Face or OCP TopoDS_Face
        One untrimmed face (its boundary is the rectangle of its UV bounds).
    edge_length : float, optional
        Target 3D edge length (model units).  The counts become
        ``round(length / edge_length)`` per direction.
    n_u, n_v : int, optional
        Explicit quad counts; override ``edge_length`` in their direction.  A missing count is
        derived from ``edge_length`` or, without it, from the other count's 3D spacing.
        Without any of them about :data:`DEFAULT_FACES` near-square quads are made.
    samples : int, optional
        Fine samples per direction for the arc-length tables (default ``max(129, 4 n + 1)``).
    diagonal : bool
        On a face closed along both u and v (a torus), lay the quads out as the diamonds of
        a grid ``sqrt(2)`` times finer (even counts), so that their diagonals follow the
        iso-curves: on a surface of revolution those are the principal curvature lines, the
        layout planar white faces need (paper Sec. 3.3). Ignored on other faces (their
        boundary would zigzag). The quad count stays about ``area / edge_length^2``.

    Returns
    -------
    mesh : QuadMesh
        ``V (n, 3)`` on the surface, ``F (n_u n_v, 4)`` oriented like the face's normal.
        Vertex ``i (n_v + 1) + j`` sits at ``(u[i], v[j])`` (seam columns/rows merged on
        closed faces).
    info : UVGridInfo

    Raises
    ------
    FaceTooSmallError
        The face is shorter than ``edge_length`` along one of its directions.
    CadInputError
        A trimmed face or one with holes, a face with a collapsed (pole) boundary, or
        non-positive sizes.

    Examples
    --------
    >>> from checker_cad.adapters import facade_surface
    >>> mesh, info = uv_grid_mesh(facade_surface(), edge_length=500.0)  # doctest: +SKIP
    >>> info.n_u, info.n_v  # doctest: +SKIP
    (25, 12)
    """
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator

    if edge_length is not None and not (np.isfinite(edge_length) and edge_length > 0):
        raise CadInputError(f"edge_length must be a positive number, got {edge_length!r}")
    for name, value in (("n_u", n_u), ("n_v", n_v)):
        if value is not None and int(value) < 1:
            raise CadInputError(f"{name} must be >= 1, got {value!r}")
    ev = SurfaceEvaluator(face)
    if _count_wires(ev.face) > 1:
        raise CadInputError(
            "the face has holes (more than one wire): a UV grid cannot follow them; "
            "use the gmsh quad mesher for trimmed faces"
        )
    k = int(samples or max(129, 4 * max(n_u or 0, n_v or 0) + 1))
    smp = _sample(ev, k)
    edge_length, n_u, n_v = _counts(smp, edge_length, n_u, n_v)
    doubly_closed = smp.closed_u and smp.closed_v
    diagonal = bool(diagonal and (doubly_closed or is_plane_or_cylinder(ev.face)))
    if diagonal and doubly_closed:  # diamonds of a grid sqrt(2) finer, even counts
        n_u, n_v = (max(4, 2 * int(round(n * np.sqrt(2.0) / 2))) for n in (n_u, n_v))
    elif diagonal:  # a plane or a cylinder: the diamonds are orthogonal at any counts
        n_u, n_v = diamond_counts(smp.length_u, smp.length_v, smp.area_grid / edge_length ** 2,
                                  smp.closed_u, smp.closed_v)
    if k < 4 * max(n_u, n_v) + 1:  # refine the arc-length tables for dense grids
        smp = _sample(ev, 4 * max(n_u, n_v) + 1, check=False)
    u, length_u = arc_length_parameters(smp.us, smp.seg_u, n_u)
    v, length_v = arc_length_parameters(smp.vs, smp.seg_v, n_v)
    if diagonal:
        mesh, uv = _diamond_grid(ev, u, v, smp.closed_u, smp.closed_v)
        ratio = np.ones(mesh.n_faces)
    else:
        mesh, uv = _grid(ev, u, v, smp.closed_u, smp.closed_v)
        ratio = _uv_aspect(mesh)
    info = UVGridInfo(
        n_u=n_u, n_v=n_v, edge_length=edge_length, mean_edge_length=float(mesh.mean_edge_length),
        length_u=length_u, length_v=length_v, aspect_min=float(ratio.min()),
        aspect_max=float(ratio.max()), closed_u=smp.closed_u, closed_v=smp.closed_v, u=u, v=v,
        uv=uv, diagonal=diagonal,
    )
    log.info("UV grid %d x %d quads, target edge %.4g, mean edge %.4g", n_u, n_v, edge_length,
             info.mean_edge_length)
    return mesh, info


def _uv_aspect(mesh: Any) -> NDArray[np.float64]:
    """Per quad: its mean u-edge length over its mean v-edge length, ``(m,)``."""
    Q = mesh.V[mesh.F]  # (m, 4, 3)
    e_u = 0.5 * (np.linalg.norm(Q[:, 1] - Q[:, 0], axis=1) + np.linalg.norm(Q[:, 2] - Q[:, 3], axis=1))
    e_v = 0.5 * (np.linalg.norm(Q[:, 3] - Q[:, 0], axis=1) + np.linalg.norm(Q[:, 2] - Q[:, 1], axis=1))
    return e_u / np.maximum(e_v, 1e-300)


@dataclass(frozen=True)
class _Samples:
    """A ``k x k`` fine sampling of a face: parameters, points, segment lengths, closedness."""

    us: NDArray[np.float64]
    vs: NDArray[np.float64]
    seg_u: NDArray[np.float64]  # (k-1, k) lengths along u, per v column
    seg_v: NDArray[np.float64]  # (k-1, k) lengths along v, per u row
    area_grid: float
    length_u: float
    length_v: float
    closed_u: bool
    closed_v: bool


def _sample(ev: Any, k: int, check: bool = True) -> _Samples:
    """Sample the face on a ``k x k`` UV grid; with ``check``, refuse degenerate, pole and
    trimmed faces (:class:`CadInputError`)."""
    us, vs, P = _fine_grid(ev, k, k)
    size = float(np.ptp(P.reshape(-1, 3), axis=0).max())
    if size <= 0:
        raise CadInputError("the face is degenerate (all sampled points coincide)")
    tol = 1e-7 * size
    seg_u = np.linalg.norm(np.diff(P, axis=0), axis=-1)  # (k-1, k)
    seg_v = np.linalg.norm(np.diff(P, axis=1), axis=-1).T  # (k-1, k)
    area_grid = _grid_area(P)
    if check:
        for name, seg in (("v", seg_u), ("u", seg_v)):
            if np.any(seg.sum(axis=0)[[0, -1]] <= tol):
                raise CadInputError(
                    f"the face has a collapsed boundary (a pole at {name} = const): a UV grid "
                    "would make degenerate quads there; use the gmsh quad mesher for this shape"
                )
        area_face = _face_area(ev.face)
        if abs(area_face - area_grid) > 1e-2 * max(area_face, area_grid):
            raise CadInputError(
                f"the face looks trimmed (face area {area_face:.6g} but its UV rectangle covers "
                f"{area_grid:.6g}): a UV grid needs an untrimmed face; use the gmsh quad mesher"
            )
        out, n = _outside_rectangle(ev.face)
        if out:
            raise CadInputError(
                f"the face looks trimmed ({out} of {n} points on the boundary of its UV "
                "rectangle lie outside it): a UV grid needs an untrimmed face; use the gmsh "
                "quad mesher"
            )
    return _Samples(
        us=us, vs=vs, seg_u=seg_u, seg_v=seg_v, area_grid=area_grid,
        length_u=float(seg_u.sum(axis=0).mean()), length_v=float(seg_v.sum(axis=0).mean()),
        closed_u=bool(np.max(np.linalg.norm(P[0] - P[-1], axis=-1)) <= tol),
        closed_v=bool(np.max(np.linalg.norm(P[:, 0] - P[:, -1], axis=-1)) <= tol),
    )


def _counts(smp: _Samples, edge_length: float | None, n_u: int | None,
            n_v: int | None) -> tuple[float, int, int]:
    """The target edge length and the quad counts along u and v."""
    length_u, length_v = smp.length_u, smp.length_v
    if edge_length is None:
        if n_u is not None:
            edge_length = length_u / int(n_u)
        elif n_v is not None:
            edge_length = length_v / int(n_v)
        else:
            edge_length = float(np.sqrt(smp.area_grid / DEFAULT_FACES))
    edge_length = float(edge_length)
    if n_u is None or n_v is None:
        shortest = min(length_u, length_v)
        if shortest < edge_length * (1.0 - 1e-9):
            raise FaceTooSmallError(
                f"the face ({length_u:.6g} x {length_v:.6g} model units along its iso-curves) is "
                f"too small for edge_length {edge_length:.6g}: use edge_length <= {shortest:.6g} "
                "or give n_u/n_v explicitly",
                size=shortest,
                edge_length=edge_length,
            )
    derived = n_u is None and n_v is None and not (smp.closed_u or smp.closed_v)
    n_u = int(n_u) if n_u is not None else max(1, int(round(length_u / edge_length)))
    n_v = int(n_v) if n_v is not None else max(1, int(round(length_v / edge_length)))
    if derived:
        n_u, n_v = matched_counts(length_u, length_v, n_u, n_v,
                                  target=smp.area_grid / edge_length ** 2)
    return edge_length, max(n_u, 3) if smp.closed_u else n_u, max(n_v, 3) if smp.closed_v else n_v


#: :func:`matched_counts` switches to finer counts only when their cells' aspect is within
#: this (log) of square and the rounded counts' is at least twice as far off
MODULUS_FIT = 0.02
#: ... and with at most this factor (plus :data:`MODULUS_EXTRA` quads) of the rounded count:
#: 1.2 keeps a large face within issue 15's +-25 % density band of area / L^2; the extra
#: quads let a face of a few cells reach a grid that can be orthogonal, but never past
#: :data:`DENSITY_BAND` x area / L^2 (the band wins: an 80 x 60 box face at edge 30 stays
#: 3 x 2, where 4 x 3 would be 2.25 x its 5.3 quads, and the 306-face assembly 2.8 x its)
MODULUS_GROWTH = 1.2
MODULUS_EXTRA = 6
#: issue 15's density band: a face's matched count stays within this factor of area / L^2
DENSITY_BAND = 1.25


def matched_counts(length_u: float, length_v: float, n_u: int, n_v: int,
                   target: float | None = None) -> tuple[int, int]:
    """Grid counts whose cells are nearer square than ``(n_u, n_v)``'s, when a slightly finer
    pair fits: ``|log((length_u / m) / (length_v / n))| <= MODULUS_FIT``, with
    ``m n <= MODULUS_GROWTH n_u n_v + MODULUS_EXTRA`` and ``m n <= DENSITY_BAND target``;
    else ``(n_u, n_v)``.

    A structured ``m x n`` grid whose boundary stays on the face's four boundary curves has
    orthogonal diagonals only when its cells are near square on average (a discrete conformal
    modulus ``m / n`` of ``length_u / length_v``): an 80 x 60 box face at edge length 30 got
    3 x 2 cells of 26.7 x 30 and the optimiser ended at a stationary point (max |cos|
    0.026, issue 15's 306-face assembly: 96 such regions); 4 x 3 is exact, but 2.25 times the
    face's area / L^2: the density band (:data:`DENSITY_BAND`) keeps it 3 x 2. A near fit
    within the band exists mostly on faces of many cells (1000 x 700 at 34.5: 29 x 20 ->
    30 x 21, 7 % over area / L^2).

    Parameters
    ----------
    length_u, length_v : float
        The face's lengths along its iso-curves.
    n_u, n_v : int
        The rounded counts ``round(length / edge_length)``.
    target : float, optional
        The face's ``area / edge_length^2`` (None: ``length_u length_v`` over the rounded
        counts' cell, ``n_u n_v``).

    Returns
    -------
    (int, int)
    """
    def off(m: int, n: int) -> float:
        return abs(float(np.log(length_u * n / (length_v * m))))

    off0 = off(n_u, n_v)
    cap = min(MODULUS_GROWTH * n_u * n_v + MODULUS_EXTRA,
              DENSITY_BAND * (n_u * n_v if target is None else float(target)))
    fits = [(m * n, off(m, n), m, n) for m in range(n_u, 2 * n_u + 2)
            for n in range(n_v, 2 * n_v + 2)
            if m * n <= cap and off(m, n) <= min(MODULUS_FIT, 0.5 * off0)]
    if not fits:
        return n_u, n_v
    _, _, m, n = min(fits)  # the fewest quads, then the squarest
    return m, n


def _grid(ev: Any, u: NDArray[np.float64], v: NDArray[np.float64], closed_u: bool,
          closed_v: bool) -> tuple[Any, NDArray[np.float64]]:
    """The quad mesh of the iso-parameter lines ``u (n_u+1,)`` x ``v (n_v+1,)`` (seams merged)
    and its vertices' ``(n, 2)`` UV parameters."""
    from checker_cad.mesh import QuadMesh

    n_u, n_v = len(u) - 1, len(v) - 1
    uu, vv = np.meshgrid(u, v, indexing="ij")
    V = ev.points(uu.ravel(), vv.ravel())
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    index = np.arange((n_u + 1) * (n_v + 1), dtype=np.int64).reshape(n_u + 1, n_v + 1)
    if closed_u:
        index[-1] = index[0]
    if closed_v:
        index[:, -1] = index[:, 0]
    a, b = index[:-1, :-1], index[1:, :-1]
    c, d = index[1:, 1:], index[:-1, 1:]
    F = np.stack([a, b, c, d], axis=-1).reshape(-1, 4)
    if ev.reversed:
        F = F[:, ::-1]
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return QuadMesh(V[used], remap[F]), uv[used]


def is_plane_or_cylinder(face: Any) -> bool:
    """Whether a face's surface is a plane or a cylinder
    (:class:`~checker_cad.adapters.surface_model.AnalyticFrame`): its diamonds are orthogonal."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopoDS import TopoDS

    from checker_cad.adapters.surface_model import AnalyticFrame

    try:
        occ = TopoDS.Face_s(getattr(face, "wrapped", face))
        return AnalyticFrame.of(BRepAdaptor_Surface(occ)) is not None
    except Exception:  # not a face: no frame
        return False


def diamond_quads(n_u: int, n_v: int, closed_u: bool, closed_v: bool) -> int:
    """The quads of :func:`_diamond_grid` on an ``n_u x n_v`` grid (even counts): one per
    grid point with ``i + j`` odd."""
    pts = (n_u if closed_u else n_u + 1) * (n_v if closed_v else n_v + 1)
    return pts // 2


def diamond_counts(length_u: float, length_v: float, target: float, closed_u: bool,
                   closed_v: bool) -> tuple[int, int]:
    """Even grid counts for the diamonds of a plane or a cylinder: a pair whose quad count
    (:func:`diamond_quads`) is within the density band of ``target`` (``area / L^2``) if one
    is, nearest it (in log), then whose cells are nearest square; cells at most 2 : 1 (the
    half cells along the boundary at most 4 : 1).

    Parameters
    ----------
    length_u, length_v : float
        The face's lengths along its iso-curves.
    target : float
        The quads wanted.
    closed_u, closed_v : bool

    Returns
    -------
    (int, int)
        Both even, at least 2 (4 along a closed direction).
    """
    best: tuple[bool, float, float, int, int] | None = None
    # grid steps near L / sqrt(2) (a diamond spans two): look up to twice that many
    per_length = np.sqrt(2.0 * max(target, 0.5) / max(length_u * length_v, 1e-300))
    top = [max(4, 4 * int(np.ceil(length * per_length / 2.0)) + 2) for length in (length_u, length_v)]
    for m in range(4 if closed_u else 2, top[0] + 1, 2):
        for n in range(4 if closed_v else 2, top[1] + 1, 2):
            shape = abs(float(np.log(length_u * n / (length_v * m))))
            if shape > np.log(2.0) + 1e-9:
                continue
            ratio = diamond_quads(m, n, closed_u, closed_v) / target
            out = not 2.0 - DENSITY_BAND - 1e-9 <= ratio <= DENSITY_BAND + 1e-9  # +-25 %
            key = (out, abs(float(np.log(ratio))), shape, m, n)
            best = key if best is None or key < best else best
    if best is None:  # a face longer than 2 : 1 cells allow at its counts: the squarest
        m = max(4 if closed_u else 2, 2 * int(round(length_u / length_v)))
        return m, 4 if closed_v else 2
    return best[3], best[4]


def _diamond_grid(ev: Any, u: NDArray[np.float64], v: NDArray[np.float64],
                  closed_u: bool = True, closed_v: bool = True) -> tuple[Any, NDArray[np.float64]]:
    """The diamond quads of a grid ``u (n_u+1,)`` x ``v (n_v+1,)`` (both counts even):
    vertices at the grid points with ``i + j`` even, one quad around every point with
    ``i + j`` odd, its diagonals along the iso-curves; and the vertices' ``(n, 2)`` UV.

    Along an open direction the odd points on the face's boundary are vertices too, and the
    quad around one of them has it for the corner off the face: a triangle with a straight
    angle there, whose diagonals still follow the iso-curves (on a plane or a cylinder
    exactly orthogonal). The even counts put every corner of the face on an even point."""
    from checker_cad.mesh import QuadMesh

    n_u, n_v = len(u) - 1, len(v) - 1
    N_u, N_v = (n_u if closed_u else n_u + 1), (n_v if closed_v else n_v + 1)
    ii, jj = np.meshgrid(np.arange(N_u), np.arange(N_v), indexing="ij")
    odd = (ii + jj) % 2 == 1
    rim = np.zeros_like(odd)
    if not closed_u:
        rim |= (ii == 0) | (ii == n_u)
    if not closed_v:
        rim |= (jj == 0) | (jj == n_v)
    vert = ~odd | rim
    index = np.full((N_u, N_v), -1, dtype=np.int64)
    index[vert] = np.arange(int(vert.sum()))
    uv = np.stack([u[ii[vert]], v[jj[vert]]], axis=1)
    ci, cj = ii[odd], jj[odd]  # the quads' centres

    def corner(di: int, dj: int) -> NDArray[np.int64]:
        i, j = ci + di, cj + dj
        i = i % n_u if closed_u else i
        j = j % n_v if closed_v else j
        off = (i < 0) | (i >= N_u) | (j < 0) | (j >= N_v)  # off an open side: the centre
        return np.where(off, index[ci, cj], index[np.clip(i, 0, N_u - 1), np.clip(j, 0, N_v - 1)])

    F = np.stack([corner(0, -1), corner(1, 0), corner(0, 1), corner(-1, 0)], axis=1)
    if ev.reversed:
        F = F[:, ::-1]
    return QuadMesh(ev.points(uv[:, 0], uv[:, 1]), F), uv


def surface_normals(
    face: Any,
    P: NDArray[np.float64] | None = None,
    *,
    uv: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Unit surface normals of a face at points (projected first) or at parameters.

    Parameters
    ----------
    face : build123d.Face, cadquery.Face or OCP TopoDS_Face
    P : (N, 3) float64, optional
        Points near the face; each is projected to its foot point first.
    uv : (N, 2) float64, optional
        Parameters; used instead of projecting ``P``.

    Returns
    -------
    normals : (N, 3) float64
        Unit normals oriented like the face (outward for a solid's face).

    Notes
    -----
    Foot points come from the vectorised spline projector
    (:class:`checker_cad.adapters.projector.BrepProjector`, about 10x faster than looping over
    ``ShapeAnalysis_Surface``), falling back to :meth:`SurfaceEvaluator.project`; the normal is
    then evaluated exactly on the face at the foot point's parameters.

    Raises
    ------
    CadInputError
        When neither ``P`` nor ``uv`` is given.
    """
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator

    ev = SurfaceEvaluator(face)
    if uv is None:
        if P is None:
            raise CadInputError("surface_normals needs points P or parameters uv")
        uv = _foot_parameters(ev, np.asarray(P, dtype=np.float64).reshape(-1, 3))
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return ev.normals(uv[:, 0], uv[:, 1])


def _foot_parameters(ev: Any, P: NDArray[np.float64]) -> NDArray[np.float64]:
    """UV parameters of the foot points of ``P`` on the evaluator's face, ``(N, 2)``."""
    try:
        from checker_cad.adapters.projector import BrepProjector

        result = BrepProjector(ev.face).project(P)
        uv = np.asarray(result.param, dtype=np.float64)[:, :2]
        if uv.shape == (len(P), 2) and np.all(np.isfinite(uv)):
            return uv
    except (ImportError, CadInputError, AttributeError) as err:  # pragma: no cover - fallback
        log.info("spline projector unavailable (%s); projecting with ShapeAnalysis_Surface", err)
    return ev.project(P)[0]

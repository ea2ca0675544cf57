"""Freeform B-spline surfaces in build123d and fast evaluation of OCP faces.

The demo facade is a B-spline surface interpolating a grid of points
(``Face.make_surface_from_array_of_points``, i.e. OCP's ``GeomAPI_PointsToBSplineSurface``).

:class:`SurfaceEvaluator` evaluates points, normals and foot points of any OCP face.  OCP has no
batched evaluator, so it loops over points in Python around ``Geom_Surface.D1`` (measured about
2 microseconds per point on the 2-core test machine, i.e. 0.2 s for 100k points) and around
``ShapeAnalysis_Surface.NextValueOfUV`` for projections (warm-started from the previous point).

Units are millimetres throughout.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import CadInputError

__all__ = ["facade_surface", "as_topods_face", "SurfaceEvaluator"]

log = logging.getLogger("checker_cad.adapters.build123d_surface")


def facade_surface(
    width: float = 12000.0,
    height: float = 6000.0,
    depth: float = 1200.0,
    nu: int = 9,
    nv: int = 6,
) -> Any:
    """A doubly curved freeform facade as a build123d B-spline ``Face``.

    The face interpolates an ``nu x nv`` grid of points over ``[0, width] x [0, height]`` in
    the XZ plane with a bulge of ``depth`` along -Y (a barrel vault along the width, a twist and
    a saddle-like sway along the height), so both principal curvatures are non-zero almost
    everywhere.  Units are mm: the default is a 12 m x 6 m facade bulging 1.2 m.

    Parameters
    ----------
    width, height : float
        Extent of the facade along X and Z in mm (> 0).
    depth : float
        Amplitude of the bulge along Y in mm (0 gives a plane).
    nu, nv : int
        Number of interpolated points along the width and the height (>= 4).

    Returns
    -------
    build123d.Face
        An untrimmed face on a ``Geom_BSplineSurface``; its UV domain is the rectangle
        given by ``BRepTools.UVBounds_s``.

    Raises
    ------
    CadInputError
        Non-positive sizes or fewer than 4 points per direction.

    Examples
    --------
    >>> face = facade_surface(6000, 3000, 500)  # doctest: +SKIP
    >>> round(face.area / 1e6, 1)  # m^2  # doctest: +SKIP
    18.3
    """
    from build123d import Face

    if not (width > 0 and height > 0 and np.isfinite(depth)):
        raise CadInputError(f"facade_surface needs width, height > 0 (got {width}, {height})")
    if nu < 4 or nv < 4:
        raise CadInputError(f"facade_surface needs nu, nv >= 4 grid points (got {nu}, {nv})")
    s = np.linspace(0.0, 1.0, nu)[:, None]
    t = np.linspace(0.0, 1.0, nv)[None, :]
    x = width * s + 0.04 * width * np.sin(np.pi * t) * (s - 0.5)
    z = height * t + 0.0 * s
    bulge = np.sin(np.pi * s) * (0.75 + 0.25 * np.cos(np.pi * (t - 0.5)))
    sway = 0.35 * np.sin(2.0 * np.pi * s + 0.6) * (t - 0.5) * 2.0
    y = -depth * (bulge + sway)
    grid = np.stack(np.broadcast_arrays(x, y, z), axis=-1)
    points = [[tuple(map(float, p)) for p in row] for row in grid]
    return Face.make_surface_from_array_of_points(points, tol=1e-6 * max(width, height))


def as_topods_face(face: Any) -> Any:
    """Return the ``TopoDS_Face`` of a build123d/cadquery face or an OCP shape of one face.

    Raises
    ------
    CadInputError
        When ``face`` is not a face or a shape with exactly one face.
    """
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS, TopoDS_Shape

    shape = getattr(face, "wrapped", face)
    if hasattr(shape, "val") and not isinstance(shape, TopoDS_Shape):  # cq.Workplane
        shape = getattr(shape.val(), "wrapped", shape.val())
    if not isinstance(shape, TopoDS_Shape) or shape.IsNull():
        raise CadInputError(
            f"expected a build123d/cadquery Face or an OCP TopoDS_Face, got {type(face).__name__}"
        )
    if shape.ShapeType() == TopAbs_FACE:
        return TopoDS.Face_s(shape)
    faces = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        faces.append(TopoDS.Face_s(explorer.Current()))
        explorer.Next()
    if len(faces) != 1:
        raise CadInputError(
            f"the shape has {len(faces)} faces; a UV grid needs exactly one untrimmed face "
            "(mesh multi-face shapes with the gmsh quad mesher instead)"
        )
    return faces[0]


class SurfaceEvaluator:
    """Point, normal and projection queries on one OCP face.

    Parameters
    ----------
    face : build123d.Face, cadquery.Face or OCP TopoDS_Face

    Attributes
    ----------
    face : TopoDS_Face
    surface : Geom_Surface
        The face's surface with its location applied.
    bounds : tuple of float
        ``(u0, u1, v0, v1)``: the face's UV bounds.
    reversed : bool
        The face is REVERSED, so its outward normal is ``-(Su x Sv)``.
    """

    def __init__(self, face: Any) -> None:
        from OCP.BRep import BRep_Tool
        from OCP.BRepTools import BRepTools
        from OCP.TopAbs import TopAbs_REVERSED

        self.face = as_topods_face(face)
        self.surface = BRep_Tool.Surface_s(self.face)
        self.bounds = tuple(float(b) for b in BRepTools.UVBounds_s(self.face))
        self.reversed = self.face.Orientation() == TopAbs_REVERSED
        self._analysis: Any = None
        self._adaptor: Any = None

    # ----------------------------------------------------------------- evaluation
    def d1(self, u: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """Points and first derivatives at parameters ``(u, v)``.

        Parameters
        ----------
        u, v : (N,) float64

        Returns
        -------
        P, Su, Sv : (N, 3) float64
        """
        from OCP.gp import gp_Pnt, gp_Vec

        from checker_cad.adapters.surface_model import analytic_d1

        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        if self._adaptor is None:
            from OCP.GeomAdaptor import GeomAdaptor_Surface

            self._adaptor = GeomAdaptor_Surface(self.surface)
        fast = analytic_d1(self._adaptor, u, v)  # planes and cylinders: vectorised
        if fast is not None:
            return fast
        out = np.empty((u.size, 9))
        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        d1 = self.surface.D1
        for k, (uk, vk) in enumerate(zip(u.tolist(), v.tolist())):
            d1(uk, vk, p, du, dv)
            out[k] = (p.X(), p.Y(), p.Z(), du.X(), du.Y(), du.Z(), dv.X(), dv.Y(), dv.Z())
        return out[:, 0:3], out[:, 3:6], out[:, 6:9]

    def points(self, u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Surface points, ``(N,)`` parameters -> ``(N, 3)`` float64."""
        return self.d1(u, v)[0]

    def normals(self, u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Unit normals oriented like the face (``(N, 3)`` float64).

        At singular points (zero cross product) the normal of a slightly shifted parameter is used.
        """
        _, su, sv = self.d1(u, v)
        n = np.cross(su, sv)
        length = np.linalg.norm(n, axis=1)
        bad = length <= 1e-12 * np.maximum(1.0, np.linalg.norm(su, axis=1) * np.linalg.norm(sv, axis=1))
        if np.any(bad):
            u0, u1, v0, v1 = self.bounds
            uu = np.asarray(u, float).ravel()[bad]
            vv = np.asarray(v, float).ravel()[bad]
            eps_u, eps_v = 1e-4 * (u1 - u0), 1e-4 * (v1 - v0)
            uu = np.clip(uu + np.where(uu > 0.5 * (u0 + u1), -eps_u, eps_u), u0, u1)
            vv = np.clip(vv + np.where(vv > 0.5 * (v0 + v1), -eps_v, eps_v), v0, v1)
            _, su2, sv2 = self.d1(uu, vv)
            n[bad] = np.cross(su2, sv2)
            length = np.linalg.norm(n, axis=1)
        n /= np.maximum(length, 1e-300)[:, None]
        return -n if self.reversed else n

    # ----------------------------------------------------------------- projection
    def project(
        self, P: NDArray[np.float64], *, tol: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Foot points of ``P`` on the surface (``ShapeAnalysis_Surface``, warm-started).

        Parameters
        ----------
        P : (N, 3) float64
        tol : float, optional
            Projection precision in model units; default ``1e-9 x`` the face's size.

        Returns
        -------
        uv : (N, 2) float64
            Parameters of the foot points.
        distance : (N,) float64
            Distance of each point from its foot point.
        """
        from OCP.gp import gp_Pnt, gp_Pnt2d
        from OCP.ShapeAnalysis import ShapeAnalysis_Surface

        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        if self._analysis is None:
            self._analysis = ShapeAnalysis_Surface(self.surface)
        sas = self._analysis
        if tol is None:
            u0, u1, v0, v1 = self.bounds
            corners = self.points(np.array([u0, u1, u0, u1]), np.array([v0, v0, v1, v1]))
            size = float(np.ptp(corners, axis=0).max()) or 1.0
            tol = 1e-9 * size
        uv = np.empty((len(P), 2))
        dist = np.empty(len(P))
        prev: Any = None
        for k, (x, y, z) in enumerate(P.tolist()):
            q = gp_Pnt(x, y, z)
            if prev is None:
                r = sas.ValueOfUV(q, tol)
                gap = sas.Gap()
            else:
                r = sas.NextValueOfUV(prev, q, tol, -1.0)
                gap = sas.Gap()
                if gap > 10.0 * tol:  # far from the surface or a poor warm start: full search
                    r2 = sas.ValueOfUV(q, tol)
                    if sas.Gap() < gap:
                        r, gap = r2, sas.Gap()
            uv[k] = (r.X(), r.Y())
            dist[k] = gap
            prev = gp_Pnt2d(r.X(), r.Y())
        return uv, dist

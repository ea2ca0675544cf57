"""Vectorised models of one B-rep face (bicubic Hermite over a UV grid) and one edge curve.

Used by :mod:`checker_cad.adapters.projector`: the face model gives points and first
derivatives for many parameters at once, Gauss-Newton foot points on the model, and exact
OCP evaluation (``BRepAdaptor_Surface.D1``) for the final foot points and normals.
OCP is imported lazily.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline, RectBivariateSpline

__all__ = ["AnalyticFrame", "CurveModel", "FaceBank", "FaceModel", "analytic_d1"]


#: the cubic Hermite basis in powers of s: ``H[p, a](s) = sum_m _HERMITE_POWER[p, a, m] s^m``
#: (p: the cell's end, a: value or derivative; the order of :meth:`FaceModel._basis`)
_HERMITE_POWER = np.array([[[1.0, 0.0, -3.0, 2.0], [0.0, 1.0, -2.0, 1.0]],
                           [[0.0, 0.0, 3.0, -2.0], [0.0, 0.0, -1.0, 1.0]]])

#: exponents and factors of the monomials s^m and their derivatives m s^(m - 1), (2, 4)
_POWERS = np.array([[0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 1.0, 2.0]])
_POWER_COEF = np.array([[1.0, 1.0, 1.0, 1.0], [0.0, 1.0, 2.0, 3.0]])


class AnalyticFrame:
    """The placement of a plane or a cylinder (its ``ElSLib`` formulas, vectorised): origin,
    axes and radius read from OCP once, where every call through the bindings cost about
    0.3 ms (a small face's projection calls it thousands of times in an optimisation).

    Parameters
    ----------
    plane : bool
    o, x, y, z : (3,) float64
        Origin and the axes (``z`` the cylinder's axis; unused on a plane).
    r : float
        The cylinder's radius (0 on a plane).
    """

    def __init__(self, plane: bool, o: np.ndarray, x: np.ndarray, y: np.ndarray,
                 z: np.ndarray, r: float) -> None:
        self.plane, self.o, self.x, self.y, self.z, self.r = plane, o, x, y, z, r

    @classmethod
    def of(cls, adaptor: Any) -> "AnalyticFrame | None":
        """The frame of a ``BRepAdaptor_Surface`` / ``GeomAdaptor_Surface`` (its ``Plane()`` /
        ``Cylinder()`` carry the face's location), None for any other surface."""
        from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Plane

        kind = adaptor.GetType()
        if kind not in (GeomAbs_Plane, GeomAbs_Cylinder):
            return None
        plane = kind == GeomAbs_Plane
        elem = adaptor.Plane() if plane else adaptor.Cylinder()
        pos = elem.Position()
        o, x, y, z = (np.array(d.Coord()) for d in (pos.Location(), pos.XDirection(),
                                                    pos.YDirection(), pos.Direction()))
        return cls(plane, o, x, y, z, 0.0 if plane else float(elem.Radius()))

    def d1(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points and first derivatives ``(k, 3)`` at ``u, v (k,)``."""
        u = np.asarray(u, dtype=np.float64).reshape(-1, 1)
        v = np.asarray(v, dtype=np.float64).reshape(-1, 1)
        k = len(u)
        if self.plane:
            return self.o + u * self.x + v * self.y, np.tile(self.x, (k, 1)), np.tile(self.y, (k, 1))
        c, s = np.cos(u), np.sin(u)
        r = self.r
        return (self.o + r * (c * self.x + s * self.y) + v * self.z, r * (c * self.y - s * self.x),
                np.tile(self.z, (k, 1)))


    def foot(self, P: np.ndarray, bounds: tuple[float, float, float, float],
             u_wrap: bool) -> tuple[np.ndarray, np.ndarray]:
        """The closest points' parameters ``u, v (k,)`` of ``P (k, 3)`` within ``bounds``
        ``(u0, u1, v0, v1)``, in closed form (what Gauss-Newton converges to; on a cylinder
        it converges only linearly, at the rate distance / radius: a dozen steps a point).

        A plane's coordinates are clipped to the rectangle (its nearest point); a cylinder's
        angle is taken into ``[u0, u0 + 2 pi)`` and, off a partial face, to its nearer end;
        its height is clipped."""
        u0, u1, v0, v1 = bounds
        d = np.asarray(P, dtype=np.float64).reshape(-1, 3) - self.o
        if self.plane:
            return np.clip(d @ self.x, u0, u1), np.clip(d @ self.y, v0, v1)
        u = u0 + np.mod(np.arctan2(d @ self.y, d @ self.x) - u0, 2.0 * np.pi)
        if not u_wrap:  # outside the face's arc: to the nearer of its ends, in angle
            out = u > u1
            u = np.where(out & (u - u1 > u0 + 2.0 * np.pi - u), u0, np.minimum(u, u1))
        return u, np.clip(d @ self.z, v0, v1)


def analytic_d1(adaptor: Any, u: np.ndarray, v: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Exact points and first derivatives ``(k, 3)`` of a plane or a cylinder, vectorised
    (:class:`AnalyticFrame`); None for any other surface (then OCP evaluates point by point:
    about 5 us a point through the bindings, most of a small mechanical face's meshing time).

    Parameters
    ----------
    adaptor : BRepAdaptor_Surface or GeomAdaptor_Surface
    u, v : (k,) float64
    """
    frame = AnalyticFrame.of(adaptor)
    return None if frame is None else frame.d1(u, v)


#: spline samples per direction of a plane's or a cylinder's model: its points come from
#: its formulas (:class:`AnalyticFrame`), the grid only seeds the projection and sizes it
ANALYTIC_GRID = 17


def gauss_newton_step(Su: np.ndarray, Sv: np.ndarray, r: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One damped Gauss-Newton step of foot points in (u, v).

    Parameters
    ----------
    Su, Sv : (k, 3) float64
        The surface's derivatives at the current parameters.
    r : (k, 3) float64
        The points minus their current feet.

    Returns
    -------
    du, dv : (k,) float64
        The step (the 2x2 normal equations, damped by 1e-12 of their trace).
    a, c : (k,) float64
        The damped diagonal ``|Su|^2``, ``|Sv|^2`` (the step's metric).
    """
    a = np.einsum("ij,ij->i", Su, Su)
    b = np.einsum("ij,ij->i", Su, Sv)
    c = np.einsum("ij,ij->i", Sv, Sv)
    g1 = np.einsum("ij,ij->i", Su, r)
    g2 = np.einsum("ij,ij->i", Sv, r)
    mu = 1e-12 * (a + c) + 1e-300
    a, c = a + mu, c + mu
    det = a * c - b * b
    return (c * g1 - b * g2) / det, (a * g2 - b * g1) / det, a, c

class FaceModel:
    """Spline model of one face's surface over its UV bounds."""

    def __init__(self, face: Any, n_grid: int) -> None:
        from OCP.BRep import BRep_Tool
        from OCP.BRepAdaptor import BRepAdaptor_Surface
        from OCP.BRepTools import BRepTools
        from OCP.TopAbs import TopAbs_REVERSED

        self.face = face
        self.adaptor = BRepAdaptor_Surface(face)
        u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
        self.bounds = (u0, u1, v0, v1)
        self.sign = -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0
        self.natural = bool(BRep_Tool.NaturalRestriction_s(face))
        ad = self.adaptor
        self.u_wrap = ad.IsUPeriodic() and abs((u1 - u0) - ad.UPeriod()) < 1e-9 * ad.UPeriod()
        self.v_wrap = ad.IsVPeriodic() and abs((v1 - v0) - ad.VPeriod()) < 1e-9 * ad.VPeriod()
        #: a plane or a cylinder: :meth:`eval` uses its formulas (exact normals: a plane's
        #: mesh stays in its plane to the last digit, where the spline's roundoff tilts them)
        self._frame = AnalyticFrame.of(ad)
        self.analytic = self._frame is not None
        if self.analytic:
            n_grid = min(n_grid, ANALYTIC_GRID)
        self.u = np.linspace(u0, u1, n_grid)
        self.v = np.linspace(v0, v1, n_grid)
        grid = self.evaluate_exact(
            np.repeat(self.u, n_grid), np.tile(self.v, n_grid), with_normal=False
        )[0].reshape(n_grid, n_grid, 3)
        self.grid = grid
        self.splines = [RectBivariateSpline(self.u, self.v, grid[:, :, c], kx=3, ky=3, s=0) for c in range(3)]
        self.scale = float(np.linalg.norm(grid.max(axis=(0, 1)) - grid.min(axis=(0, 1)))) or 1.0
        self._hermite_nodes()
        # sides of the UV rectangle that are real edges (not collapsed to a pole)
        ext = lambda row: float(np.ptp(row, axis=0).max())  # noqa: E731
        tol = 1e-9 * self.scale
        self.real_bounds = (ext(grid[0]) > tol, ext(grid[-1]) > tol, ext(grid[:, 0]) > tol, ext(grid[:, -1]) > tol)

    # vectorised evaluation ------------------------------------------------------------
    def _hermite_nodes(self) -> None:
        """Bicubic Hermite data per grid node from the spline: (nu, nv, 2, 2, 3).

        ``[ks, kt]`` = value, h_v d/dv, h_u d/du, h_u h_v d2/dudv (scaled to unit cells).
        """
        hu, hv = self.u[1] - self.u[0], self.v[1] - self.v[0]
        d = np.empty((len(self.u), len(self.v), 2, 2, 3))
        for c, spl in enumerate(self.splines):
            d[:, :, 0, 0, c] = spl(self.u, self.v)
            d[:, :, 0, 1, c] = hv * spl(self.u, self.v, dy=1)
            d[:, :, 1, 0, c] = hu * spl(self.u, self.v, dx=1)
            d[:, :, 1, 1, c] = hu * hv * spl(self.u, self.v, dx=1, dy=1)
        self._nodes, self._hu, self._hv = d, hu, hv
        # per cell: the four corners' data, (cells, p, q, a, b, 3) flattened to (cells, 16, 3)
        c = np.stack([np.stack([d[:-1, :-1], d[:-1, 1:]], 2), np.stack([d[1:, :-1], d[1:, 1:]], 2)], 2)
        self._cells = np.ascontiguousarray(c.reshape(-1, 16, 3))
        # the same per cell in the power basis: S(s, t) = sum_mn s^m t^n A[cell, m, n]
        M = _HERMITE_POWER  # (p, a, m): contract (p, a) then (q, b), as two BLAS products
        T = np.tensordot(c.reshape(-1, 2, 2, 2, 2, 3), M, axes=([1, 3], [0, 1]))  # k q b c m
        T = np.tensordot(T, M, axes=([1, 2], [0, 1]))  # (k, c, m, n)
        self._power = np.ascontiguousarray(T.transpose(0, 2, 3, 1))

    @staticmethod
    def _basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hermite basis (k, corner, kind) and its derivative, on s in [0, 1]."""
        s2, s3 = s * s, s * s * s
        B = np.stack(
            [np.stack([2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s], -1), np.stack([-2 * s3 + 3 * s2, s3 - s2], -1)], 1
        )
        dB = np.stack(
            [np.stack([6 * s2 - 6 * s, 3 * s2 - 4 * s + 1], -1), np.stack([-6 * s2 + 6 * s, 3 * s2 - 2 * s], -1)], 1
        )
        return B, dB

    def eval(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Surface points and first derivatives (each (k, 3)) of the bicubic model.

        Evaluated in each cell's power basis (:attr:`_power`, the Hermite data converted
        once): a few small einsums per call, where the optimiser calls this on a handful of
        points thousands of times."""
        if self._frame is not None:  # a plane or a cylinder: its exact formulas, as fast
            return self._frame.d1(u, v)
        return _power_eval(self._power, 0, len(self.u), len(self.v), self.u[0], self.v[0],
                           self._hu, self._hv, u, v)

    def clamp(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u0, u1, v0, v1 = self.bounds
        u = u0 + np.mod(u - u0, u1 - u0) if self.u_wrap else np.clip(u, u0, u1)
        v = v0 + np.mod(v - v0, v1 - v0) if self.v_wrap else np.clip(v, v0, v1)
        return u, v

    def on_bound(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(k,) bool: the parameter sits on a non-periodic edge of the UV rectangle."""
        u0, u1, v0, v1 = self.bounds
        tu, tv = 1e-12 * (1.0 + abs(u1 - u0)), 1e-12 * (1.0 + abs(v1 - v0))
        out = np.zeros(len(u), dtype=bool)
        lo_u, hi_u, lo_v, hi_v = self.real_bounds
        if not self.u_wrap:
            out |= (lo_u & (u <= u0 + tu)) | (hi_u & (u >= u1 - tu))
        if not self.v_wrap:
            out |= (lo_v & (v <= v0 + tv)) | (hi_v & (v >= v1 - tv))
        return out

    def newton(self, P: np.ndarray, u: np.ndarray, v: np.ndarray, iters: int = 12) -> tuple[np.ndarray, np.ndarray]:
        """Damped Gauss-Newton for min |S(u, v) - P|^2 on the spline (:meth:`FaceBank.newton`
        on this face alone)."""
        if getattr(self, "_bank", None) is None:
            self._bank = FaceBank([self])
        return self._bank.newton(np.zeros(len(u), dtype=np.int64), P, u, v, iters)

    def exact_d1(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact OCP points and first derivatives at ``u, v`` (each (k,))."""
        from OCP.gp import gp_Pnt, gp_Vec

        if self._frame is not None:
            return self._frame.d1(u, v)
        k = len(u)
        out, Su, Sv = np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        ad = self.adaptor
        for i in range(k):
            ad.D1(float(u[i]), float(v[i]), p, du, dv)
            out[i] = p.X(), p.Y(), p.Z()
            Su[i] = du.X(), du.Y(), du.Z()
            Sv[i] = dv.X(), dv.Y(), dv.Z()
        return out, Su, Sv

    def refine_exact(
        self, P: np.ndarray, u: np.ndarray, v: np.ndarray, iters: int = 1
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gauss-Newton steps on the exact surface; returns ``u, v, foot, unit normal``."""
        for it in range(iters + 1):
            S, Su, Sv = self.exact_d1(u, v)
            if it == iters:
                break
            du, dv, _, _ = gauss_newton_step(Su, Sv, P - S)
            u, v = self.clamp(u + du, v + dv)
        return u, v, S, self._unit_normals(S, u, v, np.cross(Su, Sv))

    def _unit_normals(self, out: np.ndarray, u: np.ndarray, v: np.ndarray, nrm: np.ndarray) -> np.ndarray:
        length = np.linalg.norm(nrm, axis=1)
        bad = length < 1e-14 * max(1.0, float(np.abs(out).max()))
        if np.any(bad):  # singular points (sphere poles): normal from the spline nearby
            eps = 1e-6 * max(self.bounds[1] - self.bounds[0], self.bounds[3] - self.bounds[2])
            uu, vv = self.clamp(u[bad] + eps, v[bad] + eps)
            _, Su, Sv = self.eval(uu, vv)
            nrm[bad] = np.cross(Su, Sv)
            length[bad] = np.linalg.norm(nrm[bad], axis=1)
        return self.sign * nrm / np.maximum(length, 1e-300)[:, None]

    def evaluate_exact(
        self, u: np.ndarray, v: np.ndarray, *, with_normal: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Exact OCP points (and unit normals) at parameters ``u, v`` (each (k,))."""
        from OCP.gp import gp_Pnt

        k = len(u)
        out = np.empty((k, 3))
        nrm = None
        p = gp_Pnt()
        ad = self.adaptor
        if with_normal:
            out, Su, Sv = self.exact_d1(u, v)
            nrm = np.cross(Su, Sv)
        else:
            fast = None if self._frame is None else self._frame.d1(u, v)
            if fast is not None:
                out = fast[0]
            for i in range(k if fast is None else 0):
                ad.D0(float(u[i]), float(v[i]), p)
                out[i] = p.X(), p.Y(), p.Z()
        if nrm is not None:
            nrm = self._unit_normals(out, u, v, nrm)
        return out, nrm


def _power_eval(power: np.ndarray, offset: Any, nu: Any, nv: Any, u0: Any, v0: Any, hu: Any,
                hv: Any, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points and first derivatives ``(k, 3)`` of bicubic cells in the power basis.

    ``power (cells, 4, 4, 3)``; the grid's ``offset`` (first cell), ``nu, nv`` (nodes),
    ``u0, v0`` (first node) and ``hu, hv`` (spacing) are scalars or ``(k,)`` per point."""
    x = (np.asarray(u, dtype=np.float64) - u0) / hu
    y = (np.asarray(v, dtype=np.float64) - v0) / hv
    i = np.clip(np.floor(x).astype(np.int64), 0, nu - 2)
    j = np.clip(np.floor(y).astype(np.int64), 0, nv - 2)
    st = np.stack([x - i, y - j], 1)[:, :, None, None]  # (k, 2, 1, 1)
    # (k, 2 [s, t], 2 [value, derivative], 4 [power]) monomials and their derivatives
    W = st ** _POWERS * _POWER_COEF
    A = power[offset + i * (nv - 1) + j]  # (k, 4, 4, 3)
    T = np.einsum("kjn,kmnc->kjmc", W[:, 1], A)  # t summed: (k, value / d/dt, m, 3)
    R = np.einsum("kim,kjmc->kijc", W[:, 0], T)  # (k, d/ds, d/dt, 3)
    hu, hv = np.reshape(hu, (-1, 1)), np.reshape(hv, (-1, 1))
    return R[:, 0, 0], R[:, 1, 0] / hu, R[:, 0, 1] / hv


class FaceBank:
    """The spline models of several faces as one: evaluation and Gauss-Newton foot points
    for points on many faces in one vectorised call (each point with its face index).

    A multi-face projection (a 45-face shell) otherwise loops over the faces for every seed
    and every Newton step: hundreds of small numpy calls per projection.
    """

    def __init__(self, faces: list[FaceModel]) -> None:
        self.faces = faces
        col = lambda get: np.array([get(f) for f in faces])  # noqa: E731
        self.nu, self.nv = col(lambda f: len(f.u)), col(lambda f: len(f.v))
        self.offset = np.concatenate([[0], np.cumsum((self.nu - 1) * (self.nv - 1))[:-1]])
        self.power = np.concatenate([f._power for f in faces])
        self.u0, self.v0 = col(lambda f: f.u[0]), col(lambda f: f.v[0])
        self.hu, self.hv = col(lambda f: f._hu), col(lambda f: f._hv)
        self.bounds = col(lambda f: f.bounds).reshape(-1, 4)
        self.u_wrap, self.v_wrap = col(lambda f: f.u_wrap), col(lambda f: f.v_wrap)
        self.real_bounds = col(lambda f: f.real_bounds).reshape(-1, 4)
        self.scale = col(lambda f: f.scale)
        self.sign = col(lambda f: f.sign)
        self.analytic = col(lambda f: f.analytic).astype(bool)

    def eval(self, fid: np.ndarray, u: np.ndarray, v: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points and first derivatives ``(k, 3)`` on faces ``fid (k,)`` (planes and
        cylinders by their formulas, like :meth:`FaceModel.eval`)."""
        exact = self.analytic[fid]
        if exact.all() and len(self.faces) == 1:  # one plane or cylinder: its formulas only
            return self.faces[0].eval(u, v)
        spl = np.flatnonzero(~exact)
        k = len(fid)
        S, Su, Sv = np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
        if len(spl):
            f = fid[spl]
            S[spl], Su[spl], Sv[spl] = _power_eval(
                self.power, self.offset[f], self.nu[f], self.nv[f], self.u0[f], self.v0[f],
                self.hu[f], self.hv[f], u[spl], v[spl])
        for f in np.unique(fid[exact]):
            sel = np.flatnonzero(fid == f)
            S[sel], Su[sel], Sv[sel] = self.faces[int(f)].eval(u[sel], v[sel])
        return S, Su, Sv

    def clamp(self, fid: np.ndarray, u: np.ndarray, v: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """Parameters kept in their faces' bounds (wrapped along periodic directions)."""
        u0, u1, v0, v1 = self.bounds[fid].T
        u = np.where(self.u_wrap[fid], u0 + np.mod(u - u0, u1 - u0), np.clip(u, u0, u1))
        v = np.where(self.v_wrap[fid], v0 + np.mod(v - v0, v1 - v0), np.clip(v, v0, v1))
        return u, v

    def on_bound(self, fid: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(k,) bool: the parameter sits on a non-periodic real edge of its face's UV
        rectangle (:meth:`FaceModel.on_bound`)."""
        u0, u1, v0, v1 = self.bounds[fid].T
        tu, tv = 1e-12 * (1.0 + np.abs(u1 - u0)), 1e-12 * (1.0 + np.abs(v1 - v0))
        lo_u, hi_u, lo_v, hi_v = self.real_bounds[fid].T
        on_u = (lo_u & (u <= u0 + tu)) | (hi_u & (u >= u1 - tu))
        on_v = (lo_v & (v <= v0 + tv)) | (hi_v & (v >= v1 - tv))
        return (~self.u_wrap[fid] & on_u) | (~self.v_wrap[fid] & on_v)

    def newton(self, fid: np.ndarray, P: np.ndarray, u: np.ndarray, v: np.ndarray,
               iters: int = 12) -> tuple[np.ndarray, np.ndarray]:
        """Damped Gauss-Newton for min |S(u, v) - P|^2 on each point's face, vectorised.

        Only points that still move are iterated; a point stops when its (clamped) step
        moves its foot by less than 1e-10 of its face's grid size."""
        u, v = np.array(u, dtype=np.float64), np.array(v, dtype=np.float64)
        fid = np.asarray(fid, dtype=np.int64)
        exact = self.analytic[fid]
        for f in np.unique(fid[exact]):  # planes and cylinders: their closed-form feet
            sel = np.flatnonzero(fid == f)
            fm = self.faces[int(f)]
            u[sel], v[sel] = fm._frame.foot(P[sel], fm.bounds, fm.u_wrap)  # type: ignore[union-attr]
        active = np.flatnonzero(~exact)
        tol = 1e-10 * self.scale
        for _ in range(iters):
            if len(active) == 0:
                break
            fa, ua, va = fid[active], u[active], v[active]
            S, Su, Sv = self.eval(fa, ua, va)
            du, dv, a, c = gauss_newton_step(Su, Sv, P[active] - S)
            un, vn = self.clamp(fa, ua + du, va + dv)
            du, dv = un - ua, vn - va
            bd = self.bounds[fa]
            du = np.where(np.abs(du) > 0.5 * (bd[:, 1] - bd[:, 0]), 0.0, du)  # wrapped
            dv = np.where(np.abs(dv) > 0.5 * (bd[:, 3] - bd[:, 2]), 0.0, dv)
            step = np.sqrt(du * du * a + dv * dv * c)
            u[active], v[active] = un, vn
            active = active[step > tol[fa]]
        return u, v

    def unit_normals(self, fid: np.ndarray, X: np.ndarray, u: np.ndarray, v: np.ndarray,
                     Su: np.ndarray, Sv: np.ndarray) -> np.ndarray:
        """Oriented unit normals ``(k, 3)`` from the model's derivatives (per face
        :meth:`FaceModel._unit_normals` where a normal vanishes, at poles)."""
        nrm = np.cross(Su, Sv)
        length = np.linalg.norm(nrm, axis=1)
        bad = length < 1e-14 * max(1.0, float(np.abs(X).max(initial=0.0)))
        out = np.empty_like(nrm)
        sign = self.sign[fid]
        out[~bad] = sign[~bad, None] * nrm[~bad] / length[~bad, None]
        for f in np.unique(fid[bad]):
            sel = np.flatnonzero(bad & (fid == f))
            out[sel] = self.faces[int(f)]._unit_normals(X[sel], u[sel], v[sel], nrm[sel])
        return out


class CurveModel:
    """Spline model of one boundary edge curve."""

    def __init__(self, edge: Any, n_samples: int) -> None:
        from OCP.BRepAdaptor import BRepAdaptor_Curve

        from OCP.GeomAbs import GeomAbs_Circle, GeomAbs_Line

        self.adaptor = BRepAdaptor_Curve(edge)
        self.t0, self.t1 = self.adaptor.FirstParameter(), self.adaptor.LastParameter()
        kind = self.adaptor.GetType()
        xyz = lambda d: np.array(d.Coord())  # noqa: E731
        #: (origin, direction) of a line, (centre, x, y, radius) of a circle (located)
        self._line = self._circle = None
        if kind == GeomAbs_Line:
            lin = self.adaptor.Line()
            self._line = (xyz(lin.Location()), xyz(lin.Direction()))
        elif kind == GeomAbs_Circle:
            circ = self.adaptor.Circle()
            pos = circ.Position()
            self._circle = (xyz(pos.Location()), xyz(pos.XDirection()), xyz(pos.YDirection()),
                            float(circ.Radius()))
        self.t = np.linspace(self.t0, self.t1, n_samples)
        self.samples = self.evaluate_exact(self.t)
        self.spline = CubicSpline(self.t, self.samples, axis=0)
        self.d1 = self.spline.derivative()
        self.d2 = self.d1.derivative()

    def evaluate_exact(self, t: np.ndarray) -> np.ndarray:
        """Exact points ``(k, 3)`` at ``t (k,)``: lines and circles by their formulas (read
        once), other curves point by point through OCP."""
        from OCP.gp import gp_Pnt

        if self._line is not None:
            o, d = self._line
            return o + np.asarray(t, dtype=np.float64).reshape(-1, 1) * d
        if self._circle is not None:
            o, x, y, r = self._circle
            t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
            return o + r * (np.cos(t) * x + np.sin(t) * y)
        p = gp_Pnt()
        out = np.empty((len(t), 3))
        for i in range(len(t)):
            self.adaptor.D0(float(t[i]), p)
            out[i] = p.X(), p.Y(), p.Z()
        return out

    def newton(self, P: np.ndarray, t: np.ndarray, iters: int = 12) -> np.ndarray:
        for _ in range(iters):
            r = self.spline(t) - P
            d1 = self.d1(t)
            d2 = self.d2(t)
            g = np.einsum("ij,ij->i", r, d1)
            h = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", r, d2)
            h = np.where(h > 1e-300, h, np.einsum("ij,ij->i", d1, d1) + 1e-300)
            dt = -g / h
            t = np.clip(t + dt, self.t0, self.t1)
            if np.all(np.abs(dt) <= 1e-14 * (abs(self.t1) + abs(self.t0) + 1.0)):
                break
        return t

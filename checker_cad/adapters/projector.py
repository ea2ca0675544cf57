"""Project points onto a B-rep: foot points and surface normals, batched and vectorised.

Method, per face of the shape:

1. the face's surface is sampled once on a UV grid over its parameter bounds and every
   coordinate is interpolated by a bicubic spline (scipy ``RectBivariateSpline``), which
   gives vectorised values and first derivatives;
2. a start point comes from a k-d tree over the grid samples (natural faces) or the OCP
   tessellation nodes with their UV (trimmed faces, so the start lies inside the trim);
3. damped Gauss-Newton in UV on the spline, for all points of a face at once, clamped to
   the UV bounds (wrapped along periodic directions);
4. the foot point and normal are finally evaluated on the *exact* OCP surface
   (``BRepAdaptor_Surface.D1``) at the UV found, so foot points lie on the CAD surface.

Boundary curves (free edges of an open shape) get the same treatment in one parameter:
:meth:`BrepProjector.project_to_boundary` keeps points on those curves.
:meth:`BrepProjector.reference_for` wraps both into the optimizer's
``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` callable where the mesh's boundary
vertices go to the boundary curves.

CAD libraries are imported lazily (this module is imported only by CAD-facing code).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.interpolate import CubicSpline, RectBivariateSpline
from scipy.spatial import cKDTree

__all__ = ["Projection", "BrepProjector", "MeshProjector"]

log = logging.getLogger("checker_cad.adapters.projector")


@dataclass(frozen=True)
class Projection:
    """Result of projecting ``k`` points.

    Attributes
    ----------
    foot : (k, 3) float64
        Closest points found on the surface (or curve).
    normal : (k, 3) float64
        Unit surface normals at the foot points (outward for solids, the face orientation
        otherwise).
    index : (k,) int64
        Face (or boundary-curve) index of each foot point.
    param : (k, 2) float64
        (u, v) of the foot on its face; for curves ``(t, nan)``.
    distance : (k,) float64
        ``|P - foot|``.
    """

    foot: np.ndarray
    normal: np.ndarray
    index: np.ndarray
    param: np.ndarray
    distance: np.ndarray


class _FaceModel:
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
        """Surface points and first derivatives (each (k, 3)) of the bicubic model."""
        nu, nv = len(self.u), len(self.v)
        x = (np.asarray(u) - self.u[0]) / self._hu
        y = (np.asarray(v) - self.v[0]) / self._hv
        i = np.clip(np.floor(x).astype(np.int64), 0, nu - 2)
        j = np.clip(np.floor(y).astype(np.int64), 0, nv - 2)
        Bs, dBs = self._basis(x - i)  # (k, p, a)
        Bt, dBt = self._basis(y - j)  # (k, q, b)
        C = self._cells[i * (nv - 1) + j]  # (k, 16, 3) in (p, q, a, b) order
        k = len(x)

        def w(A: np.ndarray, B: np.ndarray) -> np.ndarray:  # (k, p, q, a, b) weights
            return (A[:, :, None, :, None] * B[:, None, :, None, :]).reshape(k, 16, 1)

        S = (w(Bs, Bt) * C).sum(axis=1)
        Su = (w(dBs, Bt) * C).sum(axis=1) / self._hu
        Sv = (w(Bs, dBt) * C).sum(axis=1) / self._hv
        return S, Su, Sv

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
        """Damped Gauss-Newton for min |S(u, v) - P|^2 on the spline, vectorised.

        Only points that still move are iterated; a point stops when its (clamped) step
        moves its foot by less than 1e-10 of the face's grid size.
        """
        u, v = u.copy(), v.copy()
        active = np.arange(len(u))
        tol = 1e-10 * self.scale
        for _ in range(iters):
            if len(active) == 0:
                break
            ua, va = u[active], v[active]
            S, Su, Sv = self.eval(ua, va)
            r = P[active] - S
            a = np.einsum("ij,ij->i", Su, Su)
            b = np.einsum("ij,ij->i", Su, Sv)
            c = np.einsum("ij,ij->i", Sv, Sv)
            g1 = np.einsum("ij,ij->i", Su, r)
            g2 = np.einsum("ij,ij->i", Sv, r)
            mu = 1e-12 * (a + c) + 1e-300
            a, c = a + mu, c + mu
            det = a * c - b * b
            un, vn = self.clamp(ua + (c * g1 - b * g2) / det, va + (a * g2 - b * g1) / det)
            du, dv = un - ua, vn - va
            du = np.where(np.abs(du) > 0.5 * (self.bounds[1] - self.bounds[0]), 0.0, du)  # wrapped
            dv = np.where(np.abs(dv) > 0.5 * (self.bounds[3] - self.bounds[2]), 0.0, dv)
            step = np.sqrt(du * du * a + dv * dv * c)
            u[active], v[active] = un, vn
            active = active[step > tol]
        return u, v

    def exact_d1(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact OCP points and first derivatives at ``u, v`` (each (k,))."""
        from OCP.gp import gp_Pnt, gp_Vec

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
            r = P - S
            a = np.einsum("ij,ij->i", Su, Su)
            b = np.einsum("ij,ij->i", Su, Sv)
            c = np.einsum("ij,ij->i", Sv, Sv)
            g1 = np.einsum("ij,ij->i", Su, r)
            g2 = np.einsum("ij,ij->i", Sv, r)
            mu = 1e-12 * (a + c) + 1e-300
            det = (a + mu) * (c + mu) - b * b
            u, v = self.clamp(u + ((c + mu) * g1 - b * g2) / det, v + ((a + mu) * g2 - b * g1) / det)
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
            for i in range(k):
                ad.D0(float(u[i]), float(v[i]), p)
                out[i] = p.X(), p.Y(), p.Z()
        if nrm is not None:
            nrm = self._unit_normals(out, u, v, nrm)
        return out, nrm


class _CurveModel:
    """Spline model of one boundary edge curve."""

    def __init__(self, edge: Any, n_samples: int) -> None:
        from OCP.BRepAdaptor import BRepAdaptor_Curve

        self.adaptor = BRepAdaptor_Curve(edge)
        self.t0, self.t1 = self.adaptor.FirstParameter(), self.adaptor.LastParameter()
        self.t = np.linspace(self.t0, self.t1, n_samples)
        self.samples = self.evaluate_exact(self.t)
        self.spline = CubicSpline(self.t, self.samples, axis=0)
        self.d1 = self.spline.derivative()
        self.d2 = self.d1.derivative()

    def evaluate_exact(self, t: np.ndarray) -> np.ndarray:
        from OCP.gp import gp_Pnt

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


class BrepProjector:
    """Closest points on a B-rep's faces (and on its boundary curves).

    Parameters
    ----------
    shape : build123d / cadquery / OCP shape
    n_grid : int
        Spline samples per UV direction and face (65 is plenty for smooth B-spline faces).
    n_curve : int
        Spline samples per boundary edge.

    Examples
    --------
    >>> proj = BrepProjector(face)                      # doctest: +SKIP
    >>> foot, normal = proj(points)                     # (k, 3), (k, 3)
    """

    def __init__(self, shape: Any, *, n_grid: int = 65, n_curve: int = 257) -> None:
        from checker_cad.adapters.inputs import require_faces, shape_bbox, to_occ_shape

        self.shape = to_occ_shape(shape)
        faces = require_faces(self.shape)
        lo, hi = shape_bbox(self.shape)
        self.bbox_diagonal = float(np.linalg.norm(hi - lo))
        self.faces = [_FaceModel(f, n_grid) for f in faces]
        seeds_xyz, seeds_face, seeds_uv = self._seeds()
        self._tree = cKDTree(seeds_xyz)
        self._seed_face = seeds_face
        self._seed_uv = seeds_uv
        edges, self.corners = self._feature_edges()
        #: boundary and sharp feature curves (points on them stay on them)
        self.curves = [_CurveModel(e, n_curve) for e in edges]
        if self.curves:
            cs = np.concatenate([c.samples for c in self.curves])
            self._curve_tree = cKDTree(cs)
            self._curve_seed = np.concatenate(
                [np.full(len(c.t), i, dtype=np.int64) for i, c in enumerate(self.curves)]
            )
            self._curve_t = np.concatenate([c.t for c in self.curves])

    # ------------------------------------------------------------------ set-up helpers
    def _seeds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from OCP.BRep import BRep_Tool
        from OCP.BRepMesh import BRepMesh_IncrementalMesh
        from OCP.TopLoc import TopLoc_Location

        xyz, fid, uv = [], [], []
        trimmed = [i for i, f in enumerate(self.faces) if not f.natural]
        if trimmed:
            BRepMesh_IncrementalMesh(self.shape, 2e-3 * self.bbox_diagonal, False, 0.2, False)
        for i, fm in enumerate(self.faces):
            if fm.natural:
                g = fm.grid.reshape(-1, 3)
                U, W = np.meshgrid(fm.u, fm.v, indexing="ij")
                xyz.append(g)
                uv.append(np.stack([U.ravel(), W.ravel()], axis=1))
                fid.append(np.full(len(g), i, dtype=np.int64))
                continue
            loc = TopLoc_Location()
            tri = BRep_Tool.Triangulation_s(fm.face, loc)
            if tri is None or tri.NbNodes() == 0 or not tri.HasUVNodes():
                log.warning("face %d has no triangulation; seeding from its full UV grid", i)
                g = fm.grid.reshape(-1, 3)
                U, W = np.meshgrid(fm.u, fm.v, indexing="ij")
                xyz.append(g)
                uv.append(np.stack([U.ravel(), W.ravel()], axis=1))
                fid.append(np.full(len(g), i, dtype=np.int64))
                continue
            n = tri.NbNodes()
            q = np.array([tri.UVNode(j + 1).Coord() for j in range(n)])
            pts, _ = fm.evaluate_exact(q[:, 0], q[:, 1], with_normal=False)
            xyz.append(pts)
            uv.append(q)
            fid.append(np.full(n, i, dtype=np.int64))
        return np.concatenate(xyz), np.concatenate(fid), np.concatenate(uv)

    def _feature_edges(self) -> tuple[list[Any], np.ndarray]:
        """Free edges and sharp (C0) edges between two faces; seams and smooth edges excluded.

        Returns the edges and the (k, 3) points of their end vertices (the shape's corners).
        """
        from OCP.BRep import BRep_Tool
        from OCP.BRepLib import BRepLib
        from OCP.GeomAbs import GeomAbs_C0
        from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX
        from OCP.TopExp import TopExp, TopExp_Explorer
        from OCP.TopoDS import TopoDS
        from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

        BRepLib.EncodeRegularity_s(self.shape, 1e-3)  # mark tangent (G1) edges as regular
        emap = TopTools_IndexedDataMapOfShapeListOfShape()
        TopExp.MapShapesAndAncestors_s(self.shape, TopAbs_EDGE, TopAbs_FACE, emap)
        out, corners = [], []
        for i in range(1, emap.Extent() + 1):
            e = TopoDS.Edge_s(emap.FindKey(i))
            if BRep_Tool.Degenerated_s(e):
                continue
            faces = list(emap.FindFromIndex(i))
            if len(faces) == 1:
                keep = True
            elif len(faces) == 2 and faces[0].IsSame(faces[1]):
                keep = False  # a seam
            else:
                f1, f2 = TopoDS.Face_s(faces[0]), TopoDS.Face_s(faces[1])
                keep = BRep_Tool.Continuity_s(e, f1, f2) == GeomAbs_C0
            if keep:
                out.append(e)
                ex = TopExp_Explorer(e, TopAbs_VERTEX)
                while ex.More():
                    corners.append(BRep_Tool.Pnt_s(TopoDS.Vertex_s(ex.Current())).Coord())
                    ex.Next()
        pts = np.unique(np.round(np.asarray(corners, dtype=np.float64).reshape(-1, 3), 9), axis=0)
        return out, pts

    # ---------------------------------------------------------------------- projection
    def project(
        self,
        P: np.ndarray,
        *,
        k_seeds: int = 8,
        start: Projection | None = None,
        exact: bool = True,
    ) -> Projection:
        """Project points onto the surface.

        Parameters
        ----------
        P : (k, 3) float64
        k_seeds : int
            Nearest seeds tried per point (on different faces where they differ, or where
            the first foot is not a stationary point); the closest resulting foot wins.
        start : Projection, optional
            A previous projection of nearby points (same ``k``): its faces and parameters
            are the first seeds (warm start for repeated calls inside the optimizer).
        exact : bool
            Finish with a Gauss-Newton step on the exact OCP surface and evaluate the foot
            there (foot points on the CAD surface to machine precision). ``False`` stops at
            the spline model (relative error ~1e-6 of the face size; faster, used inside
            the optimizer's iterations).

        Returns
        -------
        Projection
        """
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        k = len(P)
        k_seeds = max(1, min(k_seeds, len(self._seed_face)))
        best_d = np.full(k, np.inf)
        foot = np.zeros((k, 3))
        normal = np.zeros((k, 3))
        face_of = np.zeros(k, dtype=np.int64)
        param = np.zeros((k, 2))
        on_bound = np.zeros(k, dtype=bool)

        def run(rows: np.ndarray, fids: np.ndarray, uv_rows: np.ndarray) -> None:
            for f in np.unique(fids):
                pick = fids == f
                sel = rows[pick]
                fm = self.faces[int(f)]
                uv = uv_rows[pick]
                u, v = fm.newton(P[sel], uv[:, 0], uv[:, 1])
                if exact:
                    u, v, X, N = fm.refine_exact(P[sel], u, v)
                else:
                    X, Su, Sv = fm.eval(u, v)
                    N = fm._unit_normals(X, u, v, np.cross(Su, Sv))
                d = np.linalg.norm(P[sel] - X, axis=1)
                better = d < best_d[sel]
                s = sel[better]
                best_d[s] = d[better]
                foot[s] = X[better]
                normal[s] = N[better]  # type: ignore[index]
                face_of[s] = f
                param[s, 0] = u[better]
                param[s, 1] = v[better]
                on_bound[s] = fm.on_bound(u[better], v[better])

        def stuck() -> np.ndarray:
            # not a stationary point: tangential residual left (at a pole, across a seam)
            r = P - foot
            tang = r - np.einsum("ij,ij->i", r, normal)[:, None] * normal
            out = np.linalg.norm(tang, axis=1) > 1e-6 * (best_d + 1e-3 * self.bbox_diagonal)
            return out & ~on_bound

        all_rows = np.arange(k)
        warm = start is not None and len(start.index) == k
        if warm:
            run(all_rows, start.index, start.param)  # type: ignore[union-attr]
            # only points that are stuck, or at a face edge of a multi-face shape, look further
            rows = np.flatnonzero(stuck() | (on_bound & (len(self.faces) > 1)))
            if len(rows) == 0:
                return Projection(foot, normal, face_of, param, best_d)
            _, idx = self._tree.query(P[rows], k=k_seeds)
            idx = idx.reshape(len(rows), -1)
            first_face = face_of[rows]
            first_col = 0
        else:
            rows = all_rows
            _, idx = self._tree.query(P, k=k_seeds)
            idx = idx.reshape(k, -1)
            first_face = self._seed_face[idx[:, 0]]
            run(rows, first_face, self._seed_uv[idx[:, 0]])
            first_col = 1
        # further seeds: those on another face than the first, and every seed of stuck points
        for col in range(first_col, idx.shape[1]):
            sid = idx[:, col]
            fids = self._seed_face[sid]
            want = (fids != first_face) | stuck()[rows]
            if not np.any(want):
                break
            run(rows[want], fids[want], self._seed_uv[sid[want]])
        return Projection(foot, normal, face_of, param, best_d)

    def project_to_boundary(self, P: np.ndarray) -> Projection:
        """Project points onto the nearest boundary (free edge) or sharp feature curve.

        Normals are the surface normals at the foot points.

        Raises
        ------
        ValueError
            If the shape has no boundary curves (it is closed).
        """
        if not self.curves:
            raise ValueError("the shape is closed: it has no boundary curves to project onto")
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        k = len(P)
        _, idx = self._curve_tree.query(P, k=1)
        cid = self._curve_seed[idx]
        t_all = self._curve_t[idx].copy()
        foot = np.zeros((k, 3))
        for c in np.unique(cid):
            sel = np.flatnonzero(cid == c)
            cm = self.curves[int(c)]
            t = cm.newton(P[sel], t_all[sel])
            t_all[sel] = t
            foot[sel] = cm.evaluate_exact(t)
        on_surface = self.project(foot)
        param = np.stack([t_all, np.full(k, np.nan)], axis=1)
        return Projection(foot, on_surface.normal, cid, param, np.linalg.norm(P - foot, axis=1))

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` for the optimizer."""
        pr = self.project(P)
        return pr.foot, pr.normal

    def distance(self, P: np.ndarray) -> np.ndarray:
        """(k,) distances of points to the surface."""
        return self.project(P).distance

    def reference_for(
        self, boundary_mask: np.ndarray | None, V0: np.ndarray | None = None, *, tol: float = 1e-6
    ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """A projector callable that sends the mesh's boundary vertices to boundary curves.

        Parameters
        ----------
        boundary_mask : (n,) bool or None
            Boundary vertices of the control mesh. When the callable receives ``n`` points
            (all vertices, in order), those rows are projected onto the boundary curves.
        V0 : (n, 3) float64, optional
            The initial vertices: then every vertex within ``tol x`` the bounding-box diagonal
            of a boundary or sharp feature curve is kept on the curves (``boundary_mask`` is
            not needed; a zig-zag mesh boundary off the curves stays free).
        tol : float
        """
        if V0 is not None and self.curves:
            # every vertex that starts on a boundary or sharp feature curve stays on one
            V0 = np.asarray(V0, dtype=np.float64)
            mask = self.project_to_boundary(V0).distance <= tol * self.bbox_diagonal
        elif boundary_mask is not None and self.curves:
            mask = np.asarray(boundary_mask, dtype=bool).copy()
        else:
            mask = np.zeros(0, dtype=bool)

        state: dict[str, Projection] = {}

        def reference(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            P = np.asarray(P, dtype=np.float64)
            pr = self.project(P, start=state.get("last"), exact=False)
            state["last"] = pr
            foot, normal = pr.foot.copy(), pr.normal.copy()
            if len(P) == len(mask) and np.any(mask):
                b = self.project_to_boundary(P[mask])
                foot[mask] = b.foot
                # point-to-plane along the offset from the curve acts as point-to-curve
                # (refreshed every step); on the curve itself the surface normal is used
                off = P[mask] - b.foot
                length = np.linalg.norm(off, axis=1)
                use = length > 1e-12 * self.bbox_diagonal
                nb = b.normal.copy()
                nb[use] = off[use] / length[use, None]
                normal[mask] = nb
            return foot, normal

        return reference


class MeshProjector:
    """Closest points on a triangle mesh (the input surface of a mesh file).

    Exact point-triangle distances against the ``k`` triangles whose centroids are nearest
    (vectorised); normals are the triangle normals, optionally smoothed per vertex.

    Parameters
    ----------
    V : (n, 3) float64
    T : (t, 3) int64  (quads are split into two triangles)
    k : int
        Candidate triangles per point.
    """

    def __init__(self, V: np.ndarray, T: np.ndarray, *, k: int = 16) -> None:
        V = np.asarray(V, dtype=np.float64)
        T = np.asarray(T, dtype=np.int64)
        if T.shape[1] == 4:
            T = np.concatenate([T[:, [0, 1, 2]], T[:, [0, 2, 3]]])
        self.V, self.T = V, T
        self.A, self.B, self.C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
        n = np.cross(self.B - self.A, self.C - self.A)
        self.N = n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        self._tree = cKDTree((self.A + self.B + self.C) / 3.0)
        self.k = int(min(k, len(T)))
        self.bbox_diagonal = float(np.linalg.norm(V.max(0) - V.min(0)))
        # boundary polyline(s): triangle edges used once
        e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
        uniq, counts = np.unique(e, axis=0, return_counts=True)
        self.boundary_edges = uniq[counts == 1]
        if len(self.boundary_edges):
            S0, S1 = V[self.boundary_edges[:, 0]], V[self.boundary_edges[:, 1]]
            self._seg = (S0, S1)
            self._seg_tree = cKDTree(0.5 * (S0 + S1))
        self.curves = list(range(len(self.boundary_edges)))  # non-empty when there is a boundary

    def project(self, P: np.ndarray, **_: Any) -> Projection:
        """Closest points on the triangles (keyword options of the B-rep version are ignored)."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        _, cand = self._tree.query(P, k=self.k)
        cand = cand.reshape(len(P), -1)
        Q = _closest_on_triangles(
            np.repeat(P, cand.shape[1], axis=0),
            self.A[cand.ravel()],
            self.B[cand.ravel()],
            self.C[cand.ravel()],
        ).reshape(len(P), -1, 3)
        d = np.linalg.norm(Q - P[:, None, :], axis=2)
        j = np.argmin(d, axis=1)
        rows = np.arange(len(P))
        tri = cand[rows, j]
        foot = Q[rows, j]
        return Projection(foot, self.N[tri], tri, np.full((len(P), 2), np.nan), d[rows, j])

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pr = self.project(P)
        return pr.foot, pr.normal

    def distance(self, P: np.ndarray) -> np.ndarray:
        return self.project(P).distance

    def project_to_boundary(self, P: np.ndarray) -> Projection:
        """Closest points on the mesh's boundary polyline(s); normals of the nearest triangles."""
        if not len(self.boundary_edges):
            raise ValueError("the mesh is closed: it has no boundary to project onto")
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        k = int(min(8, len(self.boundary_edges)))
        _, cand = self._seg_tree.query(P, k=k)
        cand = cand.reshape(len(P), -1)
        S0, S1 = self._seg[0][cand], self._seg[1][cand]  # (p, k, 3)
        d = S1 - S0
        t = np.einsum("pkj,pkj->pk", P[:, None, :] - S0, d) / np.maximum(np.einsum("pkj,pkj->pk", d, d), 1e-300)
        Q = S0 + np.clip(t, 0.0, 1.0)[..., None] * d
        dist = np.linalg.norm(Q - P[:, None, :], axis=2)
        j = np.argmin(dist, axis=1)
        rows = np.arange(len(P))
        foot = Q[rows, j]
        return Projection(foot, self.project(foot).normal, cand[rows, j], np.full((len(P), 2), np.nan), dist[rows, j])

    def reference_for(
        self, boundary_mask: np.ndarray | None, V0: np.ndarray | None = None, *, tol: float = 1e-6
    ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """Same interface as :meth:`BrepProjector.reference_for` (boundary polyline snapping)."""
        return BrepProjector.reference_for(self, boundary_mask, V0, tol=tol)  # type: ignore[arg-type]


def _closest_on_triangles(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Closest points on triangles ``(A, B, C)`` to ``P`` (all (k, 3)), vectorised.

    Region tests of Ericson, *Real-Time Collision Detection*, Sec. 5.1.5.
    """
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    ab, ac, ap = B - A, C - A, P - A
    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = P - B
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = P - C
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > 1e-300, denom, 1e-300)
    v = vb / denom
    w = vc / denom
    out = A + ab * v[:, None] + ac * w[:, None]  # interior
    # edges
    with np.errstate(divide="ignore", invalid="ignore"):
        m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = np.where(m_ab, d1 / (d1 - d3), 0)
        out = np.where(m_ab[:, None], A + ab * t[:, None], out)
        m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = np.where(m_ac, d2 / (d2 - d6), 0)
        out = np.where(m_ac[:, None], A + ac * t[:, None], out)
        m_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        t = np.where(m_bc, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0)
        out = np.where(m_bc[:, None], B + (C - B) * t[:, None], out)
    # vertices
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], A, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], B, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], C, out)
    return out

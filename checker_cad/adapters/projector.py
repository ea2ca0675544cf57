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
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from checker_cad.adapters.surface_model import CurveModel, FaceBank, FaceModel
from checker_cad.projection import Projection, ProjectorFn, boundary_reference

__all__ = ["Projection", "BrepProjector"]

log = logging.getLogger("checker_cad.adapters.projector")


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
        self.faces = [FaceModel(f, n_grid) for f in faces]
        self._bank = FaceBank(self.faces)
        seeds_xyz, seeds_face, seeds_uv = self._seeds()
        self._tree = cKDTree(seeds_xyz)
        self._seed_face = seeds_face
        self._seed_uv = seeds_uv
        edges, self.corners = self._feature_edges()
        #: boundary and sharp feature curves (points on them stay on them)
        self.curves = [CurveModel(e, n_curve) for e in edges]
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
        from OCP.TopAbs import TopAbs_VERTEX
        from OCP.TopExp import TopExp_Explorer
        from OCP.TopoDS import TopoDS

        from checker_cad.adapters.regions import edge_face_map, edge_kind

        emap = edge_face_map(self.shape)  # tangent (G1) edges marked regular first
        out, corners = [], []
        for i in range(1, emap.Extent() + 1):
            e = TopoDS.Edge_s(emap.FindKey(i))
            keep = edge_kind(e, list(emap.FindFromIndex(i))) in ("free", "sharp")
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
        if k == 0:  # no points (e.g. no vertex on a curve to snap): no feet
            return _Feet.empty(0).projection()
        k_seeds = max(1, min(k_seeds, len(self._seed_face)))
        best = _Feet.empty(k)
        all_rows = np.arange(k)
        warm = start is not None and len(start.index) == k
        if warm:
            self._newton(P, best, all_rows, start.index, start.param, exact)  # type: ignore[union-attr]
            # only points that are stuck, or at a face edge of a multi-face shape, look further
            rows = np.flatnonzero(self._stuck(P, best) | (best.on_bound & (len(self.faces) > 1)))
            if len(rows) == 0:
                return best.projection()
            _, idx = self._tree.query(P[rows], k=k_seeds)
            idx = idx.reshape(len(rows), -1)
            first_face = best.face_of[rows]
            first_col = 0
        else:
            rows = all_rows
            _, idx = self._tree.query(P, k=k_seeds)
            idx = idx.reshape(k, -1)
            first_face = self._seed_face[idx[:, 0]]
            self._newton(P, best, rows, first_face, self._seed_uv[idx[:, 0]], exact)
            first_col = 1
        # further seeds: those on another face than the first, and every seed of stuck points
        for col in range(first_col, idx.shape[1]):
            sid = idx[:, col]
            fids = self._seed_face[sid]
            want = (fids != first_face) | self._stuck(P, best)[rows]
            if not np.any(want):
                break
            self._newton(P, best, rows[want], fids[want], self._seed_uv[sid[want]], exact)
        return best.projection()

    def _newton(self, P: np.ndarray, best: "_Feet", rows: np.ndarray, fids: np.ndarray,
                uv_rows: np.ndarray, exact: bool) -> None:
        """Newton projections of ``P[rows]`` from seeds (face ``fids``, parameters ``uv_rows
        (r, 2)``); feet closer than ``best``'s replace them. The Newton steps run on all
        faces at once (:class:`~checker_cad.adapters.surface_model.FaceBank`); the exact
        finish evaluates OCP face by face."""
        fids = np.asarray(fids, dtype=np.int64)
        Pr = P[rows]
        u, v = self._bank.newton(fids, Pr, uv_rows[:, 0], uv_rows[:, 1])
        if exact:
            X, N = np.empty_like(Pr), np.empty_like(Pr)
            for f in np.unique(fids):
                pick = np.flatnonzero(fids == f)
                u[pick], v[pick], X[pick], N[pick] = self.faces[int(f)].refine_exact(
                    Pr[pick], u[pick], v[pick])
        else:
            X, Su, Sv = self._bank.eval(fids, u, v)
            N = self._bank.unit_normals(fids, X, u, v, Su, Sv)
        d = np.linalg.norm(Pr - X, axis=1)
        better = d < best.d[rows]
        s = rows[better]
        best.d[s] = d[better]
        best.foot[s] = X[better]
        best.normal[s] = N[better]
        best.face_of[s] = fids[better]
        best.param[s, 0] = u[better]
        best.param[s, 1] = v[better]
        best.on_bound[s] = self._bank.on_bound(fids[better], u[better], v[better])

    def _stuck(self, P: np.ndarray, best: "_Feet") -> np.ndarray:
        """Feet that are not stationary points: a tangential residual is left (at a pole,
        across a seam), away from the face bounds."""
        r = P - best.foot
        tang = r - np.einsum("ij,ij->i", r, best.normal)[:, None] * best.normal
        out = np.linalg.norm(tang, axis=1) > 1e-6 * (best.d + 1e-3 * self.bbox_diagonal)
        return out & ~best.on_bound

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
        if k == 0:
            return _Feet.empty(0).projection()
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
    ) -> ProjectorFn:
        """A projector callable that sends the mesh's boundary vertices to boundary curves
        (:func:`checker_cad.projection.boundary_reference`)."""
        return boundary_reference(self, boundary_mask, V0, tol=tol)


@dataclass
class _Feet:
    """The closest feet found so far for ``k`` points (:meth:`BrepProjector.project`)."""

    d: np.ndarray  # (k,) distances, inf before the first foot
    foot: np.ndarray  # (k, 3)
    normal: np.ndarray  # (k, 3)
    face_of: np.ndarray  # (k,) int64
    param: np.ndarray  # (k, 2)
    on_bound: np.ndarray  # (k,) bool: the foot is on its face's parameter bounds

    @classmethod
    def empty(cls, k: int) -> "_Feet":
        return cls(np.full(k, np.inf), np.zeros((k, 3)), np.zeros((k, 3)),
                   np.zeros(k, dtype=np.int64), np.zeros((k, 2)), np.zeros(k, dtype=bool))

    def projection(self) -> Projection:
        return Projection(self.foot, self.normal, self.face_of, self.param, self.d)


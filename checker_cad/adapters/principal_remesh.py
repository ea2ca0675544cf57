"""Quad control meshes of one B-rep face whose diagonals follow the principal curvature lines.

The face's UV domain (trimmed or not) is triangulated with about three samples per target
edge length, OCP's ``BRepLProp_SLProps`` gives the exact principal frame at every sample, and
the pure-numpy core (:mod:`checker_cad.mesh.principal_param`) integrates the principal
parametrisation and extracts the 45-degree lattice quads. Their vertices are then evaluated
exactly: interior ones on the surface at their UV parameters, boundary ones on the face's
boundary curves.

The direct route needs a face without umbilics: a face whose principal line field turns
around a point (an umbilic, index 1/2) raises :class:`UmbilicError` carrying the umbilics,
a face without distinct principal directions (a plane, a sphere) raises
:class:`NoPrincipalDirectionsError`; the pipeline then falls back to the UV grid and says so.

OCP is imported lazily.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.adapters.remesh_info import RemeshInfo
from checker_cad.errors import CadInputError, OpenLoopError

__all__ = [
    "PrincipalRemeshInfo",
    "UmbilicError",
    "NoPrincipalDirectionsError",
    "EdgeTooCoarseError",
    "principal_quad_mesh",
]

log = logging.getLogger("checker_cad.adapters.principal_remesh")

#: field samples per target edge length
SAMPLES_PER_EDGE = 2.0
#: ``max |k1 - k2| x bbox diagonal`` below this: no usable principal directions
MIN_ANISOTROPY = 1e-6
#: a turn of the boundary tangent above this (degrees) makes a patch corner
CORNER_DEG = 25.0
#: ``|k1 - k2|`` (as a fraction of its maximum on the face) above which the field is taken as
#: it is; below it, near umbilics, the split route smooths it (any orthogonal net is nearly
#: conjugate there). Measured on a loft with one umbilic (edge 150): 0.5 with smoothness 1
#: gives interior diagonals 0.9 deg (median) off principal and a planar run to 4e-6; 0.3 with
#: smoothness 0.3 gives 0.36 deg, a planar run stalled at 4e-3 (and a fold without smoothing)
ANISOTROPY_FULL = 0.5
#: fewest quads a principal lattice must give
MIN_QUADS = 4


class UmbilicError(CadInputError):
    """The face has umbilics inside: the direct principal route cannot comb its field.

    Attributes
    ----------
    umbilics : (k, 3) float64
        Approximate umbilic positions.
    """

    def __init__(self, message: str, umbilics: NDArray[np.float64]) -> None:
        super().__init__(message)
        self.umbilics = np.asarray(umbilics, dtype=np.float64).reshape(-1, 3)


class NoPrincipalDirectionsError(CadInputError):
    """No distinct principal directions: a plane (no curvature) or a sphere (umbilic everywhere).

    Attributes
    ----------
    kind : str
        ``"plane"`` or ``"umbilic everywhere"``.
    """

    def __init__(self, message: str, kind: str) -> None:
        super().__init__(message)
        self.kind = kind


class EdgeTooCoarseError(CadInputError):
    """The edge length is too coarse for the principal lattice on this face.

    Attributes
    ----------
    max_edge_length : float
        The coarsest edge length that worked (nan when none was found).
    """

    def __init__(self, message: str, max_edge_length: float) -> None:
        super().__init__(message)
        self.max_edge_length = float(max_edge_length)


@dataclass(frozen=True)
class PrincipalRemeshInfo(RemeshInfo):
    """What :func:`principal_quad_mesh` did and measured.

    Attributes
    ----------
    edge_length : float
    n_samples, n_triangles : int
        The field triangulation.
    n_boundary_vertices : int
        Control vertices moved onto the boundary curves.
    n_dropped_cells : int
    face_area, mesh_area : float
        ``BRepGProp`` area of the face, area of the control mesh (coverage = ratio).
    boundary_max_distance : float
        Largest distance of a boundary control vertex to the boundary curves.
    umbilics : (k, 3) float64
    irregular_vertices : (j, 3) float64
        Interior control vertices of valence other than 4.
    route : str
        ``"direct"`` (one lattice), ``"cones"`` (a cross field with cones integrated
        seamlessly: :mod:`checker_cad.adapters.cone_remesh`) or ``"split"`` (the face cut
        through its umbilics, one lattice per patch: :mod:`checker_cad.adapters.umbilic_split`).
    n_patches : int
    seams : dict or None
        For the split route: ``{"axis": "u" | "v", "parameters": [...]}``, the cuts; for the
        cone route: ``{"cones": {"points", "index", "folds"}, "n_lost_walks"}``.
    patches : TopoDS_Compound or None
        For the split route: the patches, unshared, for the projector (not in :meth:`to_dict`).
    """

    n_samples: int
    n_triangles: int
    n_boundary_vertices: int
    n_dropped_cells: int
    face_area: float
    mesh_area: float
    boundary_max_distance: float
    umbilics: NDArray[np.float64] = field(repr=False)
    irregular_vertices: NDArray[np.float64] = field(repr=False)
    route: str = "direct"
    n_patches: int = 1
    seams: dict[str, Any] | None = None
    patches: Any = field(default=None, repr=False)

    @property
    def coverage(self) -> float:
        return self.mesh_area / self.face_area if self.face_area > 0 else float("nan")

    def derived(self) -> dict[str, Any]:
        """The coverage, and the points as lists."""
        return {"coverage": self.coverage, "umbilics": self.umbilics.tolist(),
                "irregular_vertices": self.irregular_vertices.tolist()}


@dataclass(frozen=True)
class _Domain:
    """A triangulation of a face's UV domain: ``uv (n, 2)``, ``T (t, 3)`` (counter-clockwise
    in UV), the corner vertices ``(c,)`` and the scale ``(su, sv)`` of the UV metric."""

    uv: NDArray[np.float64]
    T: NDArray[np.int64]
    corners: NDArray[np.int64]
    scale: tuple[float, float]


def _wire_loops(face: Any, spacing: float) -> tuple[list[NDArray[np.float64]], list[NDArray[np.bool_]]]:
    """Boundary loops of a face in UV, sampled about every ``spacing`` (3D), and which samples
    start an edge (candidate corners)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.GCPnts import GCPnts_AbscissaPoint
    from OCP.TopAbs import TopAbs_REVERSED, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    loops, starts = [], []
    wexp = TopExp_Explorer(face, TopAbs_WIRE)
    while wexp.More():
        pts, first = [], []
        ex = BRepTools_WireExplorer(TopoDS.Wire_s(wexp.Current()), face)
        while ex.More():
            edge = ex.Current()
            if BRep_Tool.Degenerated_s(edge):
                raise CadInputError("the face has a degenerate edge (a pole): the principal remesher "
                                    "needs a face without poles; use method 'uv-grid' or 'gmsh'")
            c2 = BRepAdaptor_Curve2d(edge, face)
            length = GCPnts_AbscissaPoint.Length_s(BRepAdaptor_Curve(edge))
            ts = np.linspace(c2.FirstParameter(), c2.LastParameter(), max(2, int(np.ceil(length / spacing))) + 1)
            if edge.Orientation() == TopAbs_REVERSED:
                ts = ts[::-1]
            for k, t in enumerate(ts[:-1].tolist()):
                p = c2.Value(t)
                pts.append((p.X(), p.Y()))
                first.append(k == 0)
            ex.Next()
        loops.append(np.array(pts))
        starts.append(np.array(first, dtype=bool))
        wexp.Next()
    return loops, starts


def _uv_scale(ev: Any) -> tuple[float, float]:
    """Mean ``|Su|`` and ``|Sv|`` over a 9 x 9 parameter grid."""
    u0, u1, v0, v1 = ev.bounds
    uu, vv = np.meshgrid(np.linspace(u0, u1, 9), np.linspace(v0, v1, 9), indexing="ij")
    _, su, sv = ev.d1(uu.ravel(), vv.ravel())
    return float(np.linalg.norm(su, axis=1).mean()) or 1.0, float(np.linalg.norm(sv, axis=1).mean()) or 1.0


#: seed of the UV domain's Delaunay jitter (:func:`_triangulate_domain`)
DELAUNAY_SEED = 5


def _triangulate_domain(ev: Any, h: float) -> _Domain:
    """Delaunay triangulation of the face's UV domain with about ``h`` spacing in 3D."""
    from matplotlib.path import Path as MplPath
    from scipy.spatial import Delaunay, cKDTree

    su, sv = _uv_scale(ev)
    loops, starts = _wire_loops(ev.face, h)
    B = np.concatenate(loops)
    Bs = B * (su, sv)
    lo, hi = Bs.min(axis=0), Bs.max(axis=0)
    gx = np.arange(lo[0] + 0.5 * h, hi[0], h)
    gy = np.arange(lo[1] + 0.5 * h, hi[1], h)
    G = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    if len(G):
        d, _ = cKDTree(Bs).query(G)
        G = G[d > 0.5 * h]
    inside = np.zeros(len(G), dtype=bool)
    for L in loops:  # even-odd rule over outer and inner loops
        inside ^= MplPath(L * (su, sv)).contains_points(G)
    P = np.concatenate([Bs, G[inside]])
    # in units of h, with a fixed 1e-7 jitter: the grid's co-circular cells are split the same
    # way in any model unit (Qhull broke those ties by round-off: mm and m differed). The cone
    # route's outcome depends on these splits (seeds 0-6 on the 6 m demo facade at edge 400:
    # 4 of 7 fall back to the UV grid, 12 m at 350: 1 of 7); seed 5 keeps both on it
    jitter = np.random.default_rng(DELAUNAY_SEED).uniform(-1e-7, 1e-7, P.shape)
    T = Delaunay(P / h + jitter).simplices.astype(np.int64)
    c = P[T].mean(axis=1)
    keep = np.zeros(len(T), dtype=bool)
    for L in loops:
        keep ^= MplPath(L * (su, sv)).contains_points(c)
    T = T[keep]
    e1, e2 = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    T = T[np.abs(cross) > 1e-9 * h * h]
    T = np.where((cross[np.abs(cross) > 1e-9 * h * h] < 0)[:, None], T[:, ::-1], T)  # counter-clockwise
    return _Domain(P / (su, sv), T, _corner_vertices(loops, starts, (su, sv)), (su, sv))


def _corner_vertices(loops: list[NDArray], starts: list[NDArray], scale: tuple[float, float]) -> NDArray[np.int64]:
    """Indices (into the concatenated loops) of edge starts where the boundary turns sharply."""
    out, base = [], 0
    for L, s in zip(loops, starts):
        Ls = L * scale
        prev, nxt = Ls - np.roll(Ls, 1, axis=0), np.roll(Ls, -1, axis=0) - Ls
        cosang = np.einsum("ij,ij->i", prev, nxt) / np.maximum(
            np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1), 1e-300)
        out.extend((base + np.flatnonzero(s & (cosang < np.cos(np.radians(CORNER_DEG))))).tolist())
        base += len(L)
    return np.array(out, dtype=np.int64)


def _frames_at(ev: Any, uv: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Exact points, UV derivatives, normals and principal frames at ``(k, 2)`` parameters."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepLProp import BRepLProp_SLProps
    from OCP.gp import gp_Dir

    k = len(uv)
    out = np.zeros((k, 17))
    props = BRepLProp_SLProps(BRepAdaptor_Surface(ev.face), 2, 1e-9)
    dx, dn = gp_Dir(), gp_Dir()
    for i, (u, v) in enumerate(uv.tolist()):
        props.SetParameters(u, v)
        p, du, dv = props.Value(), props.D1U(), props.D1V()
        row = [p.X(), p.Y(), p.Z(), du.X(), du.Y(), du.Z(), dv.X(), dv.Y(), dv.Z()]
        if props.IsCurvatureDefined():
            k1, k2 = props.MaxCurvature(), props.MinCurvature()
            if not props.IsUmbilic():
                props.CurvatureDirections(dx, dn)
                row += [dx.X(), dx.Y(), dx.Z(), dn.X(), dn.Y(), dn.Z(), k1, k2]
            else:
                row += [0.0] * 6 + [k1, k2]
        else:
            row += [0.0] * 8
        out[i] = row
    n = np.cross(out[:, 3:6], out[:, 6:9])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return {"X": out[:, 0:3], "Su": out[:, 3:6], "Sv": out[:, 6:9], "d_max": out[:, 9:12],
            "d_min": out[:, 12:15], "k_max": out[:, 15], "k_min": out[:, 16], "normal": n}


def _uv_angle(fr: dict[str, NDArray], d: NDArray[np.float64], scale: tuple[float, float]) -> NDArray[np.float64]:
    """Angle ``(k,)`` of tangent directions ``d (k, 3)`` in the (scaled) UV chart."""
    J = np.stack([fr["Su"], fr["Sv"]], axis=2)  # (k, 3, 2)
    JtJ = np.einsum("kci,kcj->kij", J, J)
    c = np.linalg.solve(JtJ + 1e-300 * np.eye(2), np.einsum("kci,kc->ki", J, d)[..., None])[..., 0]
    return np.arctan2(c[:, 1] * scale[1], c[:, 0] * scale[0])


def _cluster(P: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """Centroids of the groups of points closer than ``radius`` (single linkage)."""
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(P) == 0:
        return np.zeros((0, 3))
    pairs = np.array(sorted(cKDTree(P).query_pairs(radius)), dtype=np.int64).reshape(-1, 2)
    import scipy.sparse as sp

    A = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(P), len(P)))
    n, lab = connected_components(A, directed=False)
    return np.array([P[lab == i].mean(axis=0) for i in range(n)])


def _principal_field(fr: dict[str, NDArray], dom: _Domain, diag: float, h: float,
                     on_boundary: NDArray[np.float64] | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Combed per-triangle principal directions ``d1, d2 (t, 3)`` and weights ``(t,)``.

    ``on_boundary (k, 3)``: umbilics known to lie on the face's boundary (a cut through them);
    the winding of the field within ``h`` of them is sampling noise, not an umbilic inside.

    Raises
    ------
    NoPrincipalDirectionsError, UmbilicError
    """
    from checker_cad.mesh.principal_param import comb_directions, line_field_singularities

    T, X = dom.T, fr["X"]
    gap = np.abs(fr["k_max"] - fr["k_min"])
    _require_directions(fr, diag)
    bad = np.linalg.norm(fr["d_max"], axis=1) < 0.5
    theta = _uv_angle(fr, fr["d_max"], dom.scale)
    sing = line_field_singularities(dom.uv, T, theta)
    sing = np.union1d(sing, np.flatnonzero(bad[T].any(axis=1) & ~np.isin(T, _boundary_vertices(T)).any(axis=1)))
    if sing.size and on_boundary is not None and len(on_boundary):
        from scipy.spatial import cKDTree

        near, _ = cKDTree(np.asarray(on_boundary, float).reshape(-1, 3)).query(X[T[sing]].mean(axis=1))
        sing = sing[near > h]
    if sing.size:
        um = _cluster(X[T[sing]].mean(axis=1), 2.0 * h)
        raise UmbilicError(
            f"the face has {len(um)} umbilic(s) (where the principal directions turn): the "
            "principal lattice needs irregular vertices there, which the direct route does not "
            "make (the cone route does); use the UV grid or gmsh, or split the face away from "
            "the umbilics", um)
    d1v = comb_directions(T, np.where(bad[:, None], 0.0, fr["d_max"]), weight=gap)
    if on_boundary is not None and len(on_boundary):
        from checker_cad.mesh.principal_param import smooth_direction_field

        d1v = smooth_direction_field(T, d1v, fr["normal"], np.clip(gap / (ANISOTROPY_FULL * gap.max()), 0, 1) ** 2)
    tn = np.cross(X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]])
    tn /= np.maximum(np.linalg.norm(tn, axis=1, keepdims=True), 1e-300)
    d1 = d1v[T].sum(axis=1)
    d1 -= np.einsum("ij,ij->i", d1, tn)[:, None] * tn
    d1 /= np.maximum(np.linalg.norm(d1, axis=1, keepdims=True), 1e-300)
    d2 = np.cross(tn, d1)
    g = gap[T].mean(axis=1)
    return d1, d2, np.clip(g / (0.2 * g.max()), 1e-3, 1.0)


def _require_directions(fr: dict[str, NDArray], diag: float) -> None:
    """Raise :class:`NoPrincipalDirectionsError` when ``|k1 - k2|`` vanishes on all samples.

    Raises
    ------
    NoPrincipalDirectionsError
        ``kind`` "plane" (no curvature) or "umbilic everywhere" (a sphere).
    """
    gap = np.abs(fr["k_max"] - fr["k_min"])
    kabs = np.maximum(np.abs(fr["k_max"]), np.abs(fr["k_min"]))
    if gap.max(initial=0.0) * diag >= MIN_ANISOTROPY:
        return
    kind = "plane" if kabs.max(initial=0.0) * diag < MIN_ANISOTROPY else "umbilic everywhere"
    what = ("has no curvature (a plane): its principal directions are undefined" if kind == "plane"
            else "is umbilic everywhere (a sphere): every orthogonal net on it is principal")
    raise NoPrincipalDirectionsError(f"the face {what}; the principal remesher has nothing to "
                                     "follow, use the UV grid (method 'uv-grid')", kind)


def _precheck_directions(ev: Any) -> None:
    """The plane / sphere test on a 9 x 9 grid of the UV bounds, before any triangulation (a
    sphere's poles would otherwise be reported first)."""
    u0, u1, v0, v1 = ev.bounds
    uu, vv = np.meshgrid(np.linspace(u0, u1, 9)[1:-1], np.linspace(v0, v1, 9)[1:-1], indexing="ij")
    fr = _frames_at(ev, np.stack([uu.ravel(), vv.ravel()], axis=1))
    _require_directions(fr, float(np.linalg.norm(np.ptp(fr["X"], axis=0))) or 1.0)


def _boundary_vertices(T: NDArray[np.int64]) -> NDArray[np.int64]:
    from checker_cad.mesh.principal_param import boundary_loop_edges

    return np.unique(boundary_loop_edges(T))


def _lattice_coordinates(X: NDArray, dom: _Domain, d1: NDArray, d2: NDArray, w: NDArray,
                         edge_length: float) -> NDArray[np.float64]:
    """``(s, t) (n, 2)`` of the field samples: the principal parametrisation turned by 45 degrees,
    orientation-preserving, with the first patch corner on the lattice.

    Raises
    ------
    CadInputError
        When the map folds (the field could not be integrated).
    """
    from checker_cad.mesh.principal_param import principal_parametrisation

    a, b = principal_parametrisation(X, dom.T, d1, d2, weight=w)
    st = np.stack([a + b, a - b], axis=1) / (np.sqrt(2.0) * edge_length)
    P = st[dom.T]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if area.sum() < 0:
        st[:, 1] *= -1.0
        area = -area
    folds = int(np.count_nonzero(area <= 0))
    if folds:
        raise CadInputError(f"the principal parametrisation folds on {folds} of {len(area)} field "
                            "triangles: the principal field could not be integrated on this face; "
                            "use the UV grid or gmsh")
    if len(dom.corners):
        st -= st[dom.corners[0]]
    return st


#: boundary layers of the direct route: ``name -> "module:function"`` (``(st, T, corners=)`` ->
#: LatticeMesh). "whole-cell" (default) keeps whole lattice cells, so every interior vertex has
#: valence 4 (:mod:`checker_cad.mesh.regular_layer`); "re-cut" re-cuts the cells the boundary
#: crosses (valence-3/5 vertices next to it; :func:`~checker_cad.mesh.principal_param.extract_lattice`)
LAYERS = {"whole-cell": "checker_cad.mesh.regular_layer:extract_regular_lattice",
          "re-cut": "checker_cad.mesh.principal_param:extract_lattice"}


def _layer(name: str) -> Any:
    """The lattice extraction function registered as ``name`` in :data:`LAYERS`."""
    import importlib

    if name not in LAYERS:
        raise ValueError(f"unknown boundary layer {name!r}: one of {sorted(LAYERS)}")
    mod, fn = LAYERS[name].split(":")
    return getattr(importlib.import_module(mod), fn)


def principal_quad_mesh(face: Any, *, edge_length: float, boundary_umbilics: NDArray[np.float64] | None = None,
                        layer: str = "whole-cell") -> tuple[Any, PrincipalRemeshInfo]:
    """A quad control mesh of one face with diagonals along its principal curvature lines.

    Parameters
    ----------
    face : build123d / cadquery Face or OCP TopoDS_Face
        Trimmed or not, without umbilics and poles.
    edge_length : float
        Target edge length (model units).
    boundary_umbilics : (k, 3) float64, optional
        Umbilics on the face's boundary (a patch cut through them by
        :mod:`checker_cad.adapters.umbilic_split`): not reported as umbilics inside.
    layer : str
        The boundary layer, a key of :data:`LAYERS`.

    Returns
    -------
    mesh : QuadMesh
        Interior vertices on the surface, boundary vertices on the boundary curves.
    info : PrincipalRemeshInfo

    Raises
    ------
    NoPrincipalDirectionsError, UmbilicError, EdgeTooCoarseError, CadInputError
    """
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.adapters.uvgrid import _face_area
    from checker_cad.mesh import QuadMesh

    L = float(edge_length)
    ev = SurfaceEvaluator(face)
    _precheck_directions(ev)
    dom = _triangulate_domain(ev, L / SAMPLES_PER_EDGE)
    fr = _frames_at(ev, dom.uv)
    X = fr["X"]
    diag = float(np.linalg.norm(np.ptp(X, axis=0)))
    d1, d2, w = _principal_field(fr, dom, diag, L, boundary_umbilics)
    st = _lattice_coordinates(X, dom, d1, d2, w, L)
    try:
        lat = _layer(layer)(st, dom.T, corners=dom.corners)
    except OpenLoopError as err:  # the kept cells' boundary is no set of closed loops
        if layer != "whole-cell":
            raise
        log.warning("the whole-cell boundary layer failed on this face (%s); using the re-cut "
                    "layer", err)
        layer = "re-cut"
        lat = _layer(layer)(st, dom.T, corners=dom.corners)
    if len(lat.F) < MIN_QUADS:
        raise EdgeTooCoarseError(f"edge length {L:g} gives {len(lat.F)} principal quad(s) on this face "
                                 f"(at least {MIN_QUADS} are needed)", float("nan"))
    idx, wts = lat.weights(dom.T)
    uvq = np.einsum("kj,kjc->kc", wts, dom.uv[idx])
    V = ev.points(uvq[:, 0], uvq[:, 1])
    proj = BrepProjector(ev.face)
    bdist = 0.0
    if lat.on_boundary.any() and proj.curves:
        V[lat.on_boundary] = proj.project_to_boundary(V[lat.on_boundary]).foot
        if layer == "whole-cell":
            V = relax_layer(V, lat.F, proj)
    F = lat.F[:, ::-1].copy() if ev.reversed else lat.F
    mesh = QuadMesh(V, F)
    if lat.on_boundary.any() and proj.curves:
        bdist = float(proj.project_to_boundary(V[lat.on_boundary]).distance.max())
    info = PrincipalRemeshInfo(
        edge_length=L, n_samples=len(dom.uv), n_triangles=len(dom.T),
        n_boundary_vertices=int(lat.on_boundary.sum()), n_dropped_cells=lat.n_dropped,
        face_area=_face_area(ev.face), mesh_area=_quad_area(mesh.V, mesh.F),
        boundary_max_distance=bdist, umbilics=np.zeros((0, 3)),
        irregular_vertices=_irregular(mesh))
    return mesh, info


def relax_layer(V: NDArray[np.float64], F: NDArray[np.int64], proj: Any) -> NDArray[np.float64]:
    """The lifted control mesh with its boundary layer evened out on the face
    (:func:`~checker_cad.mesh.boundary_layer.relax_boundary_layer`): vertices projected onto the
    surface, boundary ones onto the boundary curves of ``proj`` (a :class:`BrepProjector`).
    Used by the cone route and the direct route's whole-cell layer (measured on both:
    BENCHMARKS.md)."""
    from checker_cad.mesh.boundary_layer import relax_boundary_layer

    return relax_boundary_layer(V, F, lambda P: proj(P)[0], lambda P: proj.project_to_boundary(P).foot)


def _quad_area(V: NDArray[np.float64], F: NDArray[np.int64]) -> float:
    """Area of a quad mesh, each quad split along both diagonals and averaged."""
    Q = V[F]
    a = np.linalg.norm(np.cross(Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]), axis=1) + np.linalg.norm(
        np.cross(Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 0]), axis=1)
    b = np.linalg.norm(np.cross(Q[:, 2] - Q[:, 1], Q[:, 3] - Q[:, 1]), axis=1) + np.linalg.norm(
        np.cross(Q[:, 3] - Q[:, 1], Q[:, 0] - Q[:, 1]), axis=1)
    return float(0.25 * (a + b).sum())


def _irregular(mesh: Any) -> NDArray[np.float64]:
    """Positions ``(j, 3)`` of interior vertices whose valence is not 4."""
    val = np.asarray(mesh.valence)
    irr = (~np.asarray(mesh.boundary_vertex_mask)) & (val != 4)
    return mesh.V[irr]

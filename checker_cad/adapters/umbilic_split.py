"""The principal remesher on faces with umbilics: cut the face through its umbilics, one lattice per patch.

The direct principal route (:func:`~checker_cad.adapters.principal_remesh.principal_quad_mesh`)
integrates a combed principal field, which is impossible around an umbilic (the line field
turns by a half turn there). This module takes the practical route of issue 14 item 1: it

1. locates each umbilic exactly (the zero of ``(k1 - k2)^2`` near the sampled estimate, a
   bounded Nelder-Mead search on OCP's exact curvatures, :func:`refine_umbilics`);
2. cuts the face along iso-parameter curves through the umbilics (all ``u = const`` or all
   ``v = const``, whichever keeps the umbilics and the face's sides farthest apart,
   :func:`cut_parameters`), with OCCT's splitter, so that every umbilic lies on a patch
   boundary and no patch has one inside;
3. runs the direct route on each patch (:func:`umbilic_split_mesh`) and joins the patch
   meshes into one control mesh.

The patches' lattices are independent: along a cut the two sides' boundary vertices lie on
the same curve but do not coincide, so the control mesh has one edge-connected component
per patch (each with its boundary vertices on the cut), not irregular vertices at the
umbilics; the projector is built on unshared copies of the patches, so that the vertices on
a cut stay on it. A face whose umbilics cannot be separated this way raises
:class:`~checker_cad.adapters.principal_remesh.UmbilicError` with the reason, and the
pipeline falls back to the UV grid. The pipeline uses this route only when the principal
remesher is asked for explicitly: planar runs on the cut lattices were measured to stall or
fold (BENCHMARKS.md), so ``auto`` keeps the UV grid on faces with umbilics.

OCP is imported lazily.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_UMBILICS", "UMBILIC_GAP", "refine_umbilics", "true_umbilics", "cut_parameters",
           "split_face", "umbilic_split_mesh"]

log = logging.getLogger("checker_cad.adapters.umbilic_split")

#: faces with more umbilics than this are not cut (the patches would be too narrow)
MAX_UMBILICS = 6
#: ``|k1 - k2| x bbox diagonal`` below this at a refined point: an umbilic
UMBILIC_GAP = 1e-6
#: iterations of the Nelder-Mead search per umbilic
REFINE_ITERATIONS = 400
#: a cut closer than this many edge lengths (3D) to another cut or to the face's side
#: would leave a patch too narrow for the lattice
MIN_GAP_EDGES = 1.5


def refine_umbilics(face: Any, points: NDArray[np.float64], *, max_iter: int = REFINE_ITERATIONS
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact umbilics near approximate ones: the minima of ``(k1 - k2)^2`` over the UV domain.

    Parameters
    ----------
    face : TopoDS_Face or build123d Face
    points : (k, 3) float64
        Approximate umbilics (from the sampled field).
    max_iter : int
        Nelder-Mead iterations per umbilic (the search is bounded by this count only).

    Returns
    -------
    uv : (k, 2) float64
        Parameters of the umbilics (clipped to the face's UV bounds).
    X : (k, 3) float64
        Their points on the surface.
    gap : (k,) float64
        ``|k1 - k2|`` there times the face's bbox diagonal: below :data:`UMBILIC_GAP` the point
        is an umbilic; above it the estimate was no umbilic (the search ran to a minimum that
        is not zero, e.g. on the boundary, where the sampled field's winding is noise).
    """
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.GeomLProp import GeomLProp_SLProps
    from OCP.gp import gp_Pnt
    from scipy.optimize import minimize

    from checker_cad.adapters.build123d_surface import SurfaceEvaluator

    ev = SurfaceEvaluator(face)
    u0, u1, v0, v1 = ev.bounds
    surf = BRep_Tool.Surface_s(ev.face)
    props = GeomLProp_SLProps(surf, 2, 1e-9)
    lo, hi = np.array([u0, v0]), np.array([u1, v1])

    def gap2(x: NDArray[np.float64]) -> float:
        u, v = np.clip(x, lo, hi)
        props.SetParameters(float(u), float(v))
        if not props.IsCurvatureDefined():
            return 1e300
        return float((props.MaxCurvature() - props.MinCurvature()) ** 2)

    uv = []
    for p in np.asarray(points, float).reshape(-1, 3):
        start = GeomAPI_ProjectPointOnSurf(gp_Pnt(*p.tolist()), surf).LowerDistanceParameters()
        x0 = np.array(start, dtype=float)
        scale = gap2(x0) or 1.0
        res = minimize(lambda x: gap2(x) / scale, x0, method="Nelder-Mead",
                       options={"xatol": 1e-12, "fatol": 0.0, "maxiter": int(max_iter)})
        uv.append(np.clip(res.x, lo, hi))
    uv_arr = np.array(uv, dtype=float).reshape(-1, 2)
    X = ev.points(uv_arr[:, 0], uv_arr[:, 1]) if len(uv_arr) else np.zeros((0, 3))
    uu, vv = np.meshgrid(np.linspace(u0, u1, 9), np.linspace(v0, v1, 9), indexing="ij")
    diag = float(np.linalg.norm(np.ptp(ev.points(uu.ravel(), vv.ravel()), axis=0)))
    gap = np.sqrt([gap2(x) for x in uv_arr]) * diag
    return uv_arr, X, gap


def cut_parameters(uv: NDArray[np.float64], bounds: tuple[float, float, float, float],
                   scale: tuple[float, float], edge_length: float) -> tuple[int, NDArray[np.float64]]:
    """The iso-parameter cuts through the umbilics: ``(axis, values)``.

    Parameters
    ----------
    uv : (k, 2) float64
        Umbilic parameters.
    bounds : (u0, u1, v0, v1)
    scale : (su, sv)
        Mean ``|S_u|``, ``|S_v|`` (model units per parameter unit).
    edge_length : float

    Returns
    -------
    axis : int
        0: cuts ``u = const``; 1: cuts ``v = const``; the one whose narrowest patch is widest.
    values : (c,) float64
        The cut parameters, ascending (umbilics on one iso-curve share a cut).

    Raises
    ------
    UmbilicError
        When on either axis some patch would be narrower than :data:`MIN_GAP_EDGES` edges.
    """
    from checker_cad.adapters.principal_remesh import UmbilicError

    best: tuple[float, int, NDArray[np.float64]] | None = None
    for axis in (0, 1):
        lo, hi = bounds[2 * axis], bounds[2 * axis + 1]
        vals = np.sort(uv[:, axis])
        vals = vals[np.concatenate([[True], np.diff(vals) > 1e-9 * (hi - lo)])]
        width = float(np.diff(np.concatenate([[lo], vals, [hi]])).min()) * scale[axis]
        if best is None or width > best[0]:
            best = (width, axis, vals)
    assert best is not None
    width, axis, vals = best
    if width < MIN_GAP_EDGES * edge_length:
        raise UmbilicError(
            f"the face's {len(uv)} umbilic(s) cannot be cut apart: the narrowest patch between the "
            f"cuts through them would be {width:.4g} wide, less than {MIN_GAP_EDGES:g} edge lengths "
            f"({MIN_GAP_EDGES * edge_length:.4g}); use a finer edge length, the UV grid or gmsh",
            np.zeros((0, 3)))
    return axis, vals


def split_face(face: Any, axis: int, values: NDArray[np.float64]) -> list[Any]:
    """The face cut along the iso-curves ``u = values`` (axis 0) or ``v = values`` (axis 1).

    Returns
    -------
    list of TopoDS_Face
        The patches, in OCCT's order; each keeps the face's surface.

    Raises
    ------
    CadInputError
        When OCCT's splitter fails or gives fewer patches than the cuts ask for.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Splitter
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_ListOfShape

    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.errors import CadInputError

    ev = SurfaceEvaluator(face)
    surf = BRep_Tool.Surface_s(ev.face)
    s_u0, s_u1, s_v0, s_v1 = surf.Bounds()
    args, tools = TopTools_ListOfShape(), TopTools_ListOfShape()
    args.Append(ev.face)
    for c in np.asarray(values, float).tolist():
        curve = surf.UIso(c) if axis == 0 else surf.VIso(c)
        a, b = (s_v0, s_v1) if axis == 0 else (s_u0, s_u1)
        tools.Append(BRepBuilderAPI_MakeEdge(curve, a, b).Edge())
    sp = BRepAlgoAPI_Splitter()
    sp.SetArguments(args)
    sp.SetTools(tools)
    sp.Build()
    if not sp.IsDone():
        raise CadInputError("OCCT could not cut the face through its umbilics")
    out = []
    ex = TopExp_Explorer(sp.Shape(), TopAbs_FACE)
    while ex.More():
        out.append(TopoDS.Face_s(ex.Current()))
        ex.Next()
    if len(out) < len(values) + 1:
        raise CadInputError(f"cutting the face through its umbilics gave {len(out)} patch(es), "
                            f"expected at least {len(values) + 1}")
    return out


def umbilic_split_mesh(face: Any, *, edge_length: float, umbilics: NDArray[np.float64]) -> tuple[Any, Any]:
    """A principal control mesh of a face with umbilics: one direct lattice per patch between cuts.

    Parameters
    ----------
    face : build123d / cadquery Face or OCP TopoDS_Face
    edge_length : float
    umbilics : (k, 3) float64
        Approximate umbilics (``UmbilicError.umbilics`` of the direct route).

    Returns
    -------
    mesh : QuadMesh
        The patch meshes side by side (one edge-connected component per patch; vertices on a
        cut are not shared).
    info : PrincipalRemeshInfo
        Summed over the patches, with ``umbilics`` the exact umbilics, ``route`` ``"split"``,
        ``n_patches``, the ``seams`` (cut axis and parameters) and ``patches``: a compound of
        copies of the patches, whose cut edges are free edges, for the projector (the
        control vertices on a cut stay on the cut).

    Raises
    ------
    UmbilicError
        Too many umbilics, umbilics too close to be cut apart, or a patch still winding.
    CadInputError, EdgeTooCoarseError
        From the splitter or a patch's lattice.
    """
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.principal_remesh import UmbilicError, _quad_area, _uv_scale, principal_quad_mesh
    from checker_cad.adapters.uvgrid import _face_area
    from checker_cad.mesh import QuadMesh

    L = float(edge_length)
    pts = np.asarray(umbilics, float).reshape(-1, 3)
    if len(pts) > MAX_UMBILICS:
        raise UmbilicError(f"the face has {len(pts)} umbilics; cutting it through more than "
                           f"{MAX_UMBILICS} is not done (the patches get too narrow)", pts)
    ev = SurfaceEvaluator(face)
    uv, X, noise = true_umbilics(ev, pts, L)
    try:
        axis, vals = cut_parameters(uv, ev.bounds, _uv_scale(ev), L)
    except UmbilicError as err:
        raise UmbilicError(str(err), X) from err
    Vs, Fs, infos, base = [], [], [], 0
    faces = split_face(ev.face, axis, vals)
    for patch in faces:
        try:
            m, pinfo = principal_quad_mesh(patch, edge_length=L, boundary_umbilics=np.concatenate([X, noise]))
        except UmbilicError as err:
            raise UmbilicError(f"a patch between the cuts through the umbilics still has "
                               f"{len(err.umbilics)} umbilic(s) inside: {err}", X) from err
        Vs.append(m.V)
        Fs.append(m.F + base)
        base += len(m.V)
        infos.append(pinfo)
    mesh = QuadMesh(np.concatenate(Vs), np.concatenate(Fs))
    patches = _patch_compound(faces)
    first = infos[0]
    info = replace(
        first, n_samples=sum(i.n_samples for i in infos), n_triangles=sum(i.n_triangles for i in infos),
        n_boundary_vertices=sum(i.n_boundary_vertices for i in infos),
        n_dropped_cells=sum(i.n_dropped_cells for i in infos), face_area=_face_area(ev.face),
        mesh_area=_quad_area(mesh.V, mesh.F),
        boundary_max_distance=max(i.boundary_max_distance for i in infos), umbilics=X,
        irregular_vertices=np.concatenate([i.irregular_vertices for i in infos]),
        route="split", n_patches=len(infos),
        seams={"axis": "u" if axis == 0 else "v", "parameters": vals.tolist()}, patches=patches)
    log.info("principal remesh of a face with %d umbilic(s): %d patches cut along %s", len(X),
             len(infos), "u" if axis == 0 else "v")
    return mesh, info


def true_umbilics(ev: Any, pts: NDArray[np.float64], L: float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The refined umbilics ``uv (k, 2)``, ``X (k, 3)``, and the *noise* points ``(j, 3)``:
    estimates that refined to no umbilic and lie within an edge length of the face's boundary
    (the sampled field winds there without an umbilic; the patches ignore it).

    Raises
    ------
    UmbilicError
        An estimate inside the face that refines to no umbilic (the search did not find it).
    """
    from checker_cad.adapters.principal_remesh import UmbilicError
    from checker_cad.adapters.projector import BrepProjector

    uv, X, gap = refine_umbilics(ev.face, pts)
    true = gap < UMBILIC_GAP
    noise = X[~true]
    if len(noise):
        dist = BrepProjector(ev.face).project_to_boundary(noise).distance
        if (dist > L).any():
            raise UmbilicError(f"{int((dist > L).sum())} of the face's umbilic estimates could not be "
                               "located (no zero of k1 - k2 near them)", pts)
    if not true.any():
        raise UmbilicError("the face's umbilic estimates are all boundary noise, none is an umbilic", pts)
    return uv[true], X[true], noise.reshape(-1, 3)


def _patch_compound(faces: list[Any]) -> Any:
    """A compound of independent copies of the patches: their cut edges are not shared, so a
    :class:`~checker_cad.adapters.projector.BrepProjector` on it counts them as boundary curves."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.TopoDS import TopoDS_Compound

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for f in faces:
        builder.Add(comp, BRepBuilderAPI_Copy(f).Shape())
    return comp

"""One call from a CAD surface (or a mesh file) to a checkerboard pattern and panels.

>>> res = checkerboard(face, edge_length=400.0, planar=True, thickness=20.0)  # doctest: +SKIP
>>> res.metrics.max_angle_dev_deg, res.max_distance_rel                      # doctest: +SKIP

Every stage is callable alone:

* :func:`remesh` -- a quad control mesh and a projector onto the input surface
  (UV grid on an untrimmed face, gmsh for multi-face/trimmed/closed shapes, Instant Meshes
  for triangle meshes, a quad mesh file as it is);
* :func:`optimise` -- the optimizer (E_orth, optional E_plan / E_ratio) kept on the surface
  through its closeness term with our projector;
* :func:`make_pattern` -- the checkerboard pattern, its metrics and its surface normals;
* :func:`make_panels` -- thickened panels (the kit engineer's ``thicken_pattern``).

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import inspect
import logging
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from checker_cad.errors import CadInputError, FaceTooSmallError, TooDenseError

__all__ = [
    "ControlMesh",
    "OptimiseStage",
    "CheckerboardResult",
    "remesh",
    "optimise",
    "remesh_and_optimise",
    "make_pattern",
    "make_panels",
    "checkerboard",
    "save",
]

log = logging.getLogger("checker_cad.pipeline")

Method = Literal["auto", "uv-grid", "gmsh", "instant-meshes", "as-is"]


@dataclass(frozen=True)
class ControlMesh:
    """Result of :func:`remesh`.

    Attributes
    ----------
    mesh : QuadMesh
        The initial quad control mesh (model units).
    method : str
        ``"uv-grid"``, ``"gmsh"``, ``"instant-meshes"`` or ``"as-is"`` (a quad mesh file).
    edge_length : float
        The target edge length that was chosen (from ``edge_length`` or ``n_faces``).
    info : dict
        The mesher's own figures (counts, algorithm, attempts, ...).
    projector : BrepProjector or MeshProjector
        ``projector(P) -> (foot, normal)`` onto the input surface.
    source : Any
        The loaded input (``TopoDS_Shape`` or :class:`MeshInput`).
    bbox_diagonal : float
        Of the input surface.
    seconds : float
    """

    mesh: Any
    method: str
    edge_length: float
    info: dict[str, Any]
    projector: Any
    source: Any
    bbox_diagonal: float
    seconds: float = 0.0

    def summary(self) -> str:
        return (
            f"{self.method}: {self.mesh.n_faces} quads, {self.mesh.n_vertices} vertices, target "
            f"edge {self.edge_length:.4g} (mean {self.mesh.mean_edge_length:.4g})"
        )


@dataclass(frozen=True)
class OptimiseStage:
    """Result of :func:`optimise`.

    Attributes
    ----------
    mesh : QuadMesh
        The optimised control mesh.
    result : OptimizeResult
        The optimizer's own result (status, message, figures).
    max_distance, max_distance_rel : float
        Largest distance of a control vertex to the input surface, absolute and divided by
        the surface's bounding-box diagonal.
    mean_distance : float
    rounds : int
        Optimizer runs: 2 when curve vertices were snapped and the rest re-converged.
    first : OptimizeResult or None
        The first run's result when there were two (``result`` is the last one).
    """

    mesh: Any
    result: Any
    max_distance: float
    max_distance_rel: float
    mean_distance: float
    rounds: int = 1
    first: Any = None

    @property
    def iterations(self) -> int:
        """LM steps over all runs."""
        return int(self.result.iterations + (self.first.iterations if self.first is not None else 0))

    @property
    def max_abs_cos_initial(self) -> float:
        """Max |cos| of the input control mesh (before the first run)."""
        return float((self.first or self.result).max_abs_cos_initial)


@dataclass(frozen=True)
class CheckerboardResult:
    """Everything :func:`checkerboard` made, with the figures a user wants.

    Attributes
    ----------
    control : ControlMesh
    optimised : OptimiseStage
    pattern : Pattern
    metrics : PatternMetrics
    normals : (p, 3) float64
        Surface normals at the pattern vertices.
    panels : list of Panel or None
        Thickened panels when ``thickness`` was given.
    thickness : float or None
    timings : dict of str to float
    """

    control: ControlMesh
    optimised: OptimiseStage
    pattern: Any
    metrics: Any
    normals: np.ndarray
    panels: list[Any] | None
    thickness: float | None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def mesh(self) -> Any:
        """The optimised control mesh."""
        return self.optimised.mesh

    @property
    def success(self) -> bool:
        return bool(self.optimised.result.success)

    @property
    def max_distance_rel(self) -> float:
        return self.optimised.max_distance_rel

    def report(self) -> dict[str, Any]:
        """JSON-safe report: meshing, optimizer figures, distances, pattern metrics, timings."""
        pattern_d = self.control.projector.distance(self.pattern.vertices)
        opt = self.optimised.result.to_dict()
        opt.pop("history", None)
        r = self.optimised.result
        headline = {  # the optimizer's figures at the top level, as `checker-cad optimize` writes them
            "status": int(r.status),
            "success": bool(r.success),
            "message": str(r.message),
            "iterations": int(self.optimised.iterations),
            "max_abs_cos": float(r.max_abs_cos),
            "max_abs_cos_initial": float(self.optimised.max_abs_cos_initial),
            "max_planarity": float(r.max_planarity),
            "max_ratio_error": float(r.max_ratio_error),
            "wall_s": float(self.timings.get("optimise", r.wall_s)),
        }
        return {
            **headline,
            "meshing": {
                "method": self.control.method,
                "edge_length": self.control.edge_length,
                "n_faces": int(self.control.mesh.n_faces),
                "n_vertices": int(self.control.mesh.n_vertices),
                **{k: v for k, v in self.control.info.items() if _jsonable(v)},
            },
            "optimizer": {
                **opt,
                "iterations_total": self.optimised.iterations,
                "max_abs_cos_input": self.optimised.max_abs_cos_initial,
                "first_run": None if self.optimised.first is None else {
                    k: v for k, v in self.optimised.first.to_dict().items() if k != "history"
                },
            },
            "distance": {
                "max_distance": self.optimised.max_distance,
                "max_distance_rel": self.optimised.max_distance_rel,
                "mean_distance": self.optimised.mean_distance,
                "pattern_max_distance": float(pattern_d.max()),
                "pattern_max_distance_rel": float(pattern_d.max() / self.control.bbox_diagonal),
                "bbox_diagonal": self.control.bbox_diagonal,
                "rounds": self.optimised.rounds,
            },
            "pattern": self.metrics.to_dict(),
            "thickness": self.thickness,
            "n_panels": None if self.panels is None else len(self.panels),
            "timings": dict(self.timings),
        }

    def summary(self) -> str:
        r = self.optimised.result
        return (
            f"{self.control.summary()}; optimiser {r.message} after {self.optimised.iterations} "
            f"iterations, max |cos| {self.optimised.max_abs_cos_initial:.3g} -> {r.max_abs_cos:.3g}; max black angle "
            f"error {self.metrics.max_angle_dev_deg:.3g} deg; distance to surface "
            f"{self.optimised.max_distance:.3g} ({self.optimised.max_distance_rel:.2e} x bbox)"
        )


def _jsonable(v: Any) -> bool:
    return isinstance(v, (int, float, str, bool, type(None), list, tuple, dict))


def _require_closed_mesh(F: Any, source: Any) -> None:
    """Raise :class:`OpenSurfaceError` when a triangle/quad mesh has open (single-face) edges."""
    from checker_cad.errors import OpenSurfaceError

    F = np.asarray(F, dtype=np.int64)
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    key = np.minimum(a, b) * (int(F.max()) + 1) + np.maximum(a, b)
    _, counts = np.unique(key, return_counts=True)
    n_open = int(np.count_nonzero(counts == 1))
    if n_open:
        raise OpenSurfaceError(
            f"{source} was expected to be a closed surface but its mesh has {n_open} open "
            "edge(s): close the holes in the mesh, or drop --closed (closed=False) to panelize "
            "it as an open surface",
            n_open_edges=n_open,
        )


# ---------------------------------------------------------------------------- stage 1
#: remesh() refuses densities above this many quads (about 0.5 GB and minutes of LM per
#: 100k quads with E_plan; gmsh spent 4 x 120 s before failing on ~1e8 requested quads, QA F18)
DEFAULT_MAX_FACES = 500_000


def remesh(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    method: Method = "auto",
    closed: bool | None = None,
    gmsh_attempts: Any = None,
    max_faces: int | None = DEFAULT_MAX_FACES,
) -> ControlMesh:
    """Make a quad control mesh of the input and a projector onto its surface.

    Parameters
    ----------
    shape_or_path : CAD object, CAD/mesh file path, or MeshInput
    edge_length : float, optional
        Target edge length (model units).
    n_faces : int, optional
        Target quad count instead (about 400 with neither).
    method : {"auto", "uv-grid", "gmsh", "instant-meshes", "as-is"}
        ``auto``: quad mesh files as they are, triangle meshes through Instant Meshes, one
        untrimmed face as a UV grid, anything else through gmsh.
    closed : bool, optional
        Passed to gmsh: require a closed result (raises on open edges).
    gmsh_attempts : sequence of str, optional
        gmsh fallback order (default :data:`~checker_cad.adapters.gmsh_quad.DEFAULT_ATTEMPTS`).
    max_faces : int or None
        Refuse (:class:`~checker_cad.errors.TooDenseError`, before any meshing) a density that
        would give more than this many quads, estimated as surface area / edge length^2;
        None disables the check.

    Returns
    -------
    ControlMesh

    Raises
    ------
    NoFacesError, OpenSurfaceError, FaceTooSmallError, MeshKindError, MeshingError
    """
    from checker_cad.adapters.inputs import MeshInput, load_input, shape_area, shape_bbox, shape_faces
    from checker_cad.adapters.mesh_projector import MeshProjector
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.mesh import QuadMesh

    t0 = time.perf_counter()
    src = load_input(shape_or_path)
    if isinstance(src, MeshInput):
        if closed:
            _require_closed_mesh(src.F, src.source)
        proj = MeshProjector(src.V, src.F)
        if method == "auto":
            method = "instant-meshes"
            if src.kind == "quad":
                # a quad mesh is the control mesh itself unless a clearly different density
                # is asked for (within a factor 1.5 of its own edge length it is kept)
                own = QuadMesh(src.V, src.F)
                want = edge_length
                if want is None and n_faces is not None:
                    want = own.mean_edge_length * np.sqrt(own.n_faces / max(int(n_faces), 1))
                if want is None or 1 / 1.5 <= want / own.mean_edge_length <= 1.5:
                    method = "as-is"
        if method == "as-is":
            if src.kind != "quad":
                raise CadInputError(f"{src.source} is a triangle mesh: it needs remeshing, use method='instant-meshes'")
            mesh = QuadMesh(src.V, src.F)
            info: dict[str, Any] = {"method": "as-is", "source": src.source}
            h = float(mesh.mean_edge_length)
        elif method == "instant-meshes":
            from checker_cad.adapters.trimesh_remesh import remesh_triangles

            _check_density(_mesh_area(src.V, src.F), edge_length, n_faces, max_faces, src.source)
            mesh, rinfo = remesh_triangles(src.V, src.F, edge_length=edge_length, n_faces=n_faces)
            info, h = rinfo.to_dict(), rinfo.edge_length
        else:
            raise CadInputError(f"method {method!r} needs a CAD shape; a mesh file takes 'instant-meshes' or 'as-is'")
        return ControlMesh(mesh, method, h, info, proj, src, src.bbox_diagonal, time.perf_counter() - t0)

    shape = src
    if closed:
        from checker_cad.adapters.inputs import require_closed

        require_closed(shape, what="the input shape")
    lo, hi = shape_bbox(shape)
    diag = float(np.linalg.norm(hi - lo))
    faces = shape_faces(shape)
    _check_density(shape_area(shape), edge_length, n_faces, max_faces, "the shape")
    auto = method == "auto"
    if auto:
        # one face: a UV grid if it is untrimmed (the UV mesher checks), else gmsh
        method = "uv-grid" if len(faces) == 1 else "gmsh"
    mesh = None
    if method == "uv-grid":
        from checker_cad.adapters.gmsh_quad import edge_length_for
        from checker_cad.adapters.uvgrid import uv_grid_mesh

        if len(faces) != 1:
            raise CadInputError(f"method='uv-grid' needs exactly one face, the shape has {len(faces)}: use 'gmsh'")
        h = edge_length_for(shape_area(shape), edge_length=edge_length, n_faces=n_faces)
        try:
            mesh, ginfo = uv_grid_mesh(faces[0], edge_length=h)
            info = {"method": "uv-grid", **ginfo.to_dict()}
        except FaceTooSmallError:
            raise
        except CadInputError as err:
            if not auto:
                raise
            log.info("UV grid not possible (%s); meshing with gmsh", err)
            method = "gmsh"
    if method == "gmsh":
        from checker_cad.adapters.gmsh_quad import gmsh_quad_mesh

        gkw = {} if gmsh_attempts is None else {"attempts": tuple(gmsh_attempts)}
        mesh, gi = gmsh_quad_mesh(shape, edge_length=edge_length, n_faces=n_faces, closed=closed, **gkw)
        info, h = gi.to_dict(), gi.edge_length
    if mesh is None:
        raise CadInputError(f"unknown meshing method {method!r}: use auto, uv-grid or gmsh for CAD input")
    proj = BrepProjector(shape)
    mesh = _orient_like(mesh, proj)
    return ControlMesh(mesh, method, float(h), info, proj, shape, diag, time.perf_counter() - t0)


def _mesh_area(V: np.ndarray, F: np.ndarray) -> float:
    """Area of a triangle or quad mesh (quads split along 0-2)."""
    F = np.asarray(F)
    tris = F if F.shape[1] == 3 else np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]])
    a, b, c = V[tris[:, 0]], V[tris[:, 1]], V[tris[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def _check_density(area: float, edge_length: float | None, n_faces: int | None,
                   max_faces: int | None, what: str) -> None:
    """Raise :class:`TooDenseError` when ``area / h^2`` quads would exceed ``max_faces``."""
    if max_faces is None or area <= 0:
        return
    if n_faces is not None:
        estimate, asked = float(n_faces), f"n_faces={int(n_faces)}"
    elif edge_length is not None:
        estimate, asked = area / float(edge_length) ** 2, f"edge length {float(edge_length):g}"
    else:
        return
    if estimate > max_faces:
        h_min = float(np.sqrt(area / max_faces))
        raise TooDenseError(
            f"{asked} would give about {estimate:,.0f} control quads on {what} (area "
            f"{area:.4g}); the limit is {int(max_faces):,}: use an edge length of at least "
            f"{h_min:.3g} (or n_faces <= {int(max_faces):,}), or raise the limit (max_faces, --max-quads)",
            estimate=int(min(estimate, 2**62)), limit=int(max_faces), min_edge_length=h_min)


def _orient_like(mesh: Any, projector: Any) -> Any:
    """Flip all faces if most quad normals disagree with the surface normals."""
    from checker_cad.mesh import QuadMesh

    c = mesh.V[mesh.F].mean(axis=1)
    _, n = projector(c)
    if np.einsum("ij,ij->i", mesh.face_normals, n).sum() < 0:
        return QuadMesh(mesh.V, mesh.F[:, ::-1].copy())
    return mesh


# ---------------------------------------------------------------------------- stage 2
def _optimizer_takes(name: str) -> bool:
    from checker_cad.solve import optimize

    return name in inspect.signature(optimize).parameters


def optimise(
    control: ControlMesh,
    *,
    planar: bool | float = False,
    ratio: Any = None,
    close: float = 1.0,
    fix_boundary: bool = False,
    boundary: str = "slide",
    max_iter: int = 200,
    snap: bool = True,
    **optimizer_kwargs: Any,
) -> OptimiseStage:
    """Optimise the control mesh for orthogonal diagonals, staying on the input surface.

    Parameters
    ----------
    control : ControlMesh
    planar : bool or float
        Planar white quads (E_plan); a float is its weight (``True`` is 1).
    ratio : float or (m,) float64, optional
        Target diagonal ratio per quad (E_ratio).
    close : float
        Weight of the closeness-to-surface term.
    fix_boundary : bool
        Keep the boundary vertices where they are (they already lie on the boundary curves).
    boundary : {"slide", "free", "fixed"}
        How the optimizer treats boundary vertices (``"slide"``: along the input boundary;
        they are also pulled onto the surface's boundary curves by the projector).
    max_iter : int
    snap : bool
        After convergence, put the vertices that started on boundary or sharp feature curves
        exactly onto those curves, hold them and re-converge the rest (a second, short run).
    **optimizer_kwargs
        Passed on to :func:`checker_cad.solve.optimize`.

    Returns
    -------
    OptimiseStage
    """
    from checker_cad.solve import optimize

    mesh = control.mesh
    proj = control.projector
    kw: dict[str, Any] = dict(optimizer_kwargs)
    if planar:
        kw["planar"] = 1.0 if planar is True else float(planar)
    if ratio is not None:
        kw["ratio"] = ratio
    fixed = mesh.boundary_vertex_mask.copy() if fix_boundary else np.zeros(mesh.n_vertices, dtype=bool)
    corners = getattr(proj, "corners", None)
    if corners is not None and len(corners):
        # vertices at the shape's corners (ends of boundary / sharp edges) do not move
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(corners).query(mesh.V)
        fixed |= dist <= 1e-6 * control.bbox_diagonal
    if np.any(fixed):
        kw["fixed"] = fixed
    else:
        fixed = None
    if _optimizer_takes("boundary") and "boundary" not in kw and np.any(mesh.boundary_vertex_mask):
        kw["boundary"] = "fixed" if fix_boundary else boundary
    if _optimizer_takes("decay") and "decay" not in kw:
        # a slower decay of the closeness term keeps the mesh on the surface while the
        # hard terms converge (measured: facade 7e-3 -> 4e-3, torus 8e-3 -> 4e-7 x bbox)
        kw["decay"] = 0.6
    reference = proj.reference_for(mesh.boundary_vertex_mask, mesh.V) if hasattr(proj, "reference_for") else proj
    on_curve = getattr(reference, "on_curve", None)
    if on_curve is not None and len(on_curve) == mesh.n_vertices:
        # vertices on sharp feature edges inside the mesh (a cylinder's rims, a box's edges) have
        # no hard sliding constraint: they keep their place, the others move around them
        sharp = on_curve & ~mesh.boundary_vertex_mask
    else:
        sharp = np.zeros(mesh.n_vertices, dtype=bool)
    n_rounds = 1
    first = None
    if np.any(sharp):
        kw_sharp = {**kw, "fixed": sharp if fixed is None else (fixed | sharp)}
        res = optimize(mesh, reference=reference, close=close, max_iter=max_iter, **kw_sharp)
        if res.success:
            fixed, kw = kw_sharp["fixed"], kw_sharp
        else:  # e.g. a quad with all four corners on sharp edges: let them move after all
            log.info("with the sharp-edge vertices held: %s; optimising with them free", res.message)
            res = optimize(mesh, reference=proj.reference_for(mesh.boundary_vertex_mask, mesh.V),
                           close=close, max_iter=max_iter, **kw)
    else:
        res = optimize(mesh, reference=reference, close=close, max_iter=max_iter, **kw)
    if snap and res.success and on_curve is not None and np.any(on_curve):
        # the closeness pull is soft: put the vertices that belong on boundary / feature
        # curves exactly onto them, hold them there and let the rest re-converge
        cur = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
        V = cur.V.copy()
        V[on_curve] = proj.project_to_boundary(V[on_curve]).foot
        hold = on_curve | (fixed if fixed is not None else False)
        # converged means |cos| <= 1e-8 here (a corner-angle error below 6e-7 degrees): with the
        # curve vertices held, the last digits of 1e-12 are not always reachable
        kw2 = {**kw, "fixed": hold, "tol_cos": max(float(kw.get("tol_cos", 1e-12)), 1e-8)}
        if "boundary" in kw2:
            kw2["boundary"] = "free"
        ref2 = proj.reference_for(None, V)
        # the snap round starts converged up to the snap: when it needs more than SNAP_MAX_ITER
        # steps it is stalling against the held curve vertices (measured on the 5k facade
        # with E_plan: -4 after 151 and 161 steps, 60 s, both discarded), so it is cut short
        snap_iter = min(int(max_iter), SNAP_MAX_ITER)
        res2 = optimize(cur.copy(V=V), reference=ref2, close=close, max_iter=snap_iter, **kw2)
        if not res2.success and "boundary" in kw and np.any(mesh.boundary_vertex_mask):
            # too stiff with every curve vertex held: let the mesh-boundary ones slide along
            # the snapped boundary (chords of the curves) and snap them once more at the end
            hold2 = (fixed if fixed is not None else np.zeros(mesh.n_vertices, bool)) | (on_curve & ~mesh.boundary_vertex_mask)
            kw3 = {**kw2, "fixed": hold2, "boundary": "slide"}
            res3 = optimize(cur.copy(V=V), reference=proj.reference_for(None, V), close=close,
                            max_iter=snap_iter, **kw3)
            if res3.success:
                res2 = res3
        # accepted when converged, or stalled this close to it: |cos| 1e-8 is a corner-angle
        # error of 6e-7 degrees
        near = (
            res2.max_abs_cos <= 1e-8
            and (not planar or res2.max_planarity <= 1e-7)
            and (ratio is None or res2.max_ratio_error <= 1e-7)
        )
        if res2.success or near:
            first, res, n_rounds = res, res2, 2
            log.info("curve vertices snapped; re-converged: %s", res2.message)
            if res2.max_abs_cos > POLISH_COS:
                res = _polish(res2, cur, hold, kw2, max_iter)
        else:
            log.info("re-convergence with snapped curve vertices failed (%s); keeping the first result", res2.message)
    assert res is not None
    out = res.mesh if res.mesh is not None else mesh.copy(V=res.V)
    d = proj.distance(out.V)
    return OptimiseStage(
        mesh=out,
        result=res,
        max_distance=float(d.max()),
        max_distance_rel=float(d.max() / control.bbox_diagonal),
        mean_distance=float(d.mean()),
        rounds=n_rounds,
        first=first,
    )


#: LM steps allowed to the curve-snapping round (successful ones took 3-52 steps on the
#: facade, dome, torus and hypar examples)
SNAP_MAX_ITER = 70

#: after the curve-snapping round, meshes left above this max |cos| get a few pure hard-term
#: LM steps (no closeness pull): |cos| 1e-11 is a corner-angle error of 6e-10 degrees
POLISH_COS = 1e-11


def _polish(res: Any, like: Any, hold: np.ndarray, kw: dict[str, Any], max_iter: int) -> Any:
    """Finish a run that stalled near orthogonality under the soft closeness pull.

    A few LM steps on the hard terms alone, with the curve vertices still held, move the mesh by
    a tiny amount (it is already within ~1e-8 in |cos|) and bring the diagonals to
    ``|cos| <= 1e-12``; the polished result is kept only if it is better.
    """
    from checker_cad.solve import optimize

    cur = res.mesh if res.mesh is not None else like.copy(V=res.V)
    base = {k: v for k, v in kw.items() if k not in ("decay", "tol_cos", "fixed", "boundary")}
    best = res
    # 1: curve vertices held; 2: mesh-boundary vertices sliding along the boundary polyline
    # (a quad with all four corners held cannot change: seen on remeshed triangle inputs)
    bmask = np.asarray(cur.boundary_vertex_mask)
    for fixed, boundary in ((hold, "free"), (hold & ~bmask, "slide")):
        try:
            pol = optimize(cur, close=0.0, reference=None, max_iter=min(int(max_iter), 30),
                           tol_cos=1e-12, fixed=fixed, boundary=boundary, **base)
        except Exception as err:  # noqa: BLE001 - a polish must never lose a good result
            log.info("polish step failed (%s); keeping the result", err)
            continue
        if np.isfinite(pol.max_abs_cos) and pol.max_abs_cos < best.max_abs_cos and (
            not kw.get("planar") or pol.max_planarity <= max(res.max_planarity, 1e-7)
        ):
            log.info("polished: max |cos| %.2e -> %.2e", best.max_abs_cos, pol.max_abs_cos)
            best = pol
        if best.max_abs_cos <= POLISH_COS:
            break
    return best


def remesh_and_optimise(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    method: Method = "auto",
    closed: bool | None = None,
    target_distance: float = 1e-3,
    max_faces: int | None = DEFAULT_MAX_FACES,
    **optimise_kwargs: Any,
) -> tuple[ControlMesh, OptimiseStage]:
    """:func:`remesh` then :func:`optimise`, with one quality fallback.

    gmsh's quasi-structured algorithm (11) is not deterministic run to run; when its mesh
    ends farther than ``target_distance x`` the bounding-box diagonal from the surface (or the
    optimizer fails), the shape is meshed again with the deterministic Frontal-Delaunay
    attempts and the better result is kept (success first, then distance).
    """
    control = remesh(shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method,
                     closed=closed, max_faces=max_faces)
    opt = optimise(control, **optimise_kwargs)
    bad = (not opt.result.success) or opt.max_distance_rel > target_distance
    if bad and control.method == "gmsh" and control.info.get("algorithm") == "11":
        log.info("gmsh algorithm 11 result not good enough (%s, distance %.2e): trying 6 / 8",
                 opt.result.message, opt.max_distance_rel)
        try:
            c2 = remesh(shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
                        gmsh_attempts=("6", "8", "6+subdivide"))
            o2 = optimise(c2, **optimise_kwargs)
        except Exception as err:  # the first result stands
            log.info("fallback meshing failed: %s", err)
        else:
            key = lambda o: (not o.result.success, o.max_distance_rel)  # noqa: E731
            if key(o2) < key(opt):
                control, opt = c2, o2
    return control, opt


# ---------------------------------------------------------------------------- stage 3
def make_pattern(mesh: Any, *, lam: float = 0.5, projector: Any = None) -> tuple[Any, Any, np.ndarray]:
    """Checkerboard pattern of a control mesh, its metrics and normals at its vertices.

    Parameters
    ----------
    mesh : QuadMesh
    lam : float
        The lambda-family parameter (0.5: edge midpoints).
    projector : callable, optional
        ``projector(P) -> (foot, normal)``; normals come from the surface when given, else
        from the mesh's vertex normals interpolated like the pattern points.

    Returns
    -------
    pattern : Pattern
    metrics : PatternMetrics
    normals : (p, 3) float64
    """
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics

    pattern = checkerboard_pattern(mesh, lam=lam)
    metrics = pattern_metrics(pattern, mesh)
    if projector is not None and not hasattr(projector, "faces"):
        # a triangle-mesh projector's normals are facet normals: on a coarse input the
        # control mesh's own (smooth) vertex normals are the better panel directions
        projector = None
    if projector is not None:
        _, normals = projector(pattern.vertices)
        # keep the pattern's orientation where the surface normal is ambiguous
        vn = _pattern_vertex_normals(mesh, pattern)
        flip = np.einsum("ij,ij->i", normals, vn) < 0
        if flip.mean() > 0.5:
            normals = -normals
    else:
        normals = _pattern_vertex_normals(mesh, pattern)
    return pattern, metrics, np.asarray(normals, dtype=np.float64)


def _pattern_vertex_normals(mesh: Any, pattern: Any) -> np.ndarray:
    """Normals at pattern vertices: edge points average their edge's two vertex normals."""
    vn = mesh.vertex_normals
    E = mesh.edges
    N = np.zeros_like(pattern.vertices)
    N[pattern.edge_points] = vn[E[:, 0]] + vn[E[:, 1]]
    rest = np.setdiff1d(np.arange(len(N)), pattern.edge_points)
    if len(rest):
        # boundary control vertices follow the edge points: the nearest control vertex
        from scipy.spatial import cKDTree

        _, j = cKDTree(mesh.V).query(pattern.vertices[rest])
        N[rest] = vn[j]
    return N / np.maximum(np.linalg.norm(N, axis=1), 1e-300)[:, None]


# ---------------------------------------------------------------------------- stage 4
def make_panels(pattern: Any, normals: np.ndarray, thickness: float, **kwargs: Any) -> list[Any]:
    """Thicken every black and white face into a solid panel (see ``thicken_pattern``).

    With the default ``extrusion="auto"``, planar plates on an irregular mesh may need a joint
    gap wider than small panels allow; the panels are then made along the surface normals
    (``extrusion="vertex"``) instead, with a warning in the log.
    """
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.panels import thicken_pattern

    try:
        return thicken_pattern(pattern, normals, thickness, **kwargs)
    except (ExportError, IndexError, ValueError) as err:
        if kwargs.get("extrusion", "auto") != "auto":
            raise
        log.warning("%s; making the panels along the surface normals (extrusion='vertex')", err)
        return thicken_pattern(pattern, normals, thickness, **{**kwargs, "extrusion": "vertex"})


# ---------------------------------------------------------------------------- one call
def checkerboard(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    planar: bool | float = False,
    thickness: float | None = None,
    ratio: Any = None,
    lam: float = 0.5,
    method: Method = "auto",
    closed: bool | None = None,
    close: float = 1.0,
    fix_boundary: bool = False,
    max_iter: int = 200,
    **optimizer_kwargs: Any,
) -> CheckerboardResult:
    """From a surface (or a mesh file) to a checkerboard pattern, and panels if asked.

    Parameters
    ----------
    shape_or_path : build123d/cadquery/OCP shape, STEP/BREP/IGES/OBJ/STL/PLY/OFF path
    edge_length, n_faces : control-mesh density (see :func:`remesh`)
    planar : bool or float
        Planar white quads.
    thickness : float, optional
        Panel thickness; panels are made only when it is given.
    ratio : float or (m,) array, optional
        Diagonal ratio target(s) = black rectangle aspect ratio(s).
    lam : float
        Pattern parameter (0.5: midpoints).
    method, closed : see :func:`remesh`
    close, fix_boundary, max_iter, **optimizer_kwargs : see :func:`optimise`

    Returns
    -------
    CheckerboardResult
    """
    t = {}
    t0 = time.perf_counter()
    control, opt = remesh_and_optimise(
        shape_or_path, edge_length=edge_length, n_faces=n_faces, method=method, closed=closed,
        planar=planar, ratio=ratio, close=close, fix_boundary=fix_boundary, max_iter=max_iter,
        **optimizer_kwargs,
    )
    t["remesh"] = control.seconds
    t["optimise"] = time.perf_counter() - t0 - control.seconds
    t2 = time.perf_counter()
    pattern, metrics, normals = make_pattern(opt.mesh, lam=lam, projector=control.projector)
    t["pattern"] = time.perf_counter() - t2
    panels = None
    if thickness is not None:
        t3 = time.perf_counter()
        panels = make_panels(pattern, normals, float(thickness))
        t["panels"] = time.perf_counter() - t3
    t["total"] = time.perf_counter() - t0
    res = CheckerboardResult(control, opt, pattern, metrics, normals, panels, thickness, t)
    log.info("%s", res.summary())
    return res


# ---------------------------------------------------------------------------- output
def save(
    result: CheckerboardResult,
    out_dir: Any,
    *,
    title: str | None = None,
    kit: bool = True,
    units: str = "mm",
) -> dict[str, Any]:
    """Write a result: ``control.obj``, ``pattern.json``, ``report.json``, ``preview.png`` and,
    with ``kit`` and a thickness, ``kit.step``, ``kit.stl`` and ``manifest.json``.

    Files are written atomically; other files in ``out_dir`` are left alone.

    Returns
    -------
    dict of str to Path
        The files written.
    """
    from pathlib import Path

    from checker_cad.io import atomic_write_json, write_obj, write_pattern_json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Any] = {
        "control": write_obj(out / "control.obj", result.mesh, header=title or "checker_cad control mesh"),
        "pattern": write_pattern_json(out / "pattern.json", result.pattern, extra={"units": units}),
    }
    if kit and result.thickness is not None:
        from checker_cad.errors import ExportError
        from checker_cad.fabrication.kit import write_kit

        kw = dict(units=units, preview=True, control=result.mesh, title=title)
        try:
            k = write_kit(out, result.pattern, result.normals, result.thickness, result.metrics, **kw)
        except (ExportError, IndexError, ValueError) as err:
            log.warning("%s; panels along the surface normals instead", err)
            k = write_kit(out, result.pattern, result.normals, result.thickness, result.metrics,
                          extrusion="vertex", **kw)
        paths.update({key: Path(v) for key, v in k.paths.items()})
    else:
        from checker_cad.render import render_preview

        paths["preview"] = render_preview(out / "preview.png", result.pattern, control=result.mesh, title=title)
    rep = result.report()
    paths["report"] = atomic_write_json(out / "report.json", _json_safe(rep))
    return paths


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj

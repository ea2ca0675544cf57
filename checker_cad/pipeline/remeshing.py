"""Stage 1 of the pipeline: a quad control mesh of the input and a projector onto its surface.

:func:`remesh` meshes a CAD shape (UV grid on an untrimmed face, gmsh for multi-face/trimmed/
closed shapes) or a mesh file (Instant Meshes for triangle meshes, a quad mesh file as it is)
and returns a :class:`ControlMesh`; the density check and the orientation helper live here too.

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from checker_cad.errors import CadInputError, FaceTooSmallError, MeshValidationError, TooDenseError
from checker_cad.limits import DEFAULT_MAX_QUADS
from checker_cad.mesh.cleanup import orient_like as _orient_like

__all__ = ["DEFAULT_MAX_FACES", "ControlMesh", "Method", "remesh"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")

Method = Literal["auto", "principal", "uv-grid", "gmsh", "instant-meshes", "as-is"]


@dataclass(frozen=True)
class ControlMesh:
    """Result of :func:`remesh`.

    Attributes
    ----------
    mesh : QuadMesh
        The initial quad control mesh (model units).
    method : str
        ``"principal"``, ``"uv-grid"``, ``"gmsh"``, ``"instant-meshes"`` or ``"as-is"`` (a quad
        mesh file): the method that made the mesh (``info["requested"]`` and
        ``info["fallback_reason"]`` say when principal was asked for but not possible).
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
DEFAULT_MAX_FACES = DEFAULT_MAX_QUADS  # the one definition (checker_cad.limits)


def remesh(
    shape_or_path: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    method: Method = "auto",
    closed: bool | None = None,
    gmsh_attempts: Any = None,
    max_faces: int | None = DEFAULT_MAX_FACES,
    planar: bool = False,
) -> ControlMesh:
    """Make a quad control mesh of the input and a projector onto its surface.

    Parameters
    ----------
    shape_or_path : CAD object, CAD/mesh file path, or MeshInput
    edge_length : float, optional
        Target edge length (model units).
    n_faces : int, optional
        Target quad count instead (about 400 with neither).
    method : {"auto", "principal", "uv-grid", "gmsh", "instant-meshes", "as-is"}
        ``auto``: quad mesh files as they are, triangle meshes through Instant Meshes, one
        face with ``planar`` through the principal remesher, one untrimmed face as a UV grid
        (a plane or a cylinder, with or without ``planar``: its diamonds, exactly orthogonal;
        a small disc: :func:`~checker_cad.adapters.disc_grid.disc_grid_mesh`), anything else
        through gmsh. ``principal``: diagonals along the principal curvature
        lines (:func:`~checker_cad.adapters.principal_remesh.principal_quad_mesh`); on a face
        with umbilics a principal cross field with cones is integrated seamlessly, its
        singularities becoming valence-3/5 vertices
        (:func:`~checker_cad.adapters.cone_remesh.cone_quad_mesh`, ``info["route"]``
        ``"cones"``; ``auto`` with ``planar`` takes it too, :data:`AUTO_CONES`); where that
        fails the face is cut through its umbilics, one lattice per patch
        (:func:`~checker_cad.adapters.umbilic_split.umbilic_split_mesh`, ``"split"``, not
        under ``auto``); else it falls back to the UV grid (or gmsh) and says so in ``info``.
    closed : bool, optional
        Passed to gmsh: require a closed result (raises on open edges).
    gmsh_attempts : sequence of str, optional
        gmsh fallback order (default :data:`~checker_cad.adapters.gmsh_quad.DEFAULT_ATTEMPTS`).
    max_faces : int or None
        Refuse (:class:`~checker_cad.errors.TooDenseError`, before any meshing) a density that
        would give more than this many quads, estimated as surface area / edge length^2;
        None disables the check.
    planar : bool
        The mesh is for planar white faces: ``auto`` then picks ``principal`` for one face.

    Returns
    -------
    ControlMesh

    Raises
    ------
    NoFacesError, OpenSurfaceError, FaceTooSmallError, MeshKindError, MeshingError
    """
    from checker_cad.adapters.inputs import MeshInput, load_input, shape_area, shape_bbox, shape_faces
    from checker_cad.adapters.projector import BrepProjector

    t0 = time.perf_counter()
    src = load_input(shape_or_path)
    if isinstance(src, MeshInput):
        return _remesh_mesh_input(src, edge_length, n_faces, method, closed, max_faces, t0)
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
        # one face: principal for planar panels, else a UV grid if it is untrimmed (the UV
        # mesher checks), else gmsh; a plane's or a cylinder's UV grid is its diamonds,
        # whose diagonals follow its curvature lines exactly (principal took 4 s on a small
        # cylinder and stopped at max |cos| 0.011)
        one = len(faces) == 1
        method = "gmsh" if not one else "principal" if planar and not _plane_or_cylinder(
            faces[0]) else "uv-grid"
    mesh, info, h, method = _one_face_mesh(shape, faces, method, auto, edge_length, n_faces)
    if method == "gmsh":
        mesh, info, h = _gmsh_mesh(shape, edge_length, n_faces, closed, gmsh_attempts, info)
    if mesh is None:
        raise CadInputError(f"unknown meshing method {method!r}: use auto, uv-grid or gmsh for CAD input")
    # the split route's patches (cut edges unshared): control vertices on a cut stay on it;
    # the UV grid's guard built the face's projector already (half a small region's set-up)
    proj = info.pop(PROJECTOR_KEY, None) or BrepProjector(info.pop(PATCHES_KEY, shape))
    mesh = _orient_like(mesh, proj)
    return ControlMesh(mesh, method, float(h), info, proj, shape, diag, time.perf_counter() - t0)


def _gmsh_mesh(shape: Any, edge_length: float | None, n_faces: int | None, closed: bool | None,
               gmsh_attempts: Any, info: dict[str, Any]) -> tuple[Any, dict[str, Any], float]:
    """Mesh ``shape`` with gmsh, adding its record to the fallbacks' ``info``.

    Parameters
    ----------
    shape : OCP shape
        The CAD input.
    edge_length, n_faces : float or int, optional
        Target density, as in :func:`remesh`.
    closed : bool, optional
        Require a closed result.
    gmsh_attempts : sequence of str, optional
        gmsh fallback order (None: gmsh's default).
    info : dict
        What earlier routes recorded (their fallback reasons).

    Returns
    -------
    mesh : QuadMesh
    info : dict
        ``info`` updated with :meth:`GmshInfo.to_dict`.
    h : float
        The edge length gmsh targeted.
    """
    from checker_cad.adapters.gmsh_quad import gmsh_quad_mesh

    gkw = {} if gmsh_attempts is None else {"attempts": tuple(gmsh_attempts)}
    mesh, gi = gmsh_quad_mesh(shape, edge_length=edge_length, n_faces=n_faces, closed=closed, **gkw)
    return mesh, {**info, **gi.to_dict()}, gi.edge_length


def _remesh_mesh_input(src: Any, edge_length: float | None, n_faces: int | None, method: str,
                       closed: bool | None, max_faces: int | None, t0: float) -> ControlMesh:
    """:func:`remesh` of a mesh file's ``MeshInput``: as it is, or through Instant Meshes."""
    from checker_cad.adapters.mesh_projector import MeshProjector
    from checker_cad.mesh import QuadMesh

    if closed:
        _require_closed_mesh(src.F, src.source)
    proj = MeshProjector(src.V, src.F)
    if method == "auto":
        method = "instant-meshes"
        if src.kind == "quad":
            # a quad mesh is the control mesh itself unless a clearly different density is
            # asked for (within a factor 1.5 of its own edge length it is kept)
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


def _one_face_mesh(shape: Any, faces: list[Any], method: str, auto: bool,
                   edge_length: float | None, n_faces: int | None
                   ) -> tuple[Any, dict[str, Any], float, str]:
    """The principal or UV-grid mesh of a one-face shape: ``(mesh or None, info, h, method)``,
    the method ``"gmsh"`` (mesh None) when ``auto`` falls through to it."""
    from checker_cad.adapters.gmsh_quad import edge_length_for
    from checker_cad.adapters.inputs import shape_area

    mesh, info, h = None, {}, float("nan")
    if method in ("principal", "uv-grid") and len(faces) != 1:
        other = "use 'auto' (smooth regions are then done one at a time) or 'gmsh'" \
            if method == "principal" else "use 'gmsh'"
        raise CadInputError(f"method={method!r} needs exactly one face, the shape has "
                            f"{len(faces)}: {other}")
    if method == "principal" and auto and _doubly_closed(faces[0]):
        # a torus: a principal lattice cannot close over both seams (it leaves a boundary
        # with n-gon white faces along them); the diamond UV grid closes exactly
        info = {"requested": "principal", "umbilics": [], "route": (
            "diamond UV grid: the face is closed in both directions (a torus), the diamonds "
            "close over both seams with their diagonals along the iso-curves")}
        method = "uv-grid"
    if method == "principal":
        h = edge_length_for(shape_area(shape), edge_length=edge_length, n_faces=n_faces)
        mesh, info = _principal_or_fallback(faces[0], h, explicit=not auto)
        if mesh is None:
            method, auto = "uv-grid", True
    if method == "uv-grid":
        from checker_cad.adapters.uvgrid import uv_grid_mesh

        h = edge_length_for(shape_area(shape), edge_length=edge_length, n_faces=n_faces)
        try:
            # the fallback of the planar route: a torus's quads as diamonds, their diagonals
            # along its curvature lines (the square grid needs a shear to 45 deg, which
            # collapses quads into slivers whose panels overlap)
            # on a plane or a cylinder the diamonds' diagonals are exactly orthogonal at any
            # counts (a square grid's only on square cells: most small box faces stalled)
            analytic = _plane_or_cylinder(faces[0])
            mesh, ginfo = uv_grid_mesh(faces[0], edge_length=h, diagonal=True) \
                if info.get("requested") == "principal" or analytic \
                else uv_grid_mesh(faces[0], edge_length=h)
            if analytic and "route" not in info:
                info = {**info, "route": "diamond UV grid: a plane or a cylinder, the quads' "
                        "diagonals along its iso-curves (its curvature lines), orthogonal"}
            guard, proj = _uv_guard(faces[0], mesh)
            info = {**info, "method": "uv-grid", **ginfo.to_dict(), "guard": guard,
                    PROJECTOR_KEY: proj}
        except FaceTooSmallError:
            raise
        except CadInputError as err:
            if not auto:
                raise
            mesh, info, method = _trimmed_grid(faces[0], h, info)
            if mesh is None:
                log.info("UV grid not possible (%s); meshing with gmsh", err)
    return mesh, info, h, method


#: meshers of one trimmed face that the UV grid refuses, tried in order before gmsh:
#: ``method -> "module:function"`` (``(face, edge_length=)`` -> ``(mesh, info)``, raising
#: :class:`CadInputError` for a face they do not take). "disc-grid": a small disc's mapped
#: square; "frame-grid": a plane's or a cylinder's rhombi in its own frame up to the trimmed
#: boundary (gmsh's quads of a rounded-rectangle plane stalled the optimiser at its input)
TRIMMED_GRIDS = {"disc-grid": "checker_cad.adapters.disc_grid:disc_grid_mesh",
                 "frame-grid": "checker_cad.adapters.frame_grid:frame_grid_mesh"}


def _trimmed_grid(face: Any, h: float, info: dict[str, Any]) -> tuple[Any, dict[str, Any], str]:
    """The first :data:`TRIMMED_GRIDS` mesh of a trimmed face that passes the remesh guard,
    with its info, guard figures and projector: ``(mesh, info, method)``, or
    ``(None, info, "gmsh")`` when none does."""
    import importlib

    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.pipeline.remesh_guard import guard_mesh

    proj = None
    for method, target in TRIMMED_GRIDS.items():
        mod, fn = target.split(":")
        try:
            mesh, ginfo = getattr(importlib.import_module(mod), fn)(face, edge_length=h)
        except CadInputError as err:
            log.debug("no %s: %s", method, err)
            continue
        proj = proj or BrepProjector(face)
        mesh = _orient_like(mesh, proj)
        check = guard_mesh(face, mesh.V, mesh.F, projector=proj)
        if not check.ok:
            log.info("%s rejected (%s)", method, check.reason)
            info = {**info, "rejected_routes": [*info.get("rejected_routes", []),
                                                {"route": method, **check.to_json()}]}
            continue
        return mesh, {**info, **ginfo.to_dict(), "guard": check.to_json(), PROJECTOR_KEY: proj}, method
    return None, info, "gmsh"


def _uv_guard(face: Any, mesh: Any) -> tuple[dict[str, Any], Any]:
    """The guard's figures of the UV grid (the last route: kept, with a warning, when it
    fails), and the face's projector it measured with (the control mesh's projector)."""
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.pipeline.remesh_guard import guard_mesh

    proj = BrepProjector(face)
    check = guard_mesh(face, mesh.V, mesh.F, projector=proj)
    if not check.ok:
        log.warning("the UV grid's control mesh fails the remesh check (%s); no other route is "
                    "left, it is kept", check.reason)
    return check.to_json(), proj


def _plane_or_cylinder(face: Any) -> bool:
    """:func:`~checker_cad.adapters.uvgrid.is_plane_or_cylinder` (imported lazily)."""
    from checker_cad.adapters.uvgrid import is_plane_or_cylinder

    return is_plane_or_cylinder(face)


def _doubly_closed(face: Any) -> bool:
    """Whether a face's surface closes on itself along u and along v (a torus)."""
    from OCP.BRep import BRep_Tool
    from OCP.TopoDS import TopoDS

    try:
        surf = BRep_Tool.Surface_s(TopoDS.Face_s(getattr(face, "wrapped", face)))
        return bool(surf.IsUClosed() and surf.IsVClosed())
    except Exception:  # no underlying surface: not a torus
        return False


#: ``info`` key (removed before the ControlMesh is made) of the shape the projector is built on
#: when it is not the input: the patches of a face cut through its umbilics
PATCHES_KEY = "_projector_shape"
#: ``info`` key (removed likewise) of a projector already built on the input's one face
PROJECTOR_KEY = "_projector"


#: the principal remesher tries edge lengths down to this fraction of the asked one before
#: saying which one works
_COARSE_STEPS = (1 / 1.5, 1 / 2.25, 1 / 3.4, 1 / 5.1, 1 / 7.6)


#: ``auto`` keeps a principal lattice only when it covers at least this fraction of the face
#: (the wave of the benchmark, whose curvature lines fan out, gives 95 %: the UV grid then)
AUTO_MIN_COVERAGE = 0.98


def _principal_or_fallback(face: Any, h: float, *, explicit: bool) -> tuple[Any, dict[str, Any]]:
    """The principal quad mesh of one face, or ``(None, info)`` when the UV grid must do.

    A face without principal directions (plane, sphere), or one the lattice cannot be made on
    (a pole, a folded parametrisation), is an error when principal was asked for explicitly,
    else the UV grid with the reason in ``info``. A face with umbilics is cut through them,
    one lattice per patch (:func:`~checker_cad.adapters.umbilic_split.umbilic_split_mesh`);
    when principal was asked for explicitly; under ``auto``, or where the cut fails, it falls
    back to the UV grid (``info["fallback_reason"]``, ``info["umbilics"]``). Under ``auto`` a
    lattice that covers
    less than :data:`AUTO_MIN_COVERAGE` of the face falls back too; an edge length too
    coarse for the lattice is an error naming the coarsest one that works.

    Returns
    -------
    mesh : QuadMesh or None
    info : dict
    """
    from checker_cad.adapters.principal_remesh import (
        EdgeTooCoarseError,
        NoPrincipalDirectionsError,
        UmbilicError,
        principal_quad_mesh,
    )

    rejected: list[dict[str, Any]] = []
    try:
        mesh, pinfo = principal_quad_mesh(face, edge_length=h)
        if explicit or pinfo.coverage >= AUTO_MIN_COVERAGE:
            # the plain lattice: only gross failures reject it (a cylinder's lattice has 8
            # flipped quads at its seam's corners, named with a warning: docs/known-limits.md)
            accepted = _accept("lattice", face, mesh, rejected, flips_reject=False)
            if accepted is not None:
                return mesh, {"method": "principal", **pinfo.to_dict(), "guard": accepted}
            reason = f"the principal lattice was rejected: {rejected[-1]['reason']}"
        else:
            reason = (f"the principal lattice covers only {pinfo.coverage:.1%} of the face (curvature "
                      "lines fan out or the boundary cuts it coarsely); asked for by auto, at least "
                      f"{AUTO_MIN_COVERAGE:.0%} is needed")
        info = {"requested": "principal", "fallback_reason": reason, "umbilics": [],
                "rejected_routes": rejected}
        level = logging.WARNING
    except NoPrincipalDirectionsError as err:
        if explicit:
            raise
        reason = str(err)
        info: dict[str, Any] = {"requested": "principal", "fallback_reason": reason, "umbilics": []}
        level = logging.INFO  # a plane under ``auto``: expected, any orthogonal net is principal
    except UmbilicError as err:
        cones = _cones_or_reason(face, h, err, rejected) if explicit or AUTO_CONES else None
        if isinstance(cones, tuple):
            return cones[0], {"method": "principal", **cones[1].to_dict(), "guard": cones[2],
                              "rejected_routes": rejected}
        split = _split_or_reason(face, h, err, cones, rejected) if explicit else (
            f"{err}; {cones}; under auto the UV grid follows (--remesher principal also tries "
            "cutting the face through its umbilics)")
        if isinstance(split, tuple):
            return split[0], {"method": "principal", **split[1].to_dict(), "guard": split[2],
                              "rejected_routes": rejected, PATCHES_KEY: split[1].patches}
        reason = split
        info = {"requested": "principal", "fallback_reason": reason, "rejected_routes": rejected,
                "umbilics": _exact_umbilics(face, err.umbilics, h).tolist()}
        level = logging.WARNING
    except EdgeTooCoarseError as err:
        for f in _COARSE_STEPS:
            try:
                principal_quad_mesh(face, edge_length=h * f)
            except EdgeTooCoarseError:
                continue
            raise EdgeTooCoarseError(
                f"{err}: the edge length is too coarse for the principal lattice on this face; the "
                f"coarsest that works is about {h * f:.4g} (use --edge-length {h * f:.4g} or less)",
                h * f) from err
        raise
    except CadInputError as err:  # a pole, a fold: the lattice is not possible on this face
        if explicit:
            raise
        reason = str(err)
        info = {"requested": "principal", "fallback_reason": reason, "umbilics": []}
        level = logging.WARNING
    except LookupError as err:
        # a last resort for an unforeseen defect of the lattice code: the one found (a
        # KeyError in regular_layer's _place_boundary on a ruled patch of the 50-patch shell,
        # issue 15) is an OpenLoopError now, handled inside the route (the re-cut layer); under
        # auto the face is still meshed, by the UV grid, with the defect named
        if explicit:
            raise
        reason = f"the principal lattice failed ({type(err).__name__}: {err})"
        info = {"requested": "principal", "fallback_reason": reason, "umbilics": []}
        level = logging.WARNING
    _warn_uv_fallback(level, reason)
    return None, info


def _warn_uv_fallback(level: int, reason: str) -> None:
    """Say that principal falls back to the UV grid (a warning: its diagonals are not principal)."""
    if level == logging.WARNING:
        log.warning("principal remesher not possible (%s): using the UV grid. Its quads' diagonals "
                    "will NOT follow the principal curvature directions, so planar white panels "
                    "are unlikely (expect a drift or a blocked planarity)", reason)
    else:
        log.info("principal remesher not possible (%s): using the UV grid", reason)


def _accept(route: str, face: Any, mesh: Any, rejected: list[dict[str, Any]], *,
            flips_reject: bool = True) -> dict[str, Any] | None:
    """The guard's figures of a route's mesh (:func:`~checker_cad.pipeline.remesh_guard.guard_mesh`),
    or None with the rejection appended to ``rejected`` and warned about. With ``flips_reject``
    False, flipped or folded quads alone are warned about, not rejected."""
    from checker_cad.pipeline.remesh_guard import COVERAGE_BAND, FOLD_COVERAGE_BAND, guard_mesh

    check = guard_mesh(face, mesh.V, mesh.F, band=FOLD_COVERAGE_BAND if route in ("cones", "split") else COVERAGE_BAND)
    if check.ok:
        return check.to_json()
    if not flips_reject and not check.gross:
        log.warning("the %s route's control mesh has %s: kept, the optimiser has to unfold them",
                    route, check.reason)
        return check.to_json()
    log.warning("the %s route's control mesh is rejected (%s): trying the next route", route, check.reason)
    rejected.append({"route": route, **check.to_json()})
    return None


def _exact_umbilics(face: Any, points: np.ndarray, h: float) -> np.ndarray:
    """The umbilics located exactly (:func:`~checker_cad.adapters.umbilic_split.refine_umbilics`),
    or the sampled estimates when that fails."""
    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.umbilic_split import true_umbilics

    try:
        return true_umbilics(SurfaceEvaluator(face), points, h)[1]
    except CadInputError:
        return np.asarray(points, dtype=float).reshape(-1, 3)


#: ``auto`` takes the cone route on faces with umbilics (else the UV grid): see
#: :func:`_cones_or_reason`. Measured with ``benchmarks/bench_cone_layer.py --planar`` (the
#: ``panelize --planar`` path; BENCHMARKS.md) on the demo facade (edges 350, 500), a 3 x 2 m
#: loft (100, 150) and a sine bump (120, 200): the cone route drifts 3e-4 to 7e-3 x bbox where
#: the UV grid drifts 4.7e-3 to 9.5e-3 (the loft's UV grid does not converge), with black aspects
#: of 3.7-15 against 15-660 and fewer or as many white faces left not flat (boundary and n-gon)
AUTO_CONES = True


def _cones_or_reason(face: Any, h: float, err: Exception, rejected: list[dict[str, Any]]
                     ) -> tuple[Any, Any, dict[str, Any]] | str:
    """The cone route on a face with umbilics (:mod:`checker_cad.adapters.cone_remesh`):
    ``(mesh, info, guard figures)`` with irregular vertices at the cross field's
    singularities, or why it was not possible or was rejected (the split route is tried next)."""
    from checker_cad.adapters.cone_remesh import cone_quad_mesh

    try:
        mesh, info = cone_quad_mesh(face, edge_length=h, umbilics=_exact_umbilics(face, err.umbilics, h))  # type: ignore[attr-defined]
    except (CadInputError, MeshValidationError) as cone_err:
        log.warning("cone route not possible (%s): cutting the face through its umbilics", cone_err)
        rejected.append({"route": "cones", "reason": str(cone_err)})
        return f"the cone route did not work: {cone_err}"
    accepted = _accept("cones", face, mesh, rejected)
    if accepted is None:
        return f"the cone route's mesh was rejected: {rejected[-1]['reason']}"
    return mesh, info, accepted


def _split_or_reason(face: Any, h: float, err: Exception, cones: str | None = None,
                     rejected: list[dict[str, Any]] | None = None
                     ) -> tuple[Any, Any, dict[str, Any]] | str:
    """The split route on a face with umbilics (:mod:`checker_cad.adapters.umbilic_split`):
    ``(mesh, info, guard figures)``, or why it was not possible or was rejected (the UV grid
    then)."""
    from checker_cad.adapters.umbilic_split import umbilic_split_mesh

    rejected = [] if rejected is None else rejected
    why = f"; {cones}" if cones else ""
    try:
        mesh, info = umbilic_split_mesh(face, edge_length=h, umbilics=err.umbilics)  # type: ignore[attr-defined]
    except (CadInputError, MeshValidationError) as split_err:
        rejected.append({"route": "split", "reason": str(split_err)})
        return f"{err}{why}; cutting the face through them did not work either: {split_err}"
    accepted = _accept("split", face, mesh, rejected)
    if accepted is None:
        return f"{err}{why}; the mesh cut through them was rejected: {rejected[-1]['reason']}"
    return mesh, info, accepted


def _mesh_area(V: np.ndarray, F: np.ndarray) -> float:
    """Area of a triangle or quad mesh (:func:`checker_cad.mesh.geometry.mesh_area`)."""
    from checker_cad.mesh.geometry import mesh_area

    return mesh_area(np.asarray(V, dtype=np.float64), F)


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

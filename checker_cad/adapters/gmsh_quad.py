"""All-quad meshing of multi-face, trimmed or closed CAD shapes with gmsh, crash-safe.

gmsh runs in a subprocess (:mod:`checker_cad.adapters._gmsh_worker`) on a temporary BREP,
so that a segfault inside gmsh ends only that worker. The attempts fall back in order:

1. ``"transfinite"`` -- exact structured grids, when every face is 4-sided;
2. ``11`` -- quasi-structured quads (cleanest; few irregular vertices);
3. ``6`` -- Frontal-Delaunay with blossom recombination;
4. ``8`` -- Frontal-Delaunay for quads with recombination (segfaults on spheres/tori with
   gmsh 4.15; harmless here, it is just skipped);
5. ``"6+subdivide"`` -- algorithm 6 then splitting every element into quads.

An attempt is accepted only if it is all-quad, merged (one node per position), manifold,
consistently oriented and -- for a closed input -- closed. Otherwise the next one runs;
if none works, :class:`~checker_cad.errors.MeshingError` names every attempt and why it
failed.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from checker_cad.errors import FaceTooSmallError, MeshingError, OpenSurfaceError
from checker_cad.mesh.cleanup import merge_close_vertices, orient_quads, remove_valence2

__all__ = [
    "DEFAULT_ATTEMPTS",
    "GmshInfo",
    "gmsh_quad_mesh",
    "edge_length_for",
    "merge_close_vertices",
    "orient_quads",
    "remove_valence2",
]

log = logging.getLogger("checker_cad.adapters.gmsh_quad")

#: fallback order of the meshing attempts
DEFAULT_ATTEMPTS: tuple[str, ...] = ("transfinite", "11", "6", "8", "6+subdivide")

# (algorithm, transfinite, subdivide, size factor): algorithm 11 and subdivision halve the
# element size, so they get a coarser target to land near the requested edge length; the
# transfinite worker divides each chain of opposite curves into round(length / size) segments
# itself, so it gets the size asked for (a factor 1.2 there made 100-wide faces at 25 a 3 x 3
# grid, corrected to 5 x 4 cells 20 x 25, whose diagonals at |cos| 0.22 the optimiser
# straightened into black slivers of aspect up to 21 on the 50-patch shell; issue 15)
_ATTEMPT_SPECS: dict[str, tuple[int, bool, bool, float]] = {
    "transfinite": (6, True, False, 1.0),
    "11": (11, False, False, 2.2),
    "6": (6, False, False, 1.0),
    "8": (8, False, False, 1.0),
    "6+subdivide": (6, False, True, 2.0),
}


@dataclass(frozen=True)
class GmshInfo:
    """What the mesher chose and did.

    Attributes
    ----------
    algorithm : str
        The attempt that succeeded (see :data:`DEFAULT_ATTEMPTS`).
    edge_length : float
        Target edge length given to gmsh (model units).
    mean_edge_length : float
        Mean edge length of the result.
    n_faces, n_vertices : int
    closed : bool
        True when the result has no boundary edge.
    tried : tuple of (str, str)
        Every attempt and its outcome ("ok" or why it was rejected).
    seconds : float
    """

    algorithm: str
    edge_length: float
    mean_edge_length: float
    n_faces: int
    n_vertices: int
    closed: bool
    tried: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "gmsh",
            "algorithm": self.algorithm,
            "edge_length": self.edge_length,
            "mean_edge_length": self.mean_edge_length,
            "n_faces": self.n_faces,
            "n_vertices": self.n_vertices,
            "closed": self.closed,
            "tried": [list(t) for t in self.tried],
            "seconds": self.seconds,
        }


def edge_length_for(area: float, *, edge_length: float | None, n_faces: int | None) -> float:
    """Resolve the user's density choice into a target edge length.

    Exactly one of ``edge_length`` and ``n_faces`` may be given; with neither, about 400
    quads are aimed at. ``n_faces`` quads of a surface of area ``area`` have edge length
    ``sqrt(area / n_faces)``.
    """
    if edge_length is not None and n_faces is not None:
        raise ValueError("give either edge_length or n_faces, not both")
    if edge_length is not None:
        if not np.isfinite(edge_length) or edge_length <= 0:
            raise ValueError(f"edge_length must be a positive number, got {edge_length!r}")
        return float(edge_length)
    n = 400 if n_faces is None else int(n_faces)
    if n < 1:
        raise ValueError(f"n_faces must be >= 1, got {n_faces!r}")
    return float(np.sqrt(area / n))


# ------------------------------------------------------------------------------ meshing
#: an accepted mesh whose quad count is off area / edge length^2 by more than this factor is
#: made again once with the element size corrected (the fallbacks' size factors are rough:
#: a closed torus got 7x the quads through "6+subdivide")
DENSITY_TOLERANCE = 1.2

#: seconds per gmsh attempt: this much, plus :data:`ATTEMPT_SECONDS_PER_QUAD` per expected
#: quad, capped by the caller's ``timeout`` and the run's time limit
ATTEMPT_BASE_SECONDS = 15.0
ATTEMPT_SECONDS_PER_QUAD = 0.02


def attempt_timeout(n_expected: float, timeout: float) -> float:
    """Seconds allowed to one gmsh attempt meant to give about ``n_expected`` quads."""
    return float(min(timeout, ATTEMPT_BASE_SECONDS + ATTEMPT_SECONDS_PER_QUAD * n_expected))


def _run_attempt(
    brep: Path, out: Path, name: str, size: float, timeout: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | str:
    alg, transfinite, subdivide, factor = _ATTEMPT_SPECS[name]
    cmd = [
        sys.executable,
        "-m",
        "checker_cad.adapters._gmsh_worker",
        str(brep),
        str(out),
        "--algorithm",
        str(alg),
        "--size",
        repr(size * factor),
    ]
    if transfinite:
        cmd.append("--transfinite")
    if subdivide:
        cmd.append("--subdivide")
    env = dict(os.environ)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout:g} s"
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []
        if proc.returncode < 0:
            return f"gmsh crashed (signal {-proc.returncode})"
        return f"gmsh failed (exit {proc.returncode}){': ' + tail[0] if tail else ''}"
    with np.load(out) as data:
        return data["nodes"], data["tags"], data["quads"], data["tris"]  # type: ignore[return-value]


def _accept(
    nodes: np.ndarray, tags: np.ndarray, quads: np.ndarray, tris: np.ndarray, closed: bool, tol: float
) -> tuple[np.ndarray, np.ndarray] | str:
    if len(tris):
        return f"left {len(tris)} triangle(s) among {len(quads)} quads"
    if len(quads) == 0:
        return "produced no quads"
    lookup = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    lookup[tags] = np.arange(len(tags))
    F = lookup[quads]
    if np.any(F < 0):
        return "refers to unknown nodes"
    V, F = merge_close_vertices(nodes, F, tol)
    srt = np.sort(F, axis=1)
    if np.any(srt[:, 1:] == srt[:, :-1]):
        return "has degenerate quads (repeated vertices)"
    F, orientable = orient_quads(V, F)
    if not orientable:
        return "is not orientable"
    F, _ = remove_valence2(F, len(V))
    V, F = merge_close_vertices(V, F, 0.0)  # drop the removed vertices
    tail = F.reshape(-1)
    head = np.roll(F, -1, axis=1).reshape(-1)
    key = np.minimum(tail, head) * np.int64(len(V)) + np.maximum(tail, head)
    _, counts = np.unique(key, return_counts=True)
    if np.any(counts > 2):
        return f"is non-manifold ({int(np.sum(counts > 2))} edges with > 2 quads)"
    if closed and np.any(counts == 1):
        return f"is not closed ({int(np.sum(counts == 1))} boundary edges)"
    return V, F


def gmsh_quad_mesh(
    shape: Any,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    closed: bool | None = None,
    attempts: Sequence[str] = DEFAULT_ATTEMPTS,
    timeout: float = 120.0,
    project: bool = True,
) -> tuple[Any, GmshInfo]:
    """Mesh a CAD shape into an all-quad, merged, oriented, manifold :class:`QuadMesh`.

    Parameters
    ----------
    shape : build123d / cadquery / OCP shape or CAD file path
    edge_length : float, optional
        Target edge length in model units.
    n_faces : int, optional
        Target number of quads instead (edge length ``sqrt(area / n_faces)``).
    closed : bool, optional
        Require a closed result. Default: True exactly when the shape has no open edge.
        ``closed=True`` on a shape with open edges raises :class:`OpenSurfaceError`.
    attempts : sequence of str
        Fallback order, a subset of :data:`DEFAULT_ATTEMPTS`.
    timeout : float
        Seconds allowed per attempt.
    project : bool
        Project the nodes onto the exact surface afterwards (boundary nodes onto the
        boundary curves); gmsh's smoothing may leave them slightly off it.

    Returns
    -------
    mesh : QuadMesh
    info : GmshInfo

    Raises
    ------
    FaceTooSmallError
        The shape is smaller than two edge lengths across.
    OpenSurfaceError
        ``closed=True`` but the shape has open edges.
    MeshingError
        Every attempt failed; ``err.tried`` names them.
    """
    from checker_cad.adapters.inputs import require_faces, shape_area, shape_bbox, to_occ_shape, write_brep

    t0 = time.perf_counter()
    occ = to_occ_shape(shape)
    faces = require_faces(occ)
    lo, hi = shape_bbox(occ)
    diag = float(np.linalg.norm(hi - lo))
    h = edge_length_for(shape_area(occ), edge_length=edge_length, n_faces=n_faces)
    closed = _check_shape(occ, diag, h, closed, attempts)
    tried: list[tuple[str, str]] = []
    projector: list[Any] = []  # the shape's BrepProjector, made on first use
    n_expected = shape_area(occ) / h ** 2
    with tempfile.TemporaryDirectory(prefix="checker_cad_gmsh_") as tmp:
        brep = write_brep(occ, Path(tmp) / "shape.brep")
        for name in attempts:
            if name == "transfinite" and not _all_four_sided(faces):
                tried.append((name, "skipped: not every face is 4-sided"))
                continue
            run = _Run(occ, brep, Path(tmp), name, h, attempt_timeout(n_expected, timeout),
                       closed, 1e-7 * diag, projector if project else None)
            mesh = _attempt_at_density(run, n_expected, tried)
            if isinstance(mesh, str):
                log.info("gmsh attempt %s rejected: %s", name, mesh)
                tried.append((name, mesh))
                continue
            tried.append((name, "ok"))
            return mesh, _mesh_info(mesh, name, h, tried, t0)
    raise _meshing_error(h, tried)


def _mesh_info(mesh: Any, name: str, h: float, tried: list[tuple[str, str]],
               t0: float) -> GmshInfo:
    """Record of a successful attempt.

    Parameters
    ----------
    mesh : QuadMesh
        The accepted mesh.
    name : str
        The attempt that made it.
    h : float
        Target edge length.
    tried : list of (str, str)
        Every attempt so far with its outcome, ``name`` last.
    t0 : float
        ``time.perf_counter()`` at the start of the call.

    Returns
    -------
    GmshInfo
    """
    return GmshInfo(
        algorithm=name, edge_length=h, mean_edge_length=float(mesh.mean_edge_length),
        n_faces=int(mesh.n_faces), n_vertices=int(mesh.n_vertices),
        closed=bool(not np.any(mesh.boundary_edge_mask)), tried=tuple(tried),
        seconds=time.perf_counter() - t0,
    )


def _meshing_error(h: float, tried: list[tuple[str, str]]) -> MeshingError:
    """The error raised when every attempt failed, naming each with its reason.

    Parameters
    ----------
    h : float
        Target edge length.
    tried : list of (str, str)
        Every attempt with why it was rejected or skipped.

    Returns
    -------
    MeshingError
    """
    detail = "; ".join(f"{n}: {why}" for n, why in tried)
    return MeshingError(f"gmsh could not make an all-quad mesh with edge length {h:.4g} (tried "
                        f"{detail}). Try another edge length, simplify or sew the shape, or remesh "
                        "a triangulation of it with checker_cad.adapters.trimesh_remesh",
                        tried=[n for n, _ in tried])


def _check_shape(occ: Any, diag: float, h: float, closed: bool | None,
                 attempts: Sequence[str]) -> bool:
    """Refuse a shape too small for edge length ``h`` or open when ``closed``; the closedness
    to require (default: closed exactly when the shape has no open edge)."""
    from checker_cad.adapters.inputs import free_edge_count

    unknown = [a for a in attempts if a not in _ATTEMPT_SPECS]
    if unknown:
        raise ValueError(f"unknown gmsh attempts {unknown}: choose from {list(_ATTEMPT_SPECS)}")
    if diag < 2.0 * h:
        raise FaceTooSmallError(
            f"the shape is {diag:.4g} across (bounding-box diagonal), too small for edge length "
            f"{h:.4g}: use an edge length below {diag / 2:.4g}",
            size=diag,
            edge_length=h,
        )
    n_open = free_edge_count(occ)
    if closed is None:
        return n_open == 0
    if closed and n_open:
        raise OpenSurfaceError(
            f"a closed surface was expected but the shape has {n_open} open edge(s): sew it "
            "into a closed shell/solid, or pass closed=False",
            n_open_edges=n_open,
        )
    return bool(closed)


@dataclass
class _Run:
    """What one gmsh attempt needs (see :func:`_attempt`)."""

    occ: Any
    brep: Path
    tmp: Path
    name: str
    h: float
    timeout: float
    closed: bool
    tol: float
    projector: list[Any] | None
    n_runs: int = 0

    def __call__(self, h: float) -> Any:
        from checker_cad.deadline import remaining

        left = remaining()
        if left is not None and left <= 0:
            from checker_cad.errors import TimeLimitReachedError

            raise TimeLimitReachedError("the time limit ran out while meshing with gmsh",
                                        stage="remesh")
        self.n_runs += 1
        out = self.tmp / f"mesh_{self.name}_{self.n_runs}.npz"
        limit = self.timeout if left is None else min(self.timeout, left)
        return _attempt(self.occ, self.brep, out, self.name, h, limit, self.closed, self.tol,
                        self.projector)


#: density band (+ 1.5 / sqrt(n)) of the cheap, structured transfinite attempt: round(length /
#: size) per chain, so a size a few % off moves many chains by one segment; the split
#: 50-face B-spline shell at 20 got 5 x 5 per face (1,250 for 1,354) and --planar ended with
#: black aspect 22.5; re-run at the corrected size: 1,350 quads, 3.75 (issue 15)
TRANSFINITE_TOLERANCE = 1.0

#: corrected re-runs of an off-density gmsh attempt (each one a whole gmsh run)
DENSITY_RETRIES = 2


def _attempt_at_density(run: _Run, n_expected: float, tried: list[tuple[str, str]]) -> Any:
    """One attempt; made again (up to :data:`DENSITY_RETRIES` times) with the element size
    corrected by ``sqrt(quads / n_expected)`` while its quad count is off ``n_expected`` by more
    than :data:`DENSITY_TOLERANCE` (``+ 1.5 / sqrt(n_expected)``); the closest mesh is kept
    (a structured transfinite grid is kept too: on a box its exact grids matter more)."""
    h = run.h
    mesh = run(h)
    if isinstance(mesh, str) or n_expected < 4:
        return mesh
    best, last = mesh, mesh
    # a few quads cannot hit the count closely (one quad more per side is +1/sqrt(n)): the
    # band widens on small meshes, so that retries are spent only where they can help
    band = (TRANSFINITE_TOLERANCE if run.name == "transfinite" else DENSITY_TOLERANCE) \
        + 1.5 / np.sqrt(n_expected)
    for _ in range(DENSITY_RETRIES):
        ratio = last.n_faces / n_expected
        if 1 / band <= ratio <= band:
            break
        tried.append((run.name, f"{last.n_faces} quads for about {n_expected:.0f}: made again "
                                "at a corrected size"))
        h *= float(np.sqrt(ratio))
        again = run(h)
        if isinstance(again, str):
            break
        last = again
        if abs(np.log(again.n_faces / n_expected)) < abs(np.log(best.n_faces / n_expected)):
            best = again
    return best


def _attempt(occ: Any, brep: Path, out: Path, name: str, h: float, timeout: float,
             closed: bool, tol: float, projector: list[Any] | None) -> Any:
    """One gmsh attempt: a :class:`QuadMesh`, or the reason it was rejected (str).
    ``projector`` (a one-item cache, None: no projection) puts the nodes back on the surface."""
    from checker_cad.mesh import QuadMesh

    ta = time.perf_counter()
    res = _run_attempt(brep, out, name, h, timeout)
    if not isinstance(res, str):
        res = _accept(*res, closed=closed, tol=tol)
    if isinstance(res, str):
        return res
    V, F = res
    if projector is not None:
        # some algorithms (11) smooth nodes off the surface: put them back on it, boundary
        # vertices onto the boundary curves
        from checker_cad.adapters.projector import BrepProjector

        if not projector:
            projector.append(BrepProjector(occ))
        V = _project_vertices(projector[0], V, F)
    try:
        mesh = QuadMesh(V, F)
    except Exception as err:  # validation of the core (manifold vertices etc.)
        return f"invalid quad mesh: {err}"
    log.info("gmsh attempt %s: %d quads in %.2f s", name, len(F), time.perf_counter() - ta)
    return mesh


def _project_vertices(projector: Any, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Feet of ``V`` on the surface; vertices on open mesh edges go to the boundary curves."""
    tail = F.reshape(-1)
    head = np.roll(F, -1, axis=1).reshape(-1)
    key = np.minimum(tail, head) * np.int64(len(V)) + np.maximum(tail, head)
    uniq, counts = np.unique(key, return_counts=True)
    bnd = np.zeros(len(V), dtype=bool)
    b = uniq[counts == 1]
    bnd[b // len(V)] = True
    bnd[b % len(V)] = True
    out = projector.project(V).foot
    if np.any(bnd) and projector.curves:
        out[bnd] = projector.project_to_boundary(V[bnd]).foot
    return out


def _all_four_sided(faces: Sequence[Any]) -> bool:
    """True if every face has one wire of exactly four non-degenerate edges."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    for f in faces:
        wires = TopExp_Explorer(f, TopAbs_WIRE)
        n_wires = 0
        while wires.More():
            n_wires += 1
            wires.Next()
        if n_wires != 1:
            return False
        ex = TopExp_Explorer(f, TopAbs_EDGE)
        n = 0
        while ex.More():
            if not BRep_Tool.Degenerated_s(TopoDS.Edge_s(ex.Current())):
                n += 1
            ex.Next()
        if n != 4:
            return False
    return True

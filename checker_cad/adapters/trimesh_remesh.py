"""Triangle meshes to quad control meshes with Instant Meshes (pyinstantmeshes).

``pyinstantmeshes.remesh(..., pure_quad=True)`` returns the quads as pairs of consecutive
triangles, while ``remesh_file`` writes real quads; we therefore go through temporary OBJ
files. In pure-quad mode Instant Meshes subdivides its quad-dominant result once, so it is
asked for a quarter of the wanted face count (twice the wanted edge length).

The result is welded, cleaned of degenerate quads, consistently oriented (agreeing with the
input triangles' normals) and returned as a :class:`~checker_cad.mesh.QuadMesh`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from checker_cad.errors import FaceTooSmallError, MeshingError, MeshKindError

__all__ = ["RemeshInfo", "remesh_triangles", "triangle_area"]

log = logging.getLogger("checker_cad.adapters.trimesh_remesh")


@dataclass(frozen=True)
class RemeshInfo:
    """What the quad remesher chose and did.

    Attributes
    ----------
    edge_length : float
        The target edge length (model units).
    mean_edge_length : float
    n_faces, n_vertices : int
    n_removed : int
        Degenerate quads dropped and valence-2 vertices merged away while cleaning.
    seconds : float
    """

    edge_length: float
    mean_edge_length: float
    n_faces: int
    n_vertices: int
    n_removed: int
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return {"method": "instant-meshes", **self.__dict__}


def triangle_area(V: np.ndarray, T: np.ndarray) -> float:
    """Total area of triangles ``T (t, 3)`` over ``V (n, 3)``."""
    return float(0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1).sum())


@contextlib.contextmanager
def _quiet_fds() -> Iterator[None]:
    """Silence C++ output on the process's stdout/stderr file descriptors."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def remesh_triangles(
    V: np.ndarray,
    T: np.ndarray,
    *,
    edge_length: float | None = None,
    n_faces: int | None = None,
    align_to_boundaries: bool = True,
    crease_angle: float | None = None,
    smooth_iterations: int = 2,
) -> tuple[Any, RemeshInfo]:
    """Quad-remesh a triangle mesh.

    Parameters
    ----------
    V : (n, 3) float64
    T : (t, 3) int64
        Triangles (a quad array (t, 4) is split into triangles first).
    edge_length : float, optional
        Target edge length of the quads (model units).
    n_faces : int, optional
        Target number of quads instead; default about 400.
    align_to_boundaries : bool
        Align the quads to open boundaries.
    crease_angle : float, optional
        Dihedral angle in degrees above which edges are kept as creases.
    smooth_iterations : int

    Returns
    -------
    mesh : QuadMesh
    info : RemeshInfo

    Raises
    ------
    MeshKindError
        ``T`` is neither triangles nor quads.
    FaceTooSmallError
        The mesh is smaller than two edge lengths across.
    MeshingError
        Instant Meshes produced no usable all-quad mesh.
    """
    from checker_cad.adapters.gmsh_quad import edge_length_for
    from checker_cad.mesh import QuadMesh

    t0 = time.perf_counter()
    V = np.asarray(V, dtype=np.float64)
    T = np.asarray(T, dtype=np.int64)
    if T.ndim != 2 or T.shape[1] not in (3, 4):
        raise MeshKindError(
            f"faces have shape {T.shape}, expected (t, 3) triangles or (t, 4) quads",
            n_sides=int(T.shape[1]) if T.ndim == 2 else None,
        )
    if T.shape[1] == 4:
        T = np.concatenate([T[:, [0, 1, 2]], T[:, [0, 2, 3]]])
    area = triangle_area(V, T)
    diag = float(np.linalg.norm(V.max(0) - V.min(0)))
    h = edge_length_for(area, edge_length=edge_length, n_faces=n_faces)
    if diag < 2.0 * h:
        raise FaceTooSmallError(
            f"the mesh is {diag:.4g} across, too small for edge length {h:.4g}: use an edge "
            f"length below {diag / 2:.4g}",
            size=diag,
            edge_length=h,
        )
    target_quads = max(4, int(round(area / (h * h) / 4.0)))  # pure-quad mode subdivides once
    Vq, faces = _instant_meshes(V, T, target_quads, crease_angle, align_to_boundaries,
                                smooth_iterations)
    Vq, Fq, n_removed = _clean_quads(Vq, faces, h, diag)
    Vq, Fq = _back_onto_input(V, T, Vq, Fq)
    try:
        mesh = QuadMesh(Vq, Fq)
    except Exception as err:
        raise MeshingError(f"the quad remesh is not a valid quad mesh ({err}); try another edge "
                           "length", tried=["instant-meshes"]) from err
    info = RemeshInfo(edge_length=h, mean_edge_length=float(mesh.mean_edge_length),
                      n_faces=int(mesh.n_faces), n_vertices=int(mesh.n_vertices),
                      n_removed=n_removed, seconds=time.perf_counter() - t0)
    log.info("instant meshes: %d quads (target edge %.4g, mean %.4g)", info.n_faces, h, info.mean_edge_length)
    return mesh, info


def _instant_meshes(V: np.ndarray, T: np.ndarray, target_quads: int, crease_angle: float | None,
                    align_to_boundaries: bool, smooth_iterations: int
                    ) -> tuple[np.ndarray, list[list[int]]]:
    """Run Instant Meshes (pure quads) on triangles ``T (t, 3)``: its vertices and faces."""
    import pyinstantmeshes

    from checker_cad.adapters.inputs import _read_obj

    with tempfile.TemporaryDirectory(prefix="checker_cad_im_") as tmp:
        src, dst = Path(tmp) / "in.obj", Path(tmp) / "out.obj"
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in T.tolist()]
        src.write_text("\n".join(lines) + "\n")
        try:
            with _quiet_fds():
                pyinstantmeshes.remesh_file(
                    str(src),
                    str(dst),
                    target_face_count=target_quads,
                    crease_angle=-1.0 if crease_angle is None else float(crease_angle),
                    align_to_boundaries=bool(align_to_boundaries),
                    smooth_iterations=int(smooth_iterations),
                    pure_quad=True,
                    deterministic=True,
                )
        except Exception as err:
            raise MeshingError(
                f"Instant Meshes failed ({err}); try another edge length or clean the mesh",
                tried=["instant-meshes"],
            ) from err
        if not dst.is_file():
            raise MeshingError("Instant Meshes wrote no output mesh", tried=["instant-meshes"])
        return _read_obj(dst)


def _clean_quads(Vq: np.ndarray, faces: list[list[int]], h: float, diag: float
                 ) -> tuple[np.ndarray, np.ndarray, int]:
    """Quads only, merged, without degenerate or valence-2 faces, oriented consistently; the
    number of faces removed."""
    from checker_cad.mesh.cleanup import merge_close_vertices, orient_quads, remove_valence2

    sides = {len(f) for f in faces}
    if not faces:
        raise MeshingError(
            f"Instant Meshes produced no faces for edge length {h:.4g} on a mesh {diag:.4g} across: "
            "use a smaller edge length (or pass a quad mesh file as it is, method 'as-is')",
            tried=["instant-meshes"],
        )
    if sides != {4}:
        raise MeshingError(
            f"Instant Meshes returned faces with {sorted(sides)} sides, expected quads only",
            tried=["instant-meshes"],
        )
    Fq = np.asarray(faces, dtype=np.int64)
    Vq, Fq = merge_close_vertices(Vq, Fq, 1e-9 * diag)
    srt = np.sort(Fq, axis=1)
    good = np.all(srt[:, 1:] != srt[:, :-1], axis=1)
    n_removed = int((~good).sum())
    Fq = Fq[good]
    Vq, Fq = merge_close_vertices(Vq, Fq, 0.0)  # drop vertices left unreferenced
    Fq, orientable = orient_quads(Vq, Fq)
    if not orientable:
        raise MeshingError("the quad remesh is not orientable", tried=["instant-meshes"])
    Fq, n_val2 = remove_valence2(Fq, len(Vq))  # no two-sided white faces
    if n_val2:
        Vq, Fq = merge_close_vertices(Vq, Fq, 0.0)
        n_removed += n_val2
    return Vq, Fq, n_removed


def _back_onto_input(V: np.ndarray, T: np.ndarray, Vq: np.ndarray, Fq: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Quad vertices put back on the input (interior ones on the triangles, boundary ones on
    its boundary polyline: Instant Meshes leaves its boundary off the input), and the quads
    oriented like the input (a majority vote against the nearest input triangles)."""
    from checker_cad.adapters.mesh_projector import MeshProjector

    proj = MeshProjector(V, T)
    Vq = proj.project(Vq).foot
    tail, head = Fq.reshape(-1), np.roll(Fq, -1, axis=1).reshape(-1)
    key = np.minimum(tail, head) * np.int64(len(Vq)) + np.maximum(tail, head)
    uniq, counts = np.unique(key, return_counts=True)
    bnd = np.zeros(len(Vq), dtype=bool)
    bnd[uniq[counts == 1] // len(Vq)] = True
    bnd[uniq[counts == 1] % len(Vq)] = True
    if np.any(bnd) and len(proj.boundary_edges):
        Vq[bnd] = proj.project_to_boundary(Vq[bnd]).foot
    c = Vq[Fq].mean(axis=1)
    nq = np.cross(Vq[Fq[:, 2]] - Vq[Fq[:, 0]], Vq[Fq[:, 3]] - Vq[Fq[:, 1]])
    _, n_in = proj(c)
    if np.einsum("ij,ij->i", nq, n_in).sum() < 0:
        Fq = Fq[:, ::-1].copy()
    return Vq, Fq

"""STL export of a panel kit: all panels in one binary STL, each a closed watertight body."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError

__all__ = ["is_watertight", "panels_mesh", "stl_binary", "write_stl"]


def panels_mesh(panels: Sequence[Any]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Concatenate the panels' triangle meshes.

    Returns
    -------
    V : (n, 3) float64
    F : (t, 3) int64
        Outward oriented triangles; panels share no vertex.
    """
    if not panels:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    sizes = np.array([len(p.V) for p in panels], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    V = np.concatenate([p.V for p in panels])
    F = np.concatenate([np.asarray(p.F, np.int64) + o for p, o in zip(panels, offsets)])
    return V, F


#: binary STL records, as trimesh writes them (normal, 3 corners as float32, attribute)
_STL_RECORD = np.dtype([("normals", "<f4", (3,)), ("vertices", "<f4", (3, 3)),
                        ("attributes", "<u2")])

#: cross products shorter than this give a zero normal (trimesh's ``TOL_ZERO``)
_TOL_ZERO = 1e-13


def is_watertight(F: NDArray[np.int64]) -> bool:
    """Whether every edge of the triangles ``F (t, 3)`` is in exactly two of them (by vertex
    index, as trimesh's ``is_watertight`` of an unprocessed mesh)."""
    if not len(F):
        return False
    edges = np.sort(np.asarray(F, np.int64)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    key = edges[:, 0] * (int(edges[:, 1].max()) + 1) + edges[:, 1]
    _, counts = np.unique(key, return_counts=True)
    return bool((counts == 2).all())


def stl_binary(V: NDArray[np.float64], F: NDArray[np.int64]) -> bytes:
    """The binary STL of triangles ``F (t, 3)`` over ``V (n, 3)``: a zero 80-byte header, the
    count, and per triangle its unit normal ``(T1 - T0) x (T2 - T1)`` (zero when degenerate)
    and corners. The bytes trimesh's ``export(file_type="stl")`` writes, without its import."""
    T = np.asarray(V, dtype=np.float64)[np.asarray(F, np.int64)]  # (t, 3, 3)
    edges = T[:, 1:, :] - T[:, :2, :]
    cross = np.cross(edges[:, 0], edges[:, 1])
    norm = np.sqrt(np.dot(cross * cross, [1.0] * 3))
    valid = norm > _TOL_ZERO
    norm[valid] **= -1
    unit = cross * norm.reshape((-1, 1))
    rec = np.zeros(len(F), dtype=_STL_RECORD)
    rec["normals"] = np.where(valid[:, None], unit, 0.0)
    rec["vertices"] = T
    return bytes(80) + np.uint32(len(F)).tobytes() + rec.tobytes()


def write_stl(path: str | os.PathLike[str], panels: Sequence[Any]) -> dict[str, Any]:
    """Write every panel into one binary STL file, atomically.

    Each panel is a closed, outward-oriented body; with a joint gap > 0 no two panels share a
    position, so the file re-read with vertex merging (``trimesh.load``) is watertight.

    Returns
    -------
    dict
        ``{"n_triangles": int, "watertight": bool}`` of the written mesh.

    Raises
    ------
    ExportError
        When the mesh is not watertight before writing or writing fails.
    """
    from checker_cad.io.atomic import atomic_path

    V, F = panels_mesh(panels)
    watertight = is_watertight(F)
    if len(F) and not watertight:
        raise ExportError("the panel kit mesh is not watertight; check the panels' thickness and gap")
    try:
        with atomic_path(path) as tmp:
            _write_bytes(Path(tmp), stl_binary(V, F))
    except OSError as err:
        raise ExportError(f"cannot write STL file {path}: {err}") from err
    return {"n_triangles": int(len(F)), "watertight": bool(watertight or not len(F))}


def _write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (the temporary file of :func:`write_stl`)."""
    with open(path, "wb") as fh:
        fh.write(data)

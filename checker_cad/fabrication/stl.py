"""STL export of a panel kit: all panels in one binary STL, each a closed watertight body."""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError

__all__ = ["panels_mesh", "write_stl"]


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


def write_stl(path: str | os.PathLike[str], panels: Sequence[Any]) -> dict[str, Any]:
    """Write every panel into one binary STL file, atomically (trimesh).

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
    import trimesh

    from checker_cad.io.atomic import atomic_path

    V, F = panels_mesh(panels)
    mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
    if len(F) and not mesh.is_watertight:
        raise ExportError("the panel kit mesh is not watertight; check the panels' thickness and gap")
    try:
        with atomic_path(path) as tmp:
            mesh.export(str(tmp), file_type="stl")
    except OSError as err:
        raise ExportError(f"cannot write STL file {path}: {err}") from err
    return {"n_triangles": int(len(F)), "watertight": bool(mesh.is_watertight or not len(F))}

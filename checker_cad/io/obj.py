"""Quad OBJ reading and writing.

Only ``v`` and ``f`` records are used; texture/normal indices (``f 1/1/1``) and negative
(relative) indices are understood, other records are ignored.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from checker_cad.errors import MeshFormatError, NonQuadFaceError
from checker_cad.io.atomic import atomic_write_text

__all__ = ["read_obj", "read_obj_arrays", "write_obj"]


def read_obj_arrays(path: str | os.PathLike[str]) -> tuple[np.ndarray, list[list[int]], list[int]]:
    """Parse an OBJ file into vertices, faces (any size) and the line number of each face.

    Returns
    -------
    V : (n, 3) float64
    faces : list of list of int (0-based)
    lines : list of int
        1-based line number of each face.

    Raises
    ------
    MeshFormatError
        Not a text file (binary, UTF-16), unreadable numbers or references to missing vertices.
    """
    p = str(path)
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    lines: list[int] = []
    _check_text(p)
    records = 0
    try:
        fh = open(p, encoding="utf-8", errors="replace")
    except OSError as err:
        raise MeshFormatError(f"cannot open mesh file {p!r}: {err.strerror}", path=p) from err
    with fh:
        for lineno, raw in enumerate(fh, start=1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            records += 1
            tag, _, rest = line.partition(" ")
            if tag == "v":
                parts = rest.split()
                if len(parts) < 3:
                    raise MeshFormatError(
                        f"{p}:{lineno}: vertex needs 3 coordinates, got {len(parts)}", path=p, line=lineno
                    )
                try:
                    verts.append([float(x) for x in parts[:3]])
                except ValueError as err:
                    raise MeshFormatError(f"{p}:{lineno}: bad vertex coordinate: {err}", path=p, line=lineno) from err
            elif tag == "f":
                idx = []
                for tok in rest.split():
                    try:
                        k = int(tok.split("/", 1)[0])
                    except ValueError as err:
                        raise MeshFormatError(f"{p}:{lineno}: bad face index {tok!r}", path=p, line=lineno) from err
                    if k == 0:
                        raise MeshFormatError(
                            f"{p}:{lineno}: face {len(faces)} has vertex index 0; OBJ indices start "
                            "at 1 (or count back from -1)",
                            path=p,
                            line=lineno,
                        )
                    if k < 0:
                        k = len(verts) + k + 1
                    if k < 1 or k > len(verts):
                        raise MeshFormatError(
                            f"{p}:{lineno}: face {len(faces)} refers to vertex {tok} but only "
                            f"{len(verts)} vertices are defined before it",
                            path=p,
                            line=lineno,
                        )
                    idx.append(k - 1)
                faces.append(idx)
                lines.append(lineno)
    if records and not verts and not faces:
        raise MeshFormatError(f"{p} is not a text OBJ file: none of its {records} lines is a "
                              "'v' or 'f' record", path=p)
    V = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    return V, faces, lines


#: byte-order marks of the encodings an OBJ file must not be in
_WIDE_BOMS = (b"\xff\xfe", b"\xfe\xff", b"\x00\x00\xfe\xff")


def _check_text(p: str) -> None:
    """Refuse a binary or UTF-16/32 file before parsing it (it would read as an empty mesh).

    Raises
    ------
    MeshFormatError
    """
    try:
        with open(p, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError as err:
        raise MeshFormatError(f"cannot open mesh file {p!r}: {err.strerror}", path=p) from err
    if head.startswith(_WIDE_BOMS) or b"\x00" in head:
        kind = "UTF-16/32 text" if head.startswith(_WIDE_BOMS) or head[1:2] == b"\x00" else "binary"
        raise MeshFormatError(
            f"{p} is not a text OBJ file (it looks {kind}); save it as plain ASCII / UTF-8 OBJ",
            path=p)


def read_obj(path: str | os.PathLike[str], *, validate: bool = True) -> Any:
    """Read a quad mesh from an OBJ file.

    Parameters
    ----------
    path : path-like
    validate : bool
        Validate the mesh (see :class:`checker_cad.mesh.QuadMesh`).

    Returns
    -------
    QuadMesh

    Raises
    ------
    NonQuadFaceError
        A face is a triangle, pentagon, ...: the message names the face index (0-based), its
        line and how many vertices it has.
    MeshFormatError, MeshValidationError
    """
    from checker_cad.mesh.quadmesh import QuadMesh

    V, faces, lines = read_obj_arrays(path)
    for k, f in enumerate(faces):
        if len(f) != 4:
            kind = {3: "a triangle", 5: "a pentagon", 6: "a hexagon"}.get(len(f), f"a {len(f)}-gon")
            raise NonQuadFaceError(
                f"{os.fspath(path)}:{lines[k]}: face {k} is {kind} with {len(f)} vertices; "
                "expected a quad (4 vertices). Re-mesh into quads first, e.g. "
                "`checker-cad panelize` remeshes triangle meshes",
                faces=(k,),
                n_vertices=len(f),
                line=lines[k],
            )
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 4)
    return QuadMesh(V, F, validate=validate)


def write_obj(
    path: str | os.PathLike[str], mesh_or_V: Any, F: ArrayLike | None = None, *, header: str | None = None
) -> Path:
    """Write a quad mesh (or ``V, F`` arrays, faces of any size) to OBJ, atomically.

    Coordinates are written with 17 significant digits so that a round trip is exact.
    """
    if F is None:
        V = np.asarray(mesh_or_V.V)
        faces = mesh_or_V.F
    else:
        V = np.asarray(mesh_or_V, dtype=np.float64)
        faces = F
    buf = io.StringIO()
    buf.write(f"# {header or 'checker_cad control mesh'}\n")
    np.savetxt(buf, V, fmt="v %.17g %.17g %.17g")
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        np.savetxt(buf, faces + 1, fmt="f" + " %d" * faces.shape[1])
    else:
        for f in faces:
            buf.write("f " + " ".join(str(int(i) + 1) for i in f) + "\n")
    return atomic_write_text(path, buf.getvalue())

"""Quad OBJ reading and writing.

Only ``v`` and ``f`` records are used; texture/normal indices (``f 1/1/1``) and negative
(relative) indices are understood, other records are ignored.

Both directions work in bulk: the reader classifies the lines once and converts every
coordinate and every index with one numpy call each (a file that does not parse that way, or
has a bad index, is read again line by line for the exact error and its line); the writer
formats all vertices and faces in one pass (``repr`` of each float: the shortest string that
reads back to the same float).
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from checker_cad.errors import MeshFormatError, NonQuadFaceError
from checker_cad.io.atomic import atomic_write_text

__all__ = ["read_obj", "read_obj_arrays", "read_obj_flat", "write_obj"]

#: byte-order marks of the encodings an OBJ file must not be in
_WIDE_BOMS = (b"\xff\xfe", b"\xfe\xff", b"\x00\x00\xfe\xff")
#: the ``/vt/vn`` tail of a face index
_SLASH_TAIL = re.compile(r"/\S*")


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
    V, idx, sizes, lines = read_obj_flat(path)
    starts = np.concatenate([[0], np.cumsum(sizes)]).tolist()
    flat = idx.tolist()
    faces = [flat[a:b] for a, b in zip(starts[:-1], starts[1:])]
    return V, faces, lines.tolist()


def read_obj_flat(path: str | os.PathLike[str]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Parse an OBJ file into flat arrays (the bulk reader under :func:`read_obj`).

    Returns
    -------
    V : (n, 3) float64
    indices : (sum(sizes),) int64
        Every face's 0-based vertex indices, face after face.
    sizes : (m,) int64
        Vertices of each face.
    lines : (m,) int64
        1-based line number of each face.

    Raises
    ------
    MeshFormatError
        As :func:`read_obj_arrays` (anything irregular is parsed again line by line, which
        names the line).
    """
    p = os.fspath(path)
    text = _read_text(p)
    rows = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if "#" in text:
        rows = [r.split("#", 1)[0] if "#" in r else r for r in rows]
    rows = list(map(str.strip, rows))
    v_at = [i for i, r in enumerate(rows) if r[:2] in ("v ", "v\t")]
    f_at = [i for i, r in enumerate(rows) if r[:2] in ("f ", "f\t")]
    if (not v_at and not f_at) or rows.count("v") or rows.count("f"):
        return _parse_lines(p, rows)
    v_rest = [rows[i][2:] for i in v_at]
    V = _numbers(" ".join(v_rest), np.float64)
    if V is None or V.shape[0] != 3 * len(v_rest):  # 4 or 6 numbers on some lines (w, colours), or < 3
        return _parse_lines(p, rows)
    f_rest = [rows[i][2:] for i in f_at]
    sizes = np.fromiter(map(len, map(str.split, f_rest)), dtype=np.int64, count=len(f_rest))
    joined = " ".join(f_rest)
    if "/" in joined:
        joined = _SLASH_TAIL.sub("", joined)
    idx = _numbers(joined, np.int64)
    if idx is None or idx.shape[0] != int(sizes.sum()):
        return _parse_lines(p, rows)
    # vertices defined before each face (negative indices count back from there)
    before = np.repeat(np.searchsorted(np.asarray(v_at, np.int64), f_at), sizes)
    idx = np.where(idx < 0, idx + before + 1, idx)
    if idx.size and (idx.min() < 1 or np.any(idx > before)):
        return _parse_lines(p, rows)
    return V.reshape(-1, 3), idx - 1, sizes, np.asarray(f_at, np.int64) + 1


def _numbers(text: str, dtype: type) -> np.ndarray | None:
    """Every whitespace-separated number of ``text`` in one C-level pass, or None where a token
    is not a number of that type (numpy stops there and warns)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


def _read_text(p: str) -> str:
    """The file as text, refusing a binary or UTF-16/32 file (it would read as an empty mesh).

    Raises
    ------
    MeshFormatError
    """
    try:
        with open(p, "rb") as fh:
            data = fh.read()
    except OSError as err:
        raise MeshFormatError(f"cannot open mesh file {p!r}: {err.strerror}", path=p) from err
    head = data[: 1 << 16]
    if head.startswith(_WIDE_BOMS) or b"\x00" in head:
        kind = "UTF-16/32 text" if head.startswith(_WIDE_BOMS) or head[1:2] == b"\x00" else "binary"
        raise MeshFormatError(
            f"{p} is not a text OBJ file (it looks {kind}); save it as plain ASCII / UTF-8 OBJ",
            path=p)
    return data.decode("utf-8", errors="replace")


def _parse_lines(p: str, rows: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Line-by-line parse of the stripped, comment-free ``rows``: the exact error and its line.

    Raises
    ------
    MeshFormatError
    """
    verts: list[list[float]] = []
    idx: list[int] = []
    sizes: list[int] = []
    lines: list[int] = []
    records = 0
    for lineno, line in enumerate(rows, start=1):
        if not line:
            continue
        records += 1
        tag, *parts = line.split()
        if tag == "v":
            verts.append(_vertex(p, lineno, parts))
        elif tag == "f":
            for tok in parts:
                idx.append(_face_index(p, lineno, tok, len(sizes), len(verts)))
            sizes.append(len(parts))
            lines.append(lineno)
    if records and not verts and not sizes:
        raise MeshFormatError(f"{p} is not a text OBJ file: none of its {records} lines is a "
                              "'v' or 'f' record", path=p)
    return (np.asarray(verts, dtype=np.float64).reshape(-1, 3), np.asarray(idx, np.int64),
            np.asarray(sizes, np.int64), np.asarray(lines, np.int64))


def _vertex(p: str, lineno: int, parts: list[str]) -> list[float]:
    """The first three coordinates of a ``v`` record."""
    if len(parts) < 3:
        raise MeshFormatError(
            f"{p}:{lineno}: vertex needs 3 coordinates, got {len(parts)}", path=p, line=lineno)
    try:
        return [float(x) for x in parts[:3]]
    except ValueError as err:
        raise MeshFormatError(f"{p}:{lineno}: bad vertex coordinate: {err}", path=p,
                              line=lineno) from err


def _face_index(p: str, lineno: int, tok: str, face: int, n_verts: int) -> int:
    """0-based vertex index of the face token ``tok`` (``k``, ``k/t/n``, ``-k``)."""
    try:
        k = int(tok.split("/", 1)[0])
    except ValueError as err:
        raise MeshFormatError(f"{p}:{lineno}: bad face index {tok!r}", path=p, line=lineno) from err
    if k == 0:
        raise MeshFormatError(
            f"{p}:{lineno}: face {face} has vertex index 0; OBJ indices start at 1 (or count "
            "back from -1)", path=p, line=lineno)
    if k < 0:
        k = n_verts + k + 1
    if k < 1 or k > n_verts:
        raise MeshFormatError(
            f"{p}:{lineno}: face {face} refers to vertex {tok} but only {n_verts} vertices are "
            "defined before it", path=p, line=lineno)
    return k - 1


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

    V, idx, sizes, lines = read_obj_flat(path)
    bad = np.flatnonzero(sizes != 4)
    if bad.size:
        k, n = int(bad[0]), int(sizes[bad[0]])
        kind = {3: "a triangle", 5: "a pentagon", 6: "a hexagon"}.get(n, f"a {n}-gon")
        raise NonQuadFaceError(
            f"{os.fspath(path)}:{lines[k]}: face {k} is {kind} with {n} vertices; "
            "expected a quad (4 vertices). Re-mesh into quads first, e.g. "
            "`checker-cad panelize` remeshes triangle meshes",
            faces=(k,),
            n_vertices=n,
            line=int(lines[k]),
        )
    return QuadMesh(V, idx.reshape(-1, 4), validate=validate)


def write_obj(
    path: str | os.PathLike[str], mesh_or_V: Any, F: ArrayLike | None = None, *, header: str | None = None
) -> Path:
    """Write a quad mesh (or ``V, F`` arrays, faces of any size) to OBJ, atomically.

    Each coordinate is written as the shortest decimal that reads back to the same float, so
    that a round trip is exact.
    """
    if F is None:
        V = np.asarray(mesh_or_V.V)
        faces = mesh_or_V.F
    else:
        V = np.asarray(mesh_or_V, dtype=np.float64)
        faces = F
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    parts = [f"# {header or 'checker_cad control mesh'}\n"]
    if V.shape[0]:
        parts.append("\n".join(map("v {} {} {}".format, *V.T.tolist())) + "\n")
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        if faces.shape[0]:
            fmt = "f" + " {}" * faces.shape[1]
            parts.append("\n".join(map(fmt.format, *(faces.astype(np.int64) + 1).T.tolist()))
                         + "\n")
    else:
        parts.extend("f " + " ".join(str(int(i) + 1) for i in f) + "\n" for f in faces)
    return atomic_write_text(path, "".join(parts))

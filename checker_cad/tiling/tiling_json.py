"""``tiling.json``: the tiler's file contract (issue 4).

Schema::

    {"boundary": [dirs...], "holes": [{"start": [A,B,C,D], "dirs": [...]}, ...],
     "vertices4d": [[A,B,C,D], ...], "vertices": [[x, y], ...],
     "tiles": [{"kind": "square"|"rhombus60"|"rhombus30"|"triangle", "vertices": [i,j,k(,l)]}, ...],
     "stats": {"placements": int, "tiles": int, "triangles": int, "status": str, "solve_s": float,
               "proven": bool, "method": str, "objective": float|null, "smooth_pairs": int,
               "space": str, "message": str},
     "symmetry": [names...], "solution": k}

Tile vertices are counter-clockwise ids into ``vertices4d`` / ``vertices``; ``vertices`` are
the Euclidean positions ``(A + B sqrt3, C + D sqrt3)`` (floats, for drawing only).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from checker_cad.errors import MeshFormatError
from checker_cad.io.atomic import atomic_write_json
from checker_cad.tiling.result import TilingResult, TilingStats

__all__ = ["tiling_to_dict", "write_tiling_json", "read_tiling_json"]


def tiling_to_dict(result: TilingResult, *, solution: int = 1) -> dict[str, Any]:
    """The JSON-ready dict of a :class:`TilingResult` (schema in the module docstring)."""
    b = result.boundary
    return {
        "boundary": [int(d) for d in b.dirs],
        "holes": [{"start": [int(x) for x in h.start], "dirs": [int(d) for d in h.dirs]} for h in b.holes],
        "vertices4d": result.vertices4d.astype(int).tolist(),
        "vertices": [[float(x), float(y)] for x, y in result.vertices],
        "tiles": [{"kind": k, "vertices": [int(i) for i in t]} for k, t in zip(result.kinds, result.tiles)],
        "stats": result.stats.to_dict(),
        "symmetry": list(result.symmetry),
        "solution": int(solution),
    }


def write_tiling_json(path: "str | os.PathLike[str]", result: TilingResult, *, solution: int = 1) -> Path:
    """Write ``tiling.json`` atomically."""
    return atomic_write_json(path, tiling_to_dict(result, solution=solution))


def read_tiling_json(path: "str | os.PathLike[str]") -> TilingResult:
    """Read a ``tiling.json`` back into a :class:`TilingResult` (exact 4D data).

    Raises
    ------
    MeshFormatError
        Missing keys or malformed content.
    """
    from checker_cad.tiling.boundary import Boundary, Hole

    try:
        data = json.loads(Path(path).read_text())
        b = Boundary(tuple(data["boundary"]), tuple(Hole(tuple(h["start"]), tuple(h["dirs"])) for h in data.get("holes", [])))
        V = np.asarray(data["vertices4d"], dtype=np.int64).reshape(-1, 4)
        tiles = tuple(np.asarray(t["vertices"], dtype=np.int64) for t in data["tiles"])
        kinds = tuple(str(t["kind"]) for t in data["tiles"])
        s = data["stats"]
        stats = TilingStats(
            placements=int(s["placements"]), tiles=int(s["tiles"]), triangles=int(s["triangles"]),
            status=str(s["status"]), solve_s=float(s["solve_s"]), proven=bool(s.get("proven", False)),
            method=str(s.get("method", "")), objective=s.get("objective"),
            smooth_pairs=int(s.get("smooth_pairs", 0)), space=str(s.get("space", "")),
            message=str(s.get("message", "")),
            lower_bound=None if s.get("lower_bound") is None else int(s["lower_bound"]),
            interrupted=bool(s.get("interrupted", False)),
        )
    except (KeyError, TypeError, ValueError) as err:
        raise MeshFormatError(f"{path}: not a tiling.json ({err})", path=str(path)) from err
    return TilingResult(b, V, tiles, kinds, stats, tuple(data.get("symmetry", [])))

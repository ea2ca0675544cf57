"""Folding white faces that cannot be flat into flat triangles.

A boundary white face ``[v, p(e_first), ..., p(e_last)]`` has its corners ``p(e_first)``, ``v``
and ``p(e_last)`` on chords of the boundary curve, so it is flat only where the boundary curve
is straight or an asymptotic curve of the surface (its osculating plane is then the tangent
plane, which holds the inner corners). Elsewhere a fabricator cuts it as a fan of flat
triangles around ``v``: creases from the boundary vertex to the inner corners.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.pattern import Pattern

__all__ = ["fold_white_faces"]


def fold_white_faces(pattern: Pattern, white_ids: NDArray[np.int64] | list[int]
                     ) -> tuple[Pattern, dict[int, list[int]]]:
    """Replace each listed white face by the fan of triangles around its first corner.

    Parameters
    ----------
    pattern : Pattern
    white_ids : (k,) int
        Indices into ``pattern.white`` (faces with three corners are left as they are).

    Returns
    -------
    folded : Pattern
        The same vertices and black faces. A folded white face keeps its index for its first
        triangle; its other triangles are appended at the end of ``white`` (so every other
        panel keeps its id), with the same ``white_vertex``.
    pieces : dict
        ``white index -> [indices of its triangles]`` for every face that was folded.
    """
    white = list(pattern.white)
    wv = list(np.asarray(pattern.white_vertex, dtype=np.int64).tolist())
    pieces: dict[int, list[int]] = {}
    for j in sorted({int(j) for j in white_ids}):
        w = np.asarray(white[j], dtype=np.int64)
        if len(w) <= 3:
            continue
        fan = [np.array([w[0], w[i], w[i + 1]], dtype=np.int64) for i in range(1, len(w) - 1)]
        white[j] = fan[0]
        ids = [j]
        for tri in fan[1:]:
            ids.append(len(white))
            white.append(tri)
            if wv:
                wv.append(wv[j])
        pieces[j] = ids
    return replace(pattern, white=white, white_vertex=np.asarray(wv, dtype=np.int64)), pieces

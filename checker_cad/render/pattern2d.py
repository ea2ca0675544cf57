"""A picture of a 2D checkerboard pattern (matplotlib, Agg backend, imported lazily).

Black rectangles are drawn in near-black, white faces in warm off-white with hairline grey
outlines, optional tile polygons in thin translucent red and the boundary in dark blue; the
three rectangle kinds of a rhombic tiling can be tinted apart with ``tint_kinds=True``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from checker_cad.io.atomic import atomic_path

__all__ = ["render_pattern_png"]


def _black_tones(black: list[np.ndarray]) -> np.ndarray:
    """A dark tone per black rectangle ``(4, 2)`` by its aspect-ratio class, ``(m,)`` str."""
    B = np.stack(black)
    a = np.linalg.norm(B[:, 1] - B[:, 0], axis=1)
    b = np.linalg.norm(B[:, 2] - B[:, 1], axis=1)
    r = np.round(np.maximum(a, b) / np.maximum(np.minimum(a, b), 1e-12), 2)
    kinds = np.unique(r, return_inverse=True)[1].reshape(-1)
    tones = np.array(["#111111", "#2b2d42", "#3d2b1f", "#1b3a2f"])
    return tones[kinds % len(tones)]


def render_pattern_png(
    path: str | os.PathLike[str],
    pattern: Any,
    *,
    tiles: Sequence[Any] | None = None,
    title: str | None = None,
    dpi: int = 150,
    boundary: Any = None,
    tiles_xy: Sequence[Any] | None = None,
    size_in: float = 7.0,
    tint_kinds: bool = False,
) -> Path:
    """Render the pattern to a PNG, atomically.

    Parameters
    ----------
    path : str or PathLike
    pattern : Pattern
        ``vertices (p, 3)`` (x and y used), ``black (m, 4)``, ``white`` list of index arrays.
    tiles : sequence of (k, 2) float, optional
        Tile polygons drawn as thin lines (``tiles_xy`` is an alias).
    title : str, optional
        Figure title; by default the counts of black rectangles and white faces.
    dpi : int
    boundary : Boundary or (k, 2) array_like (or list), optional
    size_in : float
        Size of the larger side of the figure in inches.
    tint_kinds : bool
        Colour black rectangles by their shape (aspect ratio class) in three dark tones.

    Returns
    -------
    Path of the written file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from checker_cad.io.pattern2d import _tiles_arg, pattern_polygons

    polys = pattern_polygons(pattern, _tiles_arg(tiles, tiles_xy), boundary)
    allp = [p for layer in polys.values() for p in layer]
    pts = np.concatenate(allp, axis=0) if allp else np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = np.maximum(hi - lo, 1e-9)
    aspect = float(ext[1] / ext[0])
    w, h = (size_in, max(2.0, size_in * aspect)) if aspect <= 1 else (max(2.0, size_in / aspect), size_in)
    fig = Figure(figsize=(w, h + (0.4 if title != "" else 0.0)), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.90 if title != "" else 0.96))
    ax.set_facecolor("white")
    lw = 0.35 * 150.0 / dpi * max(0.4, min(1.5, 40.0 / max(1.0, np.sqrt(len(polys["black"]) + 1))))
    if polys["white"]:
        ax.add_collection(PolyCollection(polys["white"], facecolors="#f6f3ec", edgecolors="#a0a0a0", linewidths=lw))
    if polys["black"]:
        face = _black_tones(polys["black"]) if tint_kinds else "#121212"
        ax.add_collection(PolyCollection(polys["black"], facecolors=face, edgecolors="none"))
    if polys["tiles"]:
        ax.add_collection(PolyCollection(polys["tiles"], facecolors="none", edgecolors="#d1495b",
                                         linewidths=lw * 1.2, alpha=0.6))
    if polys["boundary"]:
        ax.add_collection(PolyCollection(polys["boundary"], facecolors="none", edgecolors="#1d3557",
                                         linewidths=lw * 4))
    pad = 0.03 * float(ext.max())
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if title is None:
        title = f"{len(polys['black'])} black rectangles, {len(polys['white'])} white faces"
    if title:
        fig.suptitle(title, fontsize=10, y=0.985)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, facecolor="white")
    return Path(path)

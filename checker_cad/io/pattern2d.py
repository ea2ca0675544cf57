"""2D pattern files: SVG (for drawings and laser cutters) and DXF (for CAD), written atomically.

Both take a :class:`checker_cad.mesh.Pattern` (only ``vertices[:, :2]``, ``black`` and
``white`` are used), optional tile polygons (the rhombi of a tiling) and an optional boundary
(a :class:`~checker_cad.tiling.boundary.Boundary`, or one or more (k, 2) polygons).

* SVG: y axis up (the drawing is flipped into SVG's y-down frame). Groups ``<g id="white">``,
  ``<g id="black">``, ``<g id="tiles">`` and ``<g id="boundary">`` hold one ``<polygon>`` each
  per face / tile / loop: black rectangles filled black, white faces white with a thin grey
  outline, tiles and boundary as lines.
* DXF (ezdxf, R2010): one closed LWPOLYLINE per polygon on layers ``BLACK``, ``WHITE``,
  ``TILES`` and ``BOUNDARY``, in pattern units (one lattice edge = 2).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.io.atomic import atomic_path, atomic_write_text

__all__ = ["write_pattern_svg", "write_pattern_dxf", "pattern_polygons"]

PathLike = str | os.PathLike[str]


def _boundary_loops(boundary: Any) -> list[NDArray[np.float64]]:
    if boundary is None:
        return []
    if hasattr(boundary, "vertices_xy") and hasattr(boundary, "holes"):
        from checker_cad.tiling.lattice import to_xy

        return [boundary.vertices_xy()] + [to_xy(h.vertices4d()) for h in boundary.holes]
    arr = boundary if isinstance(boundary, (list, tuple)) else [boundary]
    if len(arr) and np.ndim(arr[0]) == 1:  # a single (k, 2) polygon given as a list of points
        arr = [np.asarray(arr, dtype=float)]
    return [np.asarray(b, dtype=float)[:, :2] for b in arr]


def pattern_polygons(
    pattern: Any,
    tiles: Sequence[Any] | None = None,
    boundary: Any = None,
) -> dict[str, list[NDArray[np.float64]]]:
    """The polygons to draw, as (k, 2) float arrays per layer.

    Parameters
    ----------
    pattern : Pattern
        ``vertices (p, 3)``, ``black (m, 4)``, ``white`` list of (s,) index arrays.
    tiles : sequence of (k, 2) array_like, optional
    boundary : Boundary or (k, 2) array_like or list of them, optional

    Returns
    -------
    dict with keys ``"white"``, ``"black"``, ``"tiles"``, ``"boundary"``.
    """
    P = np.asarray(pattern.vertices, dtype=float)[:, :2]
    black = np.asarray(pattern.black, dtype=np.int64).reshape(-1, 4)
    return {
        "white": [P[np.asarray(f, dtype=np.int64)] for f in pattern.white],
        "black": list(P[black]),
        "tiles": [np.asarray(t, dtype=float)[:, :2] for t in (tiles or [])],
        "boundary": _boundary_loops(boundary),
    }


def _tiles_arg(tiles: Any, tiles_xy: Any) -> Any:
    if tiles is not None and tiles_xy is not None:
        raise TypeError("give tiles or tiles_xy, not both")
    return tiles if tiles is not None else tiles_xy


def write_pattern_svg(
    path: PathLike,
    pattern: Any,
    *,
    tiles: Sequence[Any] | None = None,
    boundary: Any = None,
    tiles_xy: Sequence[Any] | None = None,
    width_mm: float = 200.0,
    margin: float = 0.04,
) -> Path:
    """Write the pattern as an SVG drawing (y axis up), atomically.

    Parameters
    ----------
    path : str or PathLike
    pattern : Pattern
    tiles : sequence of (k, 2) float, optional
        Tile polygons drawn as thin lines (``tiles_xy`` is accepted as an alias).
    boundary : Boundary or (k, 2) array_like (or list), optional
        Drawn as a thicker line (with its holes).
    width_mm : float
        Physical width of the drawing.
    margin : float
        Margin as a fraction of the larger extent.

    Returns
    -------
    Path of the written file.
    """
    polys = pattern_polygons(pattern, _tiles_arg(tiles, tiles_xy), boundary)
    allp = [p for layer in polys.values() for p in layer]
    pts = np.concatenate(allp, axis=0) if allp else np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    ext = float(max(hi - lo)) or 1.0
    m = margin * ext
    x0, y1 = lo[0] - m, hi[1] + m
    W, H = float(hi[0] - lo[0] + 2 * m), float(hi[1] - lo[1] + 2 * m)
    lw = ext / 600.0

    def pts_attr(p: NDArray) -> str:
        return " ".join(f"{x - x0:.5f},{y1 - y:.5f}" for x, y in p)

    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{width_mm:g}mm" '
        f'height="{width_mm * H / W:.4f}mm" viewBox="0 0 {W:.5f} {H:.5f}">',
        f"<title>checker_cad pattern: {len(polys['black'])} black rectangles, "
        f"{len(polys['white'])} white faces</title>",
        f'<rect x="0" y="0" width="{W:.5f}" height="{H:.5f}" fill="#ffffff"/>',
        f'<g id="white" fill="#ffffff" stroke="#8c8c8c" stroke-width="{lw:.5f}" stroke-linejoin="round">',
    ]
    out += [f'<polygon class="white" points="{pts_attr(p)}"/>' for p in polys["white"]]
    out += ["</g>", f'<g id="black" fill="#000000" stroke="#000000" stroke-width="{lw * 0.5:.5f}">']
    out += [f'<polygon class="black" points="{pts_attr(p)}"/>' for p in polys["black"]]
    out += ["</g>", f'<g id="tiles" fill="none" stroke="#d1495b" stroke-width="{lw * 0.8:.5f}" stroke-opacity="0.7">']
    out += [f'<polygon class="tile" points="{pts_attr(p)}"/>' for p in polys["tiles"]]
    out += ["</g>", f'<g id="boundary" fill="none" stroke="#1d3557" stroke-width="{lw * 2.5:.5f}">']
    out += [f'<polygon class="boundary" points="{pts_attr(p)}"/>' for p in polys["boundary"]]
    out += ["</g>", "</svg>", ""]
    return atomic_write_text(path, "\n".join(out))


def write_pattern_dxf(
    path: PathLike,
    pattern: Any,
    *,
    tiles: Sequence[Any] | None = None,
    boundary: Any = None,
    tiles_xy: Sequence[Any] | None = None,
    scale: float = 1.0,
    offset: Sequence[float] = (0.0, 0.0),
) -> Path:
    """Write the pattern as a DXF (R2010) with closed LWPOLYLINEs on four layers, atomically.

    Layers: ``BLACK`` (the rectangles), ``WHITE`` (white faces), ``TILES`` (tile polygons, if
    given; ``tiles_xy`` is an alias) and ``BOUNDARY`` (outer loop and holes, if given).
    Every point is written as ``offset + scale * xy``: e.g. ``scale = 1 / result.scale`` and
    ``offset = result.origin`` of :func:`~checker_cad.tiling.outline.fit_outline` put the
    pattern back into the outline's drawing units (mm on a facade drawing).

    Returns
    -------
    Path of the written file.

    Raises
    ------
    checker_cad.errors.BackendNotInstalledError
        If ezdxf is missing.
    """
    try:
        import ezdxf
    except ImportError as err:  # pragma: no cover - ezdxf is a dependency
        from checker_cad.errors import BackendNotInstalledError

        raise BackendNotInstalledError("ezdxf is required for DXF output: pip install ezdxf") from err
    polys = pattern_polygons(pattern, _tiles_arg(tiles, tiles_xy), boundary)
    doc = ezdxf.new("R2010")
    colors = {"BLACK": 250, "WHITE": 8, "TILES": 1, "BOUNDARY": 5}
    for name, col in colors.items():
        doc.layers.add(name, color=col)
    msp = doc.modelspace()
    off = np.asarray(offset, dtype=float).reshape(2)
    for layer, key in (("WHITE", "white"), ("BLACK", "black"), ("TILES", "tiles"), ("BOUNDARY", "boundary")):
        for p in polys[key]:
            q = off + float(scale) * p
            msp.add_lwpolyline([(float(x), float(y)) for x, y in q], close=True, dxfattribs={"layer": layer})
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    return Path(path)

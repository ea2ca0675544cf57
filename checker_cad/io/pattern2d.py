"""2D files: pattern SVG / DXF writers (atomic), and the outline readers of the 2D tiler.

Both take a :class:`checker_cad.mesh.Pattern` (only ``vertices[:, :2]``, ``black`` and
``white`` are used), optional tile polygons (the rhombi of a tiling) and an optional boundary
(a :class:`~checker_cad.tiling.boundary.Boundary`, or one or more (k, 2) polygons).

* SVG: y axis up (the drawing is flipped into SVG's y-down frame). Groups ``<g id="white">``,
  ``<g id="black">``, ``<g id="tiles">`` and ``<g id="boundary">`` hold one ``<polygon>`` each
  per face / tile / loop: black rectangles filled black, white faces white with a thin grey
  outline, tiles and boundary as lines.
* DXF (ezdxf, R2010): one closed LWPOLYLINE per polygon on layers ``BLACK``, ``WHITE``,
  ``TILES`` and ``BOUNDARY``, in pattern units (one lattice edge = 2).

Outline readers (:func:`read_outline`, :func:`read_outline_holes`) turn points, SVG paths or
files, DXF polylines and planar build123d faces/wires into closed (k, 2) polylines for
:func:`checker_cad.tiling.outline.fit_outline` (ezdxf and build123d objects are used lazily).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import BoundaryError, CadInputError
from checker_cad.io.atomic import atomic_path, atomic_write_text

__all__ = [
    "write_pattern_svg",
    "write_pattern_dxf",
    "pattern_polygons",
    "read_outline",
    "read_outline_holes",
    "parse_svg_path",
    "parse_svg_subpaths",
]

PathLike = str | os.PathLike[str]


def _boundary_loops(boundary: Any) -> list[NDArray[np.float64]]:
    if boundary is None:
        return []
    if hasattr(boundary, "vertices_xy") and hasattr(boundary, "holes"):
        # a tiling Boundary (duck-typed: io does not import the tiler)
        return [boundary.vertices_xy()] + [h.vertices_xy() for h in boundary.holes]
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
    # fills are repeated on every polygon so that readers which ignore group styles agree
    out += [f'<polygon class="white" fill="#ffffff" points="{pts_attr(p)}"/>' for p in polys["white"]]
    out += ["</g>", f'<g id="black" fill="#000000" stroke="#000000" stroke-width="{lw * 0.5:.5f}">']
    out += [f'<polygon class="black" fill="#000000" points="{pts_attr(p)}"/>' for p in polys["black"]]
    out += ["</g>", f'<g id="tiles" fill="none" stroke="#d1495b" stroke-width="{lw * 0.8:.5f}" stroke-opacity="0.7">']
    out += [f'<polygon class="tile" fill="none" points="{pts_attr(p)}"/>' for p in polys["tiles"]]
    out += ["</g>", f'<g id="boundary" fill="none" stroke="#1d3557" stroke-width="{lw * 2.5:.5f}">']
    out += [f'<polygon class="boundary" fill="none" points="{pts_attr(p)}"/>' for p in polys["boundary"]]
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
    from checker_cad.io.reproducible import new_dxf, save_dxf

    doc = new_dxf("R2010")  # no creation time in its metadata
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
        save_dxf(doc, tmp)  # no dates or random GUIDs: the same pattern gives the same bytes
    return Path(path)


# --------------------------------------------------------------------- outline readers
# (2D input of checker_cad.tiling.outline: points, SVG, DXF, planar build123d faces/wires)
def _signed_area(P: NDArray) -> float:
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


_SVG_TOKEN = re.compile(r"[MmLlHhVvCcSsQqTtAaZz]|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _bezier(P: NDArray, n: int) -> NDArray:
    t = np.linspace(0, 1, n + 1)[1:, None]
    if len(P) == 3:
        return (1 - t) ** 2 * P[0] + 2 * (1 - t) * t * P[1] + t**2 * P[2]
    return (1 - t) ** 3 * P[0] + 3 * (1 - t) ** 2 * t * P[1] + 3 * (1 - t) * t**2 * P[2] + t**3 * P[3]


def _arc(p0: NDArray, rx: float, ry: float, phi_deg: float, large: bool, sweep: bool, p1: NDArray, n: int) -> NDArray:
    """SVG elliptical arc (endpoint parameterisation, SVG spec F.6.5) sampled at n points."""
    if rx == 0 or ry == 0 or np.allclose(p0, p1):
        return p1[None]
    rx, ry = abs(rx), abs(ry)
    phi = math.radians(phi_deg)
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = (p0 - p1) / 2
    x1, y1 = c * dx + s * dy, -s * dx + c * dy
    lam = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if lam > 1:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    den = rx * rx * y1 * y1 + ry * ry * x1 * x1
    f = math.sqrt(max(0.0, num / den)) * (-1 if large == sweep else 1)
    cx1, cy1 = f * rx * y1 / ry, -f * ry * x1 / rx
    cx, cy = c * cx1 - s * cy1 + (p0[0] + p1[0]) / 2, s * cx1 + c * cy1 + (p0[1] + p1[1]) / 2
    t0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    t1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    dt = t1 - t0
    if sweep and dt < 0:
        dt += 2 * math.pi
    elif not sweep and dt > 0:
        dt -= 2 * math.pi
    t = t0 + dt * np.linspace(0, 1, n + 1)[1:]
    x = cx + rx * np.cos(t) * c - ry * np.sin(t) * s
    y = cy + rx * np.cos(t) * s + ry * np.sin(t) * c
    return np.stack([x, y], axis=1)


def parse_svg_path(d: str, *, samples: int = 16) -> NDArray[np.float64]:
    """Points of the first sub-path of an SVG path ``d`` string (curves sampled).

    Supports M L H V C S Q T A Z (absolute and relative). Coordinates are returned as written
    (SVG y axis down); :func:`read_outline` flips them.

    Returns
    -------
    pts : (k, 2) float64
    """
    return parse_svg_subpaths(d, samples=samples)[0]


def parse_svg_subpaths(d: str, *, samples: int = 16) -> list[NDArray[np.float64]]:
    """Points of every sub-path of an SVG path ``d`` string, as a list of (k, 2) arrays."""
    toks = _SVG_TOKEN.findall(d)
    if not toks or toks[0] not in "Mm":
        raise BoundaryError(f"SVG path must start with M or m, got {d[:20]!r}")
    subpaths: list[NDArray] = []
    pts: list[NDArray] = []
    cur = np.zeros(2)
    start = np.zeros(2)
    last_ctrl: NDArray | None = None
    cmd = ""
    pos = [0]  # the next token

    def num() -> float:
        i = pos[0]
        if i >= len(toks) or toks[i].isalpha():
            raise BoundaryError(f"SVG path: command {cmd!r} is missing numbers near token {i}")
        pos[0] = i + 1
        return float(toks[i])

    while pos[0] < len(toks):
        if toks[pos[0]].isalpha():
            cmd = toks[pos[0]]
            pos[0] += 1
            if cmd in "Zz":
                if pts:
                    subpaths.append(np.concatenate(pts, axis=0))
                    pts = []
                cur = start.copy()
                continue
        elif cmd == "":
            raise BoundaryError("SVG path: numbers before any command")
        rel = cmd.islower()
        if cmd.upper() == "M":
            if pts:  # a new sub-path without a Z before it
                subpaths.append(np.concatenate(pts, axis=0))
                pts = []
            cur = (cur if rel else np.zeros(2)) + np.array([num(), num()])
            start = cur.copy()
            pts.append(cur[None])
            cmd = "l" if rel else "L"
            last_ctrl = None
            continue
        piece, cur, last_ctrl = _svg_segment(cmd, cur, last_ctrl, num, samples)
        pts.append(piece)
    if pts:
        subpaths.append(np.concatenate(pts, axis=0))
    return subpaths or [np.zeros((0, 2))]


def _svg_segment(cmd: str, cur: NDArray, last_ctrl: NDArray | None, num: Any,
                 samples: int) -> tuple[NDArray, NDArray, NDArray | None]:
    """One drawing segment of SVG path command ``cmd`` (not M or Z) from ``cur``: its sampled
    points ``(k, 2)``, the new current point and the last control point (for S and T)."""
    rel = cmd.islower()
    C = cmd.upper()
    base = cur if rel else np.zeros(2)
    if C == "L":
        p = base + np.array([num(), num()])
        return p[None], p, None
    if C == "H":
        p = np.array([(cur[0] if rel else 0.0) + num(), cur[1]])
        return p[None], p, None
    if C == "V":
        p = np.array([cur[0], (cur[1] if rel else 0.0) + num()])
        return p[None], p, None
    if C in "CSQT":
        if C in "CQ":
            c1 = base + np.array([num(), num()])
        else:
            c1 = 2 * cur - last_ctrl if last_ctrl is not None else cur.copy()
        if C in "CS":
            c2 = base + np.array([num(), num()])
            p = base + np.array([num(), num()])
            return _bezier(np.array([cur, c1, c2, p]), samples), p, c2
        p = base + np.array([num(), num()])
        return _bezier(np.array([cur, c1, p]), samples), p, c1
    if C == "A":
        rx, ry, rot, la, sw = num(), num(), num(), num(), num()
        p = base + np.array([num(), num()])
        return _arc(cur, rx, ry, rot, bool(la), bool(sw), p, samples), p, None
    raise BoundaryError(f"SVG path: unsupported command {cmd!r}")


def _read_svg_file(path: Path) -> list[NDArray[np.float64]]:
    """Every closed shape of an SVG file (paths' sub-paths, polygons, rects, circles,
    ellipses), largest area first; ``transform`` attributes are not applied."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise BoundaryError(f"cannot parse SVG file {path}: {err}") from err
    num_re = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
    loops: list[NDArray] = []
    for el in root.iter():
        tag = el.tag.rsplit("}", 1)[-1]
        if tag == "path" and el.get("d"):
            loops += parse_svg_subpaths(el.get("d", ""))
        elif tag in ("polygon", "polyline") and el.get("points"):
            v = np.array([float(x) for x in re.findall(num_re, el.get("points", ""))])
            loops.append(v[: len(v) // 2 * 2].reshape(-1, 2))
        elif tag == "rect":
            x, y = float(el.get("x", 0)), float(el.get("y", 0))
            w, h = float(el.get("width", 0)), float(el.get("height", 0))
            loops.append(np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]]))
        elif tag in ("circle", "ellipse"):
            cx, cy = float(el.get("cx", 0)), float(el.get("cy", 0))
            rx = float(el.get("r", el.get("rx", 0)))
            ry = float(el.get("r", el.get("ry", 0)))
            t = np.linspace(0, 2 * np.pi, 256, endpoint=False)
            loops.append(np.stack([cx + rx * np.cos(t), cy + ry * np.sin(t)], axis=1))
    loops = [L for L in loops if len(L) >= 3]
    if not loops:
        raise BoundaryError(f"SVG file {path} has no <path>, <polygon>, <polyline>, <rect>, <circle> or <ellipse>")
    return sorted(loops, key=lambda L: -abs(_signed_area(L)))


def _read_dxf_file(path: Path) -> NDArray[np.float64]:
    try:
        import ezdxf
        from ezdxf import path as ezpath
    except ImportError as err:  # pragma: no cover - ezdxf is a dependency
        from checker_cad.errors import BackendNotInstalledError

        raise BackendNotInstalledError("ezdxf is needed to read DXF outlines: pip install ezdxf") from err
    try:
        doc = ezdxf.readfile(str(path))
    except (OSError, ezdxf.DXFStructureError) as err:
        raise BoundaryError(f"cannot read DXF file {path}: {err}") from err
    loops: list[tuple[float, NDArray]] = []
    for e in doc.modelspace().query("LWPOLYLINE POLYLINE"):
        if not e.is_closed:
            continue
        p = ezpath.make_path(e)
        cv = np.array([(v.x, v.y) for v in p.control_vertices()], dtype=float)
        span = float(np.ptp(cv, axis=0).max()) if len(cv) else 0.0
        if span <= 0:
            continue
        pts = np.array([(v.x, v.y) for v in p.flattening(span / 500.0)], dtype=float)
        if len(pts) >= 3:
            loops.append((abs(_signed_area(pts)), pts))
    if not loops:
        raise BoundaryError(f"DXF file {path} has no closed LWPOLYLINE or POLYLINE in its modelspace")
    loops.sort(key=lambda t: -t[0])
    return [pts for _, pts in loops]


def _inside(P: NDArray, poly: NDArray) -> NDArray[np.bool_]:
    """Float even-odd point-in-polygon test (for sorting DXF loops into outer and holes)."""
    A, B = poly, np.roll(poly, -1, axis=0)
    y = P[:, None, 1]
    cross = (A[None, :, 1] > y) != (B[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = A[None, :, 0] + (y - A[None, :, 1]) * (B[None, :, 0] - A[None, :, 0]) / (B[None, :, 1] - A[None, :, 1])
    return (np.sum(cross & (P[:, None, 0] < xint), axis=1) % 2) == 1


def read_outline_holes(source: Any) -> list[NDArray[np.float64]]:
    """Hole loops of a source: the closed shapes of a ``.dxf``/``.svg`` file (or sub-paths of
    an SVG path string) that lie inside its largest one (window openings...), or the inner
    wires of a planar CAD face. Empty for point arrays.
    """
    if not isinstance(source, (str, os.PathLike, np.ndarray, list, tuple)):
        return [L for L in _read_cad_loops(source)[1:] if len(L) >= 3]  # a CAD face's inner wires
    if not isinstance(source, (str, os.PathLike)):
        return []
    src = str(source)
    flip = np.array([1.0, -1.0])
    if isinstance(source, str) and src.lstrip()[:1] in ("M", "m") and not os.path.exists(src):
        loops = sorted((L * flip for L in parse_svg_subpaths(src) if len(L) >= 3),
                       key=lambda L: -abs(_signed_area(L)))
    elif Path(src).suffix.lower() == ".dxf" and Path(src).exists():
        loops = _read_dxf_file(Path(src))
    elif Path(src).suffix.lower() == ".svg" and Path(src).exists():
        loops = [L * flip for L in _read_svg_file(Path(src))]
    else:
        return []
    outer = loops[0]
    return [L for L in loops[1:] if bool(np.all(_inside(L, outer)))]


def _sample_wire(wire: Any, n: int = 720) -> NDArray[np.float64]:
    """(k, 3) points along a closed wire: uniform parameters plus every vertex (corners kept)."""
    u = set(np.linspace(0.0, 1.0, n, endpoint=False).round(12).tolist())
    for v in wire.vertices():
        try:
            t = float(wire.param_at_point(v))
        except Exception:  # pragma: no cover - depends on the kernel's projection
            continue
        u.add(round(t % 1.0, 12))
    us = sorted(u)
    return np.array([[p.X, p.Y, p.Z] for p in wire.positions(us)], dtype=float)


def _read_cad_loops(obj: Any) -> list[NDArray[np.float64]]:
    """Outer loop then inner loops (holes) of a planar build123d Face/Sketch/Wire, in 2D."""
    face = None
    if hasattr(obj, "outer_wire"):
        face = obj
    elif hasattr(obj, "faces") and callable(obj.faces) and len(obj.faces()) > 0:
        face = sorted(obj.faces(), key=lambda f: f.area, reverse=True)[0]
    if face is not None:
        wires = [face.outer_wire()] + list(face.inner_wires())
    elif hasattr(obj, "positions") and hasattr(obj, "vertices"):
        wires = [obj]
    else:
        raise CadInputError(f"cannot use {type(obj).__name__} as an outline: give a planar Face or closed Wire")
    closed = wires[0].is_closed
    if not (closed() if callable(closed) else closed):
        raise CadInputError("the outline wire is not closed")
    loops3 = [_sample_wire(w) for w in wires]
    P = loops3[0]
    c = P.mean(axis=0)
    _, sv, Vt = np.linalg.svd(P - c)
    size = float(np.ptp(P, axis=0).max())
    if sv[-1] / math.sqrt(len(P)) > 1e-6 * max(size, 1e-12):
        raise CadInputError("the outline is not planar: give a planar Face or Wire")
    nrm = Vt[2]
    if abs(nrm[2]) > 1 - 1e-9:  # in an XY plane: keep x and y as they are
        return [L[:, :2].copy() for L in loops3]
    if face is not None and hasattr(face, "normal_at"):
        fn = face.normal_at()
        nrm = np.array([fn.X, fn.Y, fn.Z], dtype=float)  # right-handed frame seen from the front
    ex = Vt[0] - (Vt[0] @ nrm) * nrm
    ex /= np.linalg.norm(ex)
    ey = np.cross(nrm, ex)
    return [np.stack([(L - c) @ ex, (L - c) @ ey], axis=1) for L in loops3]


def read_outline(source: Any) -> NDArray[np.float64]:
    """Closed polyline of an outline source, as (k, 2) float64 (not repeating the first point).

    Parameters
    ----------
    source : (k, 2) array_like, str, os.PathLike, or build123d Face/Wire
        Points; an SVG path string (starting with M/m); a ``.svg`` or ``.dxf`` file; a planar
        CAD face or wire. See the module docstring.

    Raises
    ------
    BoundaryError
        Unreadable or degenerate outline (fewer than 3 distinct points, zero area).
    """
    if isinstance(source, (str, os.PathLike)):
        s = str(source)
        if isinstance(source, str) and s.lstrip()[:1] in ("M", "m") and not os.path.exists(s):
            subs = [L for L in parse_svg_subpaths(s) if len(L) >= 3] or [parse_svg_path(s)]
            P = max(subs, key=lambda L: abs(_signed_area(L))) * np.array([1.0, -1.0])
        else:
            path = Path(s)
            if not path.exists():
                raise BoundaryError(f"outline file {path} does not exist")
            suf = path.suffix.lower()
            if suf == ".svg":
                P = _read_svg_file(path)[0] * np.array([1.0, -1.0])
            elif suf == ".dxf":
                P = _read_dxf_file(path)[0]
            else:
                raise BoundaryError(f"outline file {path}: unknown type {suf!r}, expected .svg or .dxf")
    elif isinstance(source, np.ndarray) or isinstance(source, (list, tuple)):
        P = np.asarray(source, dtype=float)
        if P.ndim != 2 or P.shape[1] not in (2, 3):
            raise BoundaryError(f"outline points must have shape (k, 2), got {P.shape}")
        P = P[:, :2]
    else:
        P = _read_cad_loops(source)[0]
    if not np.all(np.isfinite(P)):
        raise BoundaryError("outline has non-finite coordinates")
    # drop repeats (consecutive and the closing one)
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-12]
    P = P[keep]
    if len(P) > 1 and np.linalg.norm(P[-1] - P[0]) <= 1e-12:
        P = P[:-1]
    if len(P) < 3:
        raise BoundaryError(f"outline has {len(P)} distinct points; need at least 3")
    return P

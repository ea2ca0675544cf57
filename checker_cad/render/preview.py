"""A rendered 3D preview of a checkerboard pattern (matplotlib, Agg, no display needed).

Black rectangles are drawn dark and white faces light, both with two-sided Lambert shading
under one key light; the camera looks at the pattern against its mean normal from slightly
above and to the side.  The control mesh can be overlaid as thin lines.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["render_preview", "render_quick_preview", "polygon_normals", "shade"]

log = logging.getLogger("checker_cad.render.preview")

BLACK_RGB = np.array([0.10, 0.11, 0.13])
WHITE_RGB = np.array([0.95, 0.93, 0.88])
CONTROL_RGB = (0.80, 0.25, 0.15)


def polygon_normals(P: NDArray[np.float64], polygons: Sequence[NDArray[np.int64]]) -> NDArray[np.float64]:
    """Unit Newell normals of polygons.

    Parameters
    ----------
    P : (p, 3) float64
    polygons : sequence of (s,) int64

    Returns
    -------
    (len(polygons), 3) float64
    """
    out = np.zeros((len(polygons), 3))
    sizes = np.array([len(f) for f in polygons], dtype=np.int64)
    for k in np.unique(sizes):
        sel = np.flatnonzero(sizes == k)
        Q = P[np.stack([polygons[i] for i in sel])]
        out[sel] = np.cross(Q, np.roll(Q, -1, axis=1)).sum(axis=1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)


def shade(
    base: NDArray[np.float64], normals: NDArray[np.float64], light: NDArray[np.float64],
    *, ambient: float = 0.35, diffuse: float = 0.65,
) -> NDArray[np.float64]:
    """Two-sided Lambert shading: ``base x (ambient + diffuse |n . l|)``, clipped to [0, 1].

    Parameters
    ----------
    base : (3,) or (k, 3) float64
        RGB colour(s).
    normals : (k, 3) float64
    light : (3,) float64
        Unit direction towards the light.

    Returns
    -------
    (k, 3) float64
    """
    lam = np.abs(normals @ light)
    return np.clip(np.asarray(base) * (ambient + diffuse * lam)[:, None], 0.0, 1.0)


def _view(normal: NDArray[np.float64]) -> tuple[float, float, NDArray[np.float64]]:
    """Elevation, azimuth (degrees) and eye direction looking at a surface with this normal."""
    n = normal / max(np.linalg.norm(normal), 1e-300)
    elev = float(np.degrees(np.arcsin(np.clip(n[2], -1, 1)))) + 20.0
    azim = float(np.degrees(np.arctan2(n[1], n[0]))) + 38.0
    elev = float(np.clip(elev, -80.0, 80.0))
    e, a = np.radians(elev), np.radians(azim)
    eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    return elev, azim, eye


def render_preview(
    path: str | os.PathLike[str],
    pattern: Any,
    *,
    control: Any = None,
    title: str | None = "checkerboard pattern",
    subtitle: str | None = None,
    size: tuple[float, float] = (12.0, 7.0),
    dpi: int = 110,
) -> Any:
    """Render the pattern on its surface to a PNG file, atomically.

    Parameters
    ----------
    path : path-like
        Target ``.png`` file.
    pattern : checker_cad.mesh.Pattern
        ``vertices (p, 3)``, ``black (m, 4)`` and ``white`` (list of ``(s,)``).
    control : QuadMesh, optional
        Control mesh drawn as thin lines on top.
    title : str, optional
        Figure title.
    subtitle : str, optional
        Second line (default: the face counts).
    size : (float, float)
        Figure size in inches.
    dpi : int
        Nominal resolution; the scene is rendered at ``2 x dpi`` and cropped to its content.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)

    P = np.asarray(pattern.vertices, dtype=np.float64)
    black = [np.asarray(f, dtype=np.int64) for f in np.asarray(pattern.black).reshape(-1, 4)]
    white = [np.asarray(f, dtype=np.int64) for f in pattern.white]
    if subtitle is None:
        subtitle = f"{len(black)} black rectangles, {len(white)} white faces"
    finite = np.isfinite(P).all(axis=1)  # faces at non-finite vertices cannot be drawn
    black, white = ([f for f in faces if finite[f].all()] for faces in (black, white))
    hires = 2 * dpi  # the scene is rendered at twice the resolution and cropped
    # 1) the 3D scene alone, then 2) crop it to its content and compose it with the titles
    image = _crop_to_ink(_render_scene(P, black, white, control, size, hires))
    _compose(path, image, title, subtitle, hires)
    from pathlib import Path

    return Path(path)


def _shaded_view(P: np.ndarray, black: list[np.ndarray], white: list[np.ndarray]
                 ) -> tuple[float, float, np.ndarray]:
    """The view (elevation, azimuth in degrees) and the ``(b + w, 3)`` shaded face colours."""
    polys = black + white
    normals = polygon_normals(P, polys)
    mean_n = normals.sum(axis=0)
    if np.linalg.norm(mean_n) < 1e-9 * max(len(polys), 1):  # closed surface: any oblique view
        mean_n = np.array([1.0, -1.2, 0.8])
    elev, azim, eye = _view(mean_n)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, eye)
    side /= max(np.linalg.norm(side), 1e-12)
    light = 0.5 * eye + 0.6 * up - 0.9 * side
    light /= np.linalg.norm(light)
    colors = np.concatenate(
        [shade(BLACK_RGB, normals[: len(black)], light, ambient=0.55, diffuse=0.9),
         shade(WHITE_RGB, normals[len(black):], light)]
    )
    return elev, azim, colors


def _render_scene(P: np.ndarray, black: list[np.ndarray], white: list[np.ndarray],
                  control: Any, size: tuple[float, float], hires: int) -> np.ndarray:
    """The 3D scene (pattern, control mesh lines) as an ``(h, w, 3)`` uint8 image."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    elev, azim, colors = _shaded_view(P, black, white)
    fig = plt.figure(figsize=size, dpi=hires, facecolor="white")
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
    ax.set_facecolor("white")
    ax.add_collection3d(Poly3DCollection([P[f] for f in black + white], facecolors=colors,
                                         edgecolors=colors, linewidths=0.25))
    if control is not None:
        Vc = np.asarray(control.V, dtype=np.float64)
        segs = Vc[np.asarray(control.edges)]
        ax.add_collection3d(Line3DCollection(segs, colors=[CONTROL_RGB], linewidths=0.3, alpha=0.45))
    fin = P[np.isfinite(P).all(axis=1)]  # limits from finite vertices (matplotlib refuses
    fin = fin if len(fin) else np.zeros((1, 3))  # NaN ones)
    lo, hi = fin.min(axis=0), fin.max(axis=0)
    centre, half = 0.5 * lo + 0.5 * hi, 0.5 * hi - 0.5 * lo
    half = np.maximum(half, 1e-3 * half.max() + 1e-12)
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(tuple(2 * half), zoom=1.0)
    ax.set_proj_type("persp", focal_length=0.8)
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()
    try:
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def _crop_to_ink(image: np.ndarray) -> np.ndarray:
    """``image`` cropped to its non-white content with a 2 % margin."""
    ink = np.flatnonzero((image < 250).any(axis=2).any(axis=1)), np.flatnonzero(
        (image < 250).any(axis=2).any(axis=0))
    if len(ink[0]) and len(ink[1]):
        pad = int(0.02 * max(image.shape[:2]))
        r0, r1 = max(ink[0][0] - pad, 0), min(ink[0][-1] + pad + 1, image.shape[0])
        c0, c1 = max(ink[1][0] - pad, 0), min(ink[1][-1] + pad + 1, image.shape[1])
        image = image[r0:r1, c0:c1]
    return image


def _compose(path: str | os.PathLike[str], image: np.ndarray, title: str | None,
             subtitle: str | None, hires: int) -> None:
    """Write ``image`` under its title and subtitle to ``path`` (PNG, atomically)."""
    import matplotlib.pyplot as plt

    from checker_cad.io.atomic import atomic_path

    head = 0.12 if (title or subtitle) else 0.0
    # a tall, narrow scene must not clip the titles: widen it with white margins to about
    # the titles' width (~0.55 em per character, 17 and 11 pt)
    need_in = max(0.55 * 17 / 72 * len(title or ""), 0.55 * 11 / 72 * len(subtitle or "")) + 0.4
    extra = int(np.ceil(need_in * hires)) - image.shape[1]
    if extra > 0:
        image = np.pad(image, ((0, 0), (extra // 2, extra - extra // 2), (0, 0)),
                       constant_values=255)
    h_in, w_in = image.shape[0] / hires, image.shape[1] / hires
    out = plt.figure(figsize=(w_in, h_in / (1.0 - head)), dpi=hires, facecolor="white")
    try:
        ax2 = out.add_axes((0.0, 0.0, 1.0, 1.0 - head))
        ax2.imshow(image, interpolation="lanczos")
        ax2.set_axis_off()
        if title:
            out.text(0.5, 1.0 - 0.35 * head, title, ha="center", va="center", fontsize=17,
                     color="0.1")
        if subtitle:
            out.text(0.5, 1.0 - 0.75 * head, subtitle, ha="center", va="center", fontsize=11,
                     color="0.35")
        with atomic_path(path) as tmp:
            out.savefig(tmp, format="png", dpi=hires, facecolor="white")
    finally:
        plt.close(out)


def render_quick_preview(path: str | os.PathLike[str], pattern: Any, *, title: str | None = None,
                         subtitle: str | None = None, width: int = 1200, height: int = 760) -> Any:
    """A fast preview (PIL, no matplotlib): the pattern's faces in :func:`render_preview`'s view
    and shading, projected orthographically and painted back to front, under its title.

    For a run stopped at its time limit, whose preview must fit in the seconds it kept:
    :func:`render_preview` costs 3-4 s at any size on a loaded machine (matplotlib's import and
    two figures), this one about 0.1 s per thousand faces.

    Parameters
    ----------
    path : path-like
        Target ``.png`` file (written atomically).
    pattern : checker_cad.mesh.Pattern
    title, subtitle : str, optional
    width, height : int
        Pixels.

    Returns
    -------
    pathlib.Path
    """
    from pathlib import Path

    from PIL import Image, ImageDraw

    from checker_cad.io.atomic import atomic_path

    P = np.asarray(pattern.vertices, dtype=np.float64)
    finite = np.isfinite(P).all(axis=1)
    faces = [np.asarray(f, dtype=np.int64) for f in np.asarray(pattern.black).reshape(-1, 4)]
    n_black = len(faces)
    faces += [np.asarray(f, dtype=np.int64) for f in pattern.white]
    keep = [k for k, f in enumerate(faces) if len(f) >= 3 and finite[f].all()]
    image = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(image)
    head = 70 if (title or subtitle) else 10
    if keep:
        polys = [faces[k] for k in keep]
        order = [k for k in keep if k < n_black] + [k for k in keep if k >= n_black]
        elev, azim, colors = _shaded_view(P, [p for k, p in zip(keep, polys) if k < n_black],
                                          [p for k, p in zip(keep, polys) if k >= n_black])
        e, a = np.radians(elev), np.radians(azim)
        eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        up = np.array([0.0, 0.0, 1.0]) - np.sin(e) * eye
        up /= max(np.linalg.norm(up), 1e-12)
        side = np.cross(up, eye)
        xy = np.stack([P @ side, P @ up], axis=1)
        fin = xy[finite]
        lo, hi = fin.min(axis=0), fin.max(axis=0)
        s = 0.94 * min((width - 20) / max(hi[0] - lo[0], 1e-300), (height - head - 20) / max(hi[1] - lo[1], 1e-300))
        px = np.stack([width / 2 + s * (xy[:, 0] - 0.5 * (lo[0] + hi[0])),
                       head + (height - head) / 2 - s * (xy[:, 1] - 0.5 * (lo[1] + hi[1]))], axis=1)
        depth = np.array([float((P[faces[k]] @ eye).mean()) for k in order])
        for i in np.argsort(depth):  # far first: the nearer faces paint over them
            rgb = tuple(int(255 * c) for c in colors[i])
            draw.polygon([tuple(q) for q in px[faces[order[i]]].tolist()], fill=rgb, outline=rgb)
    if title:
        draw.text((width / 2, 22), title, fill=(26, 26, 26), anchor="mm", font_size=22)
    if subtitle:
        draw.text((width / 2, 50), subtitle, fill=(90, 90, 90), anchor="mm", font_size=15)
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG")
    return Path(path)

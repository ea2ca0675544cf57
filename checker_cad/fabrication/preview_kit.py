"""kit_preview.png: the thickened kit, coloured by congruence class, with a scale bar.

An orthographic view (matplotlib, Agg): the kit is seen along its mean panel normal tilted
by ``tilt`` degrees about the screen's horizontal axis, so panel thickness shows while
horizontal lengths keep their true size: the scale bar is exact along x.  Faces are drawn
back to front (painter's algorithm) with back faces culled and a simple Lambert shading.
The largest classes get their own colour and a legend entry; the rest share grey.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.fabrication.kit_context import KitContext, KitExporter

__all__ = ["render_kit_preview", "view_frame", "KitPreviewExporter"]

#: classes with a colour (and a legend entry) of their own
MAX_COLOURED = 20


def view_frame(V: NDArray[np.float64], normals: NDArray[np.float64], tilt: float
               ) -> NDArray[np.float64]:
    """Rows ``(screen x, screen y, towards the viewer)`` of the view rotation ``(3, 3)``.

    V : (n, 3) points (their principal axis is the screen x); normals : (m, 3) panel normals.
    """
    z = normals.sum(axis=0)
    z = z / np.linalg.norm(z) if np.linalg.norm(z) > 0 else np.array([0.0, 0.0, 1.0])
    c = V - V.mean(axis=0)
    flat = c - np.outer(c @ z, z)
    _, _, vt = np.linalg.svd(flat[:: max(1, len(flat) // 20000)], full_matrices=False)
    x = vt[0] - (vt[0] @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    a = np.radians(tilt)  # tilt about screen x: the viewer moves towards -y
    return np.stack([x, np.cos(a) * y + np.sin(a) * z, -np.sin(a) * y + np.cos(a) * z])


def _newell(X: NDArray[np.float64], Y: NDArray[np.float64], start: NDArray[np.int64]
            ) -> NDArray[np.float64]:
    """Newell normals ``(f, 3)`` of faces given by corner slots ``X -> Y`` (each corner and the
    next one), faces starting at ``start``."""
    terms = np.stack([(X[:, 1] - Y[:, 1]) * (X[:, 2] + Y[:, 2]),
                      (X[:, 2] - Y[:, 2]) * (X[:, 0] + Y[:, 0]),
                      (X[:, 0] - Y[:, 0]) * (X[:, 1] + Y[:, 1])], axis=1)
    return np.add.reduceat(terms, start, axis=0)


def render_kit_preview(
    path: str | os.PathLike[str],
    panels: Sequence[Any],
    classes: Any,
    *,
    units: str = "mm",
    tilt: float = 35.0,
    title: str | None = None,
    size: tuple[float, float] = (9.0, 7.0),
    dpi: int = 110,
) -> dict[str, Any]:
    """Render the kit coloured by class into a PNG, atomically.

    Parameters
    ----------
    path : path-like
    panels : sequence of Panel
    classes : CongruenceResult
        Classes of ``panels`` (same order).
    units : str
        Label of the scale bar.
    tilt : float
        Degrees between the view direction and the mean panel normal.

    Returns
    -------
    dict
        ``{"scale_bar": length, "n_faces": drawn faces}``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from checker_cad.io.atomic import atomic_path

    from checker_cad.fabrication.step_writer import _topology

    t = _topology(panels)  # every B-rep face as corner slots, vectorised
    P, start, owner = t["P"], t["face_start"], t["face_owner"]
    k = len(panels)
    tops = _unit_rows(_top_normals(panels)) if k else np.zeros((0, 3))
    R = view_frame(P, tops, tilt)
    S = P @ R.T  # screen coordinates, z towards the viewer
    n_screen = _newell(S[t["slot_v"]], S[t["slot_next"]], start)
    keep = np.flatnonzero(n_screen[:, 2] > 0)  # back faces culled
    depth = np.add.reduceat(S[t["slot_v"], 2], start) / t["face_sizes"]
    keep = keep[np.argsort(depth[keep], kind="stable")]
    n3 = _unit_rows(_newell(P[t["slot_v"]], P[t["slot_next"]], start)[keep])
    colours = _class_colours(classes)
    base = colours[classes.panel_class[owner[keep]]]
    light = _unit(np.array([-0.3, 0.4, 1.0]) @ R)
    shade = 0.55 + 0.45 * np.clip(n3 @ light, 0.0, 1.0)
    xy = np.split(S[t["slot_v"], :2], start[1:])
    polys = [xy[i] for i in keep.tolist()]
    fig, ax = plt.subplots(figsize=size)
    ax.add_collection(PolyCollection(polys, facecolors=base[:, :3] * shade[:, None],
                                     edgecolors=(0, 0, 0, 0.35), linewidths=0.2))
    fin = np.isfinite(S).all(axis=1)  # limits from finite points only (never NaN limits)
    pts = S[fin] if fin.any() else np.zeros((1, 3))
    ax.set_xlim(pts[:, 0].min(), pts[:, 0].max())
    ax.set_ylim(pts[:, 1].min(), pts[:, 1].max())
    ax.set_aspect("equal")
    ax.margins(0.03)
    ax.set_axis_off()
    bar = _scale_bar(ax, float(np.ptp(pts[:, 0])), units)
    ax.legend(handles=_legend(classes, colours), loc="upper left", bbox_to_anchor=(1.0, 1.0),
              fontsize=7, title=f"{classes.n_classes} classes", frameon=False)
    ax.set_title(title or f"{len(panels)} panels, {classes.n_classes} congruence classes")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        # the legend sits right of the axes: "tight" widens the image to hold long labels
        fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None},
                    bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
    return {"scale_bar": bar, "n_faces": int(len(keep))}


def _unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x / max(float(np.linalg.norm(x)), 1e-300)


def _unit_rows(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)


def _normal(q: NDArray[np.float64]) -> NDArray[np.float64]:
    return _unit(np.cross(q - q.mean(axis=0), np.roll(q, -1, axis=0) - q.mean(axis=0)).sum(axis=0))


def _top_normal(panel: Any) -> NDArray[np.float64]:
    k = len(panel.pattern_face)
    return _normal(np.asarray(panel.V[k:2 * k]))


def _top_normals(panels: Sequence[Any]) -> NDArray[np.float64]:
    """:func:`_top_normal` of every panel ``(n, 3)``, one batch per corner count."""
    sizes = np.fromiter((len(p.pattern_face) for p in panels), dtype=np.int64, count=len(panels))
    out = np.zeros((len(panels), 3))
    for k in np.unique(sizes).tolist():
        sel = np.flatnonzero(sizes == k)
        q = np.stack([np.asarray(panels[i].V[k:2 * k], dtype=np.float64) for i in sel.tolist()])
        c = q.mean(axis=1, keepdims=True)
        n = np.cross(q - c, np.roll(q, -1, axis=1) - c).sum(axis=1)
        out[sel] = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return out


#: the tones of panels whose class has no colour of its own (by kind)
KIND_TONES = {"black": (0.22, 0.22, 0.25, 1.0), "white": (0.86, 0.84, 0.79, 1.0)}


def _coloured(classes: Any) -> list[int]:
    """Indices of the classes that get a colour: those of two or more panels, the largest
    first, at most :data:`MAX_COLOURED` (a class of one panel says nothing in a picture)."""
    many = [i for i, c in enumerate(classes.classes) if c.count >= 2]
    return sorted(many, key=lambda i: (-classes.classes[i].count, i))[:MAX_COLOURED]


def _class_colours(classes: Any) -> NDArray[np.float64]:
    """RGBA per class: dark tones for repeated black classes, light ones for repeated white
    ones, and every other class its kind's tone (:data:`KIND_TONES`)."""
    import matplotlib

    dark, light = matplotlib.colormaps["tab20b"], matplotlib.colormaps["Pastel1"]
    out = np.array([KIND_TONES.get(c.kind, (0.6, 0.6, 0.6, 1.0)) for c in classes.classes],
                   dtype=np.float64).reshape(-1, 4)
    nb = nw = 0
    for i in _coloured(classes):
        if classes.classes[i].kind == "black":
            out[i] = dark((nb * 4) % 20 / 20.0 + 0.01)
            nb += 1
        else:
            out[i] = light(nw % 9 / 9.0 + 0.01)
            nw += 1
    return out


def _legend(classes: Any, colours: NDArray[np.float64]) -> list[Any]:
    """One entry per coloured class, then one per kind for the rest (panels and classes)."""
    from matplotlib.patches import Patch

    shown = _coloured(classes)
    handles = [Patch(color=colours[i][:3], label=f"{classes.classes[i].name} x{classes.classes[i].count}")
               for i in shown]
    for kind, tone in KIND_TONES.items():
        rest = [c for i, c in enumerate(classes.classes) if c.kind == kind and i not in set(shown)]
        if rest:
            n = sum(c.count for c in rest)
            label = (f"{n} other {kind} panels ({len(rest)} classes)" if n > len(rest)
                     else f"1 {kind} panel" if n == 1 else f"{n} {kind} panels, each unique")
            handles.append(Patch(color=tone[:3], label=label))
    return handles


def _scale_bar(ax: Any, width: float, units: str) -> float:
    """Draw a 1-2-5 scale bar about a fifth of ``width`` long at the lower left; its length."""
    target = 0.2 * width
    mag = 10.0 ** np.floor(np.log10(target))
    length = float(max(m * mag for m in (1, 2, 5) if m * mag <= target))
    x0, _ = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    y = y0 - 0.04 * (y1 - y0)
    ax.plot([x0, x0 + length], [y, y], color="k", lw=3, solid_capstyle="butt", clip_on=False)
    ax.text(x0 + 0.5 * length, y - 0.015 * (y1 - y0), f"{length:g} {units}", ha="center",
            va="top", fontsize=8, clip_on=False)
    ax.set_ylim(y - 0.08 * (y1 - y0), y1)
    return length


class KitPreviewExporter(KitExporter):
    """``kit_preview.png``. Options: ``kit_preview`` (False: not rendered), ``title``."""

    side_lane = True  # a renderer: may run in a forked child (kit_lanes)

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("kit_preview", True))

    def prepare(self, ctx: KitContext) -> None:
        from checker_cad.fabrication.congruence import kit_classes

        kit_classes(ctx)

    def write(self, path: Any, ctx: KitContext) -> dict[str, Any]:
        from checker_cad.fabrication.congruence import kit_classes

        return render_kit_preview(path, ctx.panels, kit_classes(ctx), units=ctx.units,
                                  title=ctx.option("title"))

"""cutsheets.dxf: the flat cut outline of every flat panel, nested on stock sheets.

Every panel whose bottom face (its cut outline) is flat -- a prism (``Panel.planar``), every
triangle, a fitted panel flat within tolerance, whose walls may be bevelled -- is unfolded
into its plane
(:func:`flat_outlines`): its bottom ring in a frame of that plane, turned so that its
smallest bounding rectangle is axis-aligned with the long side along x, counter-clockwise.
The bounding boxes are nested (:func:`~checker_cad.fabrication.nesting.nest_rectangles`) on
``sheet = (W, H)`` sheets laid side by side along x, ``sheet_gap`` apart.

DXF layout (ezdxf, R2010, units from the kit): layer ``SHEETS`` holds the sheet borders and
their numbers; one layer per congruence class (``B1``, ``W3``, ...) holds its closed
``LWPOLYLINE`` outlines; layer ``LABELS`` holds each outline's panel id as ``TEXT`` at its
centre (and the class name).  The file is byte-reproducible (fixed header dates and GUIDs).
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from typing import Any, Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError
from checker_cad.fabrication.kit_context import KitContext, KitExporter

__all__ = ["FlatOutlines", "flat_outlines", "cut_flatness", "write_cutsheets", "default_sheet",
           "CutSheetsExporter", "DXF_UNITS", "MM_SHEET"]

#: default stock sheet of a kit in millimetres (when every outline fits on it)
MM_SHEET = (2500.0, 1250.0)
#: mm per kit unit, for the default sheet
_MM_PER = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "ft": 304.8}

#: DXF $INSUNITS codes of the kit units
DXF_UNITS = {"mm": 4, "cm": 5, "m": 6, "in": 1, "ft": 2, "model": 0}


@dataclass(frozen=True)
class FlatOutlines:
    """Cut outlines of the planar panels of a kit.

    Attributes
    ----------
    ids : (n,) int64
        Panel ids (the planar panels, in the order given).
    polygons : list of (k, 2) float64
        Outlines in their own frame, counter-clockwise, bounding box from (0, 0) to ``size``.
    size : (n, 2) float64
        Bounding box width (the longer side) and height.
    skipped : (s,) int64
        Ids of the panels whose cut outline is not flat (not unfolded).
    bevelled : (b,) int64
        Ids of the unfolded panels whose walls are not square on their outline (fitted to the
        neighbours' walls: cut with bevelled edges).
    """

    ids: NDArray[np.int64]
    polygons: list[NDArray[np.float64]]
    size: NDArray[np.float64]
    skipped: NDArray[np.int64]
    bevelled: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def flat_outlines(panels: Sequence[Any]) -> FlatOutlines:
    """Unfold the bottom face (the cut outline) of every panel whose bottom is flat -- every
    prism, every triangle, any fitted panel flat within tolerance -- into its plane,
    vectorised per corner count.

    Parameters
    ----------
    panels : sequence of Panel
        ``V`` (bottom ring first), ``pattern_face``, ``planar``, ``id``.

    Returns
    -------
    FlatOutlines
    """
    is_flat, bevelled = cut_flatness(panels)
    flat = [i for i, f in enumerate(is_flat) if f]
    skipped = np.array([p.id for p, f in zip(panels, is_flat) if not f], dtype=np.int64)
    ks = np.array([len(panels[i].pattern_face) for i in flat], dtype=np.int64)
    polygons: list[NDArray[np.float64]] = [np.zeros((0, 2))] * len(flat)
    size = np.zeros((len(flat), 2))
    for k in np.unique(ks):
        sel = np.flatnonzero(ks == k)
        B = np.stack([np.asarray(panels[flat[i]].V[:k], dtype=np.float64) for i in sel])
        xy = _unfold(B)
        for j, i in enumerate(sel.tolist()):
            polygons[i] = xy[j]
        size[sel] = xy.max(axis=1)
    ids = np.array([panels[i].id for i in flat], dtype=np.int64)
    bev = np.array([p.id for p, b in zip(panels, bevelled) if b], dtype=np.int64)
    return FlatOutlines(ids=ids, polygons=polygons, size=size, skipped=skipped, bevelled=bev)


def cut_flatness(panels: Sequence[Any], rel_tol: float = 1e-6) -> tuple[list[bool], list[bool]]:
    """Per panel: whether its cut outline is flat -- a prism (``planar``), or a bottom ring in
    a plane within ``rel_tol`` x its size (every triangle, a fitted flat panel) -- and whether
    its walls are bevelled (not square on that plane); vectorised per corner count
    (:func:`~checker_cad.fabrication.panel_geometry.flat_rings`)."""
    from checker_cad.fabrication.panel_geometry import flat_rings

    flat = [bool(p.planar) for p in panels]
    bevelled = [False] * len(panels)
    ks = np.array([len(p.pattern_face) for p in panels], dtype=np.int64)
    todo = np.flatnonzero(~np.array(flat, dtype=bool)) if panels else np.zeros(0, np.int64)
    for k in np.unique(ks[todo]):
        sel = todo[ks[todo] == k]
        R = np.stack([np.asarray(panels[i].V[: 2 * k], dtype=np.float64) for i in sel])
        ok, square = flat_rings(R, rel_tol)
        for i, f, sq in zip(sel.tolist(), ok.tolist(), square.tolist()):
            flat[i], bevelled[i] = f, f and not sq
    return flat, bevelled


def _unfold(B: NDArray[np.float64]) -> NDArray[np.float64]:
    """Planar rings ``(g, k, 3)`` -> 2D rings ``(g, k, 2)``: in-plane frame (Newell normal),
    counter-clockwise, smallest bounding rectangle axis-aligned (long side on x), at (0, 0)."""
    g, k, _ = B.shape
    nxt = np.roll(np.arange(k), -1)
    c = B.mean(axis=1, keepdims=True)
    n = np.cross(B - c, B[:, nxt] - c).sum(axis=1)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    x = B[:, 1] - B[:, 0]
    x -= np.einsum("gi,gi->g", x, n)[:, None] * n
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
    y = np.cross(n, x)  # (x, y, n) right-handed: the ring is counter-clockwise in (x, y)
    P = np.stack([np.einsum("gki,gi->gk", B - c, x), np.einsum("gki,gi->gk", B - c, y)], axis=-1)
    # smallest-area bounding rectangle: one of its sides lies along an edge
    e = P[:, nxt] - P
    ang = np.arctan2(e[..., 1], e[..., 0])  # (g, k)
    cs, sn = np.cos(ang), np.sin(ang)
    u = np.einsum("gkd,gjd->gjk", P, np.stack([cs, sn], axis=-1))  # (g, edge j, corner k)
    v = np.einsum("gkd,gjd->gjk", P, np.stack([-sn, cs], axis=-1))
    w, h = np.ptp(u, axis=2), np.ptp(v, axis=2)
    best = np.argmin(w * h + 1e-12 * np.abs(ang), axis=1)  # ties: the smaller turn
    r = np.arange(g)
    U, Vv = u[r, best], v[r, best]
    long_y = h[r, best] > w[r, best] * (1 + 1e-12)
    U, Vv = np.where(long_y[:, None], -Vv, U), np.where(long_y[:, None], U, Vv)  # turn 90 deg
    out = np.stack([U, Vv], axis=-1)
    return out - out.min(axis=1, keepdims=True)


def _fix_class_order(doc: Any) -> None:
    """Register the CLASSES section in a fixed order (ezdxf adds the classes of the entity
    types in use from a set, in an order that changes between runs)."""
    from ezdxf.sections.classes import REQ_R2004, REQUIRED_CLASSES

    for name in REQUIRED_CLASSES.get(doc.dxfversion, REQ_R2004):
        doc.classes.add_class(name)
    for name in sorted(doc.entitydb.dxf_types_in_use()):
        doc.classes.add_class(name)


@contextlib.contextmanager
def _fixed_dxf_metadata() -> Iterator[None]:
    """ezdxf's fixed header dates, GUIDs and creator marker (no clock in the file)."""
    import ezdxf
    saved = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = saved


def write_cutsheets(
    path: str | os.PathLike[str],
    panels: Sequence[Any],
    classes: Any,
    *,
    sheet: tuple[float, float],
    spacing: float = 0.0,
    units: str = "mm",
    sheet_gap: float | None = None,
    text_height: float | None = None,
) -> dict[str, Any]:
    """Write the nested cut outlines of the planar panels as DXF, atomically.

    Parameters
    ----------
    path : path-like
    panels : sequence of Panel
    classes : CongruenceResult
        Classes of ``panels`` (same order): one DXF layer each.
    sheet : (W, H)
        Stock sheet size, model units.
    spacing : float
        Clearance between outlines and to the sheet border.
    units : str
        Kit units (the DXF ``$INSUNITS``).
    sheet_gap : float, optional
        Space between sheets in the drawing (default a tenth of ``W``).
    text_height : float, optional
        Label height (default a quarter of the median outline height, at most ``W / 50``).

    Returns
    -------
    dict
        ``n_sheets``, ``n_outlines``, ``n_panels``, ``n_skipped`` (panels whose cut outline is
        not flat), ``skipped`` (their ids), ``skip_reason`` (id -> why), ``n_bevelled``
        (outlines whose walls are bevelled, e.g. the fitted triangles),
        ``utilisation``, ``sheet``, ``method``.

    Raises
    ------
    ExportError
        An outline larger than the sheet, or the file not written.
    """
    from checker_cad.fabrication.nesting import nest_rectangles
    from checker_cad.io.atomic import atomic_path

    flat = flat_outlines(panels)
    try:
        nest = nest_rectangles(flat.size, sheet, spacing=spacing)
    except ValueError as err:
        raise ExportError(f"cut sheets: {err}") from err
    W, H = float(sheet[0]), float(sheet[1])
    step = W + (0.1 * W if sheet_gap is None else float(sheet_gap))
    if text_height is None:
        med = float(np.median(flat.size[:, 1])) if len(flat.ids) else W
        text_height = min(0.25 * med, W / 50.0)
    name_of = dict(zip((p.id for p in panels), classes.names()))
    try:
        with _fixed_dxf_metadata():
            doc, outlines = _drawing(flat, nest, classes, name_of, step, float(text_height),
                                     units)
            _fix_class_order(doc)
            text = _with_entities(doc, outlines)
            with atomic_path(path) as tmp, open(tmp, "w", encoding=doc.output_encoding,
                                                errors="dxfreplace") as fh:
                fh.write(text)
    except OSError as err:
        raise ExportError(f"cannot write cut sheets {path}: {err}") from err
    return {"n_sheets": nest.n_sheets, "n_outlines": int(len(flat.ids)),
            "n_panels": int(len(panels)),
            "n_skipped": int(len(flat.skipped)), "skipped": [int(i) for i in flat.skipped],
            "skip_reason": {str(int(i)): "cut outline not flat (a curved fitted panel)"
                            for i in flat.skipped},
            "n_bevelled": int(len(flat.bevelled)),
            "utilisation": nest.utilisation(flat.size), "sheet": [W, H], "method": nest.method,
            "spacing": float(spacing)}


def _drawing(flat: FlatOutlines, nest: Any, classes: Any, name_of: dict, step: float,
             text_height: float, units: str) -> tuple[Any, str]:
    """The ezdxf document (sheets, one layer per class) and the DXF text of the outlines and
    their labels (:func:`_outline_entities`), whose handles the document reserves."""
    import ezdxf

    W, H = (float(x) for x in nest.sheet_size)
    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = DXF_UNITS.get(units, 0)
    doc.layers.add("SHEETS", color=8)
    doc.layers.add("LABELS", color=7)
    for j, c in enumerate(classes.classes):
        doc.layers.add(c.name, color=1 + j % 6)
    msp = doc.modelspace()
    owner = ""
    for s in range(nest.n_sheets):
        x0 = s * step
        msp.add_lwpolyline([(x0, 0), (x0 + W, 0), (x0 + W, H), (x0, H)], close=True,
                           dxfattribs={"layer": "SHEETS"})
        owner = msp.add_text(f"sheet {s + 1}/{nest.n_sheets}", height=2 * text_height,
                             dxfattribs={"layer": "SHEETS", "insert": (x0, H + text_height)}
                             ).dxf.owner
    placed = _placed_outlines(flat, nest, step)
    handles = doc.entitydb.handles
    first = int(str(handles), 16)
    handles.reset("%X" % (first + 2 * len(placed)))  # one LWPOLYLINE + one TEXT each
    return doc, _outline_entities(placed, name_of, text_height, first, owner)


def _outline_entities(placed: list, name_of: dict, text_height: float, first: int,
                      owner: str) -> str:
    """The DXF text of every outline (a closed ``LWPOLYLINE`` on its class's layer) and its
    label (``TEXT`` on ``LABELS``, middle-centre at the outline's centre), with handles from
    ``first``: the tags ezdxf writes for ``add_lwpolyline(close=True)`` and
    ``add_text(...).set_placement(centre, MIDDLE_CENTER)``, formatted once per entity in plain
    Python instead of through ezdxf's entity objects (a 100k-panel kit has 200k of them)."""
    out = []
    h = first
    height = float(text_height)
    for pid, ring, centre in placed:
        layer = name_of[int(pid)]
        pts = "".join(f" 10\n{x}\n 20\n{y}\n" for x, y in ring.tolist())
        cx, cy = (float(v) for v in centre)
        out.append(
            f"  0\nLWPOLYLINE\n  5\n{h:X}\n330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n"
            f"100\nAcDbPolyline\n 90\n{len(ring)}\n 70\n1\n{pts}"
            f"  0\nTEXT\n  5\n{h + 1:X}\n330\n{owner}\n100\nAcDbEntity\n  8\nLABELS\n"
            f"100\nAcDbText\n 10\n{cx}\n 20\n{cy}\n 30\n0.0\n 40\n{height}\n"
            f"  1\n{pid} {layer}\n 72\n1\n 11\n{cx}\n 21\n{cy}\n 31\n0.0\n"
            f"100\nAcDbText\n 73\n2\n")
        h += 2
    return "".join(out)


def _with_entities(doc: Any, entities: str) -> str:
    """The document's DXF text with ``entities`` at the end of its ENTITIES section."""
    import io

    buf = io.StringIO()
    doc.write(buf)
    text = buf.getvalue()
    start = text.index("\n  2\nENTITIES\n")
    end = text.index("  0\nENDSEC\n", start)
    return text[:end] + entities + text[end:]


def _placed_outlines(flat: FlatOutlines, nest: Any, step: float
                     ) -> list[tuple[int, NDArray[np.float64], NDArray[np.float64]]]:
    """``(panel id, ring (k, 2), label point (2,))`` of every outline on its sheet."""
    out = []
    for j, (pid, ring) in enumerate(zip(flat.ids.tolist(), flat.polygons)):
        P = ring
        if nest.turned[j]:  # a quarter turn: (x, y) -> (h - y, x)
            P = np.stack([flat.size[j, 1] - ring[:, 1], ring[:, 0]], axis=1)
        P = P + nest.origin[j] + np.array([nest.sheet[j] * step, 0.0])
        centre = nest.origin[j] + np.array([nest.sheet[j] * step, 0.0]) + 0.5 * (
            flat.size[j, ::-1] if nest.turned[j] else flat.size[j])
        out.append((int(pid), P, centre))
    return out


def default_sheet(sizes: NDArray[np.float64], units: str,
                  spacing: float = 0.0) -> tuple[float, float]:
    """A stock sheet for outlines ``(n, 2)`` kept ``spacing`` apart and from the sheet edge:
    :data:`MM_SHEET` (in the kit's units) when every outline fits on it with room to spare,
    else a 2:1 sheet 1.25 x the largest outline (plus its clearance) high."""
    per = _MM_PER.get(units)
    grown = np.asarray(sizes, dtype=np.float64).reshape(-1, 2) + 2.0 * float(spacing)
    big = float(grown.max()) if len(grown) else 1.0
    if per is not None:
        W, H = MM_SHEET[0] / per, MM_SHEET[1] / per
        if np.all(np.sort(grown, axis=1)[:, ::-1] <= 0.9 * np.array([W, H])):
            return W, H
    return 2.5 * big, 1.25 * big


def _sheet_size(value: Any) -> tuple[float, float] | None:
    """A sheet option as ``(W, H)``: two numbers, or a ``"WxH"`` string; None when unset.

    Raises
    ------
    ParameterError
        Anything else.
    """
    from checker_cad.errors import ParameterError

    if value is None:
        return None
    parts = value.lower().replace("*", "x").split("x") if isinstance(value, str) else value
    try:
        W, H = (float(x) for x in parts)
    except (TypeError, ValueError):
        raise ParameterError(f"sheet must be W x H (two numbers), got {value!r}") from None
    if not (W > 0 and H > 0 and np.isfinite(W) and np.isfinite(H)):
        raise ParameterError(f"sheet must be two positive numbers, got {value!r}")
    return W, H


class CutSheetsExporter(KitExporter):
    """``cutsheets.dxf``. Options: ``sheet`` ``(W, H)`` or ``"WxH"`` (default :func:`default_sheet`),
    ``sheet_spacing`` (default twice the joint gap), ``cutsheets`` (False: not written)."""

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("cutsheets", True))

    def prepare(self, ctx: KitContext) -> None:
        from checker_cad.fabrication.congruence import kit_classes

        kit_classes(ctx)

    def write(self, path: Any, ctx: KitContext) -> dict[str, Any]:
        from checker_cad.fabrication.congruence import kit_classes

        sheet = _sheet_size(ctx.option("sheet"))
        spacing = float(ctx.option("sheet_spacing", 2.0 * ctx.gap))
        if sheet is None:  # the default sheet holds every outline with its clearance
            sheet = default_sheet(flat_outlines(ctx.panels).size, ctx.units, spacing)
        return write_cutsheets(path, ctx.panels, kit_classes(ctx), sheet=tuple(sheet),
                               spacing=spacing, units=ctx.units)

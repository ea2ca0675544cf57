"""Nesting of cut outlines on stock sheets: rectangle packing of their bounding boxes.

:func:`nest_rectangles` places ``n`` rectangles (the cut outlines' smallest bounding boxes,
grown by a spacing) on as few ``W x H`` sheets as it can:

* up to :data:`RECTPACK_MAX` rectangles, with the ``rectpack`` package: guillotine packing
  (best short side fit, shorter axis split), sheets filled one after the other, largest
  rectangles first, 90 degree turns allowed (its cost grows with the square of the
  rectangles per sheet: MaxRects took 115 s for 1,000 rectangles on two sheets);
* beyond that, or without rectpack: a shelf packer (rectangles sorted by height, laid in
  rows), linear in the count.

Both work on an integer grid (:data:`GRID` steps across the larger sheet side, rounded
outwards), so results are exact and the same on every machine.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Nesting", "nest_rectangles", "GRID", "RECTPACK_MAX"]

log = logging.getLogger("checker_cad.fabrication.nesting")

#: integer grid steps across the larger sheet side
GRID = 1 << 20
#: ``method="auto"`` uses rectpack up to this many rectangles, the shelf packer beyond
RECTPACK_MAX = 300


@dataclass(frozen=True)
class Nesting:
    """Where every rectangle went.

    Attributes
    ----------
    sheet : (n,) int64
        Sheet index of every rectangle (0-based).
    origin : (n, 2) float64
        Lower-left corner of its (possibly turned) box on the sheet.
    turned : (n,) bool
        True where the rectangle was turned by 90 degrees (its width runs along the sheet's y).
    n_sheets : int
    sheet_size : (2,) float64
    method : str
        ``"rectpack-guillotine"`` or ``"shelf"``.
    """

    sheet: NDArray[np.int64]
    origin: NDArray[np.float64]
    turned: NDArray[np.bool_]
    n_sheets: int
    sheet_size: NDArray[np.float64]
    method: str

    def utilisation(self, sizes: NDArray[np.float64]) -> float:
        """Area of the rectangles over the area of the sheets used."""
        if self.n_sheets == 0:
            return 0.0
        return float(np.prod(sizes, axis=1).sum() / (self.n_sheets * np.prod(self.sheet_size)))

    def to_json(self) -> dict[str, Any]:
        return {"n_sheets": self.n_sheets, "sheet": [float(x) for x in self.sheet_size],
                "method": self.method}


def nest_rectangles(sizes: NDArray[np.float64], sheet: tuple[float, float], *,
                    spacing: float = 0.0, method: str = "auto") -> Nesting:
    """Pack rectangles on sheets.

    Parameters
    ----------
    sizes : (n, 2) float64
        Width and height of every rectangle (model units).
    sheet : (W, H)
        Sheet size.
    spacing : float
        Clearance kept between rectangles and to the sheet edge (saw kerf, margin).
    method : {"auto", "rectpack", "shelf"}
        ``auto``: rectpack when it is installed and there are at most :data:`RECTPACK_MAX`
        rectangles, else the shelf packer.

    Returns
    -------
    Nesting

    Raises
    ------
    ValueError
        A rectangle that fits on no sheet (naming it), or a bad sheet size.
    """
    S = np.asarray(sizes, dtype=np.float64).reshape(-1, 2)
    W, H = float(sheet[0]), float(sheet[1])
    if not (np.isfinite(W) and np.isfinite(H) and W > 0 and H > 0):
        raise ValueError(f"sheet size must be two positive numbers, got {sheet!r}")
    q = max(W, H) / GRID
    grown = np.ceil((S + spacing) / q).astype(np.int64)
    bins = (int((W - spacing) // q), int((H - spacing) // q))
    fits = (((grown[:, 0] <= bins[0]) & (grown[:, 1] <= bins[1]))
            | ((grown[:, 1] <= bins[0]) & (grown[:, 0] <= bins[1])))
    if not np.all(fits):
        bad = np.flatnonzero(~fits)
        raise ValueError(
            f"{len(bad)} outline(s) do not fit on a {W:g} x {H:g} sheet (first: #{int(bad[0])}, "
            f"{S[bad[0], 0]:.4g} x {S[bad[0], 1]:.4g}); use a larger --sheet")
    if method == "auto":
        method = "shelf"
        if len(S) <= RECTPACK_MAX:
            try:
                import rectpack  # noqa: F401

                method = "rectpack"
            except ImportError:
                pass
    if method == "rectpack":
        sheet_i, xy, turned = _rectpack(grown, bins)
        name = "rectpack-guillotine"
    elif method == "shelf":
        sheet_i, xy, turned = _shelf(grown, bins)
        name = "shelf"
    else:
        raise ValueError(f"unknown nesting method {method!r}")
    origin = xy.astype(np.float64) * q + spacing
    n_sheets = int(sheet_i.max()) + 1 if len(sheet_i) else 0
    return Nesting(sheet=sheet_i, origin=origin, turned=turned, n_sheets=n_sheets,
                   sheet_size=np.array([W, H]), method=name)


def _rectpack(grown: NDArray[np.int64], bins: tuple[int, int]
              ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    from rectpack import SORT_AREA, GuillotineBssfSas, PackingBin, PackingMode, newPacker

    packer = newPacker(mode=PackingMode.Offline, bin_algo=PackingBin.BNF,
                       pack_algo=GuillotineBssfSas, sort_algo=SORT_AREA, rotation=True)
    for i, (w, h) in enumerate(grown.tolist()):
        packer.add_rect(w, h, rid=i)
    packer.add_bin(bins[0], bins[1], count=float("inf"))
    packer.pack()
    n = len(grown)
    sheet = np.full(n, -1, dtype=np.int64)
    xy = np.zeros((n, 2), dtype=np.int64)
    turned = np.zeros(n, dtype=bool)
    for b, x, y, w, h, rid in packer.rect_list():
        sheet[rid] = b
        xy[rid] = (x, y)
        turned[rid] = (w, h) != (int(grown[rid, 0]), int(grown[rid, 1]))
    if np.any(sheet < 0):
        raise RuntimeError(f"rectpack left {int(np.sum(sheet < 0))} rectangle(s) unplaced")
    return sheet, xy, turned


def _shelf(grown: NDArray[np.int64], bins: tuple[int, int]
           ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Shelf packing: each rectangle lies flat (long side along x when it fits), rows of
    decreasing height, a new sheet when a row does not fit."""
    n = len(grown)
    turned = (grown[:, 1] > grown[:, 0]) & (grown[:, 1] <= bins[0])
    wh = np.where(turned[:, None], grown[:, ::-1], grown)
    order = np.lexsort((-wh[:, 0], -wh[:, 1]))
    sheet = np.zeros(n, dtype=np.int64)
    xy = np.zeros((n, 2), dtype=np.int64)
    s, x, y, row_h = 0, 0, 0, 0
    for i in order.tolist():
        w, h = int(wh[i, 0]), int(wh[i, 1])
        if x + w > bins[0]:  # next row
            x, y, row_h = 0, y + row_h, 0
        if y + h > bins[1]:  # next sheet
            s, x, y, row_h = s + 1, 0, 0, 0
        sheet[i], xy[i] = s, (x, y)
        x += w
        row_h = max(row_h, h)
    return sheet, xy, turned

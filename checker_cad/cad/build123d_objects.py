"""Checkerboard panels as build123d objects: named, coloured solids or faces.

* :func:`panels_compound` -- a ``Compound`` whose children are one ``Solid`` per panel
  (thickened) or one ``Face``/``Shell`` per pattern face (no thickness), labelled
  ``black-<id>`` / ``white-<id>`` and coloured black / white, so ocp_vscode's ``show`` and
  build123d's exporters keep the names and colours;
* :class:`CheckerboardPanels` -- a ``BasePartObject`` (takes ``rotation``, ``align``,
  ``mode``) that runs :func:`checker_cad.pipeline.checkerboard` on a face and *is* the
  panel compound, usable in builder mode (``with BuildPart(): CheckerboardPanels(...)``)
  and algebra mode (``part = CheckerboardPanels(face, ...)``). Its ``result`` attribute holds
  the :class:`~checker_cad.pipeline.CheckerboardResult` with every figure.

build123d is imported lazily by the functions; the class is created on first access
(module ``__getattr__``) so that importing this module stays light.
"""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np

__all__ = ["BLACK", "WHITE", "panels_compound", "pattern_faces", "CheckerboardPanels"]

log = logging.getLogger("checker_cad.cad.build123d_objects")

#: RGBA colours of the two panel kinds
BLACK = (0.08, 0.08, 0.1, 1.0)
WHITE = (0.93, 0.92, 0.88, 1.0)


#: OpenCASCADE's Precision::Confusion (model units): the absolute flatness a planar face must
#: meet, whatever the model's size (BRepLib_FindSurface tests the wire's points against it)
OCC_CONFUSION = 1e-7


def _polygon_shape(P: np.ndarray, planar_tol: float) -> Any:
    """A planar ``Face`` when OpenCASCADE takes the polygon as planar, else a ``Shell`` of
    fan triangles.

    ``planar_tol`` (relative to the mean edge) decides whether a face is attempted at all;
    OpenCASCADE's own test is absolute, in model units (:data:`OCC_CONFUSION`), so a polygon
    within ``planar_tol`` but not within that gets the fan, and so does any polygon that
    OpenCASCADE still refuses as a face.
    """
    from build123d import Face, Shell, Wire

    pts = [tuple(map(float, p)) for p in P]
    c = P.mean(axis=0)
    _, s, vt = np.linalg.svd(P - c)
    size = float(np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).mean())
    dev = float(np.abs((P - c) @ vt[2]).max()) if len(P) > 3 else 0.0
    if dev <= min(planar_tol * size, OCC_CONFUSION) or len(P) == 3:
        try:
            return Face(Wire.make_polygon(pts, close=True))
        except ValueError:  # OpenCASCADE found the wire not planar after all: use the fan
            pass
    cc = tuple(map(float, c))
    tris = [Face(Wire.make_polygon([pts[i], pts[(i + 1) % len(pts)], cc], close=True)) for i in range(len(pts))]
    return Shell(tris)


def pattern_faces(pattern: Any, *, planar_tol: float = 1e-6) -> tuple[list[Any], list[Any]]:
    """build123d faces (or shells, for non-planar white polygons) of a pattern.

    Returns
    -------
    black, white : list of build123d Face/Shell
    """
    P = np.asarray(pattern.vertices, dtype=np.float64)
    black = [_polygon_shape(P[f], planar_tol) for f in np.asarray(pattern.black)]
    white = [_polygon_shape(P[np.asarray(w)], planar_tol) for w in pattern.white]
    return black, white


def panels_compound(
    source: Any,
    *,
    label: str = "checkerboard panels",
    black_color: Sequence[float] = BLACK,
    white_color: Sequence[float] = WHITE,
) -> Any:
    """A build123d ``Compound`` of named, coloured panels.

    Parameters
    ----------
    source : CheckerboardResult, list of Panel, or Pattern
        Panels become ``Solid`` children; a pattern (or a result without panels) gives
        ``Face``/``Shell`` children.
    label : str
        Label of the compound.
    black_color, white_color : RGBA floats in [0, 1]

    Returns
    -------
    build123d.Compound
        Children labelled ``black-<id>`` / ``white-<id>`` (panel ids of the manifest).
    """
    from build123d import Color, Compound, Solid

    from checker_cad.fabrication.step import panel_solid

    panels = getattr(source, "panels", None) if hasattr(source, "pattern") else source
    children: list[Any] = []
    if isinstance(panels, (list, tuple)) and panels and hasattr(panels[0], "kind"):
        for p in panels:
            solid = Solid(panel_solid(p))
            solid.label = f"{p.kind}-{p.id}"
            solid.color = Color(*(black_color if p.kind == "black" else white_color))
            children.append(solid)
    else:
        pattern = getattr(source, "pattern", source)
        black, white = pattern_faces(pattern)
        nb = len(black)
        for i, f in enumerate(black):
            f.label = f"black-{i}"
            f.color = Color(*black_color)
            children.append(f)
        for j, f in enumerate(white):
            f.label = f"white-{nb + j}"
            f.color = Color(*white_color)
            children.append(f)
    comp = Compound(children=children)
    comp.label = label
    return comp


def _make_class() -> type:
    from build123d import BasePartObject, Mode

    class CheckerboardPanels(BasePartObject):
        """Checkerboard panels on a surface, as a build123d part object.

        Args:
            face: the design surface (build123d Face/Shell/Solid, cadquery or OCP shape, or a
                CAD/mesh file path).
            edge_length: target control-mesh edge length (model units).
            thickness: panel thickness; without it the panels are faces.
            planar: also make the white quads planar.
            ratio: aspect ratio of the black rectangles.
            lam: pattern parameter (0.5: edge midpoints).
            n_faces: target control-quad count instead of ``edge_length``.
            rotation, align, mode: as for every ``BasePartObject``.
            **kwargs: passed to :func:`checker_cad.pipeline.checkerboard`.

        Attributes:
            result: the :class:`~checker_cad.pipeline.CheckerboardResult`.
        """

        _applies_to = BasePartObject._applies_to

        def __init__(
            self,
            face: Any,
            edge_length: float | None = None,
            thickness: float | None = None,
            planar: bool = False,
            ratio: Any = None,
            lam: float = 0.5,
            n_faces: int | None = None,
            rotation: Any = (0, 0, 0),
            align: Any = None,
            mode: Any = Mode.ADD,
            **kwargs: Any,
        ) -> None:
            from checker_cad.pipeline import checkerboard

            self.result = checkerboard(
                face, edge_length=edge_length, n_faces=n_faces, planar=planar, thickness=thickness,
                ratio=ratio, lam=lam, **kwargs,
            )
            part = panels_compound(self.result)
            super().__init__(part=part, rotation=rotation, align=align, mode=mode)

    return CheckerboardPanels


_CLASS: type | None = None


def __getattr__(name: str) -> Any:
    global _CLASS
    if name == "CheckerboardPanels":
        if _CLASS is None:
            _CLASS = _make_class()
        return _CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

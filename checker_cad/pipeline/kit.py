"""The panel kit of a checkerboard result: its defaults and its fallback ladder.

:func:`default_thickness` is the thickness used when none is given
(:data:`DEFAULT_THICKNESS_FRACTION` of the control mesh's mean edge length), :func:`input_units`
the unit of an input file's numbers, and :func:`write_kit_with_fallback` writes the kit with
plate prisms, falling back to panels along the surface normals and then to a joint a quarter
of the thinnest black panel wide (:class:`KitOutcome`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["DEFAULT_THICKNESS_FRACTION", "KitOutcome", "default_thickness", "input_units",
           "write_kit_with_fallback"]

# the package's one logger
log = logging.getLogger("checker_cad.pipeline")

#: panel thickness when none is given, as a fraction of the control mesh's mean edge length
DEFAULT_THICKNESS_FRACTION = 0.1

#: without a joint gap of the user's, a kit that fails along the normals is tried once more
#: with a joint of this fraction of the thinnest black panel's shortest side
THIN_PANEL_GAP_FRACTION = 0.25


def default_thickness(result: Any) -> float:
    """:data:`DEFAULT_THICKNESS_FRACTION` x the mean edge length of the initial control mesh
    (the mean over the regions of a :class:`~checker_cad.pipeline.regions.RegionsResult`)."""
    regions = getattr(result, "regions", None)
    if regions is not None:
        edge = float(np.mean([r.control.mesh.mean_edge_length for r in regions]))
    else:
        edge = float(result.control.mesh.mean_edge_length)
    return DEFAULT_THICKNESS_FRACTION * edge


def input_units(path: str | Path) -> str:
    """Length unit of an input file's numbers (pattern.json and control.obj keep them)."""
    suffix = Path(path).suffix.lower()
    if suffix in (".step", ".stp"):
        from checker_cad.adapters.inputs import step_length_unit

        return step_length_unit(path)[0]
    if suffix in (".iges", ".igs"):
        return "mm"  # OCP's IGES reader converts to mm
    return "model"  # BREP and mesh files carry no unit


@dataclass(frozen=True)
class KitOutcome:
    """The kit written by :func:`write_kit_with_fallback`.

    Attributes
    ----------
    kit : KitResult
    extrusion : str
        ``"auto"`` (plate prisms) or ``"vertex"`` (along the surface normals, the fallback).
    """

    kit: Any
    extrusion: str


def write_kit_with_fallback(out: Path, result: Any, thickness: float, *, gap: float | None,
                            units: str, source: str | None, title: str | None,
                            progress: Callable[[str, int, int], None] | None = None
                            ) -> KitOutcome:
    """Write ``kit.step``, ``kit.stl``, ``manifest.json`` and ``preview.png`` for a result.

    Planar prisms on an irregular mesh (white triangles, tilted plates) may need a gap larger
    than small panels allow, or fold: the panels are then made along the normals; when that
    fails too and no ``gap`` was given, with a joint of :data:`THIN_PANEL_GAP_FRACTION` of the
    thinnest black panel (orthogonality alone may squeeze some rectangles thinner than the
    default joint).

    Raises
    ------
    ExportError
        No kit could be made (the message says what to try).
    """
    from checker_cad.errors import ExportError, WriteError
    from checker_cad.fabrication.kit import write_kit

    kw = dict(gap=gap, units=units, preview=True, control=result.mesh, title=title,
              progress=progress)

    def attempt(extrusion: str, **more: Any) -> Any:
        return write_kit(out, result.pattern, result.normals, thickness, result.metrics,
                         extrusion=extrusion, **{**kw, **more},
                         extra={"source": source, "extrusion_fallback": extrusion != "auto"})

    try:
        return KitOutcome(attempt("auto"), "auto")
    except WriteError:  # the disk, not the geometry: no other extrusion helps
        raise
    except (ExportError, IndexError, ValueError) as err:
        log.warning("panel kit with plate prisms failed (%s); using extrusion='vertex'", err)
    try:
        try:
            return KitOutcome(attempt("vertex"), "vertex")
        except ExportError as err3:
            if gap is not None:  # the user's gap is kept
                raise
            thin = THIN_PANEL_GAP_FRACTION * _thinnest_side(result.pattern)
            log.warning("%s; retrying with a joint gap of %.3g", err3, thin)
            return KitOutcome(attempt("vertex", gap=thin), "vertex")
    except (ExportError, IndexError, ValueError) as err2:
        raise ExportError(
            f"the panel kit could not be made ({err2}); control.obj, pattern.json and "
            "report.json were written. Try a finer --edge-length, a thinner --thickness, a "
            "smaller --gap, or --ratio 1 (squares) when the control mesh is far from "
            "orthogonal diagonals"
        ) from err2


def _thinnest_side(pattern: Any) -> float:
    """The shortest side of any black rectangle."""
    P = pattern.vertices
    B = np.asarray(pattern.black)
    return float(np.linalg.norm(P[np.roll(B, -1, axis=1)] - P[B], axis=2).min())

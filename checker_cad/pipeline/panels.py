"""Stage 4 of the pipeline: thickened panels (a wrapper of the kit engineer's ``thicken_pattern``)."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

__all__ = ["make_panels", "timed_panels"]

# the package's one logger, named as before the split (not __name__)
log = logging.getLogger("checker_cad.pipeline")


# ---------------------------------------------------------------------------- stage 4
def make_panels(pattern: Any, normals: np.ndarray, thickness: float, **kwargs: Any) -> list[Any]:
    """Thicken every black and white face into a solid panel (see ``thicken_pattern``).

    With the default ``extrusion="auto"``, planar plates on an irregular mesh may need a joint
    gap wider than small panels allow; the panels are then made along the surface normals
    (``extrusion="vertex"``) instead, with a warning in the log.
    """
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.panels import thicken_pattern

    try:
        return thicken_pattern(pattern, normals, thickness, **kwargs)
    except (ExportError, IndexError, ValueError) as err:
        if kwargs.get("extrusion", "auto") != "auto":
            raise
        log.warning("%s; making the panels along the surface normals (extrusion='vertex')", err)
        return thicken_pattern(pattern, normals, thickness, **{**kwargs, "extrusion": "vertex"})


def timed_panels(pattern: Any, normals: np.ndarray, thickness: float | None,
                 timings: dict[str, float]) -> list[Any] | None:
    """:func:`make_panels` when a thickness is given (None otherwise), its time in
    ``timings["panels"]``."""
    if thickness is None:
        return None
    t = time.perf_counter()
    panels = make_panels(pattern, normals, float(thickness))
    timings["panels"] = time.perf_counter() - t
    return panels

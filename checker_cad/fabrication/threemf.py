"""kit.3mf: every panel as one named mesh object of a 3MF core package, byte-reproducible.

Written directly (zip + XML text): trimesh's 3MF exporter stamps fresh UUIDs and the current
time into every file. Re-read with ``trimesh.load`` (one geometry per panel, each watertight).
"""

from __future__ import annotations

import os
import zipfile
from typing import Any, Sequence

import numpy as np

from checker_cad.errors import ExportError

__all__ = ["write_3mf", "UNITS_3MF"]

#: 3MF's unit names for the manifest's units
UNITS_3MF = {"mm": "millimeter", "cm": "centimeter", "m": "meter", "in": "inch",
             "inch": "inch", "ft": "foot", "um": "micron"}

_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    '</Types>\n')
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
    '</Relationships>\n')


def _object_xml(index: int, panel: Any) -> str:
    V = np.asarray(panel.V, dtype=np.float64)
    F = np.asarray(panel.F, dtype=np.int64)
    verts = ('<vertex x="%r" y="%r" z="%r"/>' * len(V)) % tuple(V.ravel().tolist())
    tris = ('<triangle v1="%d" v2="%d" v3="%d"/>' * len(F)) % tuple(F.ravel().tolist())
    return (f'<object id="{index}" name="{panel.kind}_{panel.id}" type="model"><mesh>'
            f'<vertices>{verts}</vertices><triangles>{tris}</triangles></mesh></object>\n')


def write_3mf(path: str | os.PathLike[str], panels: Sequence[Any], *,
              units: str = "mm") -> dict[str, Any]:
    """Write the panels as ``path`` (3MF core: one object per panel named ``<kind>_<id>``, one
    build item each), with fixed zip dates (:func:`~checker_cad.io.reproducible.zip_member`).

    Parameters
    ----------
    path : path-like
    panels : sequence of Panel
        ``V (k, 3) float64`` and outward ``F (t, 3) int64`` each.
    units : str
        The model unit (``mm``, ``cm``, ``m``, ``in``, ...; others are written as millimetres
        and the manifest keeps the name).

    Returns
    -------
    dict
        ``{"n_objects": int, "unit": str}``.
    """
    from checker_cad.io.atomic import atomic_path
    from checker_cad.io.reproducible import zip_member

    unit = UNITS_3MF.get(units.lower(), "millimeter")
    head = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<model unit="{unit}" xml:lang="en-US" '
            'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
            '<metadata name="Application">checker_cad</metadata>\n<resources>\n')
    items = "".join(f'<item objectid="{k + 1}"/>' for k in range(len(panels)))
    try:
        with atomic_path(path) as tmp:
            with zipfile.ZipFile(tmp, "w") as z:
                z.writestr(zip_member("[Content_Types].xml"), _CONTENT_TYPES)
                z.writestr(zip_member("_rels/.rels"), _RELS)
                with z.open(zip_member("3D/3dmodel.model"), "w") as fh:
                    fh.write(head.encode())
                    for lo in range(0, len(panels), 512):  # fewer, larger deflate calls
                        fh.write("".join(_object_xml(k + 1, panels[k]) for k in
                                         range(lo, min(lo + 512, len(panels)))).encode())
                    fh.write(f"</resources>\n<build>{items}</build>\n</model>\n".encode())
    except OSError as err:
        raise ExportError(f"cannot write 3MF file {path}: {err}") from err
    return {"n_objects": len(panels), "unit": unit}

"""The exporters registry: every file checker_cad writes, its default name and its writer.

Modelled on trimesh's exporter tables (``_stl_exporters = {"stl": export_stl}``): one
table, :data:`EXPORTERS`, from which every file list of the package is built
(:data:`~checker_cad.fabrication.kit.KIT_FILES`, ``save``'s files, the CLI commands' lists).
A new format is one entry here and its writer.

Writers are named as ``"module:function"`` (or ``"module:Class"`` for kit exporters) and
imported on first use, so reading the table imports no CAD library.

**Kit exporters** (``source == "kit"``) are classes derived from :class:`KitExporter`.
:func:`~checker_cad.fabrication.kit.write_kit` thickens the panels, builds the manifest dict,
then, for the enabled entries in registry order, calls every exporter's
:meth:`KitExporter.prepare` (add manifest fields here) and afterwards every
:meth:`KitExporter.write` (write ``path`` inside the staging folder, return a JSON-safe info
dict stored in the manifest under the key). ``manifest`` is always the last one: it records
the sha256 of every file written before it. A new kit file is one class and one row of
``_KIT``.

>>> EXPORTERS["step"].filename
'kit.step'
>>> file_names("control", "pattern", "report")
('control.obj', 'pattern.json', 'report.json')
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable, Literal

from checker_cad.fabrication.kit_context import KitContext, KitExporter

__all__ = ["Exporter", "EXPORTERS", "KIT_KEYS", "PANEL_FORMATS", "KitContext", "KitExporter",
           "file_names", "exporter", "kit_exporters"]

#: what an exporter writes (``kit``: a :class:`KitExporter` class fed a :class:`KitContext`)
Source = Literal["mesh", "pattern", "report", "panels", "manifest", "image", "tiling", "kit"]


@dataclass(frozen=True)
class Exporter:
    """One output file.

    Attributes
    ----------
    key : str
        Registry key; also the key of the file in ``paths`` dicts and manifests.
    filename : str
        Default file name in an output folder.
    writer : str
        ``"module:function"`` that writes it (``function(path, source, ...)``).
    source : str
        What it writes: ``mesh``, ``pattern``, ``report``, ``panels``, ``manifest``,
        ``image`` or ``tiling``.
    """

    key: str
    filename: str
    writer: str
    source: Source

    def load(self) -> Callable[..., Any]:
        """The writer function (its module is imported now)."""
        module, _, name = self.writer.partition(":")
        return getattr(importlib.import_module(module), name)

    def write(self, path: Any, obj: Any, **options: Any) -> Any:
        """``writer(path, obj, **options)``."""
        return self.load()(path, obj, **options)

    def kit_writer(self) -> KitExporter:
        """A new instance of a kit exporter's class (``source == "kit"``)."""
        if self.source != "kit":
            raise TypeError(f"exporter {self.key!r} is not a kit exporter")
        return self.load()()


def _table(*rows: tuple[str, str, str, Source]) -> dict[str, Exporter]:
    return {row[0]: Exporter(*row) for row in rows}


# key, default file name, writer, source; in three groups by where they are used
_RUN = _table(  # every pipeline run and `checker-cad optimize`
    ("control", "control.obj", "checker_cad.io.obj:write_obj", "mesh"),
    ("pattern", "pattern.json", "checker_cad.io.pattern_json:write_pattern_json", "pattern"),
    ("report", "report.json", "checker_cad.io.atomic:atomic_write_json", "report"),
)
_KIT = _table(  # the fabrication kit, in the order written; manifest.json last (checksums)
    ("step", "kit.step", "checker_cad.fabrication.kit_exporters:StepExporter", "kit"),  # AP214
    ("stl", "kit.stl", "checker_cad.fabrication.kit_exporters:StlExporter", "kit"),  # watertight
    ("3mf", "kit.3mf", "checker_cad.fabrication.kit_exporters:ThreeMfExporter", "kit"),
    ("bom", "manifest.csv", "checker_cad.fabrication.kit_exporters:BomExporter", "kit"),
    ("preview", "preview.png", "checker_cad.fabrication.kit_exporters:PreviewExporter", "kit"),
    ("cutsheets", "cutsheets.dxf", "checker_cad.fabrication.cutsheets:CutSheetsExporter", "kit"),
    ("panel_stls", "panels", "checker_cad.fabrication.panel_stls:PanelStlsExporter", "kit"),  # dir
    ("kit_preview", "kit_preview.png", "checker_cad.fabrication.preview_kit:KitPreviewExporter",
     "kit"),
    ("manifest", "manifest.json", "checker_cad.fabrication.kit_exporters:ManifestExporter",
     "kit"),
)
_PLANAR = _table(  # `checker-cad tile`: a 2D tiling and its drawings
    ("tiling", "tiling.json", "checker_cad.tiling.tiling_json:write_tiling_json", "tiling"),
    ("svg", "pattern.svg", "checker_cad.io.pattern2d:write_pattern_svg", "pattern"),
    ("png", "pattern.png", "checker_cad.render.pattern2d:render_pattern_png", "image"),
    ("dxf", "pattern.dxf", "checker_cad.io.pattern2d:write_pattern_dxf", "pattern"),
)

#: every file checker_cad writes, by key
EXPORTERS: dict[str, Exporter] = {**_RUN, **_KIT, **_PLANAR}

#: the files of a fabrication kit (:func:`~checker_cad.fabrication.kit.write_kit`), in the
#: order they are written (``manifest`` last)
KIT_KEYS: tuple[str, ...] = tuple(k for k, e in EXPORTERS.items() if e.source == "kit")
#: the panel formats of a fabrication kit (the solids / meshes of every panel)
PANEL_FORMATS: tuple[str, ...] = ("step", "stl", "3mf")


def kit_exporters(keys: Any = None) -> list[tuple[str, Exporter]]:
    """The kit exporters ``(key, entry)`` in registry order (``keys``: only those)."""
    wanted = None if keys is None else set(keys)
    return [(k, EXPORTERS[k]) for k in KIT_KEYS if wanted is None or k in wanted]


def exporter(key: str) -> Exporter:
    """The registry entry for ``key``; ``KeyError`` names the known keys."""
    try:
        return EXPORTERS[key]
    except KeyError:
        raise KeyError(f"no exporter {key!r}; known: {', '.join(EXPORTERS)}") from None


def file_names(*keys: str) -> tuple[str, ...]:
    """Default file names of the exporters ``keys``, in order."""
    return tuple(exporter(k).filename for k in keys)

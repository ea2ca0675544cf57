"""CAD objects built on the pipeline: build123d part objects, the cadquery plugin, and
:func:`show`, which hands a result to CQ-editor or ocp_vscode in black and white.

The layer above :mod:`checker_cad.pipeline` (adapters and fabrication sit below it).
Importing it is light; build123d and cadquery load when first used.
"""

from __future__ import annotations

from checker_cad._lazy import lazy_exports

__all__ = [
    "CheckerboardPanels",
    "panels_compound",
    "checkerboard_assembly",
    "register_cadquery_plugin",
    "show",
    "show_layers",
]

_LAZY = {
    "CheckerboardPanels": "checker_cad.cad.build123d_objects",
    "panels_compound": "checker_cad.cad.build123d_objects",
    "checkerboard_assembly": "checker_cad.cad.cadquery_plugin",
    "register_cadquery_plugin": "checker_cad.cad.cadquery_plugin:register",
    "show": "checker_cad.cad.viewers",
    "show_layers": "checker_cad.cad.viewers",
}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)

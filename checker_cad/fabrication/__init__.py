"""Fabrication: thicken patterns into closed solid panels and write STEP/STL kits.

Every file the package writes is registered in :data:`~checker_cad.fabrication.exporters.EXPORTERS`.

Importing this package is light; manifold3d, OCP and trimesh load when first used.
"""

from __future__ import annotations

from checker_cad._lazy import lazy_exports

__all__ = [
    "Panel",
    "thicken_pattern",
    "default_gap",
    "write_step",
    "read_step_solids",
    "panel_solid",
    "write_stl",
    "panels_mesh",
    "build_manifest",
    "write_manifest",
    "write_kit",
    "KitResult",
    "KIT_FILES",
    "EXPORTERS",
    "Exporter",
]

_LAZY = {
    "Panel": "checker_cad.fabrication.panels",
    "thicken_pattern": "checker_cad.fabrication.panels",
    "default_gap": "checker_cad.fabrication.panels",
    "write_step": "checker_cad.fabrication.step",
    "read_step_solids": "checker_cad.fabrication.step",
    "panel_solid": "checker_cad.fabrication.step",
    "write_stl": "checker_cad.fabrication.stl",
    "panels_mesh": "checker_cad.fabrication.stl",
    "build_manifest": "checker_cad.fabrication.manifest",
    "write_manifest": "checker_cad.fabrication.manifest",
    "write_kit": "checker_cad.fabrication.kit",
    "KitResult": "checker_cad.fabrication.kit",
    "KIT_FILES": "checker_cad.fabrication.kit",
    "EXPORTERS": "checker_cad.fabrication.exporters",
    "Exporter": "checker_cad.fabrication.exporters",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)

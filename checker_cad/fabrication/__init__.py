"""Fabrication: thicken patterns into closed solid panels and write STEP/STL kits.

Importing this package is light; manifold3d, OCP and trimesh load when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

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
]

_LAZY = {
    "Panel": "panels",
    "thicken_pattern": "panels",
    "default_gap": "panels",
    "write_step": "step",
    "read_step_solids": "step",
    "panel_solid": "step",
    "write_stl": "stl",
    "panels_mesh": "stl",
    "build_manifest": "manifest",
    "write_manifest": "manifest",
    "write_kit": "kit",
    "KitResult": "kit",
    "KIT_FILES": "kit",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'checker_cad.fabrication' has no attribute {name!r}")
    return getattr(importlib.import_module(f"checker_cad.fabrication.{module}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

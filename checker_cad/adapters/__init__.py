"""Adapters between checker_cad's numpy core and CAD kernels (build123d, cadquery, OCP).

Importing this package is light: the CAD libraries are imported only when a function that
needs them is first used (attribute access loads the submodule lazily).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "facade_surface",
    "as_topods_face",
    "SurfaceEvaluator",
    "uv_grid_mesh",
    "UVGridInfo",
    "surface_normals",
    "arc_length_parameters",
]

_LAZY = {
    "facade_surface": "checker_cad.adapters.build123d_surface",
    "as_topods_face": "checker_cad.adapters.build123d_surface",
    "SurfaceEvaluator": "checker_cad.adapters.build123d_surface",
    "uv_grid_mesh": "checker_cad.adapters.uvgrid",
    "UVGridInfo": "checker_cad.adapters.uvgrid",
    "surface_normals": "checker_cad.adapters.uvgrid",
    "arc_length_parameters": "checker_cad.adapters.uvgrid",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'checker_cad.adapters' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

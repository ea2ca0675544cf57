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
    "load_input",
    "gmsh_quad_mesh",
    "remesh_triangles",
    "BrepProjector",
    "MeshProjector",
    "panels_compound",
    "CheckerboardPanels",
    "checkerboard_assembly",
    "register_cadquery_plugin",
    "lift_pattern",
    "rhombic_grid",
]

_LAZY = {
    "facade_surface": "checker_cad.adapters.build123d_surface",
    "as_topods_face": "checker_cad.adapters.build123d_surface",
    "SurfaceEvaluator": "checker_cad.adapters.build123d_surface",
    "uv_grid_mesh": "checker_cad.adapters.uvgrid",
    "UVGridInfo": "checker_cad.adapters.uvgrid",
    "surface_normals": "checker_cad.adapters.uvgrid",
    "arc_length_parameters": "checker_cad.adapters.uvgrid",
    "load_input": "checker_cad.adapters.inputs",
    "gmsh_quad_mesh": "checker_cad.adapters.gmsh_quad",
    "remesh_triangles": "checker_cad.adapters.trimesh_remesh",
    "BrepProjector": "checker_cad.adapters.projector",
    "MeshProjector": "checker_cad.adapters.mesh_projector",
    "panels_compound": "checker_cad.adapters.build123d_objects",
    "CheckerboardPanels": "checker_cad.adapters.build123d_objects",
    "checkerboard_assembly": "checker_cad.adapters.cadquery_plugin",
    "register_cadquery_plugin": "checker_cad.adapters.cadquery_plugin:register",
    "lift_pattern": "checker_cad.adapters.lift",
    "rhombic_grid": "checker_cad.adapters.lift",
}


def __getattr__(name: str) -> Any:
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'checker_cad.adapters' has no attribute {name!r}")
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr or name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

"""Adapters between checker_cad's numpy core and CAD kernels (build123d, cadquery, OCP).

Importing this package is light: the CAD libraries are imported only when a function that
needs them is first used (attribute access loads the submodule lazily).

Adapters import neither :mod:`checker_cad.pipeline` nor :mod:`checker_cad.cad`: the CAD
objects that run the pipeline (``CheckerboardPanels``, the cadquery plugin) are in
:mod:`checker_cad.cad`.
"""

from __future__ import annotations

from checker_cad._lazy import lazy_exports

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
    "lift_pattern": "checker_cad.adapters.lift",
    "rhombic_grid": "checker_cad.adapters.lift",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)

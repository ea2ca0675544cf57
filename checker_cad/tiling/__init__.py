"""2D rhombic tiling (paper Section 5): exact lattice, boundaries, placements, CP-SAT model.

Public names are loaded lazily (PEP 562), so ``import checker_cad.tiling`` imports neither
OR-Tools nor scipy; OR-Tools is imported inside :mod:`checker_cad.tiling.model` functions.

>>> from checker_cad.tiling import tile, shape_boundary          # doctest: +SKIP
>>> tile(shape_boundary("12gon:4"), symmetry="rot4").stats.tiles  # doctest: +SKIP
240
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> defining module (tiler engineer: solve/result/...; boundary engineer: boundary/...)
_EXPORTS: dict[str, str] = {
    # tiler core
    "tile": "checker_cad.tiling.solve",
    "tile_solutions": "checker_cad.tiling.solve",
    "TilingParams": "checker_cad.tiling.model",
    "TilingSpec": "checker_cad.tiling.constraints",
    "Constraint": "checker_cad.tiling.constraints",
    "CONSTRAINTS": "checker_cad.tiling.constraints",
    "TilingResult": "checker_cad.tiling.result",
    "TilingStats": "checker_cad.tiling.result",
    "check_cover": "checker_cad.tiling.result",
    "enumerate_placements": "checker_cad.tiling.placements",
    "Placements": "checker_cad.tiling.placements",
    "build_model": "checker_cad.tiling.model",
    "resolve_symmetry": "checker_cad.tiling.symmetry",
    "parse_symmetry": "checker_cad.tiling.symmetry",
    "Isometry": "checker_cad.tiling.symmetry",
    "zonogon_tiling": "checker_cad.tiling.warmstart",
    "write_tiling_json": "checker_cad.tiling.tiling_json",
    "read_tiling_json": "checker_cad.tiling.tiling_json",
    "enumerate_tilings": "checker_cad.tiling.enumerate",
    "DIRECTIONS_4D": "checker_cad.tiling.lattice",
    "to_xy": "checker_cad.tiling.lattice",
    "to_p2": "checker_cad.tiling.lattice",
    # boundaries (boundary engineer)
    "Boundary": "checker_cad.tiling.boundary",
    "Hole": "checker_cad.tiling.boundary",
    "parse_dirs": "checker_cad.tiling.boundary",
    "format_dirs": "checker_cad.tiling.boundary",
    "parse_hole": "checker_cad.tiling.boundary",
    "validate_loop": "checker_cad.tiling.boundary",
    "shape_boundary": "checker_cad.tiling.shapes",
    "outline_boundary": "checker_cad.tiling.outline",
    "edit_boundary": "checker_cad.tiling.edit",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'checker_cad.tiling' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))

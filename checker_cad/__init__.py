"""checker_cad: checkerboard patterns with black rectangles, for CAD and fabrication.

The top-level namespace holds the pure numpy/scipy core; CAD adapters, the optimizer and
the tiler live in sub-packages imported on demand (``checker_cad.solve``,
``checker_cad.tiling``, ``checker_cad.adapters``, ``checker_cad.fabrication``, and the CAD
objects in ``checker_cad.cad``).
``import checker_cad`` imports nothing heavy: the names below load on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module that defines it; loaded on first use (PEP 562), so that
#: ``import checker_cad`` (and ``checker-cad --help``) imports neither numpy nor scipy
_LAZY: dict[str, str] = {
    "errors": "checker_cad.errors",
    "read_obj": "checker_cad.io.obj",
    "write_obj": "checker_cad.io.obj",
    "read_pattern_json": "checker_cad.io.pattern_json",
    "write_pattern_json": "checker_cad.io.pattern_json",
    "DiagonalMesh": "checker_cad.mesh",
    "Pattern": "checker_cad.mesh",
    "PatternMetrics": "checker_cad.mesh",
    "QuadMesh": "checker_cad.mesh",
    "checkerboard_pattern": "checker_cad.mesh",
    "diagonal_meshes": "checker_cad.mesh",
    "pattern_metrics": "checker_cad.mesh",
    "checkerboard": "checker_cad.pipeline",
}

__all__ = ["__version__", *_LAZY]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from checker_cad import errors
    from checker_cad.io.obj import read_obj, write_obj
    from checker_cad.io.pattern_json import read_pattern_json, write_pattern_json
    from checker_cad.mesh import (DiagonalMesh, Pattern, PatternMetrics, QuadMesh,
                                  checkerboard_pattern, diagonal_meshes, pattern_metrics)
    from checker_cad.pipeline import checkerboard


def __getattr__(name: str) -> Any:
    """Load a public name from its module on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'checker_cad' has no attribute {name!r}")
    mod = importlib.import_module(module)
    value = mod if module.endswith("." + name) else getattr(mod, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

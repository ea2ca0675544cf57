"""checker_cad: checkerboard patterns with black rectangles, for CAD and fabrication.

The top-level namespace holds the pure numpy/scipy core; CAD adapters, the optimizer and
the tiler live in sub-packages imported on demand (``checker_cad.solve``,
``checker_cad.tiling``, ``checker_cad.adapters``, ``checker_cad.fabrication``, and the CAD
objects in ``checker_cad.cad``).
``import checker_cad`` never imports build123d, cadquery, OCP, gmsh or ortools.
"""

from checker_cad import errors
from checker_cad.io.obj import read_obj, write_obj
from checker_cad.io.pattern_json import read_pattern_json, write_pattern_json
from checker_cad.mesh import (
    DiagonalMesh,
    Pattern,
    PatternMetrics,
    QuadMesh,
    checkerboard_pattern,
    diagonal_meshes,
    pattern_metrics,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "errors",
    "QuadMesh",
    "DiagonalMesh",
    "diagonal_meshes",
    "Pattern",
    "checkerboard_pattern",
    "PatternMetrics",
    "pattern_metrics",
    "read_obj",
    "write_obj",
    "read_pattern_json",
    "write_pattern_json",
    "checkerboard",
]


def __getattr__(name: str):  # noqa: ANN202 - PEP 562 lazy attribute
    # checker_cad.checkerboard (CAD surface -> panels in one call) needs the CAD stack:
    # load it only when it is used
    if name == "checkerboard":
        from checker_cad.pipeline import checkerboard

        return checkerboard
    raise AttributeError(f"module 'checker_cad' has no attribute {name!r}")

"""The Section 4 optimizer: orthogonal diagonals, aspect ratios, planar white faces.

Pure numpy/scipy; no CAD imports.
"""

from checker_cad.solve.api import IterationInfo, measure, optimize
from checker_cad.solve.inputs import SQRT_RATIOS, random_ratios
from checker_cad.solve.projector import PolylineProjector, TriangleMeshProjector
from checker_cad.solve.registry import TERMS, UnknownTermError, register_term
from checker_cad.solve.result import STATUS_MESSAGES, OptimizeResult, Status

__all__ = [
    "optimize",
    "measure",
    "TERMS",
    "register_term",
    "UnknownTermError",
    "OptimizeResult",
    "IterationInfo",
    "Status",
    "STATUS_MESSAGES",
    "random_ratios",
    "SQRT_RATIOS",
    "TriangleMeshProjector",
    "PolylineProjector",
]

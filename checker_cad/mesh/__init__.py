"""The pure numpy/scipy geometry core: quad meshes, diagonal meshes, patterns, metrics.

Imports no CAD library.
"""

from checker_cad.mesh.curvature import FaceCurvature, diagonal_principal_angle, face_curvature
from checker_cad.mesh.diagonal import DiagonalMesh, diagonal_meshes
from checker_cad.mesh.geometry import (
    diagonal_abs_cos,
    face_diagonals,
    mean_edge_length,
    per_face_normals,
    per_vertex_normals,
    quad_areas,
)
from checker_cad.mesh.metrics import (
    PatternMetrics,
    black_angle_deviation,
    black_aspect_ratio,
    black_corner_angles,
    diagonal_angle_error_deg,
    pattern_metrics,
    white_planarity,
)
from checker_cad.mesh.pattern import Pattern, checkerboard_pattern
from checker_cad.mesh.quadmesh import QuadMesh, validate_quads
from checker_cad.mesh.topology import (
    EdgeTopology,
    VertexRings,
    boundary_loops,
    edge_topology,
    two_coloring,
    vertex_rings,
)


__all__ = [
    "QuadMesh",
    "validate_quads",
    "EdgeTopology",
    "VertexRings",
    "edge_topology",
    "vertex_rings",
    "boundary_loops",
    "two_coloring",
    "DiagonalMesh",
    "diagonal_meshes",
    "Pattern",
    "checkerboard_pattern",
    "PatternMetrics",
    "pattern_metrics",
    "black_corner_angles",
    "black_angle_deviation",
    "black_aspect_ratio",
    "white_planarity",
    "diagonal_angle_error_deg",
    "diagonal_abs_cos",
    "face_diagonals",
    "mean_edge_length",
    "per_face_normals",
    "per_vertex_normals",
    "quad_areas",
    "FaceCurvature",
    "face_curvature",
    "diagonal_principal_angle",
]

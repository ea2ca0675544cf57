"""Stage 3 of the pipeline: the checkerboard pattern of a control mesh, its metrics and normals."""

from __future__ import annotations

from typing import Any

import numpy as np

from checker_cad.projection import BrepSurfaceProjector

__all__ = ["MIN_NORMAL_AGREEMENT", "make_pattern", "white_boundary"]

#: a surface normal at a pattern vertex whose cosine with the pattern's own vertex normal is
#: below this (more than about 78 degrees apart, or pointing the other way) is not used for
#: the panels: the pattern's normal is (the surface folds or is degenerate there)
MIN_NORMAL_AGREEMENT = 0.2


def white_boundary(planar: Any, optimizer_kwargs: dict[str, Any]) -> str:
    """The boundary white faces' convention of a run (:func:`checker_cad.mesh.checkerboard_pattern`):
    ``"chord"`` (flat by construction) for a planar run whose E_plan constrains them so
    (``planar_boundary`` "chord", the planar default), else ``"vertex"`` (the exact boundary:
    non-planar runs, ``exact_boundary`` / ``planar_boundary=True``, interior-only E_plan)."""
    pb = optimizer_kwargs.get("planar_boundary", "chord")
    return "chord" if planar and isinstance(pb, str) and pb == "chord" else "vertex"


# ---------------------------------------------------------------------------- stage 3
def make_pattern(mesh: Any, *, lam: float = 0.5, projector: Any = None, boundary: str = "vertex"
                 ) -> tuple[Any, Any, np.ndarray]:
    """Checkerboard pattern of a control mesh, its metrics and normals at its vertices.

    Parameters
    ----------
    mesh : QuadMesh
    lam : float
        The lambda-family parameter (0.5: edge midpoints).
    projector : callable, optional
        ``projector(P) -> (foot, normal)``; normals come from the surface when given, else
        from the mesh's vertex normals interpolated like the pattern points.
    boundary : {"vertex", "chord"}
        The boundary white faces' convention (:func:`white_boundary`).

    Returns
    -------
    pattern : Pattern
    metrics : PatternMetrics
    normals : (p, 3) float64
    """
    from checker_cad.mesh import checkerboard_pattern, pattern_metrics

    pattern = checkerboard_pattern(mesh, lam=lam, boundary=boundary)
    metrics = pattern_metrics(pattern, mesh)
    if projector is not None and not isinstance(projector, BrepSurfaceProjector):
        # a triangle-mesh projector's normals are facet normals: on a coarse input the
        # control mesh's own (smooth) vertex normals are the better panel directions
        projector = None
    if projector is not None:
        _, normals = projector(pattern.vertices)
        # keep the pattern's orientation where the surface normal is ambiguous
        vn = _pattern_vertex_normals(mesh, pattern)
        agree = np.einsum("ij,ij->i", normals, vn)
        if np.mean(agree < 0) > 0.5:
            normals, agree = -normals, -agree
        # where the surface folds or its normal is undefined (a B-spline corner with collinear
        # control points) its normal may point the other way: the pattern's own is used there
        off = agree < MIN_NORMAL_AGREEMENT
        if np.any(off):
            normals = np.array(normals, dtype=np.float64)
            normals[off] = vn[off]
    else:
        normals = _pattern_vertex_normals(mesh, pattern)
    return pattern, metrics, np.asarray(normals, dtype=np.float64)


def _pattern_vertex_normals(mesh: Any, pattern: Any) -> np.ndarray:
    """Normals at pattern vertices: edge points average their edge's two vertex normals."""
    vn = mesh.vertex_normals
    E = mesh.edges
    N = np.zeros_like(pattern.vertices)
    N[pattern.edge_points] = vn[E[:, 0]] + vn[E[:, 1]]
    rest = np.setdiff1d(np.arange(len(N)), pattern.edge_points)
    if len(rest):
        # boundary control vertices follow the edge points: the nearest control vertex
        from scipy.spatial import cKDTree

        _, j = cKDTree(mesh.V).query(pattern.vertices[rest])
        N[rest] = vn[j]
    return N / np.maximum(np.linalg.norm(N, axis=1), 1e-300)[:, None]

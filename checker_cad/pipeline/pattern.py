"""Stage 3 of the pipeline: the checkerboard pattern of a control mesh, its metrics and normals."""

from __future__ import annotations

from typing import Any

import numpy as np

from checker_cad.projection import BrepSurfaceProjector

__all__ = ["MIN_NORMAL_AGREEMENT", "WHITE_BOUNDARIES", "make_pattern", "white_boundary"]

#: a surface normal at a pattern vertex whose cosine with the pattern's own vertex normal is
#: below this (more than about 78 degrees apart, or pointing the other way) is not used for
#: the panels: the pattern's normal is (the surface folds or is degenerate there)
MIN_NORMAL_AGREEMENT = 0.2


#: ``white_boundary`` of a planar run: ``"projected"`` (default) and ``"chord"`` are flat by
#: construction, ``"exact"`` is the old boundary (white faces closed through the boundary
#: vertices, on the boundary curve; non-flat ones fail the run)
WHITE_BOUNDARIES = ("projected", "chord", "exact")


def white_boundary(planar: Any, choice: str, optimizer_kwargs: dict[str, Any]) -> str:
    """The pattern's boundary convention (:func:`checker_cad.mesh.checkerboard_pattern`) for a
    run asking for ``choice`` (one of :data:`WHITE_BOUNDARIES`); ``"exact"`` also sets
    ``planar_boundary=True`` in ``optimizer_kwargs`` (E_plan on the faces closed through the
    vertex).

    Returns
    -------
    str
        ``choice`` (``"projected"`` / ``"chord"``) for a planar run whose E_plan constrains the
        edge-point polygons (``planar_boundary`` "chord", the planar default), else
        ``"vertex"`` (the exact boundary: non-planar runs, ``"exact"``, interior-only E_plan).

    Raises
    ------
    ParameterError
        ``choice`` is not one of :data:`WHITE_BOUNDARIES`.
    """
    from checker_cad.errors import ParameterError

    if choice not in WHITE_BOUNDARIES:
        raise ParameterError(f"white_boundary = {choice!r} must be one of {WHITE_BOUNDARIES}")
    if choice == "exact":
        optimizer_kwargs["planar_boundary"] = True
    pb = optimizer_kwargs.get("planar_boundary", "chord")
    chord_rows = isinstance(pb, str) and pb == "chord"
    return choice if planar and chord_rows and choice != "exact" else "vertex"


# ---------------------------------------------------------------------------- stage 3
def make_pattern(mesh: Any, *, lam: float = 0.5, projector: Any = None, boundary: str = "vertex",
                 corners: Any = None) -> tuple[Any, Any, np.ndarray]:
    """Checkerboard pattern of a control mesh, its metrics and normals at its vertices.

    Parameters
    ----------
    mesh : QuadMesh
    lam : float
        The lambda-family parameter (0.5: edge midpoints).
    projector : callable, optional
        ``projector(P) -> (foot, normal)``; normals come from the surface when given, else
        from the mesh's vertex normals interpolated like the pattern points.
    boundary : {"vertex", "chord", "projected"}
        The boundary white faces' convention (:func:`white_boundary`).
    corners : (k,) int, optional
        With ``"chord"``: the boundary vertices that keep their vertex, as the optimiser's
        E_plan had them (``schedule["chord_corners"]``; default: decided on ``mesh``).

    Returns
    -------
    pattern : Pattern
    metrics : PatternMetrics
    normals : (p, 3) float64
    """
    from dataclasses import replace

    from checker_cad.mesh import checkerboard_pattern, pattern_metrics
    from checker_cad.mesh.pattern import without_flat_whites

    pattern = checkerboard_pattern(mesh, lam=lam, boundary=boundary, corners=corners)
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
    white, wverts = without_flat_whites(pattern.vertices, pattern.white, pattern.white_vertex,
                                        normals)
    if len(white) < len(pattern.white):  # edge-on to the surface (a cylinder's rim vertex)
        pattern = replace(pattern, white=white, white_vertex=wverts)
        metrics = pattern_metrics(pattern, mesh)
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

"""The projector interface: what the optimizer and the pipeline ask of a surface projector.

A projector maps points to their closest points on a surface. The optimizer needs only the
callable ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` (:data:`ProjectorFn`).
The pipeline's surface projectors, :class:`~checker_cad.adapters.projector.BrepProjector`
(a CAD shape) and :class:`~checker_cad.adapters.mesh_projector.MeshProjector` (a triangle
mesh), also give the full :class:`Projection`, distances and projections onto the boundary
curves: :class:`SurfaceProjector`. Projectors onto an exact B-rep also carry its faces (for
exact curvature) and its corners: :class:`BrepSurfaceProjector`.

Pure numpy; imports no CAD library.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["Projection", "ProjectorFn", "SurfaceProjector", "BrepSurfaceProjector",
           "boundary_curve_slide", "boundary_reference"]

#: ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))``, the optimizer's reference callable
ProjectorFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Projection:
    """Result of projecting ``k`` points.

    Attributes
    ----------
    foot : (k, 3) float64
        Closest points found on the surface (or curve).
    normal : (k, 3) float64
        Unit surface normals at the foot points (outward for solids, the face orientation
        otherwise).
    index : (k,) int64
        Face (or boundary-curve) index of each foot point.
    param : (k, 2) float64
        (u, v) of the foot on its face; for curves ``(t, nan)``.
    distance : (k,) float64
        ``|P - foot|``.
    """

    foot: np.ndarray
    normal: np.ndarray
    index: np.ndarray
    param: np.ndarray
    distance: np.ndarray


@runtime_checkable
class SurfaceProjector(Protocol):
    """Closest points on a surface and on its boundary (or sharp feature) curves.

    Attributes
    ----------
    bbox_diagonal : float
        Diagonal of the surface's bounding box (the scale of relative tolerances).
    curves : sequence
        Boundary and sharp feature curves (empty for a closed, smooth surface).
    """

    bbox_diagonal: float
    curves: Sequence[Any]

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def project(self, P: np.ndarray, **options: Any) -> Projection: ...

    def project_to_boundary(self, P: np.ndarray) -> Projection: ...

    def distance(self, P: np.ndarray) -> np.ndarray: ...

    def reference_for(
        self, boundary_mask: np.ndarray | None, V0: np.ndarray | None = None, *, tol: float = 1e-6
    ) -> ProjectorFn: ...


@runtime_checkable
class BrepSurfaceProjector(SurfaceProjector, Protocol):
    """A :class:`SurfaceProjector` onto an exact B-rep.

    Attributes
    ----------
    faces : sequence
        One face model per B-rep face (``faces[i].adaptor`` is its OCP surface adaptor).
    corners : (c, 3) float64
        End points of the boundary and sharp feature curves.
    """

    faces: Sequence[Any]
    corners: np.ndarray


def boundary_reference(
    projector: SurfaceProjector,
    boundary_mask: np.ndarray | None,
    V0: np.ndarray | None = None,
    *,
    tol: float = 1e-6,
) -> ProjectorFn:
    """A projector callable that sends the mesh's boundary vertices to boundary curves.

    Parameters
    ----------
    projector : SurfaceProjector
    boundary_mask : (n,) bool or None
        Boundary vertices of the control mesh. When the callable receives ``n`` points
        (all vertices, in order), those rows are projected onto the boundary curves. With
        fewer points (the optimizer passes only the vertices that move: with fixed
        vertices, e.g. the shape's corners) every point goes to the surface; the pipeline
        then puts the curve vertices onto their curves in its snap round. (Passing the
        vertex indices and pulling to the curves during the run was tried: on the dome
        example the first run ended 1.35e-2 x bbox off the surface and its snap round
        stalled, so it is not done.)
    V0 : (n, 3) float64, optional
        The initial vertices: then every vertex within ``tol x`` the bounding-box diagonal
        of a boundary or sharp feature curve is kept on the curves (``boundary_mask`` is
        not needed; a zig-zag mesh boundary off the curves stays free).
    tol : float

    Returns
    -------
    ProjectorFn
        With the attribute ``on_curve``, the (n,) bool rows kept on the curves.
    """
    if V0 is not None and projector.curves:
        # every vertex that starts on a boundary or sharp feature curve stays on one
        V0 = np.asarray(V0, dtype=np.float64)
        mask = projector.project_to_boundary(V0).distance <= tol * projector.bbox_diagonal
    elif boundary_mask is not None and projector.curves:
        mask = np.asarray(boundary_mask, dtype=bool).copy()
    else:
        mask = np.zeros(0, dtype=bool)

    state: dict[str, Projection] = {}

    def reference(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = np.asarray(P, dtype=np.float64)
        pr = projector.project(P, start=state.get("last"), exact=False)
        state["last"] = pr
        foot, normal = pr.foot.copy(), pr.normal.copy()
        if len(P) == len(mask) and np.any(mask):
            b = projector.project_to_boundary(P[mask])
            foot[mask] = b.foot
            # point-to-plane along the offset from the curve acts as point-to-curve
            # (refreshed every step); on the curve itself the surface normal is used
            off = P[mask] - b.foot
            length = np.linalg.norm(off, axis=1)
            use = length > 1e-12 * projector.bbox_diagonal
            nb = b.normal.copy()
            nb[use] = off[use] / length[use, None]
            normal[mask] = nb
        return foot, normal

    reference.on_curve = mask  # type: ignore[attr-defined]  # rows kept on the curves
    return reference


#: step of :func:`boundary_curve_slide`'s tangent probes, as a fraction of the bounding-box
#: diagonal (the tangent is then off by about this times the diagonal times the curvature)
TANGENT_PROBE = 1e-6


def boundary_curve_slide(projector: SurfaceProjector) -> Callable[[np.ndarray],
                                                                  tuple[np.ndarray, np.ndarray]]:
    """The optimizer's ``boundary_curve`` callable: feet on the boundary curves and the curves'
    unit tangents there (:class:`checker_cad.solve.residuals.curve.CurveSlideTerm`).

    The tangent at a foot ``f`` is probed: ``f + e`` for the three axis steps ``e`` of
    :data:`TANGENT_PROBE` x the bounding-box diagonal are projected onto the curves, and the
    largest of the three displacements, ``~ (t . e) t``, gives ``t``; any projector with
    :meth:`SurfaceProjector.project_to_boundary` will do.

    Returns
    -------
    callable
        ``P (k, 3) -> (foot (k, 3), unit tangent (k, 3))`` in the projector's units.
    """
    eps = TANGENT_PROBE * float(projector.bbox_diagonal)

    def curve(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        foot = projector.project_to_boundary(P).foot
        k = foot.shape[0]
        probes = (foot[:, None, :] + eps * np.eye(3)[None]).reshape(-1, 3)
        D = (projector.project_to_boundary(probes).foot.reshape(k, 3, 3) - foot[:, None, :])
        best = np.argmax(np.linalg.norm(D, axis=2), axis=1)
        t = D[np.arange(k), best]
        return foot, t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)

    return curve

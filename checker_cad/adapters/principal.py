"""Principal curvature directions of a B-rep at foot points, and how well a control mesh's
diagonals follow them.

Planar white faces need the control mesh's diagonals along the surface's principal curvature
directions (paper Sec. 3.3: the diagonal meshes must be conjugate, and orthogonal conjugate
directions are principal). :func:`diagonal_alignment` measures, per quad, the angle between
its diagonals and the principal directions at the foot point of its centre, and the
*conjugacy defect* ``|II(d1, d2)| h`` that a white face would have if it stayed on the surface.
This is a diagnostic only: it explains why planarity and closeness to the surface conflict.

Curvatures come from OCP's ``BRepLProp_SLProps`` on the face's ``BRepAdaptor_Surface`` (one
call per point; OCP has no batched evaluator). OCP is imported lazily.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from checker_cad.projection import BrepSurfaceProjector

__all__ = ["PrincipalFrames", "AlignmentReport", "principal_frames", "diagonal_alignment"]

#: quads where ``|k1 - k2|`` is below this fraction of the largest ``|k1 - k2|`` on the mesh are
#: near-umbilic: their principal directions are ill-defined and they are left out of the angles
UMBILIC_RTOL = 0.05


@dataclass(frozen=True)
class PrincipalFrames:
    """Principal frames at ``k`` foot points.

    Attributes
    ----------
    foot, normal : (k, 3) float64
    d_max, d_min : (k, 3) float64
        Unit directions of maximal / minimal normal curvature (zero where undefined).
    k_max, k_min : (k,) float64
        The principal curvatures (1 / model unit).
    defined : (k,) bool
        Curvature defined and the point not umbilic (by OCP's own test).
    """

    foot: np.ndarray
    normal: np.ndarray
    d_max: np.ndarray
    d_min: np.ndarray
    k_max: np.ndarray
    k_min: np.ndarray
    defined: np.ndarray


def principal_frames(projector: BrepSurfaceProjector, P: np.ndarray) -> PrincipalFrames:
    """Principal curvature frames of the projector's B-rep at the foot points of ``P``.

    Parameters
    ----------
    projector : BrepProjector
        Its faces (``projector.faces[i].adaptor``) are evaluated at the foot parameters.
    P : (k, 3) float64

    Returns
    -------
    PrincipalFrames

    Raises
    ------
    TypeError
        When ``projector`` is not a B-rep projector (a mesh input has no exact curvature).
    """
    from OCP.BRepLProp import BRepLProp_SLProps
    from OCP.gp import gp_Dir

    if not isinstance(projector, BrepSurfaceProjector):
        raise TypeError(f"principal_frames needs a BrepProjector, got {type(projector).__name__}")
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    pr = projector.project(P)
    k = len(P)
    d_max, d_min = np.zeros((k, 3)), np.zeros((k, 3))
    k_max, k_min = np.zeros(k), np.zeros(k)
    defined = np.zeros(k, dtype=bool)
    dx, dn = gp_Dir(), gp_Dir()
    res = 1e-9 * max(float(projector.bbox_diagonal), 1.0)
    for f in np.unique(pr.index):
        rows = np.flatnonzero(pr.index == f)
        props = BRepLProp_SLProps(projector.faces[int(f)].adaptor, 2, res)
        for i in rows.tolist():
            props.SetParameters(float(pr.param[i, 0]), float(pr.param[i, 1]))
            if not props.IsCurvatureDefined():
                continue
            k_max[i], k_min[i] = props.MaxCurvature(), props.MinCurvature()
            if props.IsUmbilic():
                continue
            props.CurvatureDirections(dx, dn)
            d_max[i] = dx.X(), dx.Y(), dx.Z()
            d_min[i] = dn.X(), dn.Y(), dn.Z()
            defined[i] = True
    return PrincipalFrames(pr.foot, pr.normal, d_max, d_min, k_max, k_min, defined)


@dataclass(frozen=True)
class AlignmentReport:
    """How far a control mesh's diagonals are from the principal directions.

    Attributes
    ----------
    angle_deg : (m,) float64
        Per quad, the angle in [0, 45] degrees between the cross of its (tangential) diagonals and the principal frame at the foot of its centre: 0 when the diagonals lie
        along the principal directions, 45 when they bisect them. NaN on near-umbilic quads.
    conjugacy_defect : (m,) float64
        Per quad, ``|II(t1, t2)| h`` with unit tangential diagonal directions ``t1, t2``,
        the second fundamental form ``II`` and the mean edge length ``h``: the first-order
        non-planarity (divided by the mean edge length, like the optimizer's planarity) that the
        white faces near this quad would have if the mesh stayed on the surface. Zero for
        diagonals along principal (or, generally, conjugate) directions.
    umbilic : (m,) bool
        Near-umbilic quads (``|k1 - k2| < UMBILIC_RTOL x`` its maximum), left out of the angles.
    """

    angle_deg: np.ndarray
    conjugacy_defect: np.ndarray
    umbilic: np.ndarray

    def summary(self) -> dict[str, float]:
        """JSON-ready figures: angle max / mean / 95th percentile (non-umbilic quads), the
        fraction of quads more than 10 degrees off, and the conjugacy defect max / mean."""
        a = self.angle_deg[np.isfinite(self.angle_deg)]
        c = self.conjugacy_defect
        return {
            "principal_angle_max_deg": float(a.max()) if a.size else float("nan"),
            "principal_angle_mean_deg": float(a.mean()) if a.size else float("nan"),
            "principal_angle_p95_deg": float(np.percentile(a, 95)) if a.size else float("nan"),
            "fraction_over_10_deg": float(np.mean(a > 10.0)) if a.size else float("nan"),
            "n_umbilic_quads": int(np.count_nonzero(self.umbilic)),
            "conjugacy_defect_max": float(c.max()) if c.size else 0.0,
            "conjugacy_defect_mean": float(c.mean()) if c.size else 0.0,
        }


def diagonal_alignment(V: np.ndarray, F: np.ndarray, projector: Any) -> AlignmentReport:
    """Angle between a quad mesh's diagonals and the surface's principal directions.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64
    projector : BrepProjector

    Returns
    -------
    AlignmentReport

    Notes
    -----
    With unit tangential diagonals ``t1, t2`` at angles ``a1, a2`` to ``d_max``, the cross term
    of the second fundamental form is ``II(t1, t2) = k1 cos a1 cos a2 + k2 sin a1 sin a2``; for
    orthogonal diagonals it is ``(k1 - k2) sin(2 a1) / 2``, so the defect vanishes exactly when
    the diagonals follow the principal directions. The angle is that of the cross the two diagonals
    span (the mean of ``exp(4 i a)``), folded into [0, 45] degrees.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    Q = V[F]
    fr = principal_frames(projector, Q.mean(axis=1))
    n = fr.normal
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]

    def tangential_unit(d: np.ndarray) -> np.ndarray:
        t = d - np.einsum("ij,ij->i", d, n)[:, None] * n
        return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)

    t1, t2 = tangential_unit(d1), tangential_unit(d2)
    e1 = fr.d_max
    e2 = np.cross(n, e1)  # the minimal direction, right-handed with the normal
    c1, s1 = np.einsum("ij,ij->i", t1, e1), np.einsum("ij,ij->i", t1, e2)
    c2, s2 = np.einsum("ij,ij->i", t2, e1), np.einsum("ij,ij->i", t2, e2)
    # the diagonals as a cross (4-fold symmetric): mean of exp(4 i a) over the two of them
    z = np.exp(4j * np.arctan2(s1, c1)) + np.exp(4j * np.arctan2(s2, c2))
    off = np.mod(np.angle(z) / 4.0, 0.5 * np.pi)
    ang = np.degrees(np.minimum(off, 0.5 * np.pi - off))
    # II(t1, t2) in the principal frame (II(e1, e1) = k_max, II(e2, e2) = k_min, cross 0)
    II = fr.k_max * c1 * c2 + fr.k_min * s1 * s2
    edges = np.concatenate([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 1], Q[:, 3] - Q[:, 2], Q[:, 0] - Q[:, 3]])
    h = float(np.linalg.norm(edges, axis=1).mean())
    gap = np.abs(fr.k_max - fr.k_min)
    umbilic = ~fr.defined | (gap < UMBILIC_RTOL * max(float(gap.max(initial=0.0)), 1e-300))
    ang = np.where(umbilic, np.nan, ang)
    return AlignmentReport(angle_deg=ang, conjugacy_defect=np.abs(II) * h, umbilic=umbilic)

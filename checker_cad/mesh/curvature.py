"""Discrete principal curvature directions of a quad mesh, and how well its diagonals follow
them.

Planar white faces need the control mesh's diagonal meshes to be principal meshes (paper
Sec. 3.3: PQ diagonal meshes discretise a conjugate net, and the only orthogonal conjugate nets
are the principal curvature lines). :func:`diagonal_principal_angle` measures, per quad, how
far its diagonals are from the principal directions of the surface the mesh represents: the
diagnostic behind "planarity and staying on the surface conflict here". This is the mesh
counterpart of :mod:`checker_cad.adapters.principal`, which evaluates a B-rep.

The shape operator of each quad is fitted to the change of the (area-weighted) vertex normals
along its four edges and two diagonals, in the quad's tangent frame, by least squares
(the per-face estimate of Rusinkiewicz, "Estimating curvatures and their derivatives on
triangle meshes", 2004, here on quads). Vectorised over the quads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.geometry import face_diagonals, per_face_normals, per_vertex_normals

__all__ = ["FaceCurvature", "face_curvature", "diagonal_principal_angle", "UMBILIC_RTOL",
           "FLAT_ATOL", "FLAT_RTOL"]

#: quads whose ``|k1 - k2|`` is below this fraction of ``|k1| + |k2|`` are near-umbilic: their
#: principal directions are ill-defined (a sphere's are noise)
UMBILIC_RTOL = 0.05
#: quads whose ``|k1 - k2|`` times the mesh's mean edge length is below this are flat
FLAT_ATOL = 1e-8
#: ... and so are those below this fraction of the mesh's 90th percentile of ``|k1 - k2|``
FLAT_RTOL = 1e-3


@dataclass(frozen=True)
class FaceCurvature:
    """Per-quad principal curvatures and directions.

    Attributes
    ----------
    d_max, d_min : (m, 3) float64
        Unit tangent directions of the larger / smaller principal curvature.
    k_max, k_min : (m,) float64
        Principal curvatures (1 / model unit; the sign follows the vertex normals' side).
    normal : (m, 3) float64
        The quads' unit normals (the tangent frame's).
    defined : (m,) bool
        Non-degenerate quad, not near-umbilic and not flat (see :data:`UMBILIC_RTOL`,
        :data:`FLAT_ATOL`, :data:`FLAT_RTOL`).
    """

    d_max: NDArray[np.float64]
    d_min: NDArray[np.float64]
    k_max: NDArray[np.float64]
    k_min: NDArray[np.float64]
    normal: NDArray[np.float64]
    defined: NDArray[np.bool_]


def face_curvature(V: NDArray[np.float64], F: NDArray[np.int64]) -> FaceCurvature:
    """Principal curvatures and directions of every quad.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64

    Returns
    -------
    FaceCurvature
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    m = F.shape[0]
    Nv = per_vertex_normals(V, F)
    n = per_face_normals(V, F)
    d1, _ = face_diagonals(V, F)
    u = d1 - np.einsum("ij,ij->i", d1, n)[:, None] * n
    lu = np.linalg.norm(u, axis=1, keepdims=True)
    u = np.divide(u, lu, out=np.zeros_like(u), where=lu > 0)
    w = np.cross(n, u)
    # the six vertex pairs of a quad: four edges and two diagonals
    a = F[:, [0, 1, 2, 3, 0, 1]]
    b = F[:, [1, 2, 3, 0, 2, 3]]
    e = V[b] - V[a]  # (m, 6, 3)
    dn = Nv[b] - Nv[a]
    eu, ew = np.einsum("mkj,mj->mk", e, u), np.einsum("mkj,mj->mk", e, w)
    nu, nw = np.einsum("mkj,mj->mk", dn, u), np.einsum("mkj,mj->mk", dn, w)
    # dn = S e with S = [[p, q], [q, r]]: rows [eu, ew, 0] -> nu and [0, eu, ew] -> nw; their
    # normal equations in closed form
    suu, suw, sww = (eu * eu).sum(1), (eu * ew).sum(1), (ew * ew).sum(1)
    AtA = np.zeros((m, 3, 3))
    AtA[:, 0, 0], AtA[:, 1, 1], AtA[:, 2, 2] = suu, suu + sww, sww
    AtA[:, 0, 1] = AtA[:, 1, 0] = AtA[:, 1, 2] = AtA[:, 2, 1] = suw
    Atb = np.stack([(eu * nu).sum(1), (ew * nu + eu * nw).sum(1), (ew * nw).sum(1)], axis=1)
    scale = 2.0 * (suu + sww)
    ok = (scale > 0) & (lu[:, 0] > 0)
    AtA[~ok] = np.eye(3)
    AtA += (1e-12 * np.where(ok, scale, 1.0))[:, None, None] * np.eye(3)
    p, q, r = np.linalg.solve(AtA, Atb[..., None])[..., 0].T
    half = 0.5 * (p - r)
    rad = np.hypot(half, q)
    mean = 0.5 * (p + r)
    k1, k2 = mean + rad, mean - rad  # eigenvalues of S, k1 >= k2
    theta = 0.5 * np.arctan2(2.0 * q, p - r)  # direction of the eigenvalue k1 in (u, w)
    t1 = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * w
    t2 = np.cross(n, t1)
    # "larger curvature" by magnitude (the sign of S depends on the normals' side)
    swap = np.abs(k2) > np.abs(k1)
    d_max = np.where(swap[:, None], t2, t1)
    d_min = np.where(swap[:, None], t1, t2)
    k_max = np.where(swap, k2, k1)
    k_min = np.where(swap, k1, k2)
    spread = np.abs(k1 - k2)
    ref = float(np.percentile(spread[ok], 90)) if ok.any() else 0.0
    edge = float(np.linalg.norm(e[:, :4], axis=2).mean()) if m else 0.0
    defined = (ok & (spread > UMBILIC_RTOL * (np.abs(k1) + np.abs(k2)))
               & (spread * edge > FLAT_ATOL) & (spread > FLAT_RTOL * ref))
    return FaceCurvature(d_max=d_max, d_min=d_min, k_max=k_max, k_min=k_min, normal=n,
                         defined=defined)


def diagonal_principal_angle(V: NDArray[np.float64], F: NDArray[np.int64],
                             curvature: FaceCurvature | None = None) -> NDArray[np.float64]:
    """Angle of each quad's diagonals from the principal directions, in degrees.

    For each diagonal, the angle (in the quad's tangent plane) to the nearer of the two
    principal directions, in ``[0, 45]``; per quad the larger of its two diagonals' angles.
    0 means the diagonals follow the curvature lines, as planar white faces with orthogonal
    diagonals require; 45 is as far off as they can be.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64
    curvature : FaceCurvature, optional
        Of the same mesh (computed if not given); principal directions may come from another
        source, e.g. the reference surface.

    Returns
    -------
    angle : (m,) float64
        NaN where the principal directions are undefined (``curvature.defined`` False).
    """
    c = face_curvature(V, F) if curvature is None else curvature
    out = np.zeros(F.shape[0])
    for d in face_diagonals(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)):
        x = np.einsum("ij,ij->i", d, c.d_max)
        y = np.einsum("ij,ij->i", d, c.d_min)
        ang = np.degrees(np.arctan2(np.abs(y), np.abs(x)))  # [0, 90] from d_max
        out = np.maximum(out, np.minimum(ang, 90.0 - ang))
    return np.where(c.defined, out, np.nan)

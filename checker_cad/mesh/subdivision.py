"""Catmull-Clark subdivision of closed quad meshes (vectorised).

One step turns every quad into four and keeps every face a quad; the new mesh's vertices are
2-colourable (edge points against vertex and face points), so its diagonal meshes D1, D2 exist
on any input, also on surfaces of higher genus.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import MeshFormatError
from checker_cad.mesh.topology import edge_topology

__all__ = ["catmull_clark"]


def catmull_clark(V: NDArray[np.float64], F: NDArray[np.int64], steps: int = 1
                  ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Subdivide a closed quad mesh ``steps`` times with the Catmull-Clark rules.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64
        Closed (no boundary edge), edge-manifold and consistently oriented.
    steps : int
        Number of subdivision steps (each multiplies the face count by 4).

    Returns
    -------
    V2 : (n + E + m, 3) float64
        The moved input vertices, then one edge point per edge, then one face point per face
        (for one step; repeated steps nest).
    F2 : (4 m, 4) int64
        Face ``4 f + k`` is the corner ``k`` of input face ``f``: ``(v_k, e_k, f, e_{k-1})``.

    Raises
    ------
    MeshFormatError
        The mesh has boundary edges (the boundary rules are not implemented).
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    for _ in range(int(steps)):
        V, F = _one_step(V, F)
    return V, F


def _one_step(V: NDArray[np.float64], F: NDArray[np.int64]
              ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    n, m = len(V), len(F)
    topo = edge_topology(F, n)
    if np.any(topo.boundary_edge_mask):
        raise MeshFormatError(f"Catmull-Clark needs a closed mesh; {int(topo.boundary_edge_mask.sum())} "
                              "boundary edges found")
    face_pt = V[F].mean(axis=1)  # (m, 3)
    e = topo.edges
    edge_mid = 0.5 * (V[e[:, 0]] + V[e[:, 1]])  # (E, 3)
    edge_pt = 0.5 * (edge_mid + 0.5 * (face_pt[topo.edge_faces[:, 0]] + face_pt[topo.edge_faces[:, 1]]))
    valence = np.bincount(e.ravel(), minlength=n).astype(np.float64)
    q = np.zeros((n, 3))
    np.add.at(q, F.ravel(), np.repeat(face_pt, 4, axis=0))
    q /= np.bincount(F.ravel(), minlength=n)[:, None]
    r = np.zeros((n, 3))
    np.add.at(r, e[:, 0], edge_mid)
    np.add.at(r, e[:, 1], edge_mid)
    r /= valence[:, None]
    k = valence[:, None]
    moved = (q + 2.0 * r + (k - 3.0) * V) / k
    V2 = np.concatenate([moved, edge_pt, face_pt])
    fe = topo.face_edges + n  # (m, 4): edge k runs from corner k to corner k+1
    fp = np.arange(m, dtype=np.int64) + n + len(e)
    F2 = np.stack([F, fe, np.repeat(fp[:, None], 4, axis=1), np.roll(fe, 1, axis=1)], axis=2)
    return V2, F2.reshape(-1, 4)

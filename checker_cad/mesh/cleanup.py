"""Quad-mesh clean-up after meshing: weld close vertices, orient faces, remove valence-2 vertices.

Pure numpy/scipy, shared by every mesher (gmsh, Instant Meshes) and the mesh-file reader.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["merge_close_vertices", "remove_valence2", "orient_quads", "orient_like"]


def merge_close_vertices(
    V: np.ndarray, F: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Weld vertices closer than ``tol`` and drop unreferenced ones.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, k) int64
    tol : float

    Returns
    -------
    V2 : (n2, 3) float64
    F2 : (m, k) int64
    """
    n = len(V)
    pairs = cKDTree(V).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, label = connected_components(g, directed=False)
        # representative = first vertex of each cluster
        first = np.full(label.max() + 1, n, dtype=np.int64)
        np.minimum.at(first, label, np.arange(n))
        rep = first[label]
    else:
        rep = np.arange(n)
    F = rep[F]
    used = np.unique(F)
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[used].copy(), remap[F]


def remove_valence2(F: np.ndarray, n_vertices: int, *, max_passes: int = 10) -> tuple[np.ndarray, int]:
    """Merge the two quads around every interior vertex of valence 2.

    Such a vertex would give a two-sided (degenerate) white face. Quads ``[v, a, x, b]`` and
    ``[v, b, y, a]`` become ``[a, x, b, y]``; ``v`` is left unreferenced. The quads must be
    consistently oriented.

    Parameters
    ----------
    F : (m, 4) int64
    n_vertices : int

    Returns
    -------
    F2 : (m - k, 4) int64
    k : int
        Number of vertices removed.
    """
    removed = 0
    F = np.asarray(F, dtype=np.int64)
    for _ in range(max_passes):
        n_faces_at = np.bincount(F.ravel(), minlength=n_vertices)
        tail, head = F.reshape(-1), np.roll(F, -1, axis=1).reshape(-1)
        key = np.minimum(tail, head) * np.int64(n_vertices) + np.maximum(tail, head)
        uniq, counts = np.unique(key, return_counts=True)
        on_boundary = np.zeros(n_vertices, dtype=bool)
        b = uniq[counts == 1]
        on_boundary[b // n_vertices] = True
        on_boundary[b % n_vertices] = True
        bad = np.flatnonzero((n_faces_at == 2) & ~on_boundary)
        if len(bad) == 0:
            break
        drop: set[int] = set()
        new_faces = []
        used: set[int] = set()
        for v in bad.tolist():  # rare defects, not every vertex
            fs = np.flatnonzero(np.any(F == v, axis=1))
            if len(fs) != 2 or used.intersection(fs.tolist()):
                continue
            q1 = np.roll(F[fs[0]], -int(np.flatnonzero(F[fs[0]] == v)[0]))  # [v, a, x, b]
            q2 = np.roll(F[fs[1]], -int(np.flatnonzero(F[fs[1]] == v)[0]))  # [v, b, y, a]
            if q1[1] != q2[3] or q1[3] != q2[1]:
                continue
            quad = [q1[1], q1[2], q1[3], q2[2]]
            if len(set(quad)) != 4:
                continue
            new_faces.append(quad)
            drop.update(fs.tolist())
            used.update(fs.tolist())
            removed += 1
        if not new_faces:
            break
        keep = np.setdiff1d(np.arange(len(F)), np.fromiter(drop, dtype=np.int64))
        F = np.concatenate([F[keep], np.asarray(new_faces, dtype=np.int64)])
    return F, removed


def orient_quads(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, bool]:
    """Flip faces so that neighbours traverse shared edges in opposite directions.

    Closed components are oriented with outward normals (positive signed volume).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64

    Returns
    -------
    F2 : (m, 4) int64
    orientable : bool
        False if some component is non-orientable (F2 is then only partly consistent).
    """
    m = len(F)
    n = len(V)
    tail = F.reshape(-1)
    head = np.roll(F, -1, axis=1).reshape(-1)
    face = np.repeat(np.arange(m), 4)
    lo, hi = np.minimum(tail, head), np.maximum(tail, head)
    key = lo * np.int64(n) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])  # consecutive half-edges of one edge
    a, b = order[same], order[same + 1]
    fa, fb = face[a], face[b]
    consistent = tail[a] != tail[b]  # opposite directions
    # lifted graph: node f (kept) and f + m (flipped)
    rows = np.concatenate([fa, fa + m, fa, fa + m])
    cols = np.concatenate([fb, fb + m, fb + m, fb])
    keep = np.concatenate([consistent, consistent, ~consistent, ~consistent])
    g = sp.coo_matrix(
        (np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(2 * m, 2 * m)
    )
    _, label = connected_components(g, directed=False)
    orientable = bool(np.all(label[:m] != label[m:]))
    flip = label[:m] > label[m:]
    F2 = F.copy()
    F2[flip] = F2[flip][:, ::-1]
    # outward orientation of closed components
    gf = sp.coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m))
    n_comp, comp = connected_components(gf, directed=False)
    p0, p1, p2, p3 = (V[F2[:, k]] for k in range(4))
    vol = (np.einsum("ij,ij->i", p0, np.cross(p1, p2)) + np.einsum("ij,ij->i", p0, np.cross(p2, p3))) / 6.0
    comp_vol = np.bincount(comp, weights=vol, minlength=n_comp)
    edge_count = np.bincount(np.concatenate([face[a], face[b]]), minlength=m)  # interior edges
    closed_comp = np.bincount(comp, weights=(edge_count == 4), minlength=n_comp) == np.bincount(
        comp, minlength=n_comp
    )
    inward = closed_comp & (comp_vol < 0)
    fl = inward[comp]
    F2[fl] = F2[fl][:, ::-1]
    return F2, orientable


def orient_like(
    mesh: Any, projector: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
) -> Any:
    """Flip all faces if most quad normals disagree with the surface normals.

    Parameters
    ----------
    mesh : QuadMesh
    projector : callable
        ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))``.

    Returns
    -------
    QuadMesh
        ``mesh`` itself, or a copy with every face reversed.
    """
    from checker_cad.mesh.quadmesh import QuadMesh

    c = mesh.V[mesh.F].mean(axis=1)
    _, n = projector(c)
    if np.einsum("ij,ij->i", mesh.face_normals, n).sum() < 0:
        return QuadMesh(mesh.V, mesh.F[:, ::-1].copy())
    return mesh

"""Combinatorics of quad meshes: edges, one-rings, boundary loops, 2-colouring.

Pure numpy/scipy. Faces are ``F (m, 4) int64``; corner ``k`` of face ``f`` is followed by
corner ``(k + 1) % 4`` (counter-clockwise seen from the normal side).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from checker_cad.errors import NonManifoldError, OrientationError

__all__ = [
    "EdgeTopology",
    "VertexRings",
    "edge_topology",
    "vertex_rings",
    "boundary_loops",
    "two_coloring",
    "SurfaceTopology",
    "surface_topology",
    "boundary_edges",
    "boundary_corners",
    "CORNER_DEG",
    "chord_keeps_vertex",
]


@dataclass(frozen=True)
class EdgeTopology:
    """Undirected edges of a quad mesh and their incidences.

    Attributes
    ----------
    edges : (E, 2) int64
        Unique undirected edges, each row sorted ``i < j``, rows sorted lexicographically.
    face_edges : (m, 4) int64
        ``face_edges[f, k]`` is the edge id of ``(F[f, k], F[f, (k + 1) % 4])``.
    edge_faces : (E, 2) int64
        The (at most two) faces of each edge; ``-1`` where there is none.
    boundary_edge_mask : (E,) bool
        Edges with exactly one face.
    """

    edges: NDArray[np.int64]
    face_edges: NDArray[np.int64]
    edge_faces: NDArray[np.int64]
    boundary_edge_mask: NDArray[np.bool_]


def edge_topology(F: NDArray[np.int64], n_vertices: int) -> EdgeTopology:
    """Compute edges and check that the mesh is edge-manifold and consistently oriented.

    Parameters
    ----------
    F : (m, 4) int64
    n_vertices : int

    Returns
    -------
    EdgeTopology

    Raises
    ------
    NonManifoldError
        An edge is used by more than two faces.
    OrientationError
        Two faces traverse a shared edge in the same direction (flip one of them).
    """
    m = F.shape[0]
    tail = F.reshape(-1)
    head = np.roll(F, -1, axis=1).reshape(-1)
    lo = np.minimum(tail, head)
    hi = np.maximum(tail, head)
    key = lo * np.int64(n_vertices) + hi
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    if np.any(counts > 2):
        bad = int(np.flatnonzero(counts > 2)[0])
        faces = np.flatnonzero(inverse == bad) // 4
        i, j = divmod(int(uniq[bad]), n_vertices)
        raise NonManifoldError(
            f"edge ({i}, {j}) is shared by {int(counts[bad])} faces {faces.tolist()}; "
            "a quad mesh edge may have at most two faces (split the mesh there)",
            faces=faces,
            vertices=(i, j),
        )
    # orientation: a shared edge must be traversed once each way
    dkey = tail * np.int64(n_vertices) + head
    _, dcounts = np.unique(dkey, return_counts=True)
    if np.any(dcounts > 1):
        dup = np.unique(dkey, return_inverse=True)[1]
        bad_he = np.flatnonzero(np.bincount(dup)[dup] > 1)
        faces = np.unique(bad_he // 4)[:2]
        i, j = int(tail[bad_he[0]]), int(head[bad_he[0]])
        raise OrientationError(
            f"faces {faces.tolist()} both traverse edge {i}->{j} in the same direction; "
            "orient all faces consistently (reverse the vertex order of one of them)",
            faces=faces,
            vertices=(i, j),
        )
    E = uniq.shape[0]
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1).astype(np.int64)
    face_edges = inverse.reshape(m, 4).astype(np.int64)
    face_of_he = np.repeat(np.arange(m, dtype=np.int64), 4)
    order = np.argsort(inverse, kind="stable")
    edge_faces = np.full((E, 2), -1, dtype=np.int64)
    sorted_inv = inverse[order]
    first = np.ones(order.shape[0], dtype=bool)
    first[1:] = sorted_inv[1:] != sorted_inv[:-1]
    edge_faces[sorted_inv[first], 0] = face_of_he[order[first]]
    edge_faces[sorted_inv[~first], 1] = face_of_he[order[~first]]
    return EdgeTopology(edges, face_edges, edge_faces, counts == 1)


@dataclass(frozen=True)
class VertexRings:
    """Ordered one-rings of all vertices, in the flattened ``offsets``/``neighbors`` layout.

    The neighbours of vertex ``i`` are ``neighbors[offsets[i]:offsets[i + 1]]`` in
    counter-clockwise order around ``i`` (seen from the side the faces' normals point to).
    For a boundary vertex the ring is open: it starts and ends with the two boundary neighbours.

    Attributes
    ----------
    offsets : (n + 1,) int64
    neighbors : (offsets[-1],) int64
    closed : (n,) bool
        True for interior vertices (closed ring).
    """

    offsets: NDArray[np.int64]
    neighbors: NDArray[np.int64]
    closed: NDArray[np.bool_]

    def ring(self, i: int) -> NDArray[np.int64]:
        """Neighbours of vertex ``i``, counter-clockwise."""
        return self.neighbors[self.offsets[i] : self.offsets[i + 1]]

    @property
    def degree(self) -> NDArray[np.int64]:
        """(n,) int64 number of ring neighbours (the valence)."""
        return np.diff(self.offsets)


def vertex_rings(F: NDArray[np.int64], n_vertices: int) -> VertexRings:
    """Ordered one-rings, computed with vectorised pointer walks over face corners.

    Parameters
    ----------
    F : (m, 4) int64
        Consistently oriented, edge-manifold quads (see :func:`edge_topology`).
    n_vertices : int

    Returns
    -------
    VertexRings

    Raises
    ------
    NonManifoldError
        A vertex has more than one fan of faces (a "bow-tie" vertex).

    Notes
    -----
    At corner ``c`` (vertex ``v`` of face ``f``) let ``a`` be the next and ``b`` the previous
    vertex of ``f``. Turning counter-clockwise around ``v`` goes from edge ``(v, a)`` to edge
    ``(v, b)`` inside ``f``; the next corner around ``v`` is the one whose next vertex is ``b``.
    """
    v = F.reshape(-1)
    a = np.roll(F, -1, axis=1).reshape(-1)
    b = np.roll(F, 1, axis=1).reshape(-1)
    succ = _ccw_successors(v, a, b, np.int64(n_vertices))
    corners, ranks, heads = _walk_fans(v, succ)
    open_vertex = np.zeros(n_vertices, dtype=bool)
    open_vertex[v[heads]] = True
    cv = v[corners]
    counts_per_vertex = np.bincount(v[heads], minlength=n_vertices)
    if np.any(counts_per_vertex > 1):
        bad = int(np.flatnonzero(counts_per_vertex > 1)[0])
        raise NonManifoldError(
            f"vertex {bad} has {int(counts_per_vertex[bad])} separate fans of faces (a "
            "non-manifold vertex); duplicate the vertex for each fan",
            vertices=(bad,),
        )
    srt = np.lexsort((ranks, cv))
    corners = corners[srt]
    cv = cv[srt]
    # each corner contributes its 'a' neighbour; open rings also get the final 'b'
    n_corner_per_v = np.bincount(cv, minlength=n_vertices)
    deg = n_corner_per_v + open_vertex.astype(np.int64)
    offsets = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(deg, out=offsets[1:])
    neighbors = np.zeros(offsets[-1], dtype=np.int64)
    corner_start = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(n_corner_per_v, out=corner_start[1:])
    local = np.arange(corners.shape[0]) - corner_start[cv]
    neighbors[offsets[cv] + local] = a[corners]
    last_corner_idx = corner_start[1:] - 1
    ov = np.flatnonzero(open_vertex)
    neighbors[offsets[ov + 1] - 1] = b[corners[last_corner_idx[ov]]]
    closed = ~open_vertex & (n_corner_per_v > 0)
    return VertexRings(offsets, neighbors, closed)


def _ccw_successors(v: NDArray[np.int64], a: NDArray[np.int64], b: NDArray[np.int64],
                    N: np.int64) -> NDArray[np.int64]:
    """For each of the ``(4m,)`` corners (vertex ``v``, next ``a``, previous ``b``), the
    counter-clockwise successor corner around ``v`` (the one whose next vertex is ``b``), -1
    at a boundary."""
    nc = v.shape[0]
    key_next = v * N + a  # lookup corner by (vertex, next vertex)
    order = np.argsort(key_next)
    sorted_keys = key_next[order]
    want = v * N + b
    pos_c = np.minimum(np.searchsorted(sorted_keys, want), nc - 1)
    return np.where(sorted_keys[pos_c] == want, order[pos_c], -1)


def _walk_fans(v: NDArray[np.int64], succ: NDArray[np.int64]
               ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Walk every corner fan (vectorised over fans): the corners in walk order, their rank in
    their fan, and the heads of the open fans (corners without a predecessor).

    Raises
    ------
    NonManifoldError
        Some corner is on no walk: its vertex has more than one fan.
    """
    nc = v.shape[0]
    has_pred = np.zeros(nc, dtype=bool)
    has_pred[succ[succ >= 0]] = True
    # chain heads: corners without predecessor (boundary fans); cycles get their min corner
    heads = np.flatnonzero(~has_pred)
    visited = np.zeros(nc, dtype=bool)
    seq_corner: list[NDArray[np.int64]] = []
    seq_rank: list[NDArray[np.int64]] = []

    def walk(start: NDArray[np.int64]) -> None:
        cur = start.copy()
        rank = 0
        alive = np.ones(cur.shape[0], dtype=bool)
        while np.any(alive):
            idx = cur[alive]
            visited[idx] = True
            seq_corner.append(idx)
            seq_rank.append(np.full(idx.shape[0], rank, dtype=np.int64))
            nxt = succ[idx]
            ok = nxt >= 0
            ok[ok] = ~visited[nxt[ok]]
            new_alive = np.zeros_like(alive)
            new_alive[np.flatnonzero(alive)[ok]] = True
            cur[new_alive] = nxt[ok]
            alive = new_alive
            rank += 1

    walk(heads)
    rest = np.flatnonzero(~visited)
    if rest.size:
        # one head per vertex: its smallest unvisited corner
        first_idx = np.unique(v[rest], return_index=True)[1]
        walk(rest[first_idx])
    if not np.all(visited):
        c = int(np.flatnonzero(~visited)[0])
        raise NonManifoldError(
            f"vertex {int(v[c])} has more than one fan of faces (a non-manifold 'bow-tie' "
            "vertex); duplicate the vertex for each fan",
            vertices=(int(v[c]),),
            faces=(c // 4,),
        )
    return np.concatenate(seq_corner), np.concatenate(seq_rank), heads


def boundary_loops(
    edges: NDArray[np.int64], boundary_edge_mask: NDArray[np.bool_], F: NDArray[np.int64]
) -> list[NDArray[np.int64]]:
    """Boundary loops as vertex sequences, oriented like the faces (interior on the left).

    Parameters
    ----------
    edges : (E, 2) int64
    boundary_edge_mask : (E,) bool
    F : (m, 4) int64

    Returns
    -------
    loops : list of (k,) int64
        Each loop lists its vertices once, in order; loops are sorted by length, longest first.
    """
    if not np.any(boundary_edge_mask):
        return []
    n = int(F.max()) + 1
    tail = F.reshape(-1)
    head = np.roll(F, -1, axis=1).reshape(-1)
    bset = set()
    be = edges[boundary_edge_mask]
    bkeys = be[:, 0] * n + be[:, 1]
    lo = np.minimum(tail, head)
    hi = np.maximum(tail, head)
    is_b = np.isin(lo * n + hi, bkeys)
    nxt = dict(zip(tail[is_b].tolist(), head[is_b].tolist()))
    loops: list[NDArray[np.int64]] = []
    for start in list(nxt.keys()):
        if start in bset:
            continue
        loop = [start]
        bset.add(start)
        cur = nxt[start]
        while cur != start and cur not in bset:
            loop.append(cur)
            bset.add(cur)
            cur = nxt.get(cur, start)
        loops.append(np.asarray(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


def two_coloring(edges: NDArray[np.int64], n_vertices: int) -> tuple[NDArray[np.int8], bool]:
    """2-colour the vertex graph by breadth-first search parity.

    Parameters
    ----------
    edges : (E, 2) int64, or quads (m, 4) int64 (their edges are used)
    n_vertices : int

    Returns
    -------
    colors : (n,) int8
        0 or 1; in each connected component the smallest vertex index gets colour 0.
    is_bipartite : bool
        False when some edge joins two vertices of the same colour (an odd cycle). The colours
        are then only a BFS parity and the two diagonal meshes are not defined.
    """
    n = n_vertices
    edges = np.asarray(edges, dtype=np.int64)
    if edges.ndim == 2 and edges.shape[1] == 4:
        ring = np.stack([edges.reshape(-1), np.roll(edges, -1, axis=1).reshape(-1)], axis=1)
        edges = np.unique(np.sort(ring, axis=1), axis=0)
    if edges.shape[0] == 0:
        return np.zeros(n, dtype=np.int8), True
    A = sp.coo_matrix(
        (np.ones(edges.shape[0] * 2), (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
        shape=(n, n),
    ).tocsr()
    colors = np.full(n, -1, dtype=np.int8)
    ncomp, labels = sp.csgraph.connected_components(A, directed=False)
    roots = np.unique(labels, return_index=True)[1]
    # level-synchronous BFS from all roots at once
    frontier = np.zeros(n, dtype=bool)
    frontier[roots] = True
    colors[roots] = 0
    level = 0
    while np.any(frontier):
        reached = (A @ frontier.astype(np.float64)) > 0
        new = reached & (colors < 0)
        level += 1
        colors[new] = level % 2
        frontier = new
    colors[colors < 0] = 0  # isolated vertices
    ok = bool(np.all(colors[edges[:, 0]] != colors[edges[:, 1]]))
    return colors, ok


@dataclass(frozen=True)
class SurfaceTopology:
    """Topological type of an (orientable, edge-manifold) quad mesh.

    Attributes
    ----------
    euler : int
        ``V - E + F`` over the vertices used by faces.
    n_boundary_loops : int
    n_components : int
        Edge-connected components.
    genus : int
        Total genus, ``(2 n_components - euler - n_boundary_loops) / 2``.
    """

    euler: int
    n_boundary_loops: int
    n_components: int
    genus: int

    @property
    def disk_or_sphere(self) -> bool:
        """One component of genus 0 with at most one boundary loop."""
        return self.n_components == 1 and self.genus == 0 and self.n_boundary_loops <= 1

    def describe(self) -> str:
        """E.g. ``"genus 1, 3 boundary loops"``."""
        return f"genus {self.genus}, {self.n_boundary_loops} boundary loops"


def surface_topology(F: NDArray[np.int64], n_vertices: int) -> SurfaceTopology:
    """Euler characteristic, boundary loops, components and genus of a quad mesh.

    ``F`` ((m, 4) int64) and ``n_vertices`` are those of :func:`edge_topology`, and so are the
    errors raised (``NonManifoldError``, ``OrientationError``).

    Returns
    -------
    SurfaceTopology
    """
    F = np.asarray(F, dtype=np.int64)
    topo = edge_topology(F, n_vertices)
    used = np.unique(F)
    euler = int(used.size - topo.edges.shape[0] + F.shape[0])
    b = len(boundary_loops(topo.edges, topo.boundary_edge_mask, F))
    E = topo.edges
    adj = sp.coo_matrix((np.ones(E.shape[0]), (E[:, 0], E[:, 1])), shape=(n_vertices, n_vertices))
    labels = connected_components(adj, directed=False)[1]
    comps = int(np.unique(labels[used]).size)
    return SurfaceTopology(euler=euler, n_boundary_loops=b, n_components=comps,
                           genus=(2 * comps - euler - b) // 2)


def boundary_edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boundary edges ``(b, 2)`` and the boundary-vertex mask ``(n,) bool`` (n = F.max()+1)."""
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1 if F.size else 0
    a, b = F.ravel(), np.roll(F, -1, axis=1).ravel()
    # one int64 key per undirected edge: a 1D sort, ~4x faster than np.unique(axis=0)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    u, cnt = np.unique(key, return_counts=True)
    single = u[cnt == 1]
    be = np.stack([single // max(n, 1), single % max(n, 1)], axis=1)
    mask = np.zeros(n, dtype=bool)
    mask[be.ravel()] = True
    return be, mask


#: a boundary vertex where the boundary polyline turns by more than this (degrees) is a corner
CORNER_DEG = 30.0


def boundary_corners(V: np.ndarray, F: np.ndarray, angle_deg: float = CORNER_DEG) -> np.ndarray:
    """Boundary vertices where the boundary polyline turns by more than ``angle_deg``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64
    angle_deg : float

    Returns
    -------
    (k,) int64
        Vertex ids (also every boundary vertex that does not have exactly two boundary edges).
    """
    be, bmask = boundary_edges(F)
    if be.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    both = np.concatenate([be, be[:, ::-1]])
    order = np.argsort(both[:, 0], kind="stable")
    both = both[order]
    cnt = np.bincount(both[:, 0], minlength=V.shape[0])
    verts = np.flatnonzero(cnt > 0)
    irregular = verts[cnt[verts] != 2]
    reg = verts[cnt[verts] == 2]
    start = np.concatenate([[0], np.cumsum(cnt)])[reg]
    a, b = both[start, 1], both[start + 1, 1]
    u = V[reg] - V[a]
    w = V[b] - V[reg]
    cosang = np.einsum("ij,ij->i", u, w) / np.maximum(
        np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
    sharp = reg[cosang < np.cos(np.radians(angle_deg))]
    return np.union1d(irregular, sharp).astype(np.int64)


def chord_keeps_vertex(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``(n,) bool``: the boundary vertices whose white face keeps the vertex itself under the
    pattern's chord convention (:func:`checker_cad.mesh.pattern.checkerboard_pattern`): the
    boundary's corners (:func:`boundary_corners`) and the vertices in one quad only.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 4) int64
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(V.shape[0])
    keep = np.zeros(n, dtype=bool)
    keep[boundary_corners(V, F)] = True
    keep |= np.bincount(F.ravel(), minlength=n)[:n] == 1
    _, bmask = boundary_edges(F)
    return keep & np.pad(bmask, (0, max(0, n - bmask.shape[0])))[:n]

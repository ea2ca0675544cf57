"""Checkerboard patterns from control meshes by edge-point subdivision (paper Sec. 3.1, Fig. 4).

Each control edge ``(i, j)`` with ``i`` in D1 (colour 0) and ``j`` in D2 (colour 1) gets the
point ``lam * v_i + (1 - lam) * v_j``. The four points on the edges of a control quad form the
black face: a parallelogram with sides ``lam * (v3 - v1)`` and ``(1 - lam) * (v4 - v2)``, i.e.
parallel to the quad's diagonals, so it is a rectangle exactly when the diagonals are
orthogonal (Varignon's theorem for ``lam = 1/2``). The points around a control vertex form its
white face, a homothetic copy of its one-ring (factor ``1 - lam`` about a D1 vertex, ``lam``
about a D2 vertex), planar exactly when the ring's vertices are coplanar.

Boundary conventions (``boundary``):

* ``"vertex"`` (exact): a boundary control vertex ``v`` also becomes a pattern vertex, and its
  white face is ``[v, p(e_first), ..., p(e_last)]`` (the fan of its edge points closed through
  ``v``). Black and white faces tile the control mesh exactly, with no gap at the boundary; a
  corner vertex of valence 2 gives a white triangle. Such a face is flat iff ``v``, its two
  boundary neighbours and its inner neighbours are coplanar: on a curved boundary curve that
  plane is the curve's osculating plane, which the inner neighbours cannot reach near the
  surface (issue 14).
* ``"chord"`` (flat by construction): the white face of a boundary vertex that is no corner
  of the boundary (:func:`~checker_cad.mesh.topology.boundary_corners`) is the polygon of its
  edge points only, ``[p(e_first), ..., p(e_last)]``: a triangle for valence 3 (always flat), a
  homothetic copy of its four neighbours for valence 4 (flat iff they are coplanar, like an
  interior white face). The pattern's boundary then runs along the chord ``p(e_first) p(e_last)``
  between consecutive boundary edge points instead of through ``v``: at ``v`` it is
  ``|v - (x + y) / 2| / 2`` inside the control polygon, about ``h^2 kappa / 4`` from the
  boundary curve (``h`` the control edge, ``kappa`` the curve's curvature; the exact boundary's
  own control edges are ``h^2 kappa / 8`` off it). Corners keep
  ``v`` (cutting them off would leave a gap of order ``h``).
* ``"projected"`` (flat by construction): as ``"vertex"``, but the pattern vertex of a
  boundary vertex that is no corner is ``v`` moved onto the best-fit plane of its white face's
  edge points (the plane of the triangle ``p1, p_mid, p3`` at valence 3): the face is flat
  whenever those are coplanar, like under ``"chord"``, and the moved vertex is never farther
  from ``v`` than the chord (the in-surface part of the chord's gap, which the geodesic
  curvature of the boundary makes, is kept; the normal part is the move off the surface).
  Measured: on a round trim the kit's edge stays as close to the boundary curve as the exact
  boundary's (coverage too), half the chord's gap; on boundaries bent normal to the surface it
  is the chord's.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import MeshFormatError, NotBipartiteWarning, ParameterError
from checker_cad.mesh.quadmesh import QuadMesh
from checker_cad.mesh.topology import chord_keeps_vertex

__all__ = ["BOUNDARY_MODES", "Pattern", "checkerboard_pattern"]

SCHEMA = "checker_cad.pattern/1"


@dataclass(frozen=True)
class Pattern:
    """A checkerboard pattern: black quads (one per control face), white polygons (one per vertex).

    Attributes
    ----------
    vertices : (p, 3) float64
        Pattern vertices: first one per control edge (in ``mesh.edges`` order), then the
        boundary control vertices that are corners of their white faces (every boundary
        vertex with ``boundary="vertex"`` or ``"projected"``, moved onto their faces' planes
        with ``"projected"``; the boundary's corners with ``"chord"``).
    black : (m, 4) int64
        Black faces, ``black[k]`` from control face ``control_face[k]``, same orientation.
    white : list of (s,) int64
        White faces, counter-clockwise like the control mesh.
    control_face : (m,) int64
    white_vertex : (w,) int64
        Control vertex of each white face.
    edge_points : (E,) int64
        Pattern vertex of each control edge.
    lam : float
        The affine parameter: ``lam * D1 + (1 - lam) * D2``.
    bipartite : bool
        False when the control mesh had odd cycles (then ``lam`` is 1/2).
    boundary : {"vertex", "chord", "projected"}
        The boundary white faces' convention (module docstring).
    """

    vertices: NDArray[np.float64]
    black: NDArray[np.int64]
    white: list[NDArray[np.int64]]
    control_face: NDArray[np.int64]
    white_vertex: NDArray[np.int64]
    edge_points: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    lam: float = 0.5
    bipartite: bool = True
    boundary: str = "vertex"

    @property
    def n_black(self) -> int:
        return int(self.black.shape[0])

    @property
    def n_white(self) -> int:
        return len(self.white)

    def boundary_segments(self) -> NDArray[np.int64]:
        """``(b, 2)`` pattern-vertex pairs of the edges that only one face (black or white) has:
        the pattern's (and the kit's) outer edge."""
        faces = [*self.black, *self.white]
        if not faces:
            return np.zeros((0, 2), dtype=np.int64)
        a = np.concatenate([np.asarray(f, dtype=np.int64) for f in faces])
        b = np.concatenate([np.roll(np.asarray(f, dtype=np.int64), -1) for f in faces])
        n = np.int64(max(int(self.vertices.shape[0]), 1))
        key = np.minimum(a, b) * n + np.maximum(a, b)
        u, first, cnt = np.unique(key, return_index=True, return_counts=True)
        once = first[cnt == 1]
        return np.stack([a[once], b[once]], axis=1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the keys ``vertices, black, white, control_face`` and more."""
        return {
            "schema": SCHEMA,
            "lambda": float(self.lam),
            "bipartite": bool(self.bipartite),
            "white_boundary": str(self.boundary),
            "vertices": self.vertices.tolist(),
            "black": self.black.tolist(),
            "white": [w.tolist() for w in self.white],
            "control_face": self.control_face.tolist(),
            "white_vertex": self.white_vertex.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Pattern":
        """Inverse of :meth:`to_dict` (extra keys are ignored).

        Raises
        ------
        MeshFormatError
            A required key is missing or an index is out of range.
        """
        for key in ("vertices", "black", "white", "control_face"):
            if key not in data:
                raise MeshFormatError(f"pattern data has no {key!r} key")
        P = np.asarray(data["vertices"], dtype=np.float64).reshape(-1, 3)
        black = np.asarray(data["black"], dtype=np.int64).reshape(-1, 4)
        white = [np.asarray(w, dtype=np.int64) for w in data["white"]]
        n = P.shape[0]
        if black.size and (black.min() < 0 or black.max() >= n):
            raise MeshFormatError("a black face refers to a vertex that does not exist")
        if any(w.size and (w.min() < 0 or w.max() >= n) for w in white):
            raise MeshFormatError("a white face refers to a vertex that does not exist")
        return cls(
            vertices=P,
            black=black,
            white=white,
            control_face=np.asarray(data["control_face"], dtype=np.int64),
            white_vertex=np.asarray(data.get("white_vertex", []), dtype=np.int64),
            lam=float(data.get("lambda", 0.5)),
            bipartite=bool(data.get("bipartite", True)),
            boundary=str(data.get("white_boundary", "vertex")),
        )


BOUNDARY_MODES = ("vertex", "chord", "projected")


def checkerboard_pattern(mesh: QuadMesh, lam: float = 0.5, boundary: str = "vertex",
                         corners: NDArray[np.int64] | None = None) -> Pattern:
    """Subdivide a control mesh into a checkerboard pattern.

    Parameters
    ----------
    mesh : QuadMesh
        The control mesh ``C``; its quads should have orthogonal diagonals for black rectangles.
    lam : float
        Affine parameter of the family ``lam * D1 + (1 - lam) * D2`` (paper Fig. 4);
        ``0.5`` is edge-midpoint subdivision. It must lie strictly between 0 and 1: at the
        ends the black faces collapse onto the diagonals.
    boundary : {"vertex", "chord", "projected"}
        The white faces of boundary vertices: closed through the vertex (exact boundary), or,
        where the boundary is no corner, their edge points only / closed through the vertex
        moved onto their plane (flat by construction for valence 3; module docstring).
    corners : (k,) int64, optional
        With ``"chord"`` / ``"projected"``: the boundary vertices whose white face keeps the
        vertex where it is (default
        :func:`~checker_cad.mesh.topology.chord_keeps_vertex` of ``mesh``; pass the set the
        optimiser's E_plan used, ``planar_corners``).

    Returns
    -------
    Pattern

    Warns
    -----
    NotBipartiteWarning
        The vertex graph has odd cycles, so D1/D2 are undefined; the lambda = 1/2 pattern is
        returned instead of ``lam``.

    Raises
    ------
    ParameterError
        ``lam`` is not a finite number strictly between 0 and 1 (a ``ValueError``), or
        ``boundary`` is not one of :data:`BOUNDARY_MODES`.
    """
    if boundary not in BOUNDARY_MODES:
        raise ParameterError(f"boundary = {boundary!r} must be one of {BOUNDARY_MODES}")
    lam = float(lam)
    if not np.isfinite(lam) or not 0.0 < lam < 1.0:
        raise ParameterError(
            f"lambda = {lam} must lie strictly between 0 and 1 (0.5 is midpoint subdivision; "
            "at 0 or 1 the black rectangles collapse to segments)"
        )
    V = mesh.V
    edges = mesh.edges
    colors, bipartite = mesh.coloring
    if not bipartite and lam != 0.5:
        warnings.warn(
            "the control mesh is not bipartite (odd cycles), so the diagonal meshes D1, D2 do "
            f"not exist and lam = {lam} is undefined; returning the lam = 1/2 pattern",
            NotBipartiteWarning,
            stacklevel=2,
        )
        lam = 0.5
    i, j = edges[:, 0], edges[:, 1]
    # weight of the colour-0 end
    i_is_d1 = colors[i] == 0
    wi = np.where(i_is_d1, lam, 1.0 - lam)[:, None]
    edge_pts = wi * V[i] + (1.0 - wi) * V[j]
    E = edges.shape[0]

    black = mesh.face_edges.copy()  # edge id == pattern vertex id of its point
    keep = None if boundary == "vertex" else _kept_vertices(mesh, corners)
    bverts, wverts, white = _white_faces(mesh, keep if boundary == "chord" else None)
    vertices = np.concatenate([edge_pts, V[bverts]], axis=0)
    if boundary == "projected":
        _project_boundary_corners(vertices, white, wverts, mesh.boundary_vertex_mask & ~keep)
    white, wverts = without_flat_whites(vertices, white, wverts)
    return Pattern(
        vertices=vertices,
        black=black,
        white=white,
        control_face=np.arange(mesh.n_faces, dtype=np.int64),
        white_vertex=wverts,
        edge_points=np.arange(E, dtype=np.int64),
        lam=lam,
        bipartite=bool(bipartite),
        boundary=boundary,
    )


def _kept_vertices(mesh: QuadMesh, corners: NDArray[np.int64] | None) -> NDArray[np.bool_]:
    """``(n,) bool``: the boundary vertices whose white face keeps the vertex where it is
    (``corners``, else :func:`~checker_cad.mesh.topology.chord_keeps_vertex`; a vertex in one
    quad always)."""
    if corners is None:
        return chord_keeps_vertex(mesh.V, mesh.F)
    keep = mesh.rings.degree <= 2
    keep[np.asarray(corners, dtype=np.int64)] = True
    return keep


def _project_boundary_corners(P: NDArray[np.float64], white: list[NDArray[np.int64]],
                              wverts: NDArray[np.int64], which: NDArray[np.bool_]) -> None:
    """``boundary="projected"``: in place, move the own pattern vertex (first corner) of the
    white face of every control vertex in ``which`` onto the best-fit plane of the face's edge
    points (the plane of the triangle ``p1, p_mid, p3`` at valence 3)."""
    idx = np.flatnonzero(which[wverts])
    for k in np.unique([len(white[j]) for j in idx]).tolist():
        sel = [j for j in idx if len(white[j]) == k]
        W = np.array([white[j] for j in sel], dtype=np.int64)
        Q = P[W[:, 1:]]
        c = Q.mean(axis=1)
        C = Q - c[:, None, :]
        _, U = np.linalg.eigh(np.einsum("ksi,ksj->kij", C, C))
        n = U[:, :, 0]
        d = np.einsum("kj,kj->k", P[W[:, 0]] - c, n)
        P[W[:, 0]] -= d[:, None] * n


def without_flat_whites(P: NDArray[np.float64], white: list[NDArray[np.int64]],
                        wverts: NDArray[np.int64], normals: NDArray[np.float64] | None = None
                        ) -> tuple[list[NDArray[np.int64]], NDArray[np.int64]]:
    """The white faces ``white`` (and their control vertices ``wverts (w,)``) without those
    that have no area (:func:`_flat_white`): no panel, and nothing of the surface to cover."""
    flat = _flat_white(P, white, normals)
    if not flat.any():
        return white, wverts
    return [w for w, f in zip(white, flat) if not f], np.asarray(wverts)[~flat]


def _flat_white(P: NDArray[np.float64], white: list[NDArray[np.int64]],
                normals: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
    """``(w,) bool``: the white faces without area (every point on one line: the white face
    of a boundary vertex in one quad at a straight angle, the edge points of its two edges
    and itself), whose vector area is under 1e-10 of their perimeter squared; with
    ``normals (p, 3)`` at the pattern vertices, its part along their mean (the same face
    on a cylinder's rim lies in the rim's plane, edge-on to the surface)."""
    if not white:
        return np.zeros(0, dtype=bool)
    sizes = np.array([len(w) for w in white], dtype=np.int64)
    flat = np.concatenate(white)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    nxt = np.arange(1, len(flat) + 1)
    nxt[starts + sizes - 1] = starts  # each polygon closes on its first point
    first = np.repeat(flat[starts], sizes)
    a, b = P[flat] - P[first], P[flat[nxt]] - P[first]
    vec = np.add.reduceat(np.cross(a, b), starts, axis=0) / 2
    if normals is None:
        area = np.linalg.norm(vec, axis=1)
    else:
        n = np.add.reduceat(np.asarray(normals, dtype=np.float64)[flat], starts, axis=0)
        area = np.abs(np.einsum("ij,ij->i", vec, n)) / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    perim = np.add.reduceat(np.linalg.norm(b - a, axis=1), starts)
    return (sizes >= 1) & (area <= 1e-10 * perim ** 2)


def _white_faces(mesh: QuadMesh, keep: NDArray[np.bool_] | None = None) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                           list[NDArray[np.int64]]]:
    """The white faces of a control mesh's pattern: one per used vertex, the pattern vertices
    of its ring edges in ring order (edge id = pattern vertex id), a boundary vertex's own
    pattern vertex (numbered ``E + k`` after the edge points) first; with ``keep`` (the chord
    convention) only the boundary vertices in ``keep`` have one.

    Returns
    -------
    bverts : (b,) int64
        Boundary vertices, in the order their own pattern vertices are numbered.
    wverts : (w,) int64
        The vertex of each white face.
    white : list of (s,) int64
    """
    edges = mesh.edges
    E = edges.shape[0]
    rings = mesh.rings
    deg = rings.degree
    used = deg > 0
    boundary = used & ~rings.closed
    if keep is not None:
        boundary = boundary & keep
    bverts = np.flatnonzero(boundary).astype(np.int64)
    self_index = np.full(mesh.n_vertices, -1, dtype=np.int64)
    self_index[bverts] = E + np.arange(bverts.size, dtype=np.int64)
    # edge ids of (v, ring neighbour) in ring order
    n = np.int64(mesh.n_vertices)
    owner = np.repeat(np.arange(mesh.n_vertices, dtype=np.int64), deg)
    nb = rings.neighbors
    key = np.minimum(owner, nb) * n + np.maximum(owner, nb)
    ekey = edges[:, 0] * n + edges[:, 1]
    eid = np.searchsorted(ekey, key)
    # prepend the boundary vertex itself to its fan
    wverts = np.flatnonzero(used).astype(np.int64)
    sizes = deg[wverts] + boundary[wverts]
    starts = np.zeros(wverts.size + 1, dtype=np.int64)
    np.cumsum(sizes, out=starts[1:])
    flat = np.zeros(starts[-1], dtype=np.int64)
    is_b = boundary[wverts]
    flat[starts[:-1][is_b]] = self_index[wverts[is_b]]
    shift = np.zeros(mesh.n_vertices, dtype=np.int64)
    shift[boundary] = 1
    local = np.arange(nb.size) - rings.offsets[owner]
    pos_map = np.zeros(mesh.n_vertices, dtype=np.int64)
    pos_map[wverts] = starts[:-1]
    flat[pos_map[owner] + shift[owner] + local] = eid
    return bverts, wverts, np.split(flat, starts[1:-1])

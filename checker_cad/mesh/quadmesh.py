"""The quad mesh container: ``V (n, 3) float64`` and ``F (m, 4) int64`` with validation."""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from checker_cad.errors import (
    EmptyMeshError,
    IndexOutOfRangeError,
    MeshValidationError,
    NonFiniteError,
    NonQuadFaceError,
    RepeatedVertexError,
)
from checker_cad.mesh import geometry, topology

__all__ = ["QuadMesh", "validate_quads"]


def _face_array(F: Any) -> NDArray[np.int64]:
    """``F`` as an ``(m, 4)`` int64 array (rows of 4 integral vertex indices), or the error
    naming the first bad face."""
    if isinstance(F, np.ndarray) and F.ndim == 2:
        Fa = F
    else:
        faces = list(F)
        for k, face in enumerate(faces):
            if np.ndim(face) != 1:
                raise NonQuadFaceError(
                    f"face {k} is {face!r}, not a list of vertex indices; F must be (m, 4) "
                    "(one row of 4 vertex indices per quad)",
                    faces=(k,),
                )
            if len(face) != 4:
                raise NonQuadFaceError(
                    f"face {k} has {len(face)} vertices; expected 4 (a quad mesh is required: "
                    "re-mesh triangles/polygons into quads first)",
                    faces=(k,),
                    n_vertices=len(face),
                )
        Fa = np.asarray(faces, dtype=np.int64).reshape(-1, 4)
    if Fa.ndim != 2 or (Fa.shape[0] and Fa.shape[1] != 4):
        raise NonQuadFaceError(
            f"F has shape {Fa.shape}; expected (m, 4): every face must have 4 vertices", faces=(0,)
        )
    if Fa.dtype == np.bool_:
        raise MeshValidationError("F holds booleans, not vertex indices")
    if Fa.size and not np.issubdtype(Fa.dtype, np.integer):
        if not np.all(np.mod(Fa, 1) == 0):
            raise MeshValidationError("F holds non-integer vertex indices")
    return Fa.astype(np.int64).reshape(-1, 4)


def validate_quads(V: ArrayLike, F: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Coerce and check vertex and face arrays.

    Parameters
    ----------
    V : (n, 3) array_like of float
    F : (m, 4) array_like of int, or a sequence of faces (checked for length 4 each)

    Returns
    -------
    V : (n, 3) float64, F : (m, 4) int64

    Raises
    ------
    EmptyMeshError, NonQuadFaceError, IndexOutOfRangeError, RepeatedVertexError, NonFiniteError
        Each names the offending face or vertex index (0-based).
    """
    try:
        Vf = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise MeshValidationError(f"V cannot be read as (n, 3) float coordinates: {err}") from err
    if Vf.ndim != 2 or Vf.shape[1] != 3:
        raise MeshValidationError(f"V has shape {Vf.shape}, expected (n, 3) vertex coordinates")
    Fi = _face_array(F)
    if Fi.shape[0] == 0 or Vf.shape[0] == 0:
        raise EmptyMeshError(
            f"the mesh is empty ({Vf.shape[0]} vertices, {Fi.shape[0]} faces); give at least one quad"
        )
    n = Vf.shape[0]
    bad = np.flatnonzero(np.any((Fi < 0) | (Fi >= n), axis=1))
    if bad.size:
        f = int(bad[0])
        raise IndexOutOfRangeError(
            f"face {f} = {Fi[f].tolist()} refers to a vertex outside 0..{n - 1} "
            f"({bad.size} such faces)",
            faces=bad[:20],
        )
    s = np.sort(Fi, axis=1)
    rep = np.flatnonzero(np.any(s[:, 1:] == s[:, :-1], axis=1))
    if rep.size:
        f = int(rep[0])
        raise RepeatedVertexError(
            f"face {f} = {Fi[f].tolist()} uses a vertex twice; a quad needs 4 distinct vertices "
            f"({rep.size} such faces)",
            faces=rep[:20],
        )
    nonfinite = np.flatnonzero(~np.all(np.isfinite(Vf), axis=1))
    if nonfinite.size:
        i = int(nonfinite[0])
        raise NonFiniteError(
            f"vertex {i} has a non-finite coordinate {Vf[i].tolist()} ({nonfinite.size} such "
            "vertices); fix or remove them",
            vertices=nonfinite[:20],
        )
    return np.ascontiguousarray(Vf), np.ascontiguousarray(Fi)


class QuadMesh:
    """A validated quad mesh with cached topology and geometry.

    Parameters
    ----------
    V : (n, 3) array_like of float
        Vertex positions.
    F : (m, 4) array_like of int
        Quads, counter-clockwise seen from the normal side, consistently oriented.
    validate : bool
        Check indices, repeated vertices, finiteness, edge manifoldness and orientation.

    Raises
    ------
    MeshValidationError
        A subclass naming the offending face or vertex (see :func:`validate_quads`), or
        ``NonManifoldError`` / ``OrientationError`` from the edge topology.

    Examples
    --------
    >>> import numpy as np
    >>> m = QuadMesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.]]), [[0, 1, 2, 3]])
    >>> m.n_faces, m.boundary_loops[0].tolist()
    (1, [0, 1, 2, 3])
    """

    def __init__(self, V: ArrayLike, F: ArrayLike, *, validate: bool = True) -> None:
        if validate:
            self._V, self._F = validate_quads(V, F)
            _ = self.topology  # edge-manifold and orientation checks
            _ = self.rings  # vertex-manifold check
        else:
            self._V = np.ascontiguousarray(np.asarray(V, dtype=np.float64))
            self._F = np.ascontiguousarray(np.asarray(F, dtype=np.int64))
        self._V.setflags(write=False)
        self._F.setflags(write=False)

    # ------------------------------------------------------------------ basics
    @property
    def V(self) -> NDArray[np.float64]:
        """(n, 3) float64 vertex positions (read-only)."""
        return self._V

    @property
    def F(self) -> NDArray[np.int64]:
        """(m, 4) int64 quads (read-only)."""
        return self._F

    @property
    def n_vertices(self) -> int:
        return int(self._V.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self._F.shape[0])

    def copy(self, V: ArrayLike | None = None) -> "QuadMesh":
        """A mesh with the same faces and new (or copied) vertex positions, sharing topology caches.

        Raises
        ------
        NonFiniteError
            If the new coordinates are not finite.
        """
        newV = np.array(self._V if V is None else V, dtype=np.float64)
        if newV.shape != self._V.shape:
            raise MeshValidationError(f"V has shape {newV.shape}, expected {self._V.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(newV), axis=1))
        if bad.size:
            raise NonFiniteError(f"vertex {int(bad[0])} is not finite", vertices=bad[:20])
        out = QuadMesh(newV, self._F, validate=False)
        for name in ("topology", "rings", "boundary_loops", "coloring"):
            if name in self.__dict__:
                out.__dict__[name] = self.__dict__[name]
        return out

    def __repr__(self) -> str:
        return f"QuadMesh(n_vertices={self.n_vertices}, n_faces={self.n_faces})"

    # ---------------------------------------------------------------- topology
    @cached_property
    def topology(self) -> topology.EdgeTopology:
        """Edges and incidences (see :class:`checker_cad.mesh.topology.EdgeTopology`)."""
        return topology.edge_topology(self._F, self.n_vertices)

    @property
    def edges(self) -> NDArray[np.int64]:
        """(E, 2) int64 unique undirected edges, sorted."""
        return self.topology.edges

    @property
    def face_edges(self) -> NDArray[np.int64]:
        """(m, 4) int64 edge id of ``(F[:, k], F[:, (k + 1) % 4])``."""
        return self.topology.face_edges

    @property
    def edge_faces(self) -> NDArray[np.int64]:
        """(E, 2) int64 faces of each edge, ``-1`` where none."""
        return self.topology.edge_faces

    @property
    def boundary_edge_mask(self) -> NDArray[np.bool_]:
        """(E,) bool edges with a single face."""
        return self.topology.boundary_edge_mask

    @cached_property
    def rings(self) -> topology.VertexRings:
        """Counter-clockwise one-rings of all vertices."""
        return topology.vertex_rings(self._F, self.n_vertices)

    @property
    def boundary_vertex_mask(self) -> NDArray[np.bool_]:
        """(n,) bool vertices on the boundary (or unused by any face)."""
        return ~self.rings.closed

    @property
    def valence(self) -> NDArray[np.int64]:
        """(n,) int64 number of edges at each vertex."""
        return self.rings.degree

    @cached_property
    def boundary_loops(self) -> list[NDArray[np.int64]]:
        """Boundary loops, longest first, each oriented like the faces."""
        t = self.topology
        return topology.boundary_loops(t.edges, t.boundary_edge_mask, self._F)

    @cached_property
    def coloring(self) -> tuple[NDArray[np.int8], bool]:
        """``(colors (n,) int8, is_bipartite)`` from :func:`topology.two_coloring`."""
        return topology.two_coloring(self.edges, self.n_vertices)

    @property
    def is_closed(self) -> bool:
        """True when the mesh has no boundary edge."""
        return not bool(np.any(self.boundary_edge_mask))

    @property
    def euler_characteristic(self) -> int:
        """``V - E + F`` over the used vertices."""
        used = np.unique(self._F).shape[0]
        return int(used - self.edges.shape[0] + self.n_faces)

    # ---------------------------------------------------------------- geometry
    @property
    def face_normals(self) -> NDArray[np.float64]:
        """(m, 3) float64 unit normals (cross product of the diagonals)."""
        return geometry.per_face_normals(self._V, self._F)

    @property
    def vertex_normals(self) -> NDArray[np.float64]:
        """(n, 3) float64 area-weighted unit normals."""
        return geometry.per_vertex_normals(self._V, self._F)

    @property
    def mean_edge_length(self) -> float:
        """Mean edge length."""
        return geometry.mean_edge_length(self._V, self.edges)

    @property
    def bbox_diagonal(self) -> float:
        """Length of the axis-aligned bounding box diagonal."""
        return float(np.linalg.norm(self._V.max(axis=0) - self._V.min(axis=0)))

    @property
    def diagonal_abs_cos(self) -> NDArray[np.float64]:
        """(m,) float64 ``|cos|`` between the diagonals of each quad."""
        return geometry.diagonal_abs_cos(self._V, self._F)

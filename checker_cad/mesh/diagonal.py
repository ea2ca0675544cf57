"""The two diagonal meshes D1 and D2 of a control mesh (paper Sec. 3.1, Fig. 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import NotBipartiteError
from checker_cad.mesh.quadmesh import QuadMesh

__all__ = ["DiagonalMesh", "diagonal_meshes", "face_diagonal_of_color"]


@dataclass(frozen=True)
class DiagonalMesh:
    """One diagonal mesh, indexed by control-mesh vertex ids.

    Attributes
    ----------
    color : int
        0 for D1, 1 for D2.
    vertices : (k,) int64
        Control vertices of this colour.
    edges : (e,) -> (e, 2) int64
        The diagonals of the control quads joining two vertices of this colour.
    faces : list of (s,) int64
        One face per interior control vertex of the *other* colour: its one-ring, CCW.
    face_center : (len(faces),) int64
        The control vertex of the other colour that each face surrounds.
    """

    color: int
    vertices: NDArray[np.int64]
    edges: NDArray[np.int64]
    faces: list[NDArray[np.int64]]
    face_center: NDArray[np.int64]

    def positions(self, V: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, 3) float64 positions of :attr:`vertices` in ``V``."""
        return V[self.vertices]


def face_diagonal_of_color(
    F: NDArray[np.int64], colors: NDArray[np.int8], color: int
) -> NDArray[np.int64]:
    """(m, 2) int64: for each quad, the diagonal whose two end vertices have ``color``."""
    first_even = colors[F[:, 0]] == color
    return np.where(first_even[:, None], F[:, [0, 2]], F[:, [1, 3]])


def diagonal_meshes(mesh: QuadMesh) -> tuple[DiagonalMesh, DiagonalMesh]:
    """Split a control mesh into its two diagonal meshes.

    Parameters
    ----------
    mesh : QuadMesh

    Returns
    -------
    D1, D2 : DiagonalMesh
        D1 holds the colour-0 vertices (the colour of the smallest vertex index of each
        component), D2 the colour-1 vertices.

    Raises
    ------
    NotBipartiteError
        The vertex graph has an odd cycle (e.g. a torus with an odd number of rings), so
        the vertices cannot be split into two diagonal meshes. The lambda = 1/2 pattern
        still exists: use ``checkerboard_pattern(mesh, lam=0.5)``.
    """
    colors, ok = mesh.coloring
    if not ok:
        bad = np.flatnonzero(colors[mesh.edges[:, 0]] == colors[mesh.edges[:, 1]])
        e = mesh.edges[bad[0]]
        raise NotBipartiteError(
            f"the vertex graph is not bipartite: edge ({int(e[0])}, {int(e[1])}) closes an odd "
            f"cycle ({bad.size} edges join same-coloured vertices). The diagonal meshes D1, D2 "
            "do not exist; the lambda = 1/2 pattern does (checkerboard_pattern(mesh, lam=0.5))",
            vertices=(int(e[0]), int(e[1])),
        )
    rings = mesh.rings
    out = []
    for color in (0, 1):
        verts = np.flatnonzero(colors == color).astype(np.int64)
        diag = np.unique(np.sort(face_diagonal_of_color(mesh.F, colors, color), axis=1), axis=0)
        centers = np.flatnonzero((colors != color) & rings.closed).astype(np.int64)
        faces = [rings.ring(int(c)).copy() for c in centers]
        out.append(DiagonalMesh(color, verts, diag, faces, centers))
    return out[0], out[1]

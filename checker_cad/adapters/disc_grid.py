"""Quad control meshes of small flat discs (a cylinder's cap, a boss, a round pad).

A disc is a plane face bounded by one full circle: it is trimmed, so the UV grid cannot mesh
it, and gmsh (a subprocess per call) spent about a second on each of the 24 caps of a 306-face
assembly, with 12 quads where ``area / L^2`` asks for 3. :func:`disc_grid_mesh` maps an
``m x m`` grid of the square ``[-1, 1]^2`` onto the disc by the elliptical grid mapping
``(x, y) -> (x sqrt(1 - y^2 / 2), y sqrt(1 - x^2 / 2))``, which sends the square's boundary
onto the circle. With ``m = 2`` its four quads are kites, whose diagonals are orthogonal
(the checkerboard's black faces rectangles without any optimisation); larger ``m`` flatten
the corner quads, so only small discs are meshed here (:data:`MAX_CELLS`), larger ones go to
gmsh.

OCP is imported lazily.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from checker_cad.errors import CadInputError

__all__ = ["MAX_CELLS", "DiscInfo", "disc_grid_mesh"]

#: the largest grid (cells per side) made here; a larger disc is gmsh's (the elliptical
#: mapping's corner quads approach a straight angle as ``m`` grows)
MAX_CELLS = 4


@dataclass(frozen=True)
class DiscInfo:
    """What :func:`disc_grid_mesh` chose.

    Attributes
    ----------
    n : int
        Cells per side of the mapped square grid (``n^2`` quads).
    radius : float
    edge_length : float
        The target edge length.
    """

    n: int
    radius: float
    edge_length: float

    def to_dict(self) -> dict[str, Any]:
        return {"method": "disc-grid", "n": self.n, "n_faces": self.n * self.n,
                "radius": self.radius, "edge_length": self.edge_length}


def _disc_circle(face: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Centre, the circle's in-plane axes ``x, y (3,)`` and radius of a plane face bounded by
    one full circle; :class:`CadInputError` for any other face."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Circle, GeomAbs_Plane
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    if BRepAdaptor_Surface(face).GetType() != GeomAbs_Plane:
        raise CadInputError("not a disc: the face is not planar")
    wires = TopExp_Explorer(face, TopAbs_WIRE)
    n_wires, edges = 0, []
    while wires.More():
        n_wires += 1
        ex = TopExp_Explorer(wires.Current(), TopAbs_EDGE)
        while ex.More():
            edges.append(TopoDS.Edge_s(ex.Current()))
            ex.Next()
        wires.Next()
    if n_wires != 1 or len(edges) != 1:
        raise CadInputError(f"not a disc: {n_wires} wire(s), {len(edges)} edge(s)")
    curve = BRepAdaptor_Curve(edges[0])
    span = curve.LastParameter() - curve.FirstParameter()
    if curve.GetType() != GeomAbs_Circle or abs(span - 2.0 * np.pi) > 1e-9:
        raise CadInputError("not a disc: its edge is not a full circle")
    circ = curve.Circle()
    pos = circ.Position()
    xyz = lambda d: np.array(d.Coord())  # noqa: E731
    return xyz(pos.Location()), xyz(pos.XDirection()), xyz(pos.YDirection()), float(circ.Radius())


def disc_grid_mesh(face: Any, *, edge_length: float) -> tuple[Any, DiscInfo]:
    """The mapped-square quad mesh of a small disc face.

    Parameters
    ----------
    face : build123d / OCP face
        A plane face bounded by one full circle.
    edge_length : float
        Target edge length: ``n = max(2, round(sqrt(pi) r / edge_length))`` cells per side,
        about ``area / edge_length^2`` quads.

    Returns
    -------
    mesh : QuadMesh
        ``(n + 1)^2`` vertices on the disc (its boundary ones on the circle), ``n^2`` quads
        (orientation not fixed: the caller orients it like the face).
    info : DiscInfo

    Raises
    ------
    CadInputError
        Not a disc, or one needing more than :data:`MAX_CELLS` cells per side.
    """
    from checker_cad.adapters.inputs import to_occ_shape
    from checker_cad.mesh import QuadMesh

    if not (np.isfinite(edge_length) and edge_length > 0):
        raise CadInputError(f"edge_length must be a positive number, got {edge_length!r}")
    face = to_occ_shape(face)
    centre, x, y, r = _disc_circle(face)
    n = max(2, int(round(np.sqrt(np.pi) * r / edge_length)))
    if n > MAX_CELLS:
        raise CadInputError(f"the disc needs {n} x {n} cells: more than {MAX_CELLS} (gmsh's)")
    s = np.linspace(-1.0, 1.0, n + 1)
    X, Y = np.meshgrid(s, s, indexing="ij")
    a = X * np.sqrt(1.0 - 0.5 * Y * Y)
    b = Y * np.sqrt(1.0 - 0.5 * X * X)
    V = centre + r * (a.reshape(-1, 1) * x + b.reshape(-1, 1) * y)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return QuadMesh(V, F), DiscInfo(n, r, float(edge_length))

"""Smooth regions of a B-rep: faces joined across smooth (tangent) edges, split at sharp ones.

An edge between two faces is *sharp* when OCP rates its continuity ``GeomAbs_C0`` after
``BRepLib.EncodeRegularity`` (angular tolerance :data:`REGULARITY_ANGLE`, radians) has marked
the tangent (G1) edges as regular. This is the test :class:`~checker_cad.adapters.projector.BrepProjector`
uses for its sharp feature curves (:func:`edge_kind` is shared by both).

CAD libraries are imported lazily (this module is imported only by CAD-facing code).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

__all__ = ["REGULARITY_ANGLE", "FaceGraph", "edge_face_map", "edge_kind", "face_graph",
           "group_shape", "is_flat", "smooth_groups", "smooth_regions"]

#: angular tolerance (radians) under which an edge between two faces counts as tangent
REGULARITY_ANGLE = 1e-3

EdgeKind = Literal["degenerate", "free", "seam", "sharp", "smooth"]


def edge_kind(edge: Any, faces: list[Any]) -> EdgeKind:
    """Classify an edge by the faces it bounds.

    Parameters
    ----------
    edge : TopoDS_Edge
    faces : list of TopoDS_Shape
        The edge's ancestor faces (from ``TopExp.MapShapesAndAncestors_s``), after
        ``BRepLib.EncodeRegularity_s`` has been run on the shape.

    Returns
    -------
    {"degenerate", "free", "seam", "sharp", "smooth"}
        ``free``: one face; ``seam``: the same face twice; ``sharp``: two faces meeting at a
        C0 edge, or more than two faces; ``smooth``: two faces meeting tangentially.
    """
    from OCP.BRep import BRep_Tool
    from OCP.GeomAbs import GeomAbs_C0
    from OCP.TopoDS import TopoDS

    if BRep_Tool.Degenerated_s(edge):
        return "degenerate"
    if len(faces) == 1:
        return "free"
    if len(faces) == 2 and faces[0].IsSame(faces[1]):
        return "seam"
    if len(faces) != 2:
        return "sharp"
    f1, f2 = TopoDS.Face_s(faces[0]), TopoDS.Face_s(faces[1])
    return "sharp" if BRep_Tool.Continuity_s(edge, f1, f2) == GeomAbs_C0 else "smooth"


def edge_face_map(shape: Any) -> Any:
    """``TopTools_IndexedDataMapOfShapeListOfShape`` edge -> faces, regularity encoded first."""
    from OCP.BRepLib import BRepLib
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    BRepLib.EncodeRegularity_s(shape, REGULARITY_ANGLE)  # mark tangent (G1) edges as regular
    emap = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, emap)
    return emap


@dataclass(frozen=True)
class FaceGraph:
    """The faces of a B-rep and the edges between them, with the cheap measures of both.

    Attributes
    ----------
    faces : list of TopoDS_Face
        In ``TopExp.MapShapes`` order (the shape's face numbering, from 0).
    area : (n,) float64
        Area of each face.
    pairs : (e, 2) int64
        The two faces of each edge (``i == j`` for a seam; ``-1`` as the second entry for a
        free edge, an edge of more than two faces keeps its first two).
    length : (e,) float64
        Length of each edge.
    kind : list of str
        :func:`edge_kind` of each edge.
    edges : list of TopoDS_Edge
    radius : (n,) float64
        The smallest radius of curvature of each analytic face (cylinder, cone at its
        smaller end, sphere, torus: its tube), ``inf`` for planes and free-form faces.
    """

    faces: list[Any]
    area: np.ndarray
    pairs: np.ndarray
    length: np.ndarray
    kind: list[str]
    edges: list[Any]
    radius: np.ndarray | None = None

    def dihedral_deg(self, k: int, n_samples: int = 3) -> float:
        """The largest angle (degrees) between the two faces' outward normals along edge ``k``
        (0 on a tangent edge, 90 on a box edge); ``nan`` for a free, seam or degenerate edge."""
        i, j = (int(x) for x in self.pairs[k])
        if j < 0 or i == j or self.kind[k] == "degenerate":
            return float("nan")
        return _edge_angle_deg(self.edges[k], self.faces[i], self.faces[j], n_samples)


def face_graph(shape: Any) -> FaceGraph:
    """The :class:`FaceGraph` of a shape (regularity encoded first, see :func:`edge_face_map`).

    Cost: one area per face and one length per edge (milliseconds for a few hundred faces).
    """
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from checker_cad.adapters.inputs import require_faces, to_occ_shape

    shape = to_occ_shape(shape)
    faces = require_faces(shape)
    fmap = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, fmap)
    area = np.empty(len(faces))
    for i, f in enumerate(faces):
        props = GProp_GProps()
        BRepGProp.SurfaceProperties_s(f, props, 1e-3)  # 0.1 % is plenty for planning
        area[i] = props.Mass()
    emap = edge_face_map(shape)
    pairs, length, kind, edges = [], [], [], []
    for k in range(1, emap.Extent() + 1):
        edge = TopoDS.Edge_s(emap.FindKey(k))
        anc = _ancestors(emap.FindFromIndex(k))
        idx = [fmap.FindIndex(f) - 1 for f in anc[:2]] + [-1]
        props = GProp_GProps()
        BRepGProp.LinearProperties_s(edge, props)
        pairs.append(idx[:2])
        length.append(props.Mass())
        kind.append(edge_kind(edge, anc))
        edges.append(edge)
    return FaceGraph(faces, area, np.asarray(pairs, dtype=np.int64).reshape(-1, 2),
                     np.asarray(length, dtype=np.float64), kind, edges,
                     np.array([analytic_radius(f) for f in faces], dtype=np.float64))


def analytic_radius(face: Any) -> float:
    """The smallest radius of curvature of an analytic face (see :attr:`FaceGraph.radius`):
    read from its surface's definition, no sampling; ``inf`` for a plane or a free-form face."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools
    from OCP.GeomAbs import GeomAbs_Cone, GeomAbs_Cylinder, GeomAbs_Sphere, GeomAbs_Torus

    ad = BRepAdaptor_Surface(face, False)
    kind = ad.GetType()
    if kind == GeomAbs_Cylinder:
        return float(ad.Cylinder().Radius())
    if kind == GeomAbs_Sphere:
        return float(ad.Sphere().Radius())
    if kind == GeomAbs_Torus:
        return float(ad.Torus().MinorRadius())
    if kind == GeomAbs_Cone:
        cone = ad.Cone()
        _, _, v0, v1 = BRepTools.UVBounds_s(face)
        # radius at v along the generatrix: R + v sin(half angle); its normal curvature
        # radius is that over cos(half angle)
        a = cone.SemiAngle()
        ends = [abs(cone.RefRadius() + v * np.sin(a)) for v in (v0, v1)]
        r = min(ends) if min(ends) > 0 else max(ends)  # to its apex: the other end's
        return float(r / max(np.cos(a), 1e-12)) if r > 0 else float("inf")
    return float("inf")


def _ancestors(faces: Any) -> list[Any]:
    """The faces of a ``TopTools_ListOfShape`` (first and last, padded to its length: iterating
    the list through the bindings costs about 0.5 ms per edge)."""
    n = faces.Extent()
    if n <= 1:
        return [faces.First()] if n else []
    return [faces.First(), faces.Last()] + [faces.First()] * (n - 2)


def _edge_angle_deg(edge: Any, f1: Any, f2: Any, n_samples: int) -> float:
    """Largest angle between the oriented normals of ``f1`` and ``f2`` at ``n_samples``
    points along their common ``edge`` (read through the edge's curves on both faces)."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve2d, BRepAdaptor_Surface
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopoDS import TopoDS

    def normals(face: Any) -> np.ndarray:
        face = TopoDS.Face_s(face)
        c2d, surf = BRepAdaptor_Curve2d(edge, face), BRepAdaptor_Surface(face, False)
        t = np.linspace(c2d.FirstParameter(), c2d.LastParameter(), n_samples + 2)[1:-1]
        out = np.zeros((len(t), 3))
        for m, ti in enumerate(t):
            uv, p, du, dv = c2d.Value(float(ti)), gp_Pnt(), gp_Vec(), gp_Vec()
            surf.D1(uv.X(), uv.Y(), p, du, dv)
            n = du.Crossed(dv)
            out[m] = (n.X(), n.Y(), n.Z())
        if face.Orientation() == TopAbs_REVERSED:
            out = -out
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)

    try:
        a, b = normals(f1), normals(f2)
    except Exception:  # no curve of the edge on a face (a bad B-rep): count it as sharp
        return 180.0
    cos = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def smooth_groups(graph: FaceGraph) -> list[list[int]]:
    """The faces of each smooth region (see :func:`smooth_regions`), as face indices."""
    n = len(graph.faces)
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for k, kind in enumerate(graph.kind):
        if kind == "smooth":
            a, b = (root(int(x)) for x in graph.pairs[k])
            parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda g: (-len(g), g[0]))


def group_shape(graph: FaceGraph, group: list[int]) -> Any:
    """One region as a shape: the face itself for one face, else a compound of its faces."""
    from checker_cad.adapters.inputs import _compound

    return graph.faces[group[0]] if len(group) == 1 else _compound([graph.faces[i] for i in group])


def smooth_regions(shape: Any) -> list[Any]:
    """Group the faces of ``shape`` into smooth regions.

    Two faces are in the same region when a chain of smooth (tangent) edges joins them;
    sharp edges separate regions. Faces keep their orientation in ``shape`` (outward normals
    stay outward).

    Parameters
    ----------
    shape : build123d / cadquery / OCP shape

    Returns
    -------
    list of TopoDS_Shape
        One shape per region, largest region (by face count) first, ties in face order. A
        one-face region is the ``TopoDS_Face`` itself, otherwise a ``TopoDS_Compound`` of its
        faces. A shape with a single smooth region gives a list of one element.

    Raises
    ------
    NoFacesError
        The shape has no faces.
    """
    graph = face_graph(shape)
    return [group_shape(graph, g) for g in smooth_groups(graph)]


def is_flat(shape: Any) -> bool:
    """Whether every face of the shape lies on a plane."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane

    from checker_cad.adapters.inputs import shape_faces

    faces = shape_faces(shape)
    return bool(faces) and all(BRepAdaptor_Surface(f).GetType() == GeomAbs_Plane for f in faces)

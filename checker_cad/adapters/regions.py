"""Smooth regions of a B-rep: faces joined across smooth (tangent) edges, split at sharp ones.

An edge between two faces is *sharp* when OCP rates its continuity ``GeomAbs_C0`` after
``BRepLib.EncodeRegularity`` (angular tolerance :data:`REGULARITY_ANGLE`, radians) has marked
the tangent (G1) edges as regular. This is the test :class:`~checker_cad.adapters.projector.BrepProjector`
uses for its sharp feature curves (:func:`edge_kind` is shared by both).

CAD libraries are imported lazily (this module is imported only by CAD-facing code).
"""

from __future__ import annotations

from typing import Any, Literal

__all__ = ["REGULARITY_ANGLE", "edge_face_map", "edge_kind", "is_flat", "smooth_regions"]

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
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from checker_cad.adapters.inputs import _compound, require_faces, to_occ_shape

    shape = to_occ_shape(shape)
    faces = require_faces(shape)
    fmap = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, fmap)
    parent = list(range(len(faces)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    emap = edge_face_map(shape)
    for k in range(1, emap.Extent() + 1):
        anc = list(emap.FindFromIndex(k))
        if edge_kind(TopoDS.Edge_s(emap.FindKey(k)), anc) != "smooth":
            continue
        a, b = (root(fmap.FindIndex(f) - 1) for f in anc)
        parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(len(faces)):
        groups.setdefault(root(i), []).append(i)
    ordered = sorted(groups.values(), key=lambda g: (-len(g), g[0]))
    return [faces[g[0]] if len(g) == 1 else _compound([faces[i] for i in g]) for g in ordered]


def is_flat(shape: Any) -> bool:
    """Whether every face of the shape lies on a plane."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane

    from checker_cad.adapters.inputs import shape_faces

    faces = shape_faces(shape)
    return bool(faces) and all(BRepAdaptor_Surface(f).GetType() == GeomAbs_Plane for f in faces)

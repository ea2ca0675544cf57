"""Load anything a user may hand us: CAD objects, CAD files and mesh files.

Every CAD input becomes a raw OCP ``TopoDS_Shape`` (:func:`to_occ_shape`); every mesh file
becomes a :class:`MeshInput` with all-triangle or all-quad faces (:func:`read_mesh_file`).
:func:`load_input` dispatches on the kind of input and returns one of the two.

Accepted CAD objects: build123d ``Face``/``Shell``/``Solid``/``Part``/``Compound`` (and
builders with a ``.part``/``.sketch``/``.line``), cadquery ``Workplane`` and ``Shape``, a
raw OCP ``TopoDS_Shape``, or a list/tuple of any of these. Files: ``.step``/``.stp``,
``.brep``/``.brp``, ``.iges``/``.igs`` (CAD) and ``.obj``/``.stl``/``.ply``/``.off`` (meshes).

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Literal, Sequence

import numpy as np

from checker_cad.errors import CadInputError, MeshKindError, NoFacesError, OpenSurfaceError

__all__ = [
    "CAD_SUFFIXES",
    "MESH_SUFFIXES",
    "MeshInput",
    "load_input",
    "to_occ_shape",
    "read_cad_file",
    "write_brep",
    "step_length_unit",
    "read_mesh_file",
    "shape_faces",
    "free_edge_count",
    "require_faces",
    "require_closed",
    "shape_bbox",
    "shape_area",
]

log = logging.getLogger("checker_cad.adapters.inputs")

CAD_SUFFIXES = (".step", ".stp", ".brep", ".brp", ".iges", ".igs")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off")


@dataclass(frozen=True)
class MeshInput:
    """A polygon mesh read from a file.

    Attributes
    ----------
    V : (n, 3) float64
        Vertex coordinates, in the file's units.
    F : (m, 3) or (m, 4) int64
        Faces: all triangles or all quads.
    kind : {"tri", "quad"}
    source : str
        Where it came from (the file path).
    """

    V: np.ndarray
    F: np.ndarray
    kind: Literal["tri", "quad"]
    source: str

    @property
    def bbox_diagonal(self) -> float:
        """Length of the bounding-box diagonal."""
        return float(np.linalg.norm(self.V.max(axis=0) - self.V.min(axis=0)))


# ----------------------------------------------------------------------------- CAD objects
def to_occ_shape(obj: Any) -> Any:
    """Convert a build123d / cadquery / OCP object (or a path) to a ``TopoDS_Shape``.

    Parameters
    ----------
    obj : build123d Shape or builder, cadquery Workplane or Shape, TopoDS_Shape, path,
        or a list/tuple of these (combined into one compound).

    Returns
    -------
    OCP.TopoDS.TopoDS_Shape

    Raises
    ------
    CadInputError
        If the object is of an unknown type or empty.
    """
    from OCP.TopoDS import TopoDS_Shape

    if isinstance(obj, TopoDS_Shape):
        if obj.IsNull():
            raise CadInputError("the OCP shape is null: pass a shape with geometry")
        return obj
    if isinstance(obj, (str, os.PathLike)):
        return read_cad_file(obj)
    # build123d builders (BuildPart, BuildSketch, BuildLine) hold their result in an attribute
    for attr in ("part", "sketch", "line"):
        if type(obj).__name__.startswith("Build") and hasattr(obj, attr):
            return to_occ_shape(getattr(obj, attr))
    # cadquery Workplane: the objects on its stack (shapes only)
    if hasattr(obj, "vals") and hasattr(obj, "objects") and hasattr(obj, "workplane"):
        vals = [v for v in obj.vals() if hasattr(v, "wrapped")]
        if not vals:
            raise NoFacesError(
                "the cadquery Workplane holds no shape: end the chain with a solid or face "
                "(e.g. .box(...), .extrude(...)) before passing it"
            )
        return _compound([to_occ_shape(v) for v in vals])
    # build123d and cadquery Shapes both wrap a TopoDS_Shape in `.wrapped`
    wrapped = getattr(obj, "wrapped", None)
    if wrapped is not None and isinstance(wrapped, TopoDS_Shape):
        return to_occ_shape(wrapped)
    if isinstance(obj, (list, tuple)):
        if not obj:
            raise NoFacesError("an empty list of shapes was given: pass at least one face")
        return _compound([to_occ_shape(o) for o in obj])
    raise CadInputError(
        f"cannot use an object of type {type(obj).__name__} as CAD input: pass a build123d "
        "or cadquery shape, a cadquery Workplane, an OCP TopoDS_Shape or a file path "
        f"({', '.join(CAD_SUFFIXES + MESH_SUFFIXES)})"
    )


def _compound(shapes: Sequence[Any]) -> Any:
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    if len(shapes) == 1:
        return shapes[0]
    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for s in shapes:
        builder.Add(comp, s)
    return comp


#: the last file read by :func:`read_cad_file`: ``(path, mtime_ns, size) -> shape`` (a run
#: reads its input twice, to split it into regions and to mesh it: 0.8-1.7 s for a 306-face
#: STEP at load 5, within a small ``--time-limit``)
_LAST_READ: dict[tuple[str, int, int], Any] = {}


def read_cad_file(path: str | os.PathLike[str]) -> Any:
    """Read a STEP, BREP or IGES file into one ``TopoDS_Shape`` (the same file, unchanged
    since, is read once: :data:`_LAST_READ`).

    Raises
    ------
    CadInputError
        If the file is missing, has an unknown suffix or cannot be read.
    NoFacesError
        If it holds no face.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if not p.is_file():
        raise CadInputError(f"CAD file not found: {p}")
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    if key in _LAST_READ:
        return _LAST_READ[key]
    shape = _read_cad_file(p, suffix)
    _LAST_READ.clear()
    _LAST_READ[key] = shape
    return shape


def _read_cad_file(p: Path, suffix: str) -> Any:
    """:func:`read_cad_file`'s reading, by suffix."""
    if suffix in (".brep", ".brp"):
        from OCP.BRep import BRep_Builder
        from OCP.BRepTools import BRepTools
        from OCP.TopoDS import TopoDS_Shape

        shape = TopoDS_Shape()
        ok = BRepTools.Read_s(shape, str(p), BRep_Builder())
        if not ok or shape.IsNull():
            raise CadInputError(f"could not read BREP file {p}: is it an OpenCASCADE .brep?")
    elif suffix in (".step", ".stp", ".iges", ".igs"):
        shape = _read_exchange_file(p, suffix)
    else:
        raise CadInputError(
            f"unknown CAD file suffix {suffix!r} of {p}: use one of {', '.join(CAD_SUFFIXES)}"
        )
    require_faces(shape, what=str(p))
    return shape


@contextlib.contextmanager
def _stdout_silenced() -> Iterator[None]:
    """Send file descriptor 1 to the null device (OCCT's reader prints its errors there)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def _read_exchange_file(p: Path, suffix: str) -> Any:
    """Read a STEP or IGES file in its own length unit (see :func:`step_length_unit`).

    Raises
    ------
    CadInputError
        An empty file, or one the reader refuses (not STEP / IGES).
    NoFacesError
        Nothing transferable in it.
    """
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static

    kind = "STEP" if suffix in (".step", ".stp") else "IGES"
    with open(p, "rb") as fh:
        head = fh.read(4096)
    if not head.strip() and p.stat().st_size <= 4096:
        raise CadInputError(f"input file is empty: {p}")
    if kind == "STEP":
        from OCP.STEPControl import STEPControl_Reader

        reader = STEPControl_Reader()
        unit = step_length_unit(p)
    else:
        from OCP.IGESControl import IGESControl_Reader

        reader = IGESControl_Reader()
        unit = ("mm", 1.0)
    saved = Interface_Static.CVal_s("xstep.cascade.unit") or "MM"
    try:
        with _stdout_silenced():
            Interface_Static.SetCVal_s("xstep.cascade.unit", _OCCT_UNIT.get(unit[0], "MM"))
            status = reader.ReadFile(str(p))
            if status != IFSelect_RetDone:
                raise CadInputError(f"not a {kind} file ({p}: the {kind} reader cannot parse it)")
            if kind == "STEP":  # the file's own unit, not OCCT's mm (IGES stays in mm)
                reader.SetSystemLengthUnit(unit[1])
            reader.TransferRoots()
            shape = reader.OneShape()
    finally:
        Interface_Static.SetCVal_s("xstep.cascade.unit", saved)
    if shape is None or shape.IsNull():
        raise NoFacesError(f"{p} holds no transferable shape: export surfaces or solids")
    return shape


_OCCT_UNIT = {"mm": "MM", "cm": "CM", "m": "M", "km": "KM", "um": "UM",
              "inch": "INCH", "ft": "FT", "mil": "MIL"}


_SI_PREFIX = {"": 1e3, "$": 1e3, ".MILLI.": 1.0, ".CENTI.": 10.0, ".DECI.": 100.0, ".KILO.": 1e6,
              ".MICRO.": 1e-3}
_NAMED_UNITS = {"INCH": ("inch", 25.4), "FOOT": ("ft", 304.8), "FEET": ("ft", 304.8), "MIL": ("mil", 0.0254)}
_SI_NAMES = {1e3: "m", 1.0: "mm", 10.0: "cm", 100.0: "dm", 1e6: "km", 1e-3: "um"}


def step_length_unit(path: str | os.PathLike[str]) -> tuple[str, float]:
    """The length unit a STEP file is written in: ``(name, size in mm)``.

    Read from the file's ``LENGTH_UNIT`` entity (``SI_UNIT`` prefix or a
    ``CONVERSION_BASED_UNIT`` name); ``("mm", 1.0)`` when none is found.
    """
    import re

    with open(path, "rb") as fh:
        text = fh.read(4_000_000).decode("latin-1", errors="replace")
    for stmt in re.findall(r"=\s*\(([^;]*LENGTH_UNIT[^;]*)\)\s*;", text):
        m = re.search(r"CONVERSION_BASED_UNIT\s*\(\s*'([^']+)'", stmt)
        if m:
            name = m.group(1).strip().upper()
            if name in _NAMED_UNITS:
                return _NAMED_UNITS[name]
        m = re.search(r"SI_UNIT\s*\(\s*(\.\w+\.|\$)\s*,\s*\.METRE\.\s*\)", stmt)
        if m and m.group(1) in _SI_PREFIX:
            f = _SI_PREFIX[m.group(1)]
            return _SI_NAMES[f], f
    return "mm", 1.0


def write_brep(shape: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``shape`` as an OpenCASCADE BREP file (used to hand shapes to gmsh)."""
    from OCP.BRepTools import BRepTools

    p = Path(path)
    if not BRepTools.Write_s(shape, str(p)):
        raise CadInputError(f"could not write BREP file {p}")
    return p


def shape_faces(shape: Any) -> list[Any]:
    """All faces of ``shape`` as ``TopoDS_Face`` objects, in exploration order (no duplicates)."""
    shape = to_occ_shape(shape)
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    fmap = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, fmap)
    return [TopoDS.Face_s(fmap.FindKey(i)) for i in range(1, fmap.Extent() + 1)]


def require_faces(shape: Any, *, what: str = "the shape") -> list[Any]:
    """Return the faces of ``shape``; raise :class:`NoFacesError` if there is none."""
    faces = shape_faces(shape)
    if not faces:
        raise NoFacesError(
            f"{what} has no faces (it is a wire, an edge, a point or empty): pass a face, a "
            "shell or a solid, e.g. make a surface from the wire first"
        )
    return faces


def free_edge_count(shape: Any) -> int:
    """Number of non-degenerate edges that belong to exactly one face (open edges)."""
    shape = to_occ_shape(shape)
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    emap = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, emap)
    n = 0
    for i in range(1, emap.Extent() + 1):
        if emap.FindFromIndex(i).Size() == 1 and not BRep_Tool.Degenerated_s(
            TopoDS.Edge_s(emap.FindKey(i))
        ):
            n += 1
    return n


def require_closed(shape: Any, *, what: str = "the shape") -> None:
    """Raise :class:`OpenSurfaceError` unless every edge of ``shape`` is shared by two faces."""
    require_faces(shape, what=what)
    n_open = free_edge_count(shape)
    if n_open:
        raise OpenSurfaceError(
            f"{what} was expected to be a closed surface but has {n_open} open edge(s): sew "
            "its faces into a closed shell or solid (e.g. BRepBuilderAPI_Sewing / "
            "build123d Shell/Solid), or mesh it as an open surface (closed=False)",
            n_open_edges=n_open,
        )


def shape_bbox(shape: Any) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box ``(lo (3,), hi (3,))`` of ``shape`` (optimal, untoleranced)."""
    shape = to_occ_shape(shape)
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    if box.IsVoid():
        raise NoFacesError("the shape has no geometry to bound")
    x0, y0, z0, x1, y1, z1 = box.Get()
    return np.array([x0, y0, z0]), np.array([x1, y1, z1])


def shape_area(shape: Any) -> float:
    """Total surface area of ``shape``."""
    shape = to_occ_shape(shape)
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    return float(props.Mass())


# ------------------------------------------------------------------------------ mesh files
def _read_obj(path: Path) -> tuple[np.ndarray, list[list[int]]]:
    """The one OBJ parser (:func:`checker_cad.io.obj.read_obj_arrays`: refuses binary and
    UTF-16 files, bad numbers and indices, with the line)."""
    from checker_cad.io.obj import read_obj_arrays

    V, faces, _ = read_obj_arrays(path)
    return V, faces


def _read_off(path: Path) -> tuple[np.ndarray, list[list[int]]]:
    tokens: list[str] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            line = line.split("#", 1)[0]
            tokens.extend(line.split())
    if not tokens or not tokens[0].endswith("OFF"):
        raise CadInputError(f"{path} is not an ASCII OFF file (no OFF header)")
    pos = 1
    nv, nf = int(tokens[pos]), int(tokens[pos + 1])
    pos += 3
    V = np.asarray(tokens[pos : pos + 3 * nv], dtype=np.float64).reshape(nv, 3)
    pos += 3 * nv
    faces = []
    for _ in range(nf):
        k = int(tokens[pos])
        faces.append([int(t) for t in tokens[pos + 1 : pos + 1 + k]])
        pos += 1 + k
    return V, faces


def _polygons_to_array(
    V: np.ndarray, faces: list[list[int]], path: Path
) -> tuple[np.ndarray, Literal["tri", "quad"]]:
    if not faces:
        raise NoFacesError(f"{path} has no faces: pass a surface mesh, not a point cloud")
    sides = np.array([len(f) for f in faces])
    kinds = set(np.unique(sides).tolist())
    if kinds == {4}:
        return np.asarray(faces, dtype=np.int64), "quad"
    if kinds == {3}:
        return np.asarray(faces, dtype=np.int64), "tri"
    if kinds == {3, 4}:
        # a mixed mesh is remeshed anyway: split quads along their 0-2 diagonal
        tris = [f for f in faces if len(f) == 3]
        for f in faces:
            if len(f) == 4:
                tris.append([f[0], f[1], f[2]])
                tris.append([f[0], f[2], f[3]])
        log.info("%s mixes triangles and quads: quads split into triangles", path)
        return np.asarray(tris, dtype=np.int64), "tri"
    bad = int(np.flatnonzero((sides != 3) & (sides != 4))[0])
    raise MeshKindError(
        f"{path}: face {bad} has {int(sides[bad])} vertices, expected 3 (triangle mesh) or 4 "
        "(quad mesh): triangulate or quadrangulate the mesh in your modeller first",
        face=bad,
        n_sides=int(sides[bad]),
    )


def read_mesh_file(path: str | os.PathLike[str]) -> MeshInput:
    """Read an OBJ, STL, PLY or OFF mesh file.

    OBJ and ASCII OFF are parsed here so that quads stay quads; STL and PLY (and binary
    OFF) go through trimesh, which returns triangles.

    Returns
    -------
    MeshInput
        With ``F`` of shape (m, 3) (``kind="tri"``) or (m, 4) (``kind="quad"``).

    Raises
    ------
    MeshKindError
        If a face is neither a triangle nor a quad (e.g. a pentagon).
    CadInputError
        If the file is missing, empty or unreadable, or indices are out of range.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if not p.is_file():
        raise CadInputError(f"mesh file not found: {p}")
    if suffix not in MESH_SUFFIXES:
        raise CadInputError(f"unknown mesh suffix {suffix!r} of {p}: use {', '.join(MESH_SUFFIXES)}")
    V: np.ndarray
    if suffix == ".obj":
        V, faces = _read_obj(p)
        F, kind = _polygons_to_array(V, faces, p)
    elif suffix == ".off" and _is_ascii(p):
        V, faces = _read_off(p)
        F, kind = _polygons_to_array(V, faces, p)
    else:
        import trimesh

        try:
            tm = trimesh.load(str(p), force="mesh", process=False)
        except Exception as err:  # trimesh raises many kinds
            raise CadInputError(f"could not read mesh file {p}: {err}") from err
        V = np.asarray(tm.vertices, dtype=np.float64)
        F = np.asarray(tm.faces, dtype=np.int64)
        if F.size == 0:
            raise NoFacesError(f"{p} has no faces: pass a surface mesh, not a point cloud")
        kind = "tri"
        if np.all(np.isfinite(V)) and len(V):
            # STL stores every triangle's corners separately: weld coincident corners
            from checker_cad.mesh.cleanup import merge_close_vertices

            diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
            V, F = merge_close_vertices(V, F, 1e-10 * diag)
    if V.size == 0:
        raise NoFacesError(f"{p} has no vertices")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(V), axis=1))[0])
        raise CadInputError(f"{p}: vertex {bad} has a non-finite coordinate; fix the file")
    if F.min() < 0 or F.max() >= len(V):
        raise CadInputError(f"{p}: a face index is out of range 0..{len(V) - 1}")
    return MeshInput(V=V, F=F, kind=kind, source=str(p))


def _is_ascii(p: Path) -> bool:
    with open(p, "rb") as fh:
        head = fh.read(512)
    return b"\0" not in head


# ------------------------------------------------------------------------------- dispatch
def load_input(obj: Any) -> Any | MeshInput:
    """Load ``obj`` as a CAD shape (``TopoDS_Shape``) or a :class:`MeshInput`.

    Paths with a mesh suffix give a :class:`MeshInput`, a :class:`MeshInput` passes through;
    everything else goes to :func:`to_occ_shape` and is checked to have faces.
    """
    if isinstance(obj, MeshInput):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        suffix = Path(obj).suffix.lower()
        if suffix in MESH_SUFFIXES:
            return read_mesh_file(obj)
        if suffix not in CAD_SUFFIXES:
            raise CadInputError(
                f"unknown input suffix {suffix!r} of {obj}: use one of "
                f"{', '.join(CAD_SUFFIXES + MESH_SUFFIXES)}"
            )
    shape = to_occ_shape(obj)
    require_faces(shape, what=f"the {type(obj).__name__} input")
    return shape

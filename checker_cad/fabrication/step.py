"""STEP export: one valid OCP solid per panel, all in one file.

Each solid is assembled directly from its B-rep faces (planar polygons for prism panels,
triangles otherwise) with shared vertices and edges, so no sewing is needed:
``BRepBuilderAPI_MakeVertex/MakeEdge`` once per corner/edge -> ``BRepBuilderAPI_MakeWire`` ->
``BRepBuilderAPI_MakeFace(gp_Pln(outward normal), wire)`` -> ``BRep_Builder`` shell ->
``BRepBuilderAPI_MakeSolid``, then a check with
``BRepCheck_Analyzer`` and ``BRepGProp`` (positive volume).  Panels whose direct build fails
fall back to ``BRepBuilderAPI_Sewing`` + ``ShapeFix_Solid``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from checker_cad.errors import ExportError

__all__ = ["panel_solid", "write_step", "read_step_solids", "quiet_occt", "crossed_panels"]

log = logging.getLogger("checker_cad.fabrication.step")


@contextlib.contextmanager
def quiet_occt() -> Iterator[None]:
    """Silence OCCT's default messenger (the STEP translator's statistics on stdout)."""
    from OCP.Message import Message, Message_Gravity

    printers = Message.DefaultMessenger_s().Printers()
    saved = []
    for printer in printers:
        saved.append((printer, printer.GetTraceLevel()))
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    try:
        yield
    finally:
        for printer, level in saved:
            printer.SetTraceLevel(level)


def _solid_volume(shape: Any) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


def _direct_solid(V: np.ndarray, faces: Sequence[np.ndarray]) -> Any:
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeSolid,
        BRepBuilderAPI_MakeVertex,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt
    from OCP.TopoDS import TopoDS_Shell

    coords = [tuple(p) for p in np.asarray(V, dtype=np.float64).tolist()]
    vertices = [BRepBuilderAPI_MakeVertex(gp_Pnt(*p)).Vertex() for p in coords]
    edges: dict[tuple[int, int], Any] = {}
    builder = BRep_Builder()
    shell = TopoDS_Shell()
    builder.MakeShell(shell)
    for face in faces:
        idx = [int(i) for i in face]
        wire = BRepBuilderAPI_MakeWire()
        for a, b in zip(idx, idx[1:] + idx[:1]):
            key = (a, b) if a < b else (b, a)
            edge = edges.get(key)
            if edge is None:
                edge = BRepBuilderAPI_MakeEdge(vertices[key[0]], vertices[key[1]]).Edge()
                edges[key] = edge
            wire.Add(edge)
        if not wire.IsDone():
            return None
        # Newell normal (outward) and centroid in plain Python: faces have 3-4 corners, where
        # numpy's per-call overhead would dominate
        pts = [coords[i] for i in idx]
        nx = ny = nz = 0.0
        for (x0, y0, z0), (x1, y1, z1) in zip(pts, pts[1:] + pts[:1]):
            nx += (y0 - y1) * (z0 + z1)
            ny += (z0 - z1) * (x0 + x1)
            nz += (x0 - x1) * (y0 + y1)
        length = (nx * nx + ny * ny + nz * nz) ** 0.5
        if length <= 0.0:
            return None
        cx = sum(p[0] for p in pts) / len(pts)
        cy = sum(p[1] for p in pts) / len(pts)
        cz = sum(p[2] for p in pts) / len(pts)
        plane = gp_Pln(gp_Pnt(cx, cy, cz), gp_Dir(nx / length, ny / length, nz / length))
        maker = BRepBuilderAPI_MakeFace(plane, wire.Wire(), True)
        if not maker.IsDone():
            return None
        builder.Add(shell, maker.Face())
    shell.Closed(True)
    solid_maker = BRepBuilderAPI_MakeSolid(shell)
    if not solid_maker.IsDone():
        return None
    return solid_maker.Solid()


def _sewn_solid(V: np.ndarray, triangles: np.ndarray, tol: float) -> Any:
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakePolygon,
        BRepBuilderAPI_MakeSolid,
        BRepBuilderAPI_Sewing,
    )
    from OCP.gp import gp_Pnt
    from OCP.ShapeFix import ShapeFix_Solid
    from OCP.TopoDS import TopoDS

    sewing = BRepBuilderAPI_Sewing(tol)
    for tri in triangles:
        poly = BRepBuilderAPI_MakePolygon()
        for i in tri:
            poly.Add(gp_Pnt(*map(float, V[int(i)])))
        poly.Close()
        sewing.Add(BRepBuilderAPI_MakeFace(poly.Wire(), True).Face())
    sewing.Perform()
    shell = TopoDS.Shell_s(sewing.SewedShape())
    solid = BRepBuilderAPI_MakeSolid(shell).Solid()
    fixer = ShapeFix_Solid(solid)
    fixer.Perform()
    return fixer.Solid()


def panel_solid(panel: Any) -> Any:
    """Build the OCP ``TopoDS_Solid`` of one panel and check it.

    Parameters
    ----------
    panel : checker_cad.fabrication.Panel

    Returns
    -------
    TopoDS_Solid
        Valid (``BRepCheck_Analyzer``) with positive volume.

    Raises
    ------
    ExportError
        When no valid solid of positive volume can be built.
    """
    from OCP.BRepCheck import BRepCheck_Analyzer

    V = np.asarray(panel.V, dtype=np.float64)
    solid = _direct_solid(V, panel.faces)
    ok = solid is not None and BRepCheck_Analyzer(solid).IsValid() and _solid_volume(solid) > 0
    if not ok:
        log.info("panel %d: direct B-rep failed, sewing its triangles", panel.id)
        size = float(np.ptp(V, axis=0).max())
        solid = _sewn_solid(V, np.asarray(panel.F), 1e-6 * size)
        if not (BRepCheck_Analyzer(solid).IsValid() and _solid_volume(solid) > 0):
            raise ExportError(
                f"panel {panel.id} ({panel.kind}) gives no valid OCP solid; try a smaller gap or "
                "thickness"
            )
    return solid


def write_step(
    path: str | os.PathLike[str],
    panels: Sequence[Any],
    *,
    names: bool = True,
    progress: Callable[[int, int], None] | None = None,
    units: str = "mm",
) -> dict[str, Any]:
    """Write all panels as one STEP file (one solid per panel), atomically.

    Parameters
    ----------
    path : path-like
        Target ``.step`` file (AP214, in ``units``).
    panels : sequence of Panel
    names : bool
        Write an assembly through OCP's XCAF document (``STEPCAFControl_Writer``) in which
        every solid is a part named ``"<kind>_<id>"`` (e.g. ``black_12``) and coloured dark or
        light, so CAD tools list the panels by id.  With ``False`` a plain compound of solids
        is written (``STEPControl_Writer``).  Both re-read as exactly one solid per panel.
    progress : callable, optional
        ``progress(n_done, n_total)`` while the solids are built.
    units : str
        Length unit of the panels' coordinates (``mm``, ``cm``, ``m``, ``in``, ...): the file
        is written in it (OCCT's ``write.step.unit``), unknown units as millimetres.

    Returns
    -------
    dict
        ``{"n_solids": int, "volume": float (total OCP volume), "named": bool}``.

    Raises
    ------
    ExportError
        A panel without a valid solid, or the STEP writer failing.
    """
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    from checker_cad.io.atomic import atomic_path

    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    total_volume = 0.0
    n = len(panels)
    for k, panel in enumerate(panels):
        solid = panel_solid(panel)
        total_volume += _solid_volume(solid)
        builder.Add(compound, solid)
        if progress is not None and (k % 32 == 0 or k == n - 1):
            progress(k + 1, n)
    with quiet_occt():
        with _cascade_unit(units), atomic_path(path) as tmp:
            writer = _named_writer(compound, panels) if names else _plain_writer(compound)
            if not _write_ok(writer.Write(str(tmp))):
                raise ExportError(f"OCP's STEP writer failed for {path}")
            _make_reproducible(tmp)
    return {"n_solids": n, "volume": total_volume, "named": bool(names)}


def _make_reproducible(path: Any) -> None:
    """Rewrite OCCT's file in canonical form: fixed header time, occurrence ids counted from
    1, the colour section in a content order (:func:`~checker_cad.io.step_text.canonical_step`)."""
    from checker_cad.io.reproducible import iso_timestamp
    from checker_cad.io.step_text import canonical_step

    with open(path, encoding="latin-1", newline="") as fh:
        text = fh.read()
    with open(path, "w", encoding="latin-1", newline="") as fh:
        fh.write(canonical_step(text, iso_timestamp()))


def _write_ok(status: Any) -> bool:
    from OCP.IFSelect import IFSelect_RetDone

    return status == IFSelect_RetDone


#: OCCT's names of the length units (``xstep.cascade.unit``, ``write.step.unit``)
OCCT_UNITS = {"mm": "MM", "cm": "CM", "m": "M", "km": "KM", "um": "UM", "in": "INCH",
              "inch": "INCH", "ft": "FT", "mil": "MIL"}


@contextlib.contextmanager
def _cascade_unit(units: str) -> Iterator[None]:
    """Let OCCT take shapes as in ``units`` and write the file in them (``xstep.cascade.unit``,
    ``write.step.unit``, AP214); the previous settings are restored after."""
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Controller

    STEPControl_Controller.Init_s()
    name = OCCT_UNITS.get(str(units).lower(), "MM")
    keys = ("xstep.cascade.unit", "write.step.unit", "write.step.schema")
    saved = [Interface_Static.CVal_s(k) for k in keys]
    for key, value in zip(keys, (name, name, "AP214")):
        Interface_Static.SetCVal_s(key, value)
    try:
        yield
    finally:
        for key, value in zip(keys, saved):
            if value:
                Interface_Static.SetCVal_s(key, value)


def _plain_writer(compound: Any) -> Any:
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    if writer.Transfer(compound, STEPControl_AsIs) != IFSelect_RetDone:
        raise ExportError("OCP could not transfer the panel compound to STEP")
    return writer


def _named_writer(compound: Any, panels: Sequence[Any]) -> Any:
    """An XCAF assembly: one named, coloured part per panel."""
    from OCP.Quantity import Quantity_Color, Quantity_TOC_RGB
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colors = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    root = shapes.AddShape(compound, True)
    TDataStd_Name.Set_s(root, TCollection_ExtendedString("checker_cad_kit"))
    components = TDF_LabelSequence()
    shapes.GetComponents_s(root, components)
    if components.Length() != len(panels):
        raise ExportError(
            f"XCAF made {components.Length()} components for {len(panels)} panels; "
            "write the kit with names=False"
        )
    dark = Quantity_Color(0.10, 0.11, 0.13, Quantity_TOC_RGB)
    light = Quantity_Color(0.95, 0.93, 0.88, Quantity_TOC_RGB)
    for k, panel in enumerate(panels):
        label = components.Value(k + 1)
        name = TCollection_ExtendedString(f"{panel.kind}_{panel.id}")
        TDataStd_Name.Set_s(label, name)  # the instance
        part = TDF_Label()
        if shapes.GetReferredShape_s(label, part):
            TDataStd_Name.Set_s(part, name)  # the part (STEP PRODUCT name)
        colors.SetColor(label, dark if panel.kind == "black" else light,
                        XCAFDoc_ColorType.XCAFDoc_ColorSurf)
    writer = STEPCAFControl_Writer()
    writer.SetNameMode(True)
    writer.SetColorMode(True)
    if not writer.Transfer(doc, STEPControl_AsIs):
        raise ExportError("OCP could not transfer the named panel assembly to STEP")
    return writer


def read_step_solids(path: str | os.PathLike[str]) -> list[Any]:
    """Read a STEP file and return its solids (``TopoDS_Solid``), in file order.

    Raises
    ------
    ExportError
        When the file cannot be read.
    """
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    with quiet_occt():
        reader = STEPControl_Reader()
        if reader.ReadFile(str(path)) != IFSelect_RetDone:
            raise ExportError(f"cannot read STEP file {path}")
        reader.TransferRoots()
        shape = reader.OneShape()
    solids = []
    explorer = TopExp_Explorer(shape, TopAbs_SOLID)
    while explorer.More():
        solids.append(TopoDS.Solid_s(explorer.Current()))
        explorer.Next()
    return solids


#: panels thinner than this fraction of the median panel volume are checked the way OCP's STEP
#: reader orients solids (a twisted sliver can be classified inside out)
THIN_VOLUME_FRACTION = 0.2


def crossed_panels(panels: Sequence[Any]) -> list[int]:
    """Positions of the panels with a face whose polygon crosses itself in its plane.

    A bow-tie face (a folded quad) encloses a positive signed volume when one lobe outweighs
    the other, but OCP's STEP reader splits its loop into two and reads the solid inside out
    (or as another solid than the panel): such a panel is no part for a fabricator.

    Parameters
    ----------
    panels : sequence of Panel
        ``V (v, 3)`` and ``faces`` (lists of corner indices).

    Returns
    -------
    list of int
        Positions in ``panels`` (vectorised over all faces: :func:`~checker_cad.io.step_text.
        crossed_loops`).
    """
    from checker_cad.fabrication.step_writer import _topology
    from checker_cad.io.step_text import crossed_loops

    if not panels:
        return []
    t = _topology(panels)
    P = t["P"]
    normal = np.add.reduceat(np.cross(P[t["slot_v"]], P[t["slot_next"]]), t["face_start"],
                             axis=0)  # (f, 3) twice the vector areas (Newell)
    bad = crossed_loops(P[t["slot_v"]], t["face_start"], t["face_sizes"], normal)
    return sorted(set(t["face_owner"][bad].tolist()))


def read_inside_out(panels: Sequence[Any]) -> list[int]:
    """Positions of the panels OCP's STEP reader would turn inside out.

    On reading a solid, OCP (``ShapeFix_Solid``) reverses it when its classifier puts the
    point at infinity inside. On a thin twisted sliver (a white panel of 1.5 % of the median
    volume on a filleted bracket) that classification fails, and the solid is read with
    negative volume although every face is wound outward. Only panels below
    :data:`THIN_VOLUME_FRACTION` of the median volume are checked (about 4 ms each).

    Parameters
    ----------
    panels : sequence of Panel

    Returns
    -------
    list of int
        Positions in ``panels``.
    """
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.TopAbs import TopAbs_IN

    if not panels:
        return []
    vol = np.array([float(p.volume) for p in panels])
    thin = np.flatnonzero(vol < THIN_VOLUME_FRACTION * float(np.median(vol)))
    out = []
    with quiet_occt():
        for i in thin.tolist():
            try:
                solid = panel_solid(panels[i])
            except ExportError:
                out.append(i)  # no valid solid at all: not a panel for the STEP file
                continue
            cls = BRepClass3d_SolidClassifier(solid)
            cls.PerformInfinitePoint(1e-7)
            if cls.State() == TopAbs_IN:
                out.append(i)
    return out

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

__all__ = ["panel_solid", "write_step", "read_step_solids", "quiet_occt"]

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

    vertices = [BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex() for p in V]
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
        pts = V[idx]
        normal = 0.5 * np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)  # Newell, outward
        length = float(np.linalg.norm(normal))
        if length <= 0.0:
            return None
        normal /= length
        plane = gp_Pln(gp_Pnt(*map(float, pts.mean(axis=0))), gp_Dir(*map(float, normal)))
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
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Write all panels as one STEP file (a compound of one solid per panel), atomically.

    Parameters
    ----------
    path : path-like
        Target ``.step`` file.
    panels : sequence of Panel
    progress : callable, optional
        ``progress(n_done, n_total)`` while the solids are built.

    Returns
    -------
    dict
        ``{"n_solids": int, "volume": float}`` (total OCP volume).

    Raises
    ------
    ExportError
        A panel without a valid solid, or the STEP writer failing.
    """
    from OCP.BRep import BRep_Builder
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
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
        writer = STEPControl_Writer()
        Interface_Static.SetCVal_s("write.step.unit", "MM")
        Interface_Static.SetCVal_s("write.step.schema", "AP214")
        if writer.Transfer(compound, STEPControl_AsIs) != IFSelect_RetDone:
            raise ExportError("OCP could not transfer the panel compound to STEP")
        with atomic_path(path) as tmp:
            if writer.Write(str(tmp)) != IFSelect_RetDone:
                raise ExportError(f"OCP's STEP writer failed for {path}")
    return {"n_solids": n, "volume": total_volume}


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

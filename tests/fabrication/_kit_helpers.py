"""Shared helpers of the kit tests: a small curved pattern, and independent readers."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from checker_cad.mesh import checkerboard_pattern, pattern_metrics
from tests.fabrication.test_panels import grid_mesh, grid_normals

BEND = 3e-4


def small_pattern(nx: int = 4, ny: int = 3):
    """A gently curved grid pattern, its normals, metrics and control mesh."""
    mesh = grid_mesh(nx, ny, bend=BEND)
    pattern = checkerboard_pattern(mesh)
    return pattern, grid_normals(pattern.vertices, BEND), pattern_metrics(pattern, mesh), mesh


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def manifest(folder: Path) -> dict:
    return json.loads((Path(folder) / "manifest.json").read_text())


def folder_bytes(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> bytes)."""
    root = Path(folder)
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def self_consistent(folder: Path) -> str:
    """Assert that ``folder`` holds one complete kit whose files match its manifest (hashed
    here with hashlib), and return its run id."""
    m = manifest(folder)
    assert m["sha256"], "a manifest without checksums"
    for name, digest in m["sha256"].items():
        assert sha256(Path(folder) / name) == digest, name
    for name in m["files"].values():
        assert (Path(folder) / name).exists(), name
    report = Path(folder) / "report.json"
    if report.exists():
        assert json.loads(report.read_text())["manifest_sha256"] == sha256(Path(folder) / "manifest.json")
    return m["run_id"]


def step_parts(path: Path) -> list[tuple[str | None, object]]:
    """(name, shape) of every component of a STEP assembly, read with OCP's XCAF reader."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.Transfer(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    free = TDF_LabelSequence()
    tool.GetFreeShapes(free)
    comps = TDF_LabelSequence()
    tool.GetComponents_s(free.Value(1), comps)
    out = []
    for k in range(1, comps.Length() + 1):
        label = comps.Value(k)
        attr = TDataStd_Name()
        name = attr.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), attr) else None
        out.append((name, tool.GetShape_s(label)))
    return out


def occ_volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


def occ_valid(shape) -> bool:
    from OCP.BRepCheck import BRepCheck_Analyzer

    return bool(BRepCheck_Analyzer(shape).IsValid())


def stl_z_range(path: Path) -> tuple[float, float]:
    """min / max z of a binary STL, read with numpy alone."""
    data = Path(path).read_bytes()
    n = int(np.frombuffer(data, "<u4", 1, 80)[0])
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tri = np.frombuffer(data, rec, n, 84)
    return float(tri["v"][..., 2].min()), float(tri["v"][..., 2].max())

"""panelize on STEP input keeps the file's own length unit everywhere (geometry, --edge-length,
manifest, kit.step, kit.3mf), and refuses empty / non-STEP files with one plain line."""

from __future__ import annotations

import json
import re
import zipfile

import numpy as np
import pytest

pytest.importorskip("OCP")


def _write_plane_step(path, half: float, unit: str) -> None:
    """A square plane face of side ``2 * half`` written with STEP length unit ``unit``."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.gp import gp_Pln
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    saved = [Interface_Static.CVal_s(k) for k in ("xstep.cascade.unit", "write.step.unit")]
    Interface_Static.SetCVal_s("xstep.cascade.unit", unit)
    Interface_Static.SetCVal_s("write.step.unit", unit)
    try:
        face = BRepBuilderAPI_MakeFace(gp_Pln(), -half, half, -half, half).Face()
        writer.Transfer(face, STEPControl_AsIs)
        writer.Write(str(path))
    finally:
        for k, v in zip(("xstep.cascade.unit", "write.step.unit"), saved):
            Interface_Static.SetCVal_s(k, v or "MM")


def _step_bbox_mm(path) -> np.ndarray:
    """Extents (3,) of a STEP file as OCP reads it by default (converted to millimetres)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    saved = Interface_Static.CVal_s("xstep.cascade.unit")
    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
    try:
        reader.ReadFile(str(path))
        reader.TransferRoots()
        box = Bnd_Box()
        BRepBndLib.Add_s(reader.OneShape(), box)
    finally:
        Interface_Static.SetCVal_s("xstep.cascade.unit", saved or "MM")
    b = np.array(box.Get())
    return b[3:] - b[:3]


def _3mf_extent(path) -> tuple[str, np.ndarray]:
    """The model unit and the x/y extents (2,) of a 3MF file's vertices."""
    with zipfile.ZipFile(path) as z:
        name = next(n for n in z.namelist() if n.endswith(".model"))
        text = z.read(name).decode()
    unit = re.search(r'<model unit="([^"]+)"', text).group(1)
    xs = np.array([float(v) for v in re.findall(r' x="([^"]+)"', text)])
    ys = np.array([float(v) for v in re.findall(r' y="([^"]+)"', text)])
    return unit, np.array([np.ptp(xs), np.ptp(ys)])


@pytest.mark.parametrize("unit, side, edge, unit_3mf, mm_per_unit",
                         [("M", 4.0, 0.5, "meter", 1000.0), ("MM", 4000.0, 500.0, "millimeter", 1.0),
                          ("INCH", 40.0, 5.0, "inch", 25.4)])
def test_panelize_keeps_the_step_unit(tmp_path, unit, side, edge, unit_3mf, mm_per_unit):
    from checker_cad.cli import main

    src = tmp_path / f"plane_{unit}.step"
    _write_plane_step(src, side / 2, unit)
    out = tmp_path / "out"
    code = main(["panelize", str(src), "--out", str(out), "--edge-length", str(edge),
                 "--max-iter", "5", "--no-progress"])
    assert code == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["units"] == unit.lower()
    got_unit, ext = _3mf_extent(out / "kit.3mf")
    assert got_unit == unit_3mf
    np.testing.assert_allclose(ext, [side, side], rtol=0.01)
    # kit.step says its unit: OCP's default (mm) reading gives the input's physical size
    np.testing.assert_allclose(_step_bbox_mm(out / "kit.step")[:2], [side * mm_per_unit] * 2,
                               rtol=0.01)


@pytest.mark.parametrize("content, message", [("", "input file is empty"),
                                              ("just some text\n", "not a STEP file (")])
def test_bad_step_files_give_one_plain_line(tmp_path, capfd, content, message):
    from checker_cad.cli import main

    src = tmp_path / "bad.step"
    src.write_text(content)
    out = tmp_path / "out"
    code = main(["panelize", str(src), "--out", str(out), "--no-progress"])
    captured = capfd.readouterr()
    assert code == 2
    assert captured.out == ""
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and message in lines[0]
    assert "IFSelect" not in captured.err and "****" not in captured.err
    assert not out.exists()

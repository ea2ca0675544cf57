"""Issue 15: a panel with a self-crossing (bow-tie) face encloses a positive signed volume, but
OCP's STEP reader splits the face and reads the solid inside out. The kit leaves it out (named
in the manifest's ``inside_out``) and its STEP re-read agrees with OCP."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("OCP")

from checker_cad.mesh.pattern import checkerboard_pattern  # noqa: E402
from checker_cad.mesh.primitives import grid  # noqa: E402

#: the boundary white face 4 of the 4 x 3 grid's pattern (panel 16) is
#: ``[v, (6, 0), (4, 1.5), (2, 0)]``; its control vertex v (pattern vertex 35, in no other
#: face) moved to (2.5, 0.5) folds it into a bow-tie whose larger lobe still winds outward
BOWTIE_VERTEX, BOWTIE_AT, BOWTIE_ID = 35, (2.5, 0.5), 16


def _bowtie_pattern():
    pattern = checkerboard_pattern(grid(4, 3, size=(4.0, 3.0)))
    assert not (np.asarray(pattern.black) == BOWTIE_VERTEX).any()
    P = pattern.vertices.copy()
    P[BOWTIE_VERTEX, :2] = BOWTIE_AT
    N = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    return dataclasses.replace(pattern, vertices=P), N


def _ocp_solids(path):
    """Independent re-read: OCP's STEP reader, each solid's volume and validity."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    explorer = TopExp_Explorer(reader.OneShape(), TopAbs_SOLID)
    out = []
    while explorer.More():
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(explorer.Current(), props)
        out.append((float(props.Mass()), bool(BRepCheck_Analyzer(explorer.Current()).IsValid())))
        explorer.Next()
    return out


def test_crossed_loops_finds_a_bowtie_and_passes_simple_polygons():
    from checker_cad.io.step_text import crossed_loops

    loops = [[(0, 0), (4, 0), (4, 1), (0, 1)],         # rectangle
             [(0, 0), (4, 0), (2, 1), (4, 2), (0, 2)],  # concave, simple
             [(0, 0), (4, 0), (0, 1), (4, 1)],          # bow-tie
             [(0, 0), (1, 0), (0, 1)],                  # triangle
             [(2.5, 0.5), (6, 0), (4, 1.5), (2, 0)]]    # the test pattern's folded face
    Q = np.concatenate([np.c_[np.asarray(q, float), np.full(len(q), 7.0)] for q in loops])
    sizes = np.array([len(q) for q in loops])
    start = np.r_[0, np.cumsum(sizes)[:-1]]
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, -0.8], [0.0, 0.8, 0.6]])  # any plane
    got = crossed_loops(Q @ tilt.T, start, sizes, np.tile([0.0, 0.0, 1.0], (5, 1)) @ tilt.T)
    assert got.tolist() == [False, False, True, False, True]


def test_bowtie_panel_disagrees_with_ocp_and_the_reread_now_says_so(tmp_path):
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.kit_exporters import check_step_solids
    from checker_cad.fabrication.panels import thicken_pattern
    from checker_cad.fabrication.step_writer import write_step_direct

    pattern, N = _bowtie_pattern()
    panels = thicken_pattern(pattern, N, 0.05)
    k = next(i for i, p in enumerate(panels) if p.id == BOWTIE_ID)
    assert panels[k].volume > 0  # the signed volume the numpy re-read used to trust
    path = tmp_path / "kit.step"
    write_step_direct(path, panels)
    ocp = _ocp_solids(path)
    assert len(ocp) == len(panels)
    assert [i for i, (v, _) in enumerate(ocp) if v <= 0] == [k]  # OCP: inside out
    assert ocp[k][0] == pytest.approx(-panels[k].volume, rel=1e-6)
    with pytest.raises(ExportError, match=rf"crossing itself \(white_{BOWTIE_ID}\)"):
        check_step_solids(path, panels)


def test_kit_drops_the_bowtie_and_every_ocp_solid_is_positive(tmp_path):
    import trimesh

    from checker_cad.fabrication.kit import write_kit

    pattern, N = _bowtie_pattern()
    kit = write_kit(tmp_path / "kit", pattern, N, 0.05, units="mm")
    dropped = kit.manifest["inside_out"]
    assert [d["id"] for d in dropped] == [BOWTIE_ID] and "crossing itself" in dropped[0]["reason"]
    ids = [p.id for p in kit.panels]
    assert BOWTIE_ID not in ids and len(ids) == pattern.n_black + pattern.n_white - 1
    ocp = _ocp_solids(tmp_path / "kit" / "kit.step")
    assert len(ocp) == kit.manifest["n_panels"] == len(kit.manifest["panels"]) == len(ids)
    assert all(v > 0 and valid for v, valid in ocp)
    vol = np.array([v for v, _ in ocp])
    assert vol == pytest.approx([p.volume for p in kit.panels], rel=1e-6)
    mesh = trimesh.load(tmp_path / "kit" / "kit.stl")
    assert mesh.is_watertight and mesh.volume == pytest.approx(vol.sum(), rel=1e-6)

"""STEP (one valid solid per panel) and STL (watertight) export."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")
trimesh = pytest.importorskip("trimesh")

from checker_cad.fabrication import (  # noqa: E402
    panel_solid,
    panels_mesh,
    read_step_solids,
    thicken_pattern,
    write_step,
    write_stl,
)
from checker_cad.mesh import checkerboard_pattern  # noqa: E402

from tests.fabrication.test_panels import grid_mesh, grid_normals  # noqa: E402


@pytest.fixture(scope="module")
def panels():
    bend = 5e-4
    mesh = grid_mesh(5, 4, bend=bend)
    pattern = checkerboard_pattern(mesh, lam=0.4)
    return thicken_pattern(pattern, grid_normals(pattern.vertices, bend), 12.0)


def _volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return props.Mass()


def _faces(shape):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    out = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out.append(ex.Current())
        ex.Next()
    return out


def test_step_file_holds_one_valid_solid_per_panel(tmp_path, panels):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.GeomAbs import GeomAbs_Plane
    from OCP.TopoDS import TopoDS

    path = tmp_path / "kit.step"
    info = write_step(path, panels)
    assert info["n_solids"] == len(panels)
    solids = read_step_solids(path)
    assert len(solids) == len(panels)
    volumes = np.array([_volume(s) for s in solids])
    assert all(BRepCheck_Analyzer(s).IsValid() for s in solids)
    np.testing.assert_allclose(volumes, [p.volume for p in panels], rtol=1e-7)
    # black panels are real planar prisms: 6 planar faces (not triangles)
    for p, s in zip(panels, solids):
        faces = _faces(s)
        if p.planar:
            assert len(faces) == len(p.pattern_face) + 2
        else:  # cap triangles, walls as planar quads where fitted
            assert len(faces) == len(p.faces) < len(p.F)
        assert all(BRepAdaptor_Surface(TopoDS.Face_s(f)).GetType() == GeomAbs_Plane for f in faces)
    assert sum(p.planar for p in panels) >= sum(p.kind == "black" for p in panels)
    fitted_quads = sum(len(f) == 4 for p in panels if not p.planar for f in p.faces)
    walls = sum(len(p.pattern_face) for p in panels if not p.planar)
    assert fitted_quads >= 0.75 * walls
    assert not [f for f in tmp_path.iterdir() if f.name != "kit.step"]  # no temp file left


def test_step_names_every_panel_and_plain_mode_works(tmp_path, panels):
    import re

    named = tmp_path / "named.step"
    write_step(named, panels)
    products = re.findall(r"PRODUCT\('([^']*)'", named.read_text())
    assert products[0] == "checker_cad_kit"
    assert products[1:] == [f"{p.kind}_{p.id}" for p in panels]
    assert "COLOUR_RGB" in named.read_text()
    bd = pytest.importorskip("build123d")
    kit = bd.import_step(named)  # build123d sees one labelled solid per panel
    assert len(kit.solids()) == len(panels)
    assert [c.label for c in kit.children] == [f"{p.kind}_{p.id}" for p in panels]
    plain = tmp_path / "plain.step"
    info = write_step(plain, panels, names=False)
    assert not info["named"]
    solids = read_step_solids(plain)
    np.testing.assert_allclose([_volume(s) for s in solids], [p.volume for p in panels], rtol=1e-7)


def test_panel_solid_falls_back_to_sewing_for_awkward_faces(panels):
    from dataclasses import replace

    from OCP.BRepCheck import BRepCheck_Analyzer

    p = next(p for p in panels if not p.planar)
    # give the direct builder a non-planar quad (it refuses); the sewn triangles still work
    k = len(p.pattern_face)
    bad_faces = (np.array([0, 1, k + 1, k]),) + p.faces
    solid = panel_solid(replace(p, faces=bad_faces))
    assert BRepCheck_Analyzer(solid).IsValid()
    assert _volume(solid) == pytest.approx(p.volume, rel=1e-7)


def test_stl_is_watertight_with_one_body_per_panel(tmp_path, panels):
    path = tmp_path / "kit.stl"
    info = write_stl(path, panels)
    V, F = panels_mesh(panels)
    assert info["n_triangles"] == len(F)
    loaded = trimesh.load(path)
    assert loaded.is_watertight
    assert loaded.volume == pytest.approx(sum(p.volume for p in panels), rel=1e-5)
    bodies = loaded.split(only_watertight=True)
    assert len(bodies) == len(panels)
    assert not [f for f in tmp_path.iterdir() if f.name != "kit.stl"]


@pytest.mark.parametrize("names", [True, False])
def test_step_is_written_in_the_given_unit(tmp_path, panels, names):
    """``units="m"``: the file says metres, and OCP (reading in mm) scales it by 1000."""
    from checker_cad.fabrication.step_writer import write_step_direct

    mm, m = tmp_path / "mm.step", tmp_path / "m.step"
    write_step(mm, panels, names=names)
    write_step(m, panels, names=names, units="m")
    assert "SI_UNIT(.MILLI.,.METRE.)" in mm.read_text()
    assert "SI_UNIT($,.METRE.)" in m.read_text()
    vol_mm = sum(_volume(s) for s in read_step_solids(mm))
    vol_m = sum(_volume(s) for s in read_step_solids(m))
    assert vol_m == pytest.approx(1e9 * vol_mm, rel=1e-6)
    direct = tmp_path / "direct_m.step"
    write_step_direct(direct, panels, units="m")
    assert "SI_UNIT($,.METRE.)" in direct.read_text()
    vol_direct = sum(_volume(s) for s in read_step_solids(direct))
    assert vol_direct == pytest.approx(vol_m, rel=1e-6)

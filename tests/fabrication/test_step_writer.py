"""The direct STEP writer, re-read with OCP (and build123d for the names and colours)."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("OCP")

from checker_cad.fabrication import read_step_solids, thicken_pattern  # noqa: E402
from checker_cad.fabrication.congruence import congruence_classes  # noqa: E402
from checker_cad.fabrication.joints import mitre_panels  # noqa: E402
from checker_cad.fabrication.step_writer import write_step_direct  # noqa: E402
from checker_cad.mesh import checkerboard_pattern  # noqa: E402

from tests.fabrication.test_panels import grid_mesh, grid_normals  # noqa: E402

BEND = 3e-4


def _volume(solid):
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(solid, props)
    return props.Mass()


def _n_faces(solid):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    n, ex = 0, TopExp_Explorer(solid, TopAbs_FACE)
    while ex.More():
        n += 1
        ex.Next()
    return n


@pytest.fixture(scope="module", params=["gap", "mitre"])
def panels(request):
    pattern = checkerboard_pattern(grid_mesh(5, 4, bend=BEND))
    normals = grid_normals(pattern.vertices, BEND)
    if request.param == "gap":  # prisms and fitted panels (triangle caps)
        return thicken_pattern(pattern, normals, 8.0)
    return mitre_panels(pattern, normals, 8.0, offset="centred")


def test_direct_step_rereads_as_valid_solids_with_the_kit_volumes(tmp_path, panels):
    from OCP.BRepCheck import BRepCheck_Analyzer

    path = tmp_path / "kit.step"
    info = write_step_direct(path, panels, chunk=7)  # several blocks
    assert info["n_solids"] == len(panels)
    solids = read_step_solids(path)
    assert len(solids) == len(panels)
    assert all(BRepCheck_Analyzer(s).IsValid() for s in solids)
    volumes = np.array([_volume(s) for s in solids])
    assert np.all(volumes > 0)
    np.testing.assert_allclose(volumes, [p.volume for p in panels], rtol=1e-6)  # manifold3d's
    assert [_n_faces(s) for s in solids] == [len(p.faces) for p in panels]
    assert not [f for f in tmp_path.iterdir() if f.name != "kit.step"]


def test_direct_step_names_colours_and_bytes(tmp_path, panels, monkeypatch):
    bd = pytest.importorskip("build123d")
    classes = congruence_classes(panels)
    a, b = tmp_path / "a" / "kit.step", tmp_path / "b" / "kit.step"
    write_step_direct(a, panels, classes=classes)
    write_step_direct(b, panels, classes=classes)
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert re.findall(r"PRODUCT\('([^']*)','[^']*','([^']*)'", text) == [("checker_cad_kit", "")] + [
        (f"{p.kind}_{p.id}", c) for p, c in zip(panels, classes.names())]
    assert "'2026-01-01T00:00:00'" in text
    kit = bd.import_step(a)  # the XCAF reader: one labelled, coloured solid per panel
    assert len(kit.solids()) == len(panels)
    assert [c.label for c in kit.children] == [f"{p.kind}_{p.id}" for p in panels]
    dark = [tuple(c.color)[0] < 0.5 for c in kit.children]
    assert dark == [p.kind == "black" for p in panels]
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "86400")
    write_step_direct(b, panels, classes=classes)
    assert "'1970-01-02T00:00:00'" in b.read_text()

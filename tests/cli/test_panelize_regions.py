"""``checker-cad panelize`` on a solid with sharp edges: one smooth region per box face."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.cli._checks import corner_angles_deg as _corner_angles_deg
from tests.cli._checks import occ_distance as _occ_distance

bd = pytest.importorskip("build123d")

#: the box's half sizes: its faces are the planes x = +-1000, y = +-500, z = +-400
HALF = np.array([1000.0, 500.0, 400.0])


@pytest.fixture(scope="module")
def box_kit(tmp_path_factory):
    step = tmp_path_factory.mktemp("in") / "box.step"
    bd.export_step(bd.Box(*(2 * HALF)), str(step))
    out = tmp_path_factory.mktemp("out") / "kit"
    code = main(["panelize", str(step), "--edge-length", "150", "--out", str(out), "--no-progress"])
    return step, out, code


@pytest.mark.slow
def test_box_panelizes_into_a_valid_kit(box_kit):
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from checker_cad.fabrication.step import read_step_solids

    _, out, code = box_kit
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["success"] and report["meshing"]["n_regions"] == 6
    assert len(report["regions"]) == 6
    assert report["iterations"] == sum(r["iterations"] for r in report["regions"])
    assert report["max_abs_cos"] == max(r["max_abs_cos"] for r in report["regions"])
    assert report["meshing"]["n_faces"] == sum(r["n_faces"] for r in report["regions"])

    manifest = json.loads((out / "manifest.json").read_text())
    solids = read_step_solids(out / "kit.step")
    assert len(solids) == len(manifest["panels"]) == report["n_panels"]
    for s in solids:
        assert BRepCheck_Analyzer(s).IsValid()
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(s, props)
        assert props.Mass() > 0
    trimesh = pytest.importorskip("trimesh")
    stl = trimesh.load(out / "kit.stl", force="mesh")
    bodies = stl.split(only_watertight=False)
    assert len(bodies) == len(solids)
    assert all(b.is_watertight for b in bodies)


@pytest.mark.slow
def test_box_pattern_is_exact_and_never_straddles_an_edge(box_kit):
    from checker_cad.adapters.inputs import read_cad_file
    from checker_cad.io import read_obj

    step, out, _ = box_kit
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    black = np.asarray(pattern["black"], dtype=np.int64)
    assert np.abs(_corner_angles_deg(P, black) - 90.0).max() < 1e-6

    diag = 2 * np.linalg.norm(HALF)
    control = read_obj(out / "control.obj")
    assert _occ_distance(read_cad_file(step), control.V).max() <= 1e-6 * diag

    # every pattern face lies in one plane of the box (a face whose vertices are all on a
    # box edge lies in both of its planes, which is allowed)
    tol = 1e-6 * diag
    on = np.abs(np.abs(P) - HALF) <= tol  # (p, 3): vertex on the plane x, y or z = +-half
    side = np.sign(P)
    faces = [list(b) for b in black] + [list(w) for w in pattern["white"]]
    for f in faces:
        planes = [(ax, s) for ax in range(3) for s in (-1, 1)
                  if np.all(on[f, ax]) and np.all(side[f, ax] == s)]
        assert planes, f"pattern face {f} is not in one face of the box"


def test_box_with_planar_and_a_tolerance(tmp_path):
    """--planar --tolerance on a box: its flat regions need no band (their white faces are
    planar while the vertices stay in the face planes), so it converges on the box exactly."""
    step = tmp_path / "box.step"
    bd.export_step(bd.Box(*(2 * HALF)), str(step))
    out = tmp_path / "out"
    # the UV grid's corner quads on the 2000 x 800 end faces give black rectangles up to about
    # 5:1 after the planar run: above the default --max-aspect 4 (which would fail the run,
    # issue 14), so the limit is raised here; the band is what this test is about
    code = main(["panelize", str(step), "--edge-length", "250", "--planar", "--tolerance", "0.001",
                 "--max-aspect", "6", "--out", str(out), "--no-progress"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["success"] and report["max_abs_cos"] < 1e-8
    from checker_cad.io import read_obj

    V = read_obj(out / "control.obj").V
    # on the box's surface: on at least one face plane, inside the box's extent
    on_plane = np.isclose(np.abs(V), HALF, rtol=0, atol=1e-6 * np.linalg.norm(2 * HALF)).any(axis=1)
    assert on_plane.all() and np.all(np.abs(V) <= HALF + 1e-6)

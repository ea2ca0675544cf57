"""Acceptance of ``checker-cad demo``: run it as a user would and re-read what it wrote."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.cli._checks import corner_angles_deg as _corner_angles_deg

pytest.importorskip("build123d")
trimesh = pytest.importorskip("trimesh")

# the demo's files (issue 17: kit.3mf, manifest.csv, the cut sheets, one STL per class, the
# kit's preview and the run's report)
DEMO_FILES = {"control.obj", "pattern.json", "kit.step", "kit.stl", "kit.3mf", "manifest.csv",
              "manifest.json", "preview.png", "cutsheets.dxf", "panels", "kit_preview.png",
              "report.json"}
# the small facade at an edge length its principal (cone-route) mesh takes; at 600 the cone
# route's mesh covers 87 % of it, is rejected, and the UV grid follows
SMALL = ["--edge-length", "400", "--width", "6000", "--height", "3000", "--depth", "700"]
SMALL_UV = ["--edge-length", "600", "--width", "6000", "--height", "3000", "--depth", "700"]


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    (out / "README.txt").write_text("a file the demo must not touch")
    proc = subprocess.run(
        [sys.executable, "-m", "checker_cad.cli", "demo", "--out", str(out), *SMALL,
         "--thickness", "30"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.mark.slow
def test_demo_prints_a_summary(demo_dir):
    out, proc = demo_dir
    text = proc.stdout
    for word in ("quads", "iterations", "max diagonal-angle error", "deg", "time"):
        assert word in text
    assert "converged" in text and "NOT converged" not in text


def _worst_distance(face, V) -> float:
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    dist = BRepExtrema_DistShapeShape()
    dist.LoadS1(face.wrapped)
    worst = 0.0
    for p in V:
        dist.LoadS2(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex())
        dist.Perform()
        worst = max(worst, dist.Value())
    return worst


def _planarity(P: np.ndarray, face) -> float:
    """Largest corner distance from the best-fit plane / mean edge (0 for a triangle)."""
    Q = P[np.asarray(face)]
    C = Q - Q.mean(axis=0)
    n = np.linalg.svd(C)[2][-1]
    return float(np.abs(C @ n).max() / np.linalg.norm(np.roll(Q, -1, 0) - Q, axis=1).mean())


@pytest.mark.slow
def test_the_default_kit_is_planar(demo_dir):
    """The demo makes every white panel flat by default (a kit cut from flat sheet): re-measured
    on pattern.json, every white face is planar to 1e-6 x its edge; the boundary ones that
    could not be flat on the facade's curved boundary are cut as flat triangles, and report.json
    names them with the manifest's ids. The black rectangles stay within an aspect of 4 (as
    report.json says: its ``aspect`` section is the files'), and the control mesh stays near the
    facade. The facade has two umbilics: its mesh is the principal remesher's cone route
    (irregular vertices at the cones, their n-gon white faces flat too). Measured: aspect 2.9,
    6.2e-3 x bbox off the facade here (the UV grid at edge 600: 9.4e-3), 1.7e-3 on the default
    12 m facade (UV grid: 6.2e-3)."""
    from checker_cad.adapters import facade_surface
    from checker_cad.io import read_obj

    out, proc = demo_dir
    assert "white panels flat within" in proc.stdout
    data = json.loads((out / "pattern.json").read_text())
    P = np.asarray(data["vertices"], dtype=np.float64)
    control = read_obj(out / "control.obj")
    assert max(_planarity(P, face) for face in data["white"]) <= 1e-6
    report = json.loads((out / "report.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    assert report["flatness"]["n_non_flat"] == 0 and report["success"]
    folded = report["folded"]
    if folded:  # each folded panel: triangles around a boundary control vertex, in the manifest
        ids = {p["id"] for p in manifest["panels"]}
        n_black = len(data["black"])
        for row in folded["panels"]:
            assert len(row["triangles"]) >= 2 and set(row["triangles"]) <= ids
            verts = {data["white_vertex"][t - n_black] for t in row["triangles"]}
            assert len(verts) == 1 and control.boundary_vertex_mask[verts.pop()]
        assert len(data["white"]) == len(data["white_vertex"]) == report["n_white"]
    Q = P[np.asarray(data["black"])]
    a, b = np.linalg.norm(Q[:, 1] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 2] - Q[:, 1], axis=1)
    aspect = np.maximum(a, b) / np.minimum(a, b)
    assert aspect.max() <= 4.0
    assert report["aspect"]["max"] == pytest.approx(aspect.max(), rel=1e-9)
    assert report["aspect"]["n_over"] == 0 and report["aspect"]["max_allowed"] == 4.0
    assert report["control_method"] == "principal" and "principal remesher" in proc.stdout
    # irregular control vertices (the cones and the boundary layer's): their n-gon white faces
    # are among the flat ones measured above
    assert (control.valence[~control.boundary_vertex_mask] != 4).any()
    diag = float(np.linalg.norm([6000.0, 3000.0, 700.0]))
    assert _worst_distance(facade_surface(6000.0, 3000.0, 700.0), control.V) <= 1.5e-2 * diag


@pytest.mark.slow
def test_report_has_the_remesh_section(demo_dir):
    """report.json's ``remesh`` section, as ``panelize`` writes it: the method, the remeshed
    input's alignment (median <= p90 <= max), the two umbilics of the facade (points on it
    where OCP's principal curvatures meet), the irregular vertices (the interior vertices of
    control.obj not in four quads) and the coverage (pattern.json's area over BRepGProp's)."""
    from checker_cad.adapters import facade_surface
    from tests.adapters.test_cone_remesh import valences
    from tests.adapters.test_umbilic_split import curvature_gap, read_obj_plain
    from tests.cli.test_panelize_principal import face_area, polygon_area

    out, _ = demo_dir
    report = json.loads((out / "report.json").read_text())
    rem = report["remesh"]
    assert rem["method"] == report["control_method"] == "principal" and rem["route"] == "cones"
    al = rem["alignment"]
    assert 0.0 <= al["median_deg"] <= al["p90_deg"] <= al["max_deg"] <= 90.0
    assert al["interior_quads"]["median_deg"] < 1.0
    face = facade_surface(6000.0, 3000.0, 700.0)
    U = np.asarray(rem["umbilics"], dtype=float)
    assert U.shape == (2, 3) and curvature_gap(face, U).max() < 1e-4
    assert _worst_distance(face, U) < 1e-6 * 6000.0
    V, F = read_obj_plain(out / "control.obj")
    val, bnd = valences(F, len(V))
    assert len(rem["irregular_vertices"]) == int(((val != 4) & ~bnd).sum()) > 0
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    cov = polygon_area(P, [*pattern["black"], *pattern["white"]]) / face_area(face)
    assert rem["coverage"] == pytest.approx(cov, rel=1e-6) and 0.97 <= cov <= 1.01


def _shoelace(P: np.ndarray) -> float:
    return 0.5 * float(P[:, 0] @ np.roll(P[:, 1], -1) - P[:, 1] @ np.roll(P[:, 0], -1))


@pytest.mark.slow
def test_every_flat_panel_is_on_the_cut_sheets(demo_dir):
    """Every panel is on cutsheets.dxf or named in the manifest's ``cutsheets.skipped`` with a
    reason; the folded boundary triangles (walls fitted to their neighbours) are flat: on the
    sheets as 3-vertex outlines of their ``cut_area``, ``planar`` in the manifest; the summary
    counts the panels on the sheets."""
    ezdxf = pytest.importorskip("ezdxf")
    out, proc = demo_dir
    m = json.loads((out / "manifest.json").read_text())
    cs = m["cutsheets"]
    msp = ezdxf.readfile(out / "cutsheets.dxf").modelspace()
    rings = [np.array([(x, y) for x, y, *_ in e.get_points()])
             for e in msp.query("LWPOLYLINE") if e.dxf.layer not in ("SHEETS", "LABELS")]
    centre = np.array([R.mean(axis=0) for R in rings])
    labels = {int(t.dxf.text.split()[0]): np.array(t.dxf.align_point)[:2]
              for t in msp.query("TEXT") if t.dxf.layer == "LABELS"}
    skipped = set(cs["skipped"])
    assert len(rings) == len(labels) == m["n_panels"] - len(skipped)
    assert set(labels) | skipped == {p["id"] for p in m["panels"]}
    assert all(cs["skip_reason"][str(i)] for i in skipped)
    by_id = {p["id"]: p for p in m["panels"]}
    tris = [p for p in m["panels"] if p["n_corners"] == 3]
    assert tris and all(p["planar"] for p in tris) and not skipped & {p["id"] for p in tris}
    for pid, xy in labels.items():
        R = rings[int(np.argmin(np.linalg.norm(centre - xy, axis=1)))]
        p = by_id[pid]
        assert p["planar"] and len(R) == p["n_corners"]
        assert abs(_shoelace(R) - p["cut_area"]) <= 1e-6 * p["cut_area"]
        assert 0 < p["cut_area"] < p["area"]  # inset by the joint gap
    assert f"cut sheets: {cs['n_sheets']} ({len(labels)} of {m['n_panels']} panels" in proc.stdout


def test_without_folding_the_curved_boundary_fails_the_planar_demo(tmp_path):
    """--no-fold-boundary keeps the boundary white panels whole: they cannot be flat on the
    curved boundary, so the run exits 1 and names them (kind boundary) in report.json."""
    proc = subprocess.run(
        [sys.executable, "-m", "checker_cad.cli", "demo", "--out", str(tmp_path / "o"),
         "--edge-length", "900", "--width", "4000", "--height", "2000", "--depth", "400",
         "--max-iter", "60", "--thickness", "30", "--no-progress", "--no-fold-boundary"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    rows = report["flatness"]["non_flat"]
    assert rows and report["folded"] is None and {r["kind"] for r in rows} == {"boundary"}
    data = json.loads((tmp_path / "o" / "pattern.json").read_text())
    P = np.asarray(data["vertices"], dtype=np.float64)
    for r in rows:  # the report's figures are the panels' own
        assert _planarity(P, data["white"][r["white"]]) == pytest.approx(r["planarity"], rel=1e-6)
    assert "targets missed" in proc.stdout


def test_black_rectangles_over_max_aspect_fail_the_planar_demo(tmp_path):
    """A planar demo whose black rectangles are longer than --max-aspect x their width exits 1,
    names them in report.json (the ids measured here from pattern.json) and in the summary;
    the summary gives the aspect range."""
    out = tmp_path / "o"
    proc = subprocess.run(
        [sys.executable, "-m", "checker_cad.cli", "demo", "--out", str(out), "--edge-length", "900",
         "--width", "4000", "--height", "2000", "--depth", "400", "--max-iter", "60",
         "--thickness", "30", "--no-progress", "--max-aspect", "1.2"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    data = json.loads((out / "pattern.json").read_text())
    P = np.asarray(data["vertices"], dtype=np.float64)
    Q = P[np.asarray(data["black"])]
    a, b = np.linalg.norm(Q[:, 1] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 2] - Q[:, 1], axis=1)
    aspect = np.maximum(a, b) / np.minimum(a, b)
    over = np.flatnonzero(aspect > 1.2).tolist()
    report = json.loads((out / "report.json").read_text())
    assert over and report["aspect"]["panels_over"] == over and not report["success"]
    assert f"{len(over)} black rectangle(s) are longer than 1.2" in proc.stdout
    assert f"aspect {aspect.min():.2f}-{aspect.max():.2f}" in proc.stdout


@pytest.mark.slow
def test_black_faces_are_rectangles_to_1e6_degrees(demo_dir):
    out, _ = demo_dir
    data = json.loads((out / "pattern.json").read_text())
    P = np.asarray(data["vertices"], dtype=np.float64)
    black = np.asarray(data["black"], dtype=np.int64)
    assert black.shape[1] == 4 and len(data["control_face"]) == len(black)
    assert np.abs(_corner_angles_deg(P, black) - 90.0).max() <= 1e-6
    # the control mesh file has the quads the black faces came from
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    assert control.n_faces == len(black)


@pytest.mark.slow
def test_step_has_one_valid_solid_per_manifest_panel(demo_dir):
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    out, _ = demo_dir
    manifest = json.loads((out / "manifest.json").read_text())
    reader = STEPControl_Reader()
    assert reader.ReadFile(str(out / "kit.step")) == IFSelect_RetDone
    reader.TransferRoots()
    shape = reader.OneShape()
    volumes = []
    ex = TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        solid = ex.Current()
        assert BRepCheck_Analyzer(solid).IsValid()
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(solid, props)
        volumes.append(props.Mass())
        ex.Next()
    assert len(volumes) == len(manifest["panels"]) == manifest["n_panels"]
    assert min(volumes) > 0
    np.testing.assert_allclose(volumes, [p["volume"] for p in manifest["panels"]], rtol=1e-6)
    kinds = {p["kind"] for p in manifest["panels"]}
    assert kinds == {"black", "white"}
    assert all(p["thickness"] == 30.0 for p in manifest["panels"])
    assert manifest["units"] == "mm" and "max_angle_dev_deg" in manifest["metrics"]


@pytest.mark.slow
def test_stl_is_watertight_and_matches_the_manifest(demo_dir):
    out, _ = demo_dir
    manifest = json.loads((out / "manifest.json").read_text())
    mesh = trimesh.load(out / "kit.stl")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(manifest["total_volume"], rel=1e-5)


@pytest.mark.slow
def test_rerun_keeps_foreign_files_and_leaves_no_temp_files(demo_dir):
    from checker_cad.cli import main

    out, _ = demo_dir
    before = (out / "manifest.json").stat().st_mtime_ns
    # lam 0.4 stretches the black rectangles by 1.5 against lam 0.5 (aspect 4.1 here): the
    # rerun is what is tested, so the aspect limit is raised
    assert main(["demo", "--out", str(out), *SMALL, "--no-progress", "--lam", "0.4",
                 "--max-aspect", "6"]) == 0
    assert (out / "README.txt").read_text() == "a file the demo must not touch"
    assert {f.name for f in out.iterdir()} == DEMO_FILES | {"README.txt"}
    assert (out / "manifest.json").stat().st_mtime_ns >= before
    data = json.loads((out / "pattern.json").read_text())
    assert data["lambda"] == pytest.approx(0.4)


@pytest.mark.slow
def test_control_mesh_stays_on_the_facade_without_a_crease(tmp_path):
    # regression (QA): with point-to-plane closeness only, vertices slid along the surface and
    # left a crease of stretched rectangles (this small facade: diagonal ratio 4.75, 1.9 mm off);
    # without planar faces (--no-planar) the mesh stays on the facade
    from checker_cad.adapters import facade_surface
    from checker_cad.cli import main
    from checker_cad.io import read_obj

    out = tmp_path / "out"
    assert main(["demo", "--out", str(out), *SMALL_UV, "--no-planar", "--no-progress"]) == 0
    control = read_obj(out / "control.obj")
    V, F = control.V, control.F
    d1 = np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1)
    d2 = np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)
    assert np.maximum(d1 / d2, d2 / d1).max() < 2.5
    assert _worst_distance(facade_surface(6000.0, 3000.0, 700.0), V) < 0.05  # mm


def test_bad_arguments_exit_with_an_error(tmp_path, capsys):
    from checker_cad.cli import main

    with pytest.raises(SystemExit) as err:
        main(["demo", "--out", str(tmp_path), "--lam", "1.5"])
    assert err.value.code == 2
    assert "--lam must be in (0, 1)" in capsys.readouterr().err
    # a facade narrower than the edge length: a specific error, exit code 2, nothing written
    code = main(["demo", "--out", str(tmp_path / "o"), "--edge-length", "20000", "--no-progress"])
    assert code == 2
    assert "too small for edge_length" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    assert main(["demo", "--out", str(a_file), "--no-progress"]) == 2
    assert "is a file" in capsys.readouterr().err
    assert a_file.read_text() == "x"


@pytest.mark.slow
def test_demo_folder_verifies_and_ids_agree(demo_dir):
    from checker_cad.cli import main

    out, _ = demo_dir
    report = json.loads((out / "report.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    assert report["run_id"] == manifest["run_id"] and len(report["run_id"]) == 16
    assert main(["verify", str(out)]) == 0


def test_a_kit_that_cannot_be_made_is_exit_1_with_the_pattern_and_why(tmp_path, monkeypatch,
                                                                       capsys):
    """A panel the kernel refuses (here: thickening raises after a kit file was begun) is a
    target missed, not bad input: exit 1, the control mesh, pattern and report are written,
    no half kit is left beside them, and report.json says why."""
    import checker_cad.fabrication.kit as kit
    from checker_cad.cli import main
    from checker_cad.errors import ExportError

    def broken(folder, *args, **kwargs):
        (folder / "kit.step").write_text("ISO-10303-21; half")
        raise ExportError("panel 7 is not a closed manifold solid (manifold3d: NotManifold)")

    monkeypatch.setattr(kit, "_make_and_write", broken)
    out = tmp_path / "o"
    code = main(["demo", "--out", str(out), "--edge-length", "900", "--width", "4000",
                 "--height", "2000", "--depth", "400", "--max-iter", "10", "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1, captured.err
    assert sorted(p.name for p in out.iterdir()) == ["control.obj", "manifest.json",
                                                     "pattern.json", "report.json"]
    report = json.loads((out / "report.json").read_text())
    assert report["success"] is False and "panel 7" in report["kit_error"]
    assert report["n_panels"] == 0 and report["files"] == sorted(report["files"], key=[
        "control.obj", "pattern.json", "manifest.json", "report.json"].index)
    assert "NO KIT" in captured.out and "panel 7" in captured.err
    assert "Traceback" not in captured.err

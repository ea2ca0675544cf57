"""``checker-cad panelize``: files written, re-read and checked independently."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.cli._checks import corner_angles_deg as _corner_angles_deg
from tests.cli._checks import occ_distance as _occ_distance

bd = pytest.importorskip("build123d")

FILES = ("control.obj", "pattern.json", "report.json", "kit.step", "kit.stl", "manifest.json", "preview.png")


@pytest.fixture(scope="module")
def facade_step(tmp_path_factory):
    from checker_cad.adapters.build123d_surface import facade_surface

    path = tmp_path_factory.mktemp("in") / "facade.step"
    bd.export_step(facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5), str(path))
    return path


@pytest.mark.slow
def test_step_in_panels_out(facade_step, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # a file that is not ours must survive
    code = main(["panelize", str(facade_step), "--edge-length", "400", "--thickness", "30",
                 "--out", str(out), "--no-progress"])
    assert code == 0
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "notes.txt").read_text() == "mine"

    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    black = np.asarray(pattern["black"], dtype=np.int64)
    assert np.abs(_corner_angles_deg(P, black) - 90.0).max() < 1e-6
    assert len(pattern["control_face"]) == len(black)

    # the control mesh stays on the CAD surface (checked with OCP's own distance)
    from checker_cad.adapters.inputs import read_cad_file, shape_faces
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    shape = read_cad_file(facade_step)
    d = _occ_distance(shape_faces(shape)[0], control.V)
    report = json.loads((out / "report.json").read_text())
    diag = report["distance"]["bbox_diagonal"]
    assert d.max() <= 1e-3 * diag
    assert report["max_distance"] == pytest.approx(d.max(), rel=1e-3, abs=1e-6 * diag)
    assert report["max_distance_rel"] == pytest.approx(report["max_distance"] / diag)
    assert report["optimizer"]["success"] and report["optimizer"]["max_abs_cos"] < 1e-8
    # the optimizer's headline figures also stand at the top level (as in `optimize`'s report)
    for key in ("status", "iterations", "max_abs_cos", "max_planarity", "wall_s"):
        assert key in report, key
    assert report["status"] == report["optimizer"]["status"] == 1
    assert report["max_abs_cos"] == report["optimizer"]["max_abs_cos"]
    assert report["iterations"] >= report["optimizer"]["iterations"]

    # the kit: one valid solid of positive volume per manifest panel, watertight STL
    from OCP.BRepCheck import BRepCheck_Analyzer

    from checker_cad.fabrication.step import read_step_solids

    manifest = json.loads((out / "manifest.json").read_text())
    solids = read_step_solids(out / "kit.step")
    assert len(solids) == len(manifest["panels"]) == len(black) + len(pattern["white"])
    assert all(BRepCheck_Analyzer(s).IsValid() for s in solids)
    trimesh = pytest.importorskip("trimesh")
    stl = trimesh.load(out / "kit.stl", force="mesh")
    assert stl.is_watertight


def _hypar_step(path, n=5):
    W, H, D = 12000.0, 6000.0, 900.0
    c = W * H / (8.0 * D)
    xs, ys = np.linspace(-W / 2, W / 2, n), np.linspace(-H / 2, H / 2, n)
    face = bd.Face.make_surface_from_array_of_points([[(x, y, x * y / c) for y in ys] for x in xs])
    bd.export_step(face, str(path))
    return path


def _distances_and_diag(step, out):
    from checker_cad.adapters.inputs import read_cad_file, shape_faces
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    face = shape_faces(read_cad_file(step))[0]
    report = json.loads((out / "report.json").read_text())
    return _occ_distance(face, control.V), report["distance"]["bbox_diagonal"], report


def _panelize_planar(step, n_faces: int, out, *more: str) -> int:
    """``panelize STEP --n-faces N --planar --tolerance 0.001``: the exit code."""
    return main(["panelize", str(step), "--n-faces", str(n_faces), "--planar", "--tolerance",
                 "0.001", "--out", str(out), "--no-progress", *more])


def test_planar_within_tolerance(tmp_path):
    """--planar --tolerance 0.001 on a 200-quad hypar roof: the mesh drifts past the band,
    is held within it, and still converges to planar white faces and exact rectangles; the
    distance, re-measured with OCP, stays within 1e-3 x the bounding-box diagonal."""
    step = _hypar_step(tmp_path / "hypar.step")
    out = tmp_path / "out"
    # the UV grid along the rulings (its diagonals are principal, its boundary rows straight,
    # so every white face can be flat); the principal lattice leaves boundary cells across the
    # straight sides whose white faces are named non-flat (exit 1; issue 14)
    code = _panelize_planar(step, 200, out, "--remesher", "uv-grid")
    assert code == 0
    d, diag, report = _distances_and_diag(step, out)
    assert d.max() <= 1e-3 * diag
    assert report["optimizer"]["success"] and report["planarity_blocked"] is False
    assert report["closeness"]["mode"] in ("tolerance band", "decaying pull")
    assert report["optimizer"]["max_planarity"] <= 1e-6
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    assert np.abs(_corner_angles_deg(P, np.asarray(pattern["black"])) - 90.0).max() < 1e-6
    # the white faces, re-measured on the written pattern: planar to 1e-6 x their edge length
    for face in pattern["white"]:
        Q = P[np.asarray(face)]
        if len(Q) != 4:
            continue
        C = Q - Q.mean(axis=0)
        normal = np.linalg.svd(C)[2][-1]
        edge = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
        assert np.abs(C @ normal).max() <= 1e-6 * edge


def test_planar_blocked_by_tolerance_is_reported(facade_step, tmp_path, capsys):
    """On the bulging facade at ~400 quads planar white faces need more drift than 1e-3 x
    bbox: the mesh is held within the tolerance, and the run ends as a conflict (exit 1) that
    says why, never as a success. On the UV grid: under auto the facade now takes the cone
    route, whose principal net reaches planar interior white faces within the tolerance."""
    out = tmp_path / "out"
    code = _panelize_planar(facade_step, 400, out, "--remesher", "uv-grid")
    assert code == 1
    captured = capsys.readouterr()
    assert "could not be reached within the distance tolerance" in captured.out + captured.err
    d, diag, report = _distances_and_diag(facade_step, out)
    assert d.max() <= 1e-3 * diag
    assert report["planarity_blocked"] is True and not report["optimizer"]["success"]
    assert report["optimizer"]["max_planarity"] > 1e-6
    assert report["distance"]["alignment"]["principal_angle_max_deg"] > 10.0


def test_blocked_run_is_snapped_back_within_the_tolerance(tmp_path):
    """QA (session 3): on a saddle z = c (x^2 - y^2) whose UV grid has its diagonals along the
    asymptotic directions, planarity is blocked and the band run had pushed boundary vertices
    past the surface's edge (1.2e-3 x bbox against 1e-3). The curve vertices are now put back
    and the figures re-measured: the kit is within the tolerance, and the run still fails."""
    pts = [[(x, y, 0.0003 * (x * x - y * y)) for x in np.linspace(-500, 500, 7)]
           for y in np.linspace(-500, 500, 7)]
    step = tmp_path / "saddle.step"
    bd.export_step(bd.Face.make_surface_from_array_of_points(pts), str(step))
    out = tmp_path / "out"
    # the UV grid (auto now takes the principal lattice for --planar, which is not blocked here)
    code = main(["panelize", str(step), "--n-faces", "150", "--planar", "--tolerance", "0.001",
                 "--remesher", "uv-grid", "--out", str(out), "--no-progress"])
    assert code == 1
    d, diag, report = _distances_and_diag(step, out)
    assert d.max() <= 1e-3 * diag
    assert report["planarity_blocked"] is True and not report["optimizer"]["success"]
    assert report["max_distance"] == pytest.approx(d.max(), rel=1e-3, abs=1e-9 * diag)


def test_tolerance_without_planar_is_ignored_with_a_warning(tmp_path):
    step = _hypar_step(tmp_path / "hypar.step")
    out = tmp_path / "out"
    code = main(["panelize", str(step), "--n-faces", "60", "--tolerance", "0.001",
                 "--out", str(out), "--no-progress"])
    assert code == 0  # a note, not a failure
    report = json.loads((out / "report.json").read_text())
    assert report["success"]
    assert any("--tolerance only acts with --planar" in w for w in report["warnings"])


def test_tolerance_must_be_a_fraction(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["panelize", str(tmp_path / "x.step"), "--planar", "--tolerance", "2",
              "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "fraction of the bounding-box diagonal" in capsys.readouterr().err


@pytest.mark.slow
def test_planar_mesh_file_in(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    # a shallow spherical cap as a triangle STL
    tm = trimesh.creation.icosphere(3, radius=10.0)
    keep = tm.triangles_center[:, 2] > 7.0
    cap = trimesh.Trimesh(tm.vertices, tm.faces[keep], process=True)
    cap.remove_unreferenced_vertices()
    src = tmp_path / "cap.stl"
    cap.export(src)
    out = tmp_path / "out"
    code = main(["panelize", str(src), "--edge-length", "1.2", "--planar", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())  # written even if the kit fails
    assert report["meshing"]["method"] == "instant-meshes"
    assert report["planar"] is True
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    if report["optimizer"]["success"]:
        # 1 when the run missed a target (slivers, non-flat boundary panels) or no kit could
        # be made (issue 15: that is not bad input); 0 only with every target met
        assert code == (0 if report["success"] else 1)
        assert report["optimizer"]["max_planarity"] < 1e-6
        assert np.abs(_corner_angles_deg(P, np.asarray(pattern["black"])) - 90.0).max() < 1e-6
    else:  # planarity and orthogonality on an irregular remesh may conflict: exit code says so
        assert code == 1
    # planarity on an irregular remesh changes the shape a little (paper Sec. 3.2 (5));
    # the reported distance is the true one (trimesh's own closest points)
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    surface = trimesh.load(src)  # the input as the file holds it (STL stores float32)
    _, d, _ = trimesh.proximity.closest_point(surface, control.V)
    assert report["max_distance"] == pytest.approx(d.max(), rel=1e-6, abs=1e-9)
    assert report["max_distance_rel"] < 5e-2


def test_bad_inputs_exit_2(tmp_path, capsys):
    wire = tmp_path / "wire.brep"
    from checker_cad.adapters.inputs import write_brep

    write_brep(bd.Edge.make_line((0, 0, 0), (1, 0, 0)).wrapped, wire)
    assert main(["panelize", str(wire), "--edge-length", "0.1", "--out", str(tmp_path / "o")]) == 2
    assert "no faces" in capsys.readouterr().err
    obj = tmp_path / "penta.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1.5 1 0\nv 0.5 1.5 0\nv -0.5 1 0\nf 1 2 3 4 5\n")
    assert main(["panelize", str(obj), "--edge-length", "0.1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "face 0 has 5 vertices" in err
    face = tmp_path / "small.brep"
    write_brep(bd.Face.make_rect(1, 1).wrapped, face)
    assert main(["panelize", str(face), "--edge-length", "5", "--out", str(tmp_path / "o")]) == 2
    assert "too small" in capsys.readouterr().err
    # an open surface where a closed one is required
    assert main(["panelize", str(face), "--edge-length", "0.2", "--closed", "--out", str(tmp_path / "o")]) == 2
    assert "open edge" in capsys.readouterr().err


def test_out_is_a_file_and_closed_mesh_required(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    src = tmp_path / "sheet.stl"
    # an open triangulated sheet
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    trimesh.Trimesh(V, [[0, 1, 2], [0, 2, 3]], process=False).export(src)
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    assert main(["panelize", str(src), "--edge-length", "0.2", "--out", str(not_a_dir)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert not_a_dir.read_text() == "x"
    out = tmp_path / "o"
    assert main(["panelize", str(src), "--edge-length", "0.2", "--closed", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "closed surface" in err and "open edge" in err


def test_far_too_small_edge_length_exits_2_up_front(facade_step, tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["panelize", str(facade_step), "--edge-length", "0.01", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "control quads" in err and "--max-quads" in err
    assert not (out / "report.json").exists() and not (out / "kit.step").exists()


def test_negative_gap_is_refused_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit) as ei:
        main(["panelize", str(tmp_path / "x.step"), "--gap", "-1", "--out", str(tmp_path / "o")])
    assert ei.value.code == 2
    assert "the joint gap must be > 0" in capsys.readouterr().err  # issue 17: no gap 0 either


def test_drift_off_the_surface_is_not_a_success(tmp_path, monkeypatch, capsys):
    # a kit whose control mesh leaves the input surface by more than MAX_DRIFT_REL is exit 1
    # with a warning; with the limit at 0 any optimised (moved) mesh trips it
    import checker_cad.pipeline.saving as pz  # the drift rule lives in the pipeline
    from checker_cad.io import write_obj
    from checker_cad.mesh.primitives import height_field

    rng = np.random.default_rng(1)
    m = height_field(8, 6, lambda x, y: 0.05 * x * y, size=(1.0, 1.0))
    V = m.V.copy()
    V[:, :2] += 0.12 * rng.standard_normal((m.n_vertices, 2))
    src = tmp_path / "sheet.obj"
    write_obj(src, V, m.F)
    monkeypatch.setattr(pz, "MAX_DRIFT_REL", 0.0)
    out = tmp_path / "o"
    code = main(["panelize", str(src), "--thickness", "0.05", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())
    assert report["max_distance_rel"] > 0
    assert code == 1 and report["success"] is False
    assert report["warnings"] and "away from the input" in report["warnings"][0]
    assert "WARNING" in capsys.readouterr().out


def _white_planarity(P: np.ndarray, face) -> float:
    Q = P[np.asarray(face)]
    C = Q - Q.mean(axis=0)
    n = np.linalg.svd(C)[2][-1]
    return float(np.abs(C @ n).max() / np.linalg.norm(np.roll(Q, -1, 0) - Q, axis=1).mean())


def test_fold_boundary_cuts_the_curved_boundary_panels_as_flat_triangles(facade_step, tmp_path):
    """--planar --fold-boundary on the bulging facade (curved, non-asymptotic boundary): every
    white panel of pattern.json is flat, the folded ones are the report's, they are triangles
    around boundary control vertices, and kit.step has one positive-volume solid per panel."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from checker_cad.adapters.inputs import read_cad_file
    from checker_cad.io import read_obj

    out = tmp_path / "out"
    # the exact boundary (the default makes these panels flat without folding them), on the
    # UV grid: auto takes the cone route on this facade (umbilics), whose n-gon white faces
    # are no boundary panels to fold
    code = main(["panelize", str(facade_step), "--edge-length", "600", "--planar",
                 "--white-boundary", "exact", "--remesher", "uv-grid",
                 "--fold-boundary", "--max-aspect", "1000", "--thickness", "20",
                 "--max-iter", "150", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())
    data = json.loads((out / "pattern.json").read_text())
    P = np.asarray(data["vertices"], dtype=float)
    assert max(_white_planarity(P, w) for w in data["white"]) <= 1e-6
    folded = report["folded"]
    assert folded and folded["n_folded"] >= 4 and report["flatness"]["n_non_flat"] == 0
    control = read_obj(out / "control.obj")
    n_black = len(data["black"])
    for row in folded["panels"]:
        tris = [data["white"][t - n_black] for t in row["triangles"]]
        assert all(len(t) == 3 for t in tris)
        assert control.boundary_vertex_mask[data["white_vertex"][row["white"]]]
    assert code == (0 if report["success"] else 1)
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["panels"]) == n_black + len(data["white"])
    shape = read_cad_file(out / "kit.step")
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    exp, vols = TopExp_Explorer(shape.wrapped if hasattr(shape, "wrapped") else shape, TopAbs_SOLID), []
    while exp.More():
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(exp.Current(), props)
        vols.append(props.Mass())
        exp.Next()
    assert len(vols) == len(manifest["panels"]) and min(vols) > 0


def test_time_limit_that_cannot_hold_the_kit_stops_before_it(facade_step, tmp_path, monkeypatch):
    """--time-limit bounds the kit stage too: when the kit's estimate does not fit in what is
    left, the run stops before it (exit 1) with a report naming the kit stage and a preview of
    the pattern, and no kit file. (The estimate is made huge here: no wall-clock in the test.)"""
    import checker_cad.pipeline.kit as kit_mod

    monkeypatch.setattr(kit_mod, "kit_seconds", lambda n: (1e6, 1.0))
    out = tmp_path / "out"
    code = main(["panelize", str(facade_step), "--edge-length", "600", "--max-iter", "20",
                 "--time-limit", "600", "--out", str(out), "--no-progress"])
    assert code == 1
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "time limit" and report["stage"].startswith("kit (not started")
    assert not (out / "kit.step").exists() and (out / "preview.png").is_file()
    assert sorted(p.name for p in out.iterdir()) == report["files"]

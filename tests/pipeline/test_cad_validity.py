"""Issue 15, items 2, 3, 5 and 6: every panel valid or named, a planar run moves, honest
exit codes and reports, on shapes built with build123d and trimesh.

Each case runs ``checker-cad panelize`` in a subprocess (plain and ``--planar``) and checks
the files with independent readers: kit.step re-read with OCP (one valid solid of positive
volume per manifest panel, BRepGProp), kit.stl with trimesh (watertight), report.json's files
on disk, the degenerate panels it names.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bd = pytest.importorskip("build123d")
trimesh = pytest.importorskip("trimesh")

ROOT = Path(__file__).resolve().parents[2]


def _panelize(inp: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "checker_cad.cli", "panelize", str(inp),
                           "--out", str(out), "--no-progress", *args],
                          capture_output=True, text=True, env=env, timeout=600)


def _step_solids(path: Path) -> list[tuple[bool, float]]:
    """(valid, volume) of every solid of a STEP file, read with OCP."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    out = []
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_SOLID)
    while ex.More():
        solid = TopoDS.Solid_s(ex.Current())
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(solid, props)
        out.append((bool(BRepCheck_Analyzer(solid).IsValid()), float(props.Mass())))
        ex.Next()
    return out


def _check_run(out: Path, proc: subprocess.CompletedProcess) -> dict:
    """No traceback, an exit code of the contract, report.json's files all there."""
    assert "Traceback" not in proc.stderr and "unexpected" not in proc.stderr, proc.stderr[-2000:]
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    for name in report["files"]:
        assert (out / name).exists(), name
    assert (out / "preview.png").stat().st_size > 0
    return report


def _check_kit(out: Path, report: dict) -> None:
    """kit.step: one valid, positive-volume solid per manifest panel; kit.stl watertight."""
    manifest = json.loads((out / "manifest.json").read_text())
    assert {"kit.step", "kit.stl", "manifest.json"} <= set(report["files"])
    solids = _step_solids(out / "kit.step")
    assert len(solids) == manifest["n_panels"] == report["n_panels"]
    assert all(valid for valid, _ in solids)
    vols = np.array([v for _, v in solids])
    assert vols.min() > 0
    ref = np.array([p["volume"] for p in manifest["panels"]])
    assert np.allclose(vols, ref, rtol=1e-6)
    stl = trimesh.load(out / "kit.stl")
    assert stl.is_watertight and stl.volume == pytest.approx(ref.sum(), rel=1e-6)


# ---------------------------------------------------------------------------- inputs
@pytest.fixture(scope="module")
def terrain(tmp_path_factory) -> Path:
    """An untrimmed B-spline terrain with straight boundary edges; at one corner the three
    samples are collinear (a 180-degree corner: its control quad turns reflex and the corner's
    white face folds onto its black neighbour)."""
    xs, ys = np.linspace(0.0, 600.0, 8), np.linspace(0.0, 480.0, 7)
    P = np.array([[[x, y, 40.0 * np.sin(x / 150.0) * np.cos(y / 130.0)] for x in xs] for y in ys])
    P[0, 0] = 0.5 * (P[0, 1] + P[1, 0])
    face = bd.Face.make_surface_from_array_of_points([[bd.Vector(*p) for p in row] for row in P])
    path = tmp_path_factory.mktemp("in") / "terrain.step"
    bd.export_step(face, str(path))
    return path


@pytest.fixture(scope="module")
def bspline_torus(tmp_path_factory) -> Path:
    """A closed torus as one B-spline face (no boundary, no feature curve)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    torus = bd.Solid.make_torus(300.0, 100.0)
    nurbs = bd.Solid(BRepBuilderAPI_NurbsConvert(torus.wrapped, True).Shape())
    path = tmp_path_factory.mktemp("in") / "torus.step"
    bd.export_step(nurbs, str(path))
    return path


@pytest.fixture(scope="module")
def mesh_torus(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("in") / "torus.stl"
    trimesh.creation.torus(major_radius=100.0, minor_radius=35.0).export(path)
    return path


# ---------------------------------------------------------------------------- tests
@pytest.mark.slow
def test_terrain_with_a_collinear_corner_gives_a_valid_kit(terrain, tmp_path):
    out = tmp_path / "out"
    proc = _panelize(terrain, out, "--edge-length", "60")
    report = _check_run(out, proc)
    assert proc.returncode == 0, proc.stdout
    _check_kit(out, report)
    deg = report["degenerate_panels"]
    assert deg["n_dropped"] >= 1
    manifest = json.loads((out / "manifest.json").read_text())
    ids = {p["id"] for p in manifest["panels"]}
    n_black = manifest["n_black"]
    for d in deg["dropped"]:
        assert d["id"] not in ids and d["id"] >= n_black and d["kind"] == "white"
        assert d["reason"] in ("folded", "no area", "collinear corners")
    # the optimizer's figures: a non-planar run reports the measured white-face planarity
    assert report["max_planarity"] > 1e-6


@pytest.mark.slow
def test_terrain_planar_moves(terrain, tmp_path):
    out = tmp_path / "out"
    proc = _panelize(terrain, out, "--edge-length", "60", "--planar")
    report = _check_run(out, proc)
    assert report["optimizer"]["max_displacement"] > 0
    # it moves: orthogonality improves, or (the cone route's meshes arrive orthogonal, 1.9e-14
    # measured) it stays at the target while the planar rounds run
    assert (report["max_abs_cos"] < report["max_abs_cos_initial"]
            or max(report["max_abs_cos"], report["max_abs_cos_initial"]) <= 1e-10)
    assert report["iterations"] > 1
    if report.get("n_panels") is not None:
        _check_kit(out, report)


@pytest.mark.slow
@pytest.mark.parametrize("planar", [False, True])
def test_bspline_torus(bspline_torus, tmp_path, planar):
    out = tmp_path / "out"
    proc = _panelize(bspline_torus, out, "--edge-length", "90", *(["--planar"] if planar else []))
    report = _check_run(out, proc)
    assert report["optimizer"]["max_displacement"] > 0
    assert report["max_abs_cos"] < report["max_abs_cos_initial"]
    if report.get("n_panels") is not None:
        _check_kit(out, report)
    else:  # no kit: the run fails (exit 1) and says why; no kit file is claimed
        assert proc.returncode == 1 and report["kit_error"]
        assert not {"kit.step", "kit.stl"} & set(report["files"])
    if not planar:
        assert proc.returncode == 0 and report.get("n_panels")
    # the coverage, measured here: a closed pattern's area falls short of the torus's only by
    # its panels' sag, and a shortfall past 1 % is named, not silent
    cov = _pattern_area(out / "pattern.json") / _step_area(bspline_torus)
    assert cov == pytest.approx(report["remesh"]["coverage"], rel=1e-6)
    named = [w for w in report["warnings"] if "of the surface's" in w and "nothing is uncovered" in w]
    assert bool(named) == (cov < 0.99)


def _pattern_area(path: Path) -> float:
    """Area of every black and white face of a pattern.json (fans around their centroids)."""
    data = json.loads(path.read_text())
    V = np.asarray(data["vertices"], dtype=float)
    total = 0.0
    for f in [*data["black"], *data["white"]]:
        P = V[np.asarray(f, dtype=np.int64)]
        c = P.mean(axis=0)
        total += 0.5 * np.linalg.norm(np.cross(P - c, np.roll(P, -1, axis=0) - c), axis=1).sum()
    return total


def _step_area(path: Path) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(reader.OneShape(), props)
    return float(props.Mass())


@pytest.mark.slow
@pytest.mark.parametrize("planar", [False, True])
def test_triangle_mesh_torus(mesh_torus, tmp_path, planar):
    out = tmp_path / "out"
    proc = _panelize(mesh_torus, out, "--edge-length", "16", *(["--planar"] if planar else []))
    report = _check_run(out, proc)
    assert report["optimizer"]["max_displacement"] > 0
    assert report["max_abs_cos"] < report["max_abs_cos_initial"]
    if report.get("n_panels") is not None:
        _check_kit(out, report)
    else:
        assert proc.returncode == 1 and report["kit_error"]
        assert not {"kit.step", "kit.stl"} & set(report["files"])
    if not planar:
        assert proc.returncode == 0 and report.get("n_panels")


def test_preview_subtitle_says_not_optimised():
    from types import SimpleNamespace

    from checker_cad.pipeline.saving import _preview_subtitle

    def result(success: bool, dev: float) -> SimpleNamespace:
        metrics = SimpleNamespace(n_black=12, n_white=20, max_angle_dev_deg=dev)
        return SimpleNamespace(success=success, metrics=metrics)

    assert _preview_subtitle(result(True, 1e-9)) == "12 black rectangles, 20 white faces"
    got = _preview_subtitle(result(False, 23.5))
    assert got.startswith("not optimised: ") and "rectangles, " not in got
    assert "12 black quads (up to 23.5 deg off rectangles)" in got
    assert _preview_subtitle(result(False, 1e-9)).startswith("not optimised: 12 black rectangles")


def test_written_files_are_the_ones_on_disk(tmp_path):
    from checker_cad.pipeline.saving import _written

    names = _written({"control": tmp_path / "control.obj", "preview": tmp_path / "preview.png"})
    assert set(names) == {"control.obj", "report.json", "preview.png", "manifest.json"}
    assert names.index("control.obj") < names.index("manifest.json")  # PANELIZE_FILES order
    assert "kit.step" not in names


@pytest.fixture(scope="module")
def offset_bump(tmp_path_factory) -> Path:
    """A Gaussian bump off the centre of a 2.4 x 2 m B-spline in mm (an outside tester's face:
    two umbilics, the cone route), on which two white panels of the planar run's kit came out
    with negative volume and the whole kit was refused."""
    xs, ys = np.linspace(-1200.0, 1200.0, 11), np.linspace(-1000.0, 1000.0, 9)
    P = np.array([[[x, y, 350.0 * np.exp(-((x - 150.0) ** 2 / 900.0 ** 2 + (y + 80.0) ** 2
                                             / 700.0 ** 2)) + 5e-5 * x * x] for x in xs]
                  for y in ys])
    face = bd.Face.make_surface_from_array_of_points([[bd.Vector(*p) for p in row] for row in P])
    path = tmp_path_factory.mktemp("in") / "bump.step"
    bd.export_step(face, str(path))
    return path


@pytest.mark.slow
def test_a_converged_pattern_gets_a_kit_without_its_inverted_panels(offset_bump, tmp_path):
    """Issue 15: a kit is written whenever the pattern converged; a panel whose solid has
    non-positive volume in every fallback is left out and named (report.json
    inside_out_dropped), not a reason to write no kit (measured: panels 268 and 274)."""
    out = tmp_path / "out"
    proc = _panelize(offset_bump, out, "--edge-length", "150", "--planar")
    report = _check_run(out, proc)
    assert report["optimizer"]["success"] and report["max_abs_cos"] <= 1e-10
    _check_kit(out, report)
    manifest = json.loads((out / "manifest.json").read_text())
    ids = {p["id"] for p in manifest["panels"]}
    gone = report.get("inside_out_dropped") or []
    for g in gone:
        assert g["id"] not in ids and g["reason"]
    dropped = {d["id"] for d in (report.get("degenerate_panels") or {}).get("dropped", [])}
    # every pattern face is a panel of the kit or named as left out
    n_faces = report["pattern"]["n_black"] + report["pattern"]["n_white"]
    assert len(ids) + len(gone) + len(dropped) == n_faces

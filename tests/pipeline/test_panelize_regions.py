"""Issue 15 acceptance: ``checker-cad panelize`` on filleted, narrow-faced, closed and
many-faced solids, in subprocesses: exit 0 or 1 (never 2), the kit re-read with OCP, the
report's skipped/merged regions, the quad count against area / L^2, and --time-limit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

bd = pytest.importorskip("build123d")
pytest.importorskip("gmsh")

from tests.pipeline import _issue15_shapes as shapes

ROOT = Path(__file__).resolve().parents[2]

#: (shape builder, edge length): about 150-350 quads each, small enough for a loaded machine
CASES = {
    "fillet_box": (shapes.fillet_box, 15.0),  # fillet radius 10 < 15
    "narrow_strip": (shapes.narrow_strip, 20.0),
    "torus": (shapes.nurbs_torus, 60.0),
    # 100 x 100 faces: gmsh's transfinite grid puts round(side / L) = 5 x 5 quads on each
    # at L = 20 (1,250 for 1,354 expected: re-run at a corrected size, 1,350)
    "shell50": (shapes.split_bspline_shell, 20.0),
}


#: planar runs that still miss a target, with the reason (not run: minutes each)
KNOWN_PLANAR_GAPS: dict[str, str] = {}


@pytest.fixture(scope="module")
def step_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("issue15")
    out = {}
    for name, (make, _) in CASES.items():
        out[name] = folder / f"{name}.step"
        bd.export_step(make(), str(out[name]))
    return out


def _panelize(step: Path, out: Path, h: float, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "checker_cad.cli", "panelize", str(step), "--out", str(out),
           "--edge-length", str(h), "--no-progress", *extra]
    return subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, cwd=str(ROOT))


def _step_solids(path: Path) -> list[float]:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_SOLID)
    volumes = []
    while ex.More():
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(ex.Current(), props)
        volumes.append(props.Mass())
        ex.Next()
    return volumes


def _expected_quads(report: dict, area: float, h: float) -> float:
    """area / L^2, or the plan's estimate when regions were meshed finer or skipped."""
    plan = report.get("region_plan")
    return float(plan["estimated_quads"]) if plan else area / h**2


@pytest.mark.slow
@pytest.mark.parametrize("planar", [False, True], ids=["plain", "planar"])
@pytest.mark.parametrize("name", list(CASES))
def test_panelize_issue15_shapes(step_files, tmp_path, name, planar, request):
    if planar and name in KNOWN_PLANAR_GAPS:
        request.applymarker(pytest.mark.xfail(reason=KNOWN_PLANAR_GAPS[name], run=False))
    make, h = CASES[name]
    out = tmp_path / "out"
    extra = ["--max-iter", "8", "--time-limit", "240"] + (["--planar"] if planar else [])
    proc = _panelize(step_files[name], out, h, *extra)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    report = json.loads((out / "report.json").read_text())
    want = _expected_quads(report, make().area, h)
    if report.get("status") == "time limit":  # a bounded run: the stage and the preview
        assert proc.returncode == 1 and report["stage"] in report["message"]
        assert not (out / "kit.step").exists()
        if "meshing" in report:  # it had a pattern: its preview and its density
            assert (out / "preview.png").is_file()
            n = report["meshing"]["n_faces"]
            assert 0.75 * want <= n <= 1.25 * want, (n, want)
        return
    n = report["meshing"]["n_faces"]
    # the kit re-read with OCP: one solid per manifest panel
    manifest = json.loads((out / "manifest.json").read_text())
    volumes = _step_solids(out / "kit.step")
    assert len(volumes) == manifest["n_panels"] == len(manifest["panels"]) > 0
    assert all(abs(v) > 0 for v in volumes)
    # the density: within 25 % of area / L^2 (of the plan's estimate with finer regions)
    assert 0.75 * want <= n <= 1.25 * want, (n, want)
    if name == "narrow_strip":
        (skip,) = report["skipped_regions"]
        assert skip["area"] == pytest.approx(1200.0, rel=1e-3) and skip["reason"]
        assert skip["area_units"] == "mm^2" and proc.returncode == 1
        assert report["finer_regions"][0]["edge_length"] == pytest.approx(10.0)
    # a panel that overlapped its neighbour is left out, named, and fails the run (exit 1)
    dropped = report.get("clash_dropped") or []
    kept = {p["id"] for p in manifest["panels"]}
    assert all(d["id"] not in kept and d["overlaps"] in kept and d["reason"] for d in dropped)
    if dropped:
        assert proc.returncode == 1 and any("overlapped a neighbour" in w for w in report["warnings"])
    if name == "shell50":  # 50 faces, one smooth region: one mesh across the face edges
        assert "region_plan" not in report and report["meshing"]["method"] == "gmsh"


def _black_corner_cosines(pattern_json: Path) -> Any:
    """|cos| of every corner angle ``(m, 4)`` of the pattern's black quads, from pattern.json."""
    import numpy as np

    data = json.loads(pattern_json.read_text())
    P = np.asarray(data["vertices"], dtype=float)[np.asarray(data["black"], dtype=np.int64)]
    a, b = np.roll(P, 1, axis=1) - P, np.roll(P, -1, axis=1) - P
    return np.abs(np.einsum("qkc,qkc->qk", a, b)) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))


@pytest.mark.slow
@pytest.mark.parametrize("planar", [False, True], ids=["plain", "planar"])
def test_rounded_top_face_gets_rectangles_up_to_its_boundary(tmp_path, planar):
    """A box's top face with R60 rounded corners (a trimmed plane) was gmsh's, whose quad mesh
    stalled at its input (max |cos| 0.99 -> 0.99 at edge 300-400, exit 1 "NOT rectangles");
    its frame grid goes to rectangles."""
    import numpy as np
    import trimesh

    top = shapes.rounded_top()
    step = tmp_path / "top.step"
    bd.export_step(top, str(step))
    out, h = tmp_path / "out", 100.0
    proc = _panelize(step, out, h, "--max-iter", "40", *(["--planar"] if planar else []))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    assert report["meshing"]["method"] == "frame-grid"
    assert 0.75 <= report["meshing"]["n_faces"] / (top.area / h ** 2) <= 1.25
    assert report["remesh"]["coverage"] >= 0.99
    assert _black_corner_cosines(out / "pattern.json").max() <= 1e-8  # right angles
    manifest = json.loads((out / "manifest.json").read_text())
    volumes = _step_solids(out / "kit.step")
    assert len(volumes) == manifest["n_panels"] == len(manifest["panels"]) > 0
    assert min(volumes) > 0
    stl = trimesh.load(out / "kit.stl")
    assert stl.is_watertight and len(stl.split(only_watertight=True)) == manifest["n_panels"]
    assert np.isclose(stl.volume, sum(volumes), rtol=1e-4)


@pytest.mark.slow
def test_a_quad_count_off_the_band_is_named(step_files, tmp_path):
    """The filleted box at edge 25 (fillet radius 10): gmsh puts a minimum of quads on each
    fillet strip, about 1.7 x area / L^2; the run says so (report.json ``density`` and a
    warning), counted here from control.obj and the box's own area."""
    out, h = tmp_path / "out", 25.0
    proc = _panelize(step_files["fillet_box"], out, h, "--max-iter", "8")
    assert proc.returncode in (0, 1) and "Traceback" not in proc.stderr
    report = json.loads((out / "report.json").read_text())
    n = sum(1 for line in (out / "control.obj").read_text().splitlines() if line.startswith("f "))
    ratio = n / (shapes.fillet_box().area / h ** 2)
    d = report["density"]
    assert d["n_quads"] == n and d["ratio"] == pytest.approx(ratio, rel=1e-6)
    named = [w for w in report["warnings"] if "quads for about" in w]
    assert d["within"] == (d["band"][0] <= ratio <= d["band"][1]) and bool(named) == (not d["within"])
    assert not d["within"]  # gmsh's minimum per narrow face: the case this test is about


@pytest.mark.slow
def test_time_limit_writes_a_report_naming_the_stage(step_files, tmp_path):
    out = tmp_path / "out"
    proc = _panelize(step_files["narrow_strip"], out, 20.0, "--max-iter", "8", "--time-limit", "1")
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "time limit" and report["success"] is False
    assert report["stage"] and report["stage"] in report["message"]
    assert report["time_limit"] == 1.0 and report["kit"] == "not written"
    written = sorted(p.name for p in out.iterdir())
    assert written == report["files"]
    assert not (out / "kit.step").exists()

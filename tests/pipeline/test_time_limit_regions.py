"""Issue 15: ``--time-limit`` bounds a many-region run, and the regions done keep their kit.

No clock is asserted: the budgets below are chosen so that the outcome follows from the
option values alone (the kit's fixed estimate is larger than the whole limit given)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from tests.pipeline import _issue15_shapes as shapes

ROOT = Path(__file__).resolve().parents[2]


def test_tighter_only_moves_the_deadline_closer():
    from checker_cad.deadline import current_stage, expired, remaining, stage, tighter, time_limit

    with time_limit(None):
        with tighter(None):
            assert remaining() is None
        with tighter(0.0):
            assert expired()
            stage("inside")
        assert remaining() is None and current_stage() == "inside"  # the outer run's stages
    with time_limit(1000.0):
        with tighter(2000.0):
            assert remaining() <= 1000.0
        with tighter(0.0):
            assert expired()
        assert not expired()


def test_compute_limit_keeps_the_report_time():
    from checker_cad.pipeline.time_limited import (
        WRITE_RESERVE_FRACTION,
        WRITE_RESERVE_S,
        compute_limit,
    )

    assert compute_limit(None) is None
    assert compute_limit(240.0) == pytest.approx(240.0 - WRITE_RESERVE_S)
    assert compute_limit(2.0) == pytest.approx(2.0 * (1 - WRITE_RESERVE_FRACTION))


def test_regions_after_the_first_leave_the_kit_its_time():
    """A 5 s limit is under the kit's fixed estimate: the first (largest) region is panelled,
    every later one is named as not started, and the narrow one stays the plan's skip."""
    from checker_cad.deadline import time_limit
    from checker_cad.pipeline.kit import kit_seconds
    from checker_cad.pipeline.regions import checkerboard_regions, split_regions

    assert sum(kit_seconds(0)) > 5.0
    shape = shapes.narrow_strip()
    with time_limit(5.0):
        res = checkerboard_regions(shape, split_regions(shape), edge_length=20.0, max_iter=5)
    assert len(res.regions) == 1
    reasons = [s["reason"] for s in res.skipped]
    assert len(reasons) == 7
    assert sum("the rest of it is the kit's" in r for r in reasons) == 6
    assert sum("wide, narrower than" in r for r in reasons) == 1
    # the region done is the plan's largest, at its density
    first = res.planned[0]
    assert first.area == max(s["area"] for s in res.skipped + [{"area": first.area}])
    want = first.area / first.edge_length ** 2
    assert 0.75 * want <= res.mesh.n_faces <= 1.25 * want
    figures = res.report()
    assert figures["skipped_regions"] == res.skipped and len(figures["regions"]) == 1


def _panelize(step: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "checker_cad.cli", "panelize", str(step), "--out", str(out),
           "--no-progress", *extra]
    return subprocess.run(cmd, check=False, capture_output=True, text=True, env=env,
                          cwd=str(ROOT))


def test_a_50_face_shell_under_a_small_time_limit(tmp_path):
    """50 regions (patches meeting at kinks), ``--time-limit 25``: exit 1, report.json
    either a time-limit report naming its stage, or a kit of the regions done with every
    other region named; the quads within 25 % of area / L^2 of the regions done."""
    shell = shapes.patch_shell()
    step = tmp_path / "shell50.step"
    bd.export_step(shell, str(step))
    out = tmp_path / "out"
    h = 25.0  # 4 x 4 quads on each 100 x 100 patch (a UV grid rounds its rows: 2.5 -> 3)
    proc = _panelize(step, out, "--edge-length", str(h), "--max-iter", "8", "--time-limit", "25")
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    report = json.loads((out / "report.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == sorted(report["files"])
    done = report.get("regions") or []
    skipped = report.get("skipped_regions") or []
    if report.get("status") == "time limit":
        assert report["stage"] and report["stage"] in report["message"]
        assert report["time_limit"] == 25.0 and not (out / "kit.step").exists()
    else:  # a kit of the regions done
        assert skipped and all("time limit" in s["reason"] for s in skipped)
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["n_panels"] == len(manifest["panels"]) > 0
    if done:
        assert (out / "preview.png").is_file()
        # every one of the 50 faces is in a region done or a named skipped one
        faces = [f for r in done for f in r["faces"]] + [f for s in skipped for f in s["faces"]]
        assert sorted(faces) == list(range(1, 51))
        assert all(s["reason"] and s["area"] > 0 for s in skipped)
        assert report["meshing"]["n_faces"] == sum(r["n_faces"] for r in done)
        assert np.isfinite([r["max_abs_cos"] for r in done]).all()
        grid = [r for r in done if r["method"] == "uv-grid"]  # the one-patch regions
        want = sum(r["area"] / r["edge_length"] ** 2 for r in grid)
        assert 0.75 * want <= sum(r["n_faces"] for r in grid) <= 1.25 * want
        assert all(r["n_faces"] == 16 for r in grid)  # 4 x 4 on each 100 x 100 patch
        want = sum(r["area"] / r["edge_length"] ** 2 for r in done)
        n = report["meshing"]["n_faces"]
        # the first regions are two patches joined at a tangent edge, meshed by gmsh's
        # transfinite grids: 4 x 4 quads per 100-wide face at 25 (5 x 4 before, issue 15)
        assert 0.75 * want <= n <= 1.25 * want, (n, want)


def test_a_time_limited_report_of_regions_names_them_all(tmp_path, monkeypatch):
    """The kit's estimate made huge (no clock): panelize runs the first region only, names
    the others, stops before the kit and writes the time-limit report from the result's
    fields (regions, skipped regions, density) with a preview."""
    import checker_cad.pipeline.kit as kit_mod
    from checker_cad.pipeline.saving import panelize

    monkeypatch.setattr(kit_mod, "kit_seconds", lambda n: (1e6, 1.0))
    step = tmp_path / "strip.step"
    bd.export_step(shapes.narrow_strip(), str(step))
    out = tmp_path / "out"
    rep = panelize(step, out, edge_length=20.0, max_iter=5, time_limit=600.0)
    assert rep.success is False and rep.stage.startswith("kit (not started")
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "time limit" and report["stage"] == rep.stage
    assert sorted(p.name for p in out.iterdir()) == report["files"]
    assert (out / "preview.png").is_file() and not (out / "kit.step").exists()
    (done,) = report["regions"]
    assert len(report["skipped_regions"]) == 7
    faces = done["faces"] + [f for s in report["skipped_regions"] for f in s["faces"]]
    assert sorted(faces) == list(range(1, 9))
    want = done["area"] / done["edge_length"] ** 2
    assert report["meshing"]["n_faces"] == done["n_faces"]
    assert 0.75 * want <= done["n_faces"] <= 1.25 * want
    assert report["pattern"]["n_black"] == done["n_black"]

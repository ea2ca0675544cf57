"""The Python API writes what the command line writes (issue 19): for every sub-command, the
CLI (in process) and the public pipeline function write into two folders, and the files are
compared byte for byte after masking what legitimately differs run to run:

* ``report.json`` and ``tiling.json`` (which hold wall-clock times): parsed and compared as
  dicts without the timing keys (:data:`TIMING_KEYS`, at any depth) and without the output
  folder's own path;
* every other file, STEP, DXF, 3MF and the other JSON files included, byte for byte: the kit is
  byte-reproducible (issue 17: fixed STEP header time and colour order, no DXF dates or GUIDs).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from checker_cad.cli import main
from checker_cad.fabrication.kit import KIT_FILES

#: keys holding wall-clock times (or dicts of them), masked at any depth
TIMING_KEYS = {"wall_s", "wall_s_total", "time_s", "timings", "timings_s", "solve_s", "seconds"}
#: the files with wall-clock times (compared masked); every other file byte for byte
MASKED_JSON = {"report.json", "tiling.json"}


def _mask(obj, out_dir: str):
    if isinstance(obj, dict):
        return {k: _mask(v, out_dir) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_mask(v, out_dir) for v in obj]
    if isinstance(obj, str):
        return obj.replace(out_dir, "<out>")
    return obj


def assert_same_files(a: Path, b: Path) -> set[str]:
    """Every file under ``a`` equals its twin under ``b`` (and no file is missing); returns the
    relative names compared."""
    names_a = {str(p.relative_to(a)) for p in a.rglob("*") if p.is_file()}
    names_b = {str(p.relative_to(b)) for p in b.rglob("*") if p.is_file()}
    assert names_a == names_b
    for name in sorted(names_a):
        fa, fb = a / name, b / name
        if fa.name in MASKED_JSON:
            ja = _mask(json.loads(fa.read_text()), str(a))
            jb = _mask(json.loads(fb.read_text()), str(b))
            assert ja == jb, name
        else:
            assert fa.read_bytes() == fb.read_bytes(), name
    return names_a


def test_masking_sees_a_real_difference(tmp_path):
    # the comparison itself can fail: one changed number in a report is caught
    for d, v in (("a", 1.0), ("b", 2.0)):
        (tmp_path / d).mkdir()
        (tmp_path / d / "report.json").write_text(json.dumps({"x": v, "wall_s": v}))
    with pytest.raises(AssertionError):
        assert_same_files(tmp_path / "a", tmp_path / "b")
    (tmp_path / "b" / "report.json").write_text(json.dumps({"x": 1.0, "wall_s": 9.0}))
    assert assert_same_files(tmp_path / "a", tmp_path / "b") == {"report.json"}


# ---------------------------------------------------------------------------- optimize
def _grid_obj(path: Path) -> Path:
    from tests.cli.test_optimize import _grid_obj as grid

    return grid(path, n=5, seed=3)


def test_optimize_api_equals_cli(tmp_path):
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    src = _grid_obj(tmp_path / "grid.obj")
    argv = ["--ratios", "1,1.2", "--max-iter", "40"]
    code = main(["optimize", str(src), "--out", str(tmp_path / "cli"), "--no-progress", *argv])
    report = optimize_mesh(src, tmp_path / "api", ratios="1,1.2", max_iter=40)
    assert code == (0 if report.success else 1)
    names = assert_same_files(tmp_path / "cli", tmp_path / "api")
    assert names == {"control.obj", "pattern.json", "report.json", "preview.png", "manifest.json"}
    data = json.loads((tmp_path / "api" / "report.json").read_text())
    assert data == json.loads(json.dumps(report.to_json()))  # the file is to_json()
    assert data["options"]["max_iter"] == 40 and data["options"]["ratios"] == "1,1.2"


def test_optimize_retry_ladder_is_the_pipeline_s(tmp_path):
    # a first attempt stopped at 2 steps does not converge: the ladder (in the pipeline) runs
    # the low-drift rung and the positions fallbacks; the API and the CLI record the same
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    src = _grid_obj(tmp_path / "grid.obj")
    main(["optimize", str(src), "--out", str(tmp_path / "cli"), "--no-progress", "--max-iter",
          "2", "--no-preview"])
    report = optimize_mesh(src, tmp_path / "api", max_iter=2, preview=False)
    assert_same_files(tmp_path / "cli", tmp_path / "api")
    data = report.to_json()
    tried = (data["fallback"] or {}).get("attempts") or data["drift_retry"]
    assert tried and tried[0]["reference"] == "surface"
    assert any(a["method"] == "sobolev" for a in tried)


# ---------------------------------------------------------------------------- panelize
@pytest.fixture(scope="module")
def facade_step(tmp_path_factory):
    bd = pytest.importorskip("build123d")
    from checker_cad.adapters.build123d_surface import facade_surface

    path = tmp_path_factory.mktemp("in") / "facade.step"
    bd.export_step(facade_surface(3000.0, 1500.0, 300.0, nu=5, nv=4), str(path))
    return path


def test_panelize_api_equals_cli(facade_step, tmp_path):
    from checker_cad.pipeline import checkerboard, save

    code = main(["panelize", str(facade_step), "--edge-length", "600", "--planar", "--max-iter",
                 "40", "--out", str(tmp_path / "cli"), "--no-progress"])
    res = checkerboard(str(facade_step), edge_length=600.0, planar=True, max_iter=40)
    report = save(res, tmp_path / "api")
    assert code == (0 if report.success else 1)
    names = assert_same_files(tmp_path / "cli", tmp_path / "api")
    assert names == {"control.obj", "pattern.json", "report.json", *KIT_FILES.values()}
    data = json.loads((tmp_path / "api" / "report.json").read_text())
    # the default thickness: 10 % of the control mesh's mean edge length, made in the pipeline
    assert data["thickness"] == pytest.approx(0.1 * res.control.mesh.mean_edge_length)
    assert data["planar"] is True and data["n_panels"] > 0 and "kit" not in data


# ---------------------------------------------------------------------------- demo
def test_demo_api_equals_cli(tmp_path):
    pytest.importorskip("build123d")
    from checker_cad.pipeline.demo import run_demo

    small = dict(edge_length=900.0, width=4000.0, height=2000.0, depth=400.0, max_iter=30,
                 thickness=30.0)
    argv = [x for k, v in small.items() for x in (f"--{k.replace('_', '-')}", str(v))]
    code = main(["demo", "--out", str(tmp_path / "cli"), "--no-progress", *argv])
    report = run_demo(tmp_path / "api", **small)
    assert code == (0 if report.success else 1)
    names = assert_same_files(tmp_path / "cli", tmp_path / "api")
    assert names == {"control.obj", "pattern.json", *KIT_FILES.values()}
    assert report.n_panels == report.n_black + report.n_white > 0


# ---------------------------------------------------------------------------- tile
def test_tile_api_equals_cli(tmp_path):
    pytest.importorskip("ortools")
    from checker_cad.pipeline.tile import tile_to_folder

    code = main(["tile", "--shape", "hexagon:2", "--solutions", "2", "--workers", "1",
                 "--out", str(tmp_path / "cli")])
    report = tile_to_folder(tmp_path / "api", shape="hexagon:2", solutions=2, workers=1)
    assert code == (0 if report.success else 1)
    names = assert_same_files(tmp_path / "cli", tmp_path / "api")
    assert {"tiling.json", "pattern.dxf", "solution_2/pattern.png"} <= names
    assert len(report.results) == 2 and report.to_json()["solutions"][0]["tiles"] > 0


def test_tile_control_errors_come_from_the_pipeline(tmp_path):
    from checker_cad.errors import TilingError
    from checker_cad.pipeline.tile import read_control

    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"enforce": [[[0, 0, 0]]]}))
    with pytest.raises(TilingError, match="4D lattice point"):
        read_control(bad)
    assert main(["tile", "--shape", "hexagon:2", "--control", str(bad), "--out",
                 str(tmp_path / "o")]) == 2

"""Every limit is a limit (issue 18): sizes refused up front with the estimate and the limit,
the time budget's decisions reported, and one bound per option for the CLI and the API.

No wall-clock assertion: the time-limit tests make the estimates (module constants) large or
small and assert on what the run reports (refused, ``skipped``), not on seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from checker_cad import limits
from checker_cad.cli import main
from checker_cad.errors import ParameterError, TargetError, TooDenseError
from checker_cad.limits import MAX_STUDY_VARIANTS, RATIO_MAX, RATIO_MIN, SEED_MAX, STYLE_WEIGHT_MAX
from tests.conftest import grid_obj as _grid_obj


def grid_obj(path: Path, n: int = 4) -> Path:
    """:func:`tests.conftest.grid_obj` with this file's default size."""
    return _grid_obj(path, n)


def pattern_json(path: Path, n: int = 3) -> Path:
    """The checkerboard pattern.json of an n x n grid (n^2 black rectangles)."""
    from checker_cad.io import read_obj, write_pattern_json
    from checker_cad.mesh import checkerboard_pattern

    mesh = read_obj(grid_obj(path.with_suffix(".obj"), n))
    write_pattern_json(path, checkerboard_pattern(mesh))
    return path


def run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


# ------------------------------------------------------------------ one bound per option
def test_the_bounds_are_one_function_each():
    assert limits.ratio_problem(1.0) is None and limits.ratio_problem(RATIO_MAX) is None
    assert limits.ratio_problem(RATIO_MIN) is None
    for bad in (RATIO_MIN / 2, RATIO_MAX * 2, 0.0, -1.0, float("nan"), "x"):
        assert f"[{RATIO_MIN:g}, {RATIO_MAX:g}]" in limits.ratio_problem(bad) or \
            "number" in limits.ratio_problem(bad)
    assert limits.seed_problem(0) is None and limits.seed_problem(SEED_MAX) is None
    for bad in (-7, SEED_MAX + 1, 1.5, True, "3"):
        assert str(SEED_MAX) in limits.seed_problem(bad)
    assert limits.style_weight_problem(STYLE_WEIGHT_MAX) is None
    for bad in (-1, 1e18, 0.5, float("inf")):
        assert str(STYLE_WEIGHT_MAX) in limits.style_weight_problem(bad)
    assert limits.time_slack(5.0) == 2.0 and limits.time_slack(100.0) == 10.0


@pytest.mark.parametrize("ratio", [1e-9, 1e6, [1.0, 2000.0]])
def test_api_ratio_has_the_cli_bound(ratio):
    from checker_cad.mesh.primitives import grid
    from checker_cad.pipeline.one_call import check_ratios
    from checker_cad.solve import optimize

    mesh = grid(3, 3)
    r = ratio if np.isscalar(ratio) else np.resize(ratio, mesh.n_faces)
    with pytest.raises(TargetError, match=r"\[0.001, 1000\]"):
        optimize(mesh, ratio=r, max_iter=1)
    with pytest.raises(TargetError, match=r"\[0.001, 1000\]"):
        check_ratios(ratio)  # checkerboard()'s first check, before any meshing
    with pytest.raises(TargetError, match=r"\[0.001, 1000\]"):
        check_ratios({"a": 1.0, "b": ratio if np.isscalar(ratio) else 2000.0})


def test_checkerboard_refuses_a_ratio_before_reading(tmp_path):
    from checker_cad.pipeline.one_call import checkerboard

    with pytest.raises(TargetError, match=r"\[0.001, 1000\]"):
        checkerboard(tmp_path / "does-not-exist.obj", ratio=1e-9)  # refused before the read


def test_optimize_mesh_api_ratio_bound(tmp_path):
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    with pytest.raises(TargetError, match=r"\[0.001, 1000\]"):
        optimize_mesh(grid_obj(tmp_path / "m.obj"), tmp_path / "o", ratios="random:1,5000")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kw,needle", [({"seed": -7}, "--seed"), ({"seed": 2**31}, "--seed"),
                                       ({"style_weight": 10**18}, "--style-weight"),
                                       ({"style_weight": -1}, "--style-weight")])
def test_tile_api_has_the_cli_bounds(tmp_path, kw, needle):
    from checker_cad.pipeline.tile import tile_to_folder

    with pytest.raises(ParameterError, match=needle):
        tile_to_folder(tmp_path / "o", shape="hexagon:2", **kw)
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ sizes refused up front
def test_optimize_refuses_beyond_max_quads_before_reading(tmp_path, capsys, monkeypatch):
    mesh = grid_obj(tmp_path / "m.obj", 5)  # 25 quads
    out = tmp_path / "o"

    def no_read(*a, **k):  # the refusal comes before the mesh is parsed
        raise AssertionError("read_obj was called")

    monkeypatch.setattr("checker_cad.io.read_obj", no_read)
    assert run(["optimize", str(mesh), "--out", str(out), "--max-quads", "10"]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "25 control quads" in line and "the limit is 10 (--max-quads)" in line
    assert not out.exists()


def test_optimize_refuses_beyond_the_memory(tmp_path, monkeypatch):
    from checker_cad.pipeline.optimize_mesh import count_obj_faces, optimize_mesh

    mesh = grid_obj(tmp_path / "m.obj", 5)
    assert count_obj_faces(mesh) == 25
    monkeypatch.setenv("CHECKER_CAD_MEMORY_GB", "0.01")  # 10 MiB: below the interpreter's
    with pytest.raises(TooDenseError) as err:
        optimize_mesh(mesh, tmp_path / "o")
    e = err.value
    assert e.estimate == 25 and e.memory == limits.optimizer_memory(25)
    assert e.available == int(0.01 * 2**30) and "GiB of memory" in str(e)
    assert not (tmp_path / "o").exists()


def test_demo_refuses_beyond_the_memory(tmp_path, monkeypatch):
    from checker_cad.pipeline.demo import run_demo

    monkeypatch.setenv("CHECKER_CAD_MEMORY_GB", "0.01")
    with pytest.raises(TooDenseError) as err:
        run_demo(tmp_path / "o", edge_length=2000.0)
    assert err.value.memory > err.value.available and "GiB" in str(err.value)
    assert not (tmp_path / "o").exists()


def test_kit_refuses_beyond_max_quads_and_memory(tmp_path, capsys, monkeypatch):
    pj = pattern_json(tmp_path / "p.json", 3)  # 9 black rectangles
    out = tmp_path / "o"
    assert run(["kit", str(pj), "--thickness", "0.01", "--out", str(out),
                "--max-quads", "4"]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "9 black rectangles" in line and "the limit is 4 (--max-quads)" in line
    assert not out.exists()
    monkeypatch.setenv("CHECKER_CAD_MEMORY_GB", str(pj.stat().st_size / 2**30))  # < 10 x file
    from checker_cad.pipeline.kit import kit_from_pattern

    with pytest.raises(TooDenseError) as err:
        kit_from_pattern(pj, out, thickness=0.01)
    assert err.value.memory > err.value.available and "to read" in str(err.value)
    assert not out.exists()


def test_study_refuses_too_many_variants_before_any():
    from checker_cad.cli.study import load_spec
    from checker_cad.pipeline.study_spec import StudyError

    grid = {"lam": [0.1 + 0.8 * i / 200 for i in range(101)],
            "seed": list(range(100)), "style_weight": [1, 2]}
    with pytest.raises(StudyError) as err:
        load_spec({"base": {"tile": "hexagon:2"}, "grid": grid})
    assert err.value.estimate == 101 * 100 * 2 and err.value.limit == MAX_STUDY_VARIANTS
    assert "20,200 variants" in str(err.value)
    with pytest.raises(StudyError, match="limit is 10,000"):
        load_spec({"base": {"tile": "hexagon:2"},
                   "sample": {"n": 10**9, "lam": [0.2, 0.8]}})
    with pytest.raises(StudyError, match=str(SEED_MAX)):
        load_spec({"base": {"tile": "hexagon:2"},
                   "sample": {"n": 2, "seed": -1, "lam": [0.2, 0.8]}})


# ------------------------------------------------------------------ the time budget
def test_time_budget_decisions():
    import time

    b = limits.TimeBudget(10.0, time.perf_counter())
    b.require(5.0, "x")  # fits
    b.require(11.0, "x")  # within the 2 s slack
    with pytest.raises(ParameterError, match="cannot hold the kit") as err:
        b.require(100.0, "the kit")
    assert err.value.evidence["time_limit"] == 10.0 and err.value.evidence["estimate"] >= 100
    assert b.allows("preview", 1.0) and not b.skipped
    assert not b.allows("preview", 50.0) and "preview" in b.skipped
    assert limits.TimeBudget(None, 0.0).allows("preview", 1e9)


def test_kit_time_limit_skips_the_previews_and_says_so(tmp_path, monkeypatch):
    from checker_cad.pipeline import kit as kit_mod

    pj = pattern_json(tmp_path / "p.json", 2)
    out = tmp_path / "o"
    monkeypatch.setattr(kit_mod, "PREVIEW_FIXED_S", 1e6)  # the previews never fit
    report = kit_mod.kit_from_pattern(pj, out, thickness=0.01, time_limit=600.0)
    assert set(report.skipped) == {"preview", "kit_preview"}
    assert not (out / "preview.png").exists() and not (out / "kit_preview.png").exists()
    assert (out / "kit.step").is_file()
    data = json.loads((out / "report.json").read_text())
    assert data["time_limit"] == 600.0 and "skipped for --time-limit 600 s: it takes about" in data["skipped"]["preview"]
    assert "preview" in json.loads((out / "manifest.json").read_text())["skipped"]


def test_kit_time_limit_refuses_a_kit_that_cannot_fit(tmp_path, capsys, monkeypatch):
    from checker_cad.pipeline import kit as kit_mod

    pj = pattern_json(tmp_path / "p.json", 2)
    out = tmp_path / "o"
    monkeypatch.setattr(kit_mod, "KIT_S_PER_PANEL", 100.0)  # 4 black + 9 white: 1,300 s
    assert run(["kit", str(pj), "--thickness", "0.01", "--out", str(out),
                "--time-limit", "5"]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--time-limit 5 s cannot hold the kit of 13 panels" in line and "about 1.3e+03" in line
    assert not out.exists()


def test_demo_time_limit_refused_with_the_estimate(tmp_path, monkeypatch):
    from checker_cad.pipeline import demo

    monkeypatch.setattr(demo, "kit_seconds", lambda n: (1e4, 1.0))
    with pytest.raises(ParameterError, match="cannot hold the surface, one optimizer step"):
        demo.run_demo(tmp_path / "o", edge_length=3000.0, time_limit=30.0)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ParameterError, match="time-limit"):
        demo.run_demo(tmp_path / "o", time_limit=float("nan"))


def test_demo_optimizer_gets_what_the_kit_leaves(monkeypatch):
    import time

    from checker_cad.pipeline.demo import _optimizer_share

    start = time.perf_counter()
    b = limits.TimeBudget(100.0, start)
    share = _optimizer_share(b, 20.0, 10.0, 0.5)
    assert 60.0 < share <= 70.0  # previews kept
    b = limits.TimeBudget(25.0, start)
    assert 0.5 <= _optimizer_share(b, 20.0, 10.0, 0.5) <= 5.0  # previews will not fit
    assert _optimizer_share(limits.TimeBudget(None, start), 20.0, 10.0, 0.5) is None


def test_process_started_is_before_now():
    import time

    started = limits.process_started()
    assert started <= time.perf_counter()
    # this test process started before pytest collected this module
    assert time.perf_counter() - started > 0.05


def test_optimize_time_limit_refused_before_reading(tmp_path, monkeypatch):
    from checker_cad.pipeline import optimize_mesh as om

    mesh = grid_obj(tmp_path / "m.obj", 5)
    monkeypatch.setattr(om, "_READ_S_PER_QUAD_MIN", 10.0)  # 25 quads: at least 250 s to read

    def no_read(*a, **k):
        raise AssertionError("read_obj was called")

    monkeypatch.setattr("checker_cad.io.read_obj", no_read)
    with pytest.raises(ParameterError, match="reading it would take at least") as err:
        om.optimize_mesh(mesh, tmp_path / "o", time_limit=5.0)
    assert err.value.evidence["time_limit"] == 5.0 and err.value.evidence["estimate"] > 250
    assert not (tmp_path / "o").exists()


def test_lambda_has_one_bound():
    from checker_cad.pipeline.optimize_mesh import MeshOptions
    from checker_cad.pipeline.tile import validate_options

    for bad in (0.0, 1.0, 1.5, float("nan")):
        assert "strictly between 0 and 1" in limits.lam_problem(bad)
        with pytest.raises(Exception, match="strictly between 0 and 1"):
            MeshOptions(lam=bad).check()
        with pytest.raises(ParameterError, match="strictly between 0 and 1"):
            validate_options(lam=bad, time_limit=1.0, solutions=1, workers=1, style_weight=1,
                             space="auto", search="auto")
    assert limits.lam_problem(0.5) is None

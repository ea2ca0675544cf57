"""Validation before any work, one bound per option wherever it appears (issue 18).

Each case runs the command line in-process and checks the exit code, the one-line message
(naming the bad value or the bound) and that nothing was written.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest

from checker_cad.cli import main
from checker_cad.limits import RATIO_MAX, RATIO_MIN, STYLE_WEIGHT_MAX
from tests.conftest import grid_obj as _grid_obj


def grid_obj(path: Path, n: int = 3) -> Path:
    """:func:`tests.conftest.grid_obj` with this file's default size."""
    return _grid_obj(path, n)


def run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:  # argparse refuses the value
        return int(e.code)


# ------------------------------------------------------------------ option bounds
@pytest.mark.parametrize("argv,needle", [
    (["tile", "--shape", "hexagon:2", "--seed", "-7"], "-7"),
    (["tile", "--shape", "hexagon:2", "--style-weight", "-1"], f"[0, {STYLE_WEIGHT_MAX}]"),
    (["tile", "--shape", "hexagon:2", "--style-weight", "1000000000000000000"],
     f"[0, {STYLE_WEIGHT_MAX}]"),
    (["demo", "--depth", "nan"], "'nan'"),
    (["demo", "--depth", "inf"], "'inf'"),
    (["demo", "--width", "nan"], "'nan'"),
])
def test_option_values_refused_where_parsed(tmp_path, capsys, argv, needle):
    out = tmp_path / "o"
    assert run(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("ratio", ["1e-9", "1e6", "0", "-2", "nan"])
def test_panelize_ratio_has_the_optimize_bound(tmp_path, capsys, ratio):
    mesh = grid_obj(tmp_path / "m.obj")
    out = tmp_path / "o"
    assert run(["panelize", str(mesh), "--ratio", ratio, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and not out.exists()
    if ratio in ("1e-9", "1e6"):
        assert f"[{RATIO_MIN:g}, {RATIO_MAX:g}]" in err
    # the same bound in optimize --ratios (one definition: checker_cad.limits)
    assert run(["optimize", str(mesh), "--ratios", ratio, "--out", str(out), "--no-progress"]) == 2
    assert "Traceback" not in capsys.readouterr().err and not out.exists()


def test_demo_refuses_a_density_beyond_max_quads(tmp_path, capsys):
    out = tmp_path / "o"
    assert run(["demo", "--edge-length", "2", "--out", str(out)]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "30,240,000" in line and "500,000" in line and "--edge-length 15.6" in line
    assert run(["demo", "--edge-length", "100", "--max-quads", "1000", "--out", str(out)]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "1,000" in line and "--max-quads" in line
    assert not out.exists()


def test_run_demo_checks_its_values_before_any_work(tmp_path):
    from checker_cad.errors import ParameterError, TooDenseError
    from checker_cad.pipeline.demo import run_demo

    with pytest.raises(ParameterError, match="depth.*nan"):
        run_demo(tmp_path / "o", depth=float("nan"))
    with pytest.raises(ParameterError, match="lam"):
        run_demo(tmp_path / "o", lam=1.0)
    with pytest.raises(TooDenseError) as err:
        run_demo(tmp_path / "o", edge_length=1.0, max_quads=10)
    assert err.value.limit == 10 and err.value.estimate > 10
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ mesh files
@pytest.mark.parametrize("kind", ["utf16", "binary", "stl_text"])
@pytest.mark.parametrize("command", ["optimize", "panelize"])
def test_non_text_obj_is_named_so(tmp_path, capsys, kind, command):
    src = grid_obj(tmp_path / "g.obj").read_text()
    bad = tmp_path / "bad.obj"
    if kind == "utf16":
        bad.write_bytes(src.encode("utf-16"))
    elif kind == "binary":
        bad.write_bytes(bytes(range(256)) * 8)
    else:
        bad.write_text("solid x\n facet normal 0 0 1\n  outer loop\n")
    out = tmp_path / "o"
    assert run([command, str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not a text OBJ file" in err and "empty" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("quad", [
    "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3 4\n",       # four collinear corners
    "v 0 0 0\nv 1 1 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 4\n",       # a bow-tie folded onto itself
])
@pytest.mark.parametrize("command", [["optimize"], ["panelize", "--method", "as-is"]])
def test_degenerate_quads_are_a_specific_error(tmp_path, capsys, quad, command):
    mesh = tmp_path / "q.obj"
    mesh.write_text(quad)
    out = tmp_path / "o"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = run([command[0], str(mesh), *command[1:], "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "warning" not in err
    assert "face 0" in err and "parallel diagonals" in err
    assert not out.exists()


def test_three_collinear_corners_panelize_without_a_crash(tmp_path, capsys):
    # valid (the diagonals cross) but no interior vertex: the projector gets no points
    mesh = tmp_path / "q.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 1 1 0\nf 1 2 3 4\n")
    code = run(["panelize", str(mesh), "--method", "as-is", "--out", str(tmp_path / "o"),
                "--no-progress"])
    err = capsys.readouterr().err
    assert code in (0, 1, 2) and "Traceback" not in err and "unexpected" not in err


# ------------------------------------------------------------------ output folders
def test_check_output_folder(tmp_path):
    from checker_cad.errors import OutputPathError
    from checker_cad.io import check_output_folder

    f = tmp_path / "file"
    f.write_text("x")
    for bad in (f, f / "sub", Path("/proc/checker-cad-x")):
        with pytest.raises(OutputPathError):
            check_output_folder(bad, ["a.obj"])
    (tmp_path / "o" / "a.obj").mkdir(parents=True)
    with pytest.raises(OutputPathError, match="a.obj"):
        check_output_folder(tmp_path / "o", ["a.obj"])
    assert check_output_folder(tmp_path / "new" / "deeper", ["a.obj"]) == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # the probe left nothing
    assert sorted(os.listdir(tmp_path)) == ["file", "o"]


def test_atomic_write_errors_are_write_errors(tmp_path, monkeypatch):
    from checker_cad.errors import WriteError
    from checker_cad.io import atomic_path, atomic_write_text

    (tmp_path / "d.txt").mkdir()
    with pytest.raises(WriteError, match="folder"):
        atomic_write_text(tmp_path / "d.txt", "x")

    def writer_that_hides_the_oserror(tmp: Path) -> None:
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError:
            raise AttributeError("'_idat' object has no attribute 'fileno'")  # matplotlib

    with pytest.raises(WriteError) as err, atomic_path(tmp_path / "p.png") as tmp:
        writer_that_hides_the_oserror(tmp)
    assert err.value.errno == errno.ENOSPC
    assert sorted(os.listdir(tmp_path)) == ["d.txt"]


# ------------------------------------------------------------------ time limit
def test_time_budget_keeps_room_for_the_files():
    from checker_cad.errors import ParameterError
    from checker_cad.pipeline.optimize_mesh import _solver_budget, time_slack

    assert _solver_budget(None, 1.0, 1.0, 10) is None
    # 100 s limit, 1 s spent, reading took 1 s: one step (4 s) and the files (4.5 s) are kept
    assert _solver_budget(100.0, 1.0, 1.0, 10) == pytest.approx(100.0 - 1.0 - 8.5 - 0.3)
    assert _solver_budget(5.0, 0.1, 0.01, 10) >= 0.0
    with pytest.raises(ParameterError) as err:
        _solver_budget(5.0, 3.0, 3.0, 99856)  # about 30 s needed
    assert "99,856" in str(err.value) and err.value.evidence["estimate"] > 5.0
    assert time_slack(5.0) == 2.0 and time_slack(100.0) == 10.0


def test_optimize_preview_skipped_removes_an_old_one(tmp_path, capsys):
    import json

    mesh = grid_obj(tmp_path / "m.obj")
    out = tmp_path / "o"
    assert run(["optimize", str(mesh), "--out", str(out), "--no-progress", "--max-iter", "2"]) in (0, 1)
    assert (out / "preview.png").is_file()
    assert run(["optimize", str(mesh), "--out", str(out), "--no-progress", "--max-iter", "2",
                "--no-preview"]) in (0, 1)
    assert not (out / "preview.png").exists()
    report = json.loads((out / "report.json").read_text())
    assert report["preview"] is None
    assert sorted(os.listdir(out)) == ["control.obj", "manifest.json", "pattern.json", "report.json"]


def test_manifest_gap_is_the_gap_used(tmp_path, capsys):
    # --gap 1000 on a unit grid: every joint is reduced to the slivers' width; the manifest
    # says what was used, not the 1000 asked for
    import json

    mesh = grid_obj(tmp_path / "m.obj")
    out = tmp_path / "o"
    code = run(["panelize", str(mesh), "--method", "as-is", "--gap", "1000", "--max-iter", "3",
                "--out", str(out), "--no-progress"])
    assert code in (0, 1), capsys.readouterr().err
    m = json.loads((out / "manifest.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    edges = [np.linalg.norm(P[f[i]] - P[f[(i + 1) % len(f)]])
             for f in pattern["black"] + pattern["white"] for i in range(len(f))]
    assert 0 < m["gap_min"] <= m["gap"] <= 0.5 * max(edges) < 1000
    assert len(m["reduced_joints"]) > 0
    report = json.loads((out / "report.json").read_text())
    assert report["gap"] == pytest.approx(m["gap"])

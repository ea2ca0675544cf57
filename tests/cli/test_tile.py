"""CLI contract of ``checker-cad tile``: files, tiling.json schema, errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from checker_cad.cli import main

STATS_KEYS = {"placements", "tiles", "triangles", "status", "solve_s"}
KINDS = {"square", "rhombus60", "rhombus30", "triangle"}


def _check_tiling_json(path):
    data = json.loads(path.read_text())
    assert {"boundary", "holes", "vertices4d", "vertices", "tiles", "stats"} <= set(data)
    V4 = np.array(data["vertices4d"], dtype=np.int64)
    XY = np.array(data["vertices"], dtype=float)
    assert V4.shape[1] == 4 and XY.shape == (len(V4), 2)
    np.testing.assert_allclose(XY, np.stack([V4[:, 0] + np.sqrt(3) * V4[:, 1], V4[:, 2] + np.sqrt(3) * V4[:, 3]], 1))
    assert STATS_KEYS <= set(data["stats"])
    assert data["stats"]["tiles"] == len(data["tiles"])
    for t in data["tiles"]:
        assert t["kind"] in KINDS
        assert len(t["vertices"]) == (3 if t["kind"] == "triangle" else 4)
        p = XY[t["vertices"]]
        area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        assert area > 0  # counter-clockwise
    # exact re-check of the cover from the file alone
    from checker_cad.tiling.tiling_json import read_tiling_json

    assert read_tiling_json(path).check().ok
    return data


def test_cli_writes_all_files_and_contract(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["tile", "--shape", "12gon:2", "--symmetry", "rot4", "--triangles", "--out", str(out)])
    assert code == 0
    for name in ("tiling.json", "control.obj", "pattern.json", "pattern.svg", "pattern.png", "pattern.dxf"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    data = _check_tiling_json(out / "tiling.json")
    assert data["stats"]["tiles"] == 60 and data["stats"]["triangles"] == 0
    assert data["stats"]["status"] == "OPTIMAL" and data["symmetry"] == ["rot4"]
    from checker_cad.io import read_obj, read_pattern_json

    mesh = read_obj(out / "control.obj")
    assert mesh.n_faces == 60
    pat = read_pattern_json(out / "pattern.json")
    assert len(pat.black) == 60
    assert "solution 1: OPTIMAL" in capsys.readouterr().out


def test_cli_boundary_hole_and_solutions(tmp_path):
    out = tmp_path / "k"
    dirs = ",".join(f"{k}x2" for k in range(12))  # 12-gon of side 2; the Tokyo 2020 ring hole
    code = main(["tile", "--boundary", dirs, "--hole", "1,0,2,1:5,4,3,2,1,0,11,10,9,8,7,6", "--solutions", "2",
                 "--time-limit", "20", "--out", str(out)])
    assert code == 0
    a = _check_tiling_json(out / "solution_1" / "tiling.json")
    b = _check_tiling_json(out / "solution_2" / "tiling.json")
    assert json.loads((out / "tiling.json").read_text())["tiles"] == a["tiles"]
    ta = {tuple(sorted(map(tuple, np.array(a["vertices4d"])[t["vertices"]].tolist()))) for t in a["tiles"]}
    tb = {tuple(sorted(map(tuple, np.array(b["vertices4d"])[t["vertices"]].tolist()))) for t in b["tiles"]}
    assert ta != tb
    assert a["holes"] == [{"start": [1, 0, 2, 1], "dirs": [5, 4, 3, 2, 1, 0, 11, 10, 9, 8, 7, 6]}]
    assert a["stats"]["tiles"] == b["stats"]["tiles"] == 45


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--shape", "12gon:2", "--symmetry", "rot5"], "unknown symmetry"),
        (["--shape", "blob:3"], "unknown shape"),
        (["--boundary", "0,0,3"], "boundary"),
        (["--shape", "triangle:2"], "--triangles"),
        (["--shape", "rectangle:4x2", "--symmetry", "rot4"], "does not have"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, argv, msg):
    code = main(["tile", *argv, "--out", str(tmp_path / "x")])
    assert code == 2
    assert msg in capsys.readouterr().err


def test_console_script_runs(tmp_path):
    out = tmp_path / "s"
    p = subprocess.run([sys.executable, "-m", "checker_cad.cli", "tile", "--shape", "hexagon:2", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    _check_tiling_json(out / "tiling.json")


def test_cli_local_control_file(tmp_path):
    from checker_cad.tiling import shape_boundary, tile

    base = tile(shape_boundary("12gon:2"))
    t0 = base.vertices4d[base.tiles[0]].tolist()
    ctl = tmp_path / "control.json"
    ctl.write_text(json.dumps({"forbid": [t0]}))
    out = tmp_path / "c"
    assert main(["tile", "--shape", "12gon:2", "--control", str(ctl), "--out", str(out)]) == 0
    data = _check_tiling_json(out / "tiling.json")
    V = np.array(data["vertices4d"])
    keys = {tuple(sorted(map(tuple, V[t["vertices"]].tolist()))) for t in data["tiles"]}
    assert tuple(sorted(map(tuple, t0))) not in keys


def test_cli_triangles_symmetric_pinched_vertices(tmp_path):
    # rot6 on a hexagon of odd side forces triangles; leaving them out of the quad mesh can
    # pinch vertices, which control.obj must still represent as a valid quad mesh
    out = tmp_path / "h"
    assert main(["tile", "--shape", "hexagon:3", "--symmetry", "rot6", "--triangles", "--out", str(out)]) == 0
    data = _check_tiling_json(out / "tiling.json")
    n_tri = sum(t["kind"] == "triangle" for t in data["tiles"])
    assert n_tri > 0 and data["stats"]["triangles"] == n_tri
    from checker_cad.io import read_obj, read_pattern_json

    mesh = read_obj(out / "control.obj")
    assert mesh.n_faces == len(data["tiles"]) - n_tri
    assert len(read_pattern_json(out / "pattern.json").black) == mesh.n_faces


def test_out_that_is_a_file_is_a_clear_error(tmp_path, capsys):
    from checker_cad.cli import main

    f = tmp_path / "file"
    f.write_text("keep")
    assert main(["tile", "--shape", "hexagon:1", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert f.read_text() == "keep"


@pytest.mark.parametrize(
    "extra", [["--solutions", "0"], ["--time-limit", "0"], ["--time-limit", "-5"], ["--workers", "0"]]
)
def test_cli_rejects_non_positive_counts(tmp_path, capsys, extra):
    from checker_cad.cli import main

    with pytest.raises(SystemExit) as ei:
        main(["tile", "--shape", "hexagon:1", *extra, "--out", str(tmp_path / "o")])
    assert ei.value.code == 2
    assert "expected a positive" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "content",
    ['{"enforce":[{"kind":"square","at":[0,0,0,0]}]}', '{"forbid":[[[0,0,0],[2,0,0,0],[2,0,2,0]]]}',
     '{"weights":[[[[0,0,0,0],[2,0,0,0],[2,0,2,0],[0,0,2,0]]]]}', '[1, 2]'],
)
def test_cli_malformed_control_is_a_clear_error(tmp_path, capsys, content):
    from checker_cad.cli import main

    ctl = tmp_path / "c.json"
    ctl.write_text(content)
    assert main(["tile", "--shape", "12gon:1", "--control", str(ctl), "--out", str(tmp_path / "o")]) == 2
    assert "--control" in capsys.readouterr().err


def test_cli_removes_stale_solution_folders_but_not_user_files(tmp_path):
    import json

    from checker_cad.cli import main

    out = tmp_path / "o"
    assert main(["tile", "--shape", "hexagon:2", "--solutions", "3", "--out", str(out)]) == 0
    assert (out / "solution_3" / "tiling.json").is_file()
    (out / "solution_2" / "notes.txt").write_text("mine")
    assert main(["tile", "--shape", "hexagon:1", "--out", str(out)]) == 0
    assert not (out / "solution_1").exists() and not (out / "solution_3").exists()
    assert (out / "solution_2" / "notes.txt").read_text() == "mine"
    assert not (out / "solution_2" / "tiling.json").exists()
    assert json.loads((out / "tiling.json").read_text())["stats"]["tiles"] == 3


def test_bad_lam_leaves_an_earlier_run_untouched(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["tile", "--shape", "hexagon:2", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert "tiling.json" in before
    code = main(["tile", "--shape", "12gon:2", "--lam", "1.5", "--out", str(out)])
    assert code == 2
    assert "--lam" in capsys.readouterr().err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before  # nothing replaced, nothing added
    assert not [p for p in out.iterdir() if p.name.startswith(".tile-staging")]


def test_huge_shape_refused_up_front(tmp_path, capsys):
    out = tmp_path / "huge"
    code = main(["tile", "--shape", "12gon:80", "--time-limit", "5", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "too big" in err and "placements" in err and "--shape 12gon:" in err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_huge_outline_refused_before_it_is_fitted(tmp_path, capsys, monkeypatch):
    """A 3,000-edge outline is refused from its area, with the estimate and the largest
    --outline-size that fits, before the fit (the slow part) runs."""
    from pathlib import Path

    import checker_cad.tiling.outline as outline

    def no_fit(*args, **kwargs):
        raise AssertionError("the outline was fitted before the size guard")

    monkeypatch.setattr(outline, "fit_outline", no_fit)
    svg = Path(__file__).resolve().parents[2] / "examples" / "data" / "outlines" / "blob_hole.svg"
    out = tmp_path / "huge"
    code = main(["tile", "--outline", str(svg), "--outline-size", "3000", "--triangles",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "too big" in err and "placements" in err and "--outline-size " in err
    fits = int(err.rsplit("--outline-size ", 1)[1].split()[0].rstrip(".;"))
    assert 100 < fits < 3000
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_time_out_without_tiling_exits_1_and_names_no_given_option(tmp_path, capsys):
    # an ellipse with a hole that the first-tiling search cannot finish in 2 s
    from tests.tiling.test_front import blob_with_hole

    b = blob_with_hole(10, 7)
    hole = b.holes[0]
    out = tmp_path / "t"
    code = main(["tile", "--boundary", ",".join(str(d) for d in b.dirs),
                 "--hole", ",".join(str(x) for x in hole.start) + ":" + ",".join(str(d) for d in hole.dirs),
                 "--triangles", "--time-limit", "2", "--workers", "1", "--out", str(out)])
    err = capsys.readouterr().err
    if code == 0:  # solved after all: nothing to check about the time-out message
        return
    assert code == 1, err
    assert "no complete tiling" in err and "tried" in err
    assert "add --triangles" not in err  # already given
    assert not (out / "tiling.json").exists()

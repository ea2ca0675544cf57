"""``checker-cad kit PATTERN.json`` and ``checker-cad verify DIR``: a kit from any pattern
(a flat facade -> plates along +z, a 3D pattern -> panels along its normals), checked by
checksum; bad input exits 2 with the previous kit untouched."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP")
trimesh = pytest.importorskip("trimesh")

from checker_cad.cli import main  # noqa: E402
from checker_cad.fabrication.kit import KIT_FILES  # noqa: E402
from tests.fabrication._kit_helpers import (  # noqa: E402
    folder_bytes,
    manifest,
    self_consistent,
    small_pattern,
    stl_z_range,
)


@pytest.fixture(scope="module")
def flat_json(tmp_path_factory) -> Path:
    """A flat pattern with 2D vertices (what a 2D facade drawing gives)."""
    from checker_cad.mesh import checkerboard_pattern
    from tests.fabrication.test_panels import grid_mesh

    data = checkerboard_pattern(grid_mesh(3, 2)).to_dict()
    data["vertices"] = [v[:2] for v in data["vertices"]]
    data["units"] = "mm"
    path = tmp_path_factory.mktemp("in") / "flat.json"
    path.write_text(json.dumps(data))
    return path


@pytest.fixture(scope="module")
def curved_json(tmp_path_factory) -> Path:
    pattern, *_ = small_pattern(3, 2)
    path = tmp_path_factory.mktemp("in") / "curved.json"
    path.write_text(json.dumps(pattern.to_dict()))
    return path


def test_kit_of_a_flat_pattern_is_plates_along_z(flat_json, tmp_path, capsys):
    out = tmp_path / "kit"
    code = main(["kit", str(flat_json), "--thickness", "3", "--density", "0.0027", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "flat pattern" in text and "mass" in text and " mm" in text
    names = {p.name for p in out.iterdir()}
    assert names == {*KIT_FILES.values(), "pattern.json", "report.json"}
    m = manifest(out)
    assert m["planar_input"] is True and m["units"] == "mm" and m["density"] == 0.0027
    assert stl_z_range(out / "kit.stl") == pytest.approx((0.0, 3.0), abs=1e-6)
    assert trimesh.load(out / "kit.stl").is_watertight
    self_consistent(out)
    assert main(["verify", str(out)]) == 0


def test_kit_of_a_3d_pattern_and_verify_names_changed_files(curved_json, tmp_path, capsys):
    out = tmp_path / "kit"
    assert main(["kit", str(curved_json), "--thickness", "4", "--gap", "0.5", "--out", str(out)]) == 0
    m = manifest(out)
    assert m["planar_input"] is False and m["gap"] == 0.5 and m["units"] == "model"
    report = json.loads((out / "report.json").read_text())
    assert report["run_id"] == m["run_id"] and report["n_panels"] == m["n_panels"]
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0
    assert "match the manifest" in capsys.readouterr().out
    data = bytearray((out / "kit.stl").read_bytes())
    data[100] ^= 1
    (out / "kit.stl").write_bytes(bytes(data))
    (out / "manifest.csv").unlink()
    assert main(["verify", str(out)]) == 1
    err = capsys.readouterr().err
    assert "kit.stl changed" in err and "manifest.csv missing" in err
    assert "kit.step" not in err
    # a changed manifest is caught through report.json's seal
    (out / "manifest.json").write_text((out / "manifest.json").read_text().replace('"units"', '"units" ', 1))
    assert main(["verify", str(out)]) == 1
    assert "manifest.json changed" in capsys.readouterr().err


def test_the_same_kit_command_twice_gives_the_same_bytes(curved_json, tmp_path):
    for name in ("a", "b"):
        assert main(["kit", str(curved_json), "--thickness", "4", "--out", str(tmp_path / name)]) == 0
    a, b = folder_bytes(tmp_path / "a"), folder_bytes(tmp_path / "b")
    assert sorted(a) == sorted(b)
    assert {k for k in a if a[k] != b[k]} == {"report.json"}  # its timings only
    ra, rb = (json.loads(x["report.json"]) for x in (a, b))
    ra.pop("timings"), rb.pop("timings")
    assert ra == rb


@pytest.mark.parametrize("argv, match", [
    (["--gap", "0"], "gap must be > 0"),
    (["--gap", "-1"], "gap must be > 0"),
    (["--thickness", "0"], "expected a positive number"),
])
def test_bad_options_exit_2(curved_json, tmp_path, capsys, argv, match):
    args = ["kit", str(curved_json), "--thickness", "4", "--out", str(tmp_path / "k"), *argv]
    with pytest.raises(SystemExit) as stop:
        main(args)
    assert stop.value.code == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "k").exists()


@pytest.mark.parametrize("content, match", [
    ({"vertices": [[0, 0, 0]], "black": []}, "no 'white', 'control_face' field"),
    ("not json", "cannot read pattern JSON"),
    ({"vertices": [[0, 0, 0, 1]], "black": [], "white": [], "control_face": []}, "vertices must be"),
])
def test_bad_pattern_files_exit_2_and_keep_the_kit(curved_json, tmp_path, capsys, content, match):
    out = tmp_path / "kit"
    assert main(["kit", str(curved_json), "--thickness", "4", "--out", str(out)]) == 0
    before = folder_bytes(out)
    bad = tmp_path / "bad.json"
    bad.write_text(content if isinstance(content, str) else json.dumps(content))
    capsys.readouterr()
    assert main(["kit", str(bad), "--thickness", "4", "--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert folder_bytes(out) == before


def test_a_zero_area_face_is_named(tmp_path, capsys):
    pattern, *_ = small_pattern(3, 2)
    data = pattern.to_dict()
    V = np.asarray(data["vertices"])
    V[pattern.black[2]] = V[pattern.black[2][0]]
    data["vertices"] = V.tolist()
    bad = tmp_path / "p.json"
    bad.write_text(json.dumps(data))
    assert main(["kit", str(bad), "--thickness", "1", "--out", str(tmp_path / "k")]) == 2
    assert "black face 2 has zero area" in capsys.readouterr().err


def test_kit_of_a_tiler_facade(tmp_path):
    pytest.importorskip("ortools")
    assert main(["tile", "--shape", "hexagon:2", "--workers", "1", "--out", str(tmp_path / "t")]) in (0, 1)
    tiling = json.loads((tmp_path / "t" / "pattern.json").read_text())
    out = tmp_path / "kit"
    assert main(["kit", str(tmp_path / "t" / "pattern.json"), "--thickness", "0.1", "--out", str(out)]) == 0
    m = manifest(out)
    assert m["planar_input"] is True
    assert m["n_black"] == len(tiling["black"]) and m["n_white"] == len(tiling["white"])
    assert stl_z_range(out / "kit.stl") == pytest.approx((0.0, 0.1), abs=1e-6)
    self_consistent(out)

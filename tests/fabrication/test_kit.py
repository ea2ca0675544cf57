"""write_kit: kit.step + kit.stl + manifest.json (+ preview.png) in one folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("OCP")
trimesh = pytest.importorskip("trimesh")

from checker_cad.fabrication import KIT_FILES, read_step_solids, write_kit  # noqa: E402
from checker_cad.mesh import checkerboard_pattern, pattern_metrics  # noqa: E402

from tests.fabrication.test_panels import grid_mesh, grid_normals  # noqa: E402


def test_write_kit_writes_its_files_only(tmp_path):
    bend = 3e-4
    mesh = grid_mesh(4, 3, bend=bend)
    pattern = checkerboard_pattern(mesh)
    normals = grid_normals(pattern.vertices, bend)
    foreign = tmp_path / "notes.txt"
    foreign.write_text("keep me")
    (tmp_path / "kit.stl").write_text("old content we own")
    metrics = pattern_metrics(pattern, mesh)
    kit = write_kit(tmp_path, pattern, normals, 8.0, metrics, preview=True, control=mesh,
                    extra={"source": "test"})
    assert foreign.read_text() == "keep me"
    names = sorted(f.name for f in tmp_path.iterdir())
    assert names == sorted(["notes.txt", *KIT_FILES.values()])  # no temp files left
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["units"] == "mm" and manifest["source"] == "test"
    assert manifest["files"] == {k: v for k, v in KIT_FILES.items() if k != "manifest"}
    assert manifest["n_panels"] == len(manifest["panels"]) == pattern.n_black + pattern.n_white
    assert manifest["metrics"]["n_black"] == pattern.n_black
    assert manifest["gap"] == pytest.approx(kit.gap) and kit.gap > 0
    ids = [e["id"] for e in manifest["panels"]]
    assert ids == list(range(len(ids)))
    for entry, panel in zip(manifest["panels"], kit.panels):
        assert entry["kind"] == panel.kind
        assert entry["volume"] == pytest.approx(panel.volume)
        assert entry["thickness"] == 8.0
        assert entry["corners"] == panel.pattern_face.tolist()
        corners = np.asarray(pattern.vertices)[entry["corners"]]
        assert np.linalg.norm(np.mean(corners, axis=0) - entry["centroid"]) < 8.0 + kit.gap
        if entry["kind"] == "black":
            assert entry["control_face"] == int(pattern.control_face[entry["id"]])
            assert entry["control_vertex"] == -1
        else:
            w = entry["id"] - pattern.n_black
            assert entry["control_vertex"] == int(pattern.white_vertex[w])
    assert manifest["total_area"] == pytest.approx(sum(e["area"] for e in manifest["panels"]))
    solids = read_step_solids(tmp_path / "kit.step")
    assert len(solids) == manifest["n_panels"]
    stl = trimesh.load(tmp_path / "kit.stl")
    assert stl.is_watertight
    assert stl.volume == pytest.approx(manifest["total_volume"], rel=1e-5)


def test_a_failing_writer_leaves_the_old_file(tmp_path, monkeypatch):
    from checker_cad.fabrication import stl as stl_module

    from checker_cad.errors import ExportError

    mesh = grid_mesh(2, 2)
    pattern = checkerboard_pattern(mesh)
    up = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    (tmp_path / "kit.stl").write_text("previous kit")

    def broken_write(path, data):
        with open(path, "wb") as fh:  # half a file, then the disk "fails"
            fh.write(data[: len(data) // 2])
        raise OSError("disk full")

    monkeypatch.setattr(stl_module, "_write_bytes", broken_write)
    with pytest.raises(ExportError, match="disk full"):
        write_kit(tmp_path, pattern, up, 1.0)
    assert (tmp_path / "kit.stl").read_text() == "previous kit"
    # the kit is all or nothing: nothing of the failed run is left, the old file is kept
    assert sorted(f.name for f in tmp_path.iterdir()) == ["kit.stl"]
    assert not [f for f in tmp_path.parent.iterdir() if f.name.startswith(f".{tmp_path.name}.")]


def test_formats_can_be_skipped(tmp_path):
    mesh = grid_mesh(2, 2)
    pattern = checkerboard_pattern(mesh)
    up = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    kit = write_kit(tmp_path, pattern, up, 2.0, step=False,
                    options={"cutsheets": False, "panel_stls": False, "kit_preview": False})
    assert sorted(f.name for f in tmp_path.iterdir()) == ["kit.3mf", "kit.stl", "manifest.csv",
                                                          "manifest.json"]
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["files"] == {"stl": "kit.stl", "3mf": "kit.3mf", "bom": "manifest.csv"}
    assert manifest["step"] is None
    assert set(kit.paths) == {"stl", "3mf", "bom", "manifest"}

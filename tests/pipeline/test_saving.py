"""save() and panelize() write one run per folder: a run manifest without a kit, the kit's
manifest with it, report.json sealing the manifest, and a locked folder refused up front."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

pytest.importorskip("OCP")
pytest.importorskip("trimesh")

from checker_cad.errors import OutputLockedError  # noqa: E402
from checker_cad.io.runfolder import lock_path  # noqa: E402
from checker_cad.pipeline import checkerboard, panelize, save  # noqa: E402
from tests.fabrication._kit_helpers import folder_bytes, self_consistent, sha256  # noqa: E402


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from tests.cli.test_optimize import _grid_obj

    src = _grid_obj(tmp_path_factory.mktemp("in") / "grid.obj", n=4, seed=3)
    return checkerboard(str(src), method="as-is", max_iter=5)


def test_save_without_a_kit_writes_a_run_manifest(result, tmp_path):
    report = save(result, tmp_path / "out", kit=False)
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["control.obj", "manifest.json",
                                                     "pattern.json", "preview.png", "report.json"]
    m = json.loads((out / "manifest.json").read_text())
    assert m["schema"] == "checker_cad.run/1"
    assert sorted(m["sha256"]) == ["control.obj", "pattern.json", "preview.png"]
    assert self_consistent(out) == report.seal["run_id"]
    assert set(report.paths) >= {"control", "pattern", "preview", "report", "manifest"}
    assert all(Path(p).parent == out for p in report.paths.values())


def test_save_twice_gives_the_same_kit(result, tmp_path):
    a = save(result, tmp_path / "a", gap=0.05, density=1.5)
    save(result, tmp_path / "b", gap=0.05, density=1.5)
    fa, fb = folder_bytes(tmp_path / "a"), folder_bytes(tmp_path / "b")
    assert sorted(fa) == sorted(fb) and "kit.3mf" in fa and "manifest.csv" in fa
    assert {k for k in fa if fa[k] != fb[k]} <= {"report.json"}
    data = json.loads(fa["report.json"])
    assert data["manifest_sha256"] == sha256(tmp_path / "a" / "manifest.json")
    assert data["run_id"] == json.loads(fa["manifest.json"])["run_id"] == a.seal["run_id"]
    assert all(Path(p).parent == tmp_path / "a" for p in a.paths.values())
    assert a.kit.kit.folder == tmp_path / "a"
    # another option, another run id; the previous run's files are replaced as a whole
    save(result, tmp_path / "a", kit=False)
    assert not (tmp_path / "a" / "kit.step").exists()
    assert json.loads((tmp_path / "a" / "report.json").read_text())["run_id"] != data["run_id"]


def test_panelize_refuses_a_locked_folder_before_any_work(tmp_path, monkeypatch):
    import checker_cad.pipeline.one_call as one_call

    src = tmp_path / "in.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    out = tmp_path / "out"
    lock_path(out).write_text(f"{os.getppid()}\n")  # a live process
    monkeypatch.setattr(one_call, "checkerboard", lambda *a, **k: pytest.fail("work was done"))
    with pytest.raises(OutputLockedError, match="another checker-cad run"):
        panelize(src, out)


def test_sliver_advice_does_not_repeat_the_remesher_in_use():
    """The aspect warning suggests the principal remesher only to a run that did not use it."""
    from checker_cad.pipeline.quality import aspect_failure

    aspect = {"n_over": 2, "panels_over": [1, 2], "max_allowed": 4.0, "max": 9.0}
    assert "--remesher principal" not in aspect_failure(aspect, True, "principal")
    assert "--remesher principal" in aspect_failure(aspect, True, "uv-grid")
    assert aspect_failure(aspect, False, "uv-grid") is None

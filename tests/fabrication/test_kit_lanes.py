"""The kit's renderers in a forked child (fabrication.kit_lanes): the same bytes as one lane,
a failing child redone in the parent, a failing main lane leaves no child behind."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork lane: Linux")

from checker_cad.errors import ExportError  # noqa: E402
from checker_cad.fabrication import write_kit  # noqa: E402
from checker_cad.fabrication.kit_exporters import PreviewExporter, StepExporter  # noqa: E402
from checker_cad.fabrication.preview_kit import KitPreviewExporter  # noqa: E402
from tests.fabrication._kit_helpers import (  # noqa: E402
    folder_bytes,
    manifest,
    self_consistent,
    small_pattern,
)


def _kit(folder, parallel):
    pattern, normals, metrics, mesh = small_pattern(4, 3)
    return write_kit(folder, pattern, normals, 0.05, metrics, preview=True, control=mesh,
                     options={"parallel": parallel})


def test_two_lanes_write_the_same_bytes_as_one(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    one = _kit(tmp_path / "one", False)
    two = _kit(tmp_path / "two", True)
    a, b = folder_bytes(tmp_path / "one"), folder_bytes(tmp_path / "two")
    assert set(a) == set(b) and {"preview.png", "kit_preview.png", "kit.step"} <= set(a)
    assert [k for k in a if a[k] != b[k]] == []
    assert list(one.files) == list(two.files)  # registry order either way
    assert manifest(tmp_path / "two")["kit_preview"]["n_faces"] > 0  # the child's info
    self_consistent(tmp_path / "two")


@pytest.mark.parametrize("exporter, name", [(KitPreviewExporter, "kit_preview.png"),
                                            (PreviewExporter, "preview.png")])
def test_a_failing_child_is_redone_in_the_parent(tmp_path, monkeypatch, exporter, name):
    """kit_preview.png's child forks after the classes, preview.png's before the panels."""
    import matplotlib.image as mpimg

    parent = os.getpid()
    real = exporter.write

    def only_here(self, path, ctx):
        if os.getpid() != parent:
            raise RuntimeError("renderer crashed in the child")
        return real(self, path, ctx)

    monkeypatch.setattr(exporter, "write", only_here)
    _kit(tmp_path / "kit", True)
    image = mpimg.imread(tmp_path / "kit" / name)
    assert image.shape[0] > 100 and np.ptp(image[..., :3]) > 0.5  # drawn, not blank
    self_consistent(tmp_path / "kit")


def test_a_failing_main_lane_stops_the_child_and_keeps_the_old_kit(tmp_path, monkeypatch):
    import psutil

    _kit(tmp_path / "kit", False)
    before = folder_bytes(tmp_path / "kit")

    def boom(self, path, ctx):
        raise ExportError("STEP writer failed")

    def alive() -> set[int]:
        """This process's live python children (e.g. a resource tracker an earlier test's
        multiprocessing left behind is alive before and after, and does not count)."""
        out = set()
        for c in psutil.Process().children():
            try:
                if c.status() != psutil.STATUS_ZOMBIE and "python" in c.name():
                    out.add(c.pid)
            except psutil.NoSuchProcess:
                pass
        return out

    monkeypatch.setattr(StepExporter, "write", boom)
    earlier = alive()
    with pytest.raises(ExportError, match="STEP writer failed"):
        _kit(tmp_path / "kit", True)
    assert folder_bytes(tmp_path / "kit") == before
    assert not alive() - earlier  # the renderer child was killed and reaped

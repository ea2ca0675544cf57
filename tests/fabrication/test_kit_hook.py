"""The kit exporter hook: one KitExporter class and one registry row add a file to the kit
(prepare runs for every exporter before any write; manifest fields set there reach
manifest.json and manifest.csv; the new file is listed and checksummed)."""

from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("OCP")
pytest.importorskip("trimesh")

from checker_cad.fabrication import exporters, write_kit  # noqa: E402
from checker_cad.fabrication.exporters import Exporter, KitExporter  # noqa: E402
from tests.fabrication._kit_helpers import self_consistent, small_pattern  # noqa: E402

CALLS: list[str] = []


class LabelsExporter(KitExporter):
    """A toy exporter: classes by kind in prepare, one label line per panel in write."""

    def enabled(self, ctx):
        return bool(ctx.option("labels", True))

    def prepare(self, ctx):
        CALLS.append("prepare")
        for entry in ctx.manifest["panels"]:
            entry["class"] = "B1" if entry["kind"] == "black" else "W1"
        ctx.manifest["classes"] = {"B1": {"count": sum(e["kind"] == "black" for e in ctx.manifest["panels"])}}

    def write(self, path, ctx):
        CALLS.append("write")
        assert not (ctx.folder / "manifest.json").exists()  # the manifest comes last
        path.write_text("".join(f"{p.kind}_{p.id}\n" for p in ctx.panels))
        return {"n_labels": len(ctx.panels), "sheet": ctx.option("sheet")}


@pytest.fixture
def with_labels(monkeypatch):
    row = Exporter("labels", "labels.txt", "tests.fabrication.test_kit_hook:LabelsExporter", "kit")
    table = dict(exporters.EXPORTERS)
    keys = list(exporters.KIT_KEYS)
    keys.insert(keys.index("manifest"), "labels")
    table["labels"] = row
    monkeypatch.setattr(exporters, "EXPORTERS", table)
    monkeypatch.setattr(exporters, "KIT_KEYS", tuple(keys))
    monkeypatch.setattr("checker_cad.fabrication.kit.EXPORTERS", table)
    CALLS.clear()


def test_an_added_exporter_is_written_listed_and_checksummed(tmp_path, with_labels):
    pattern, normals, metrics, _ = small_pattern(2, 2)
    out = tmp_path / "out"
    write_kit(out, pattern, normals, 2.0, metrics, options={"sheet": "2500x1250"})
    assert CALLS == ["prepare", "write"]
    m = json.loads((out / "manifest.json").read_text())
    assert m["files"]["labels"] == "labels.txt" and "labels.txt" in m["sha256"]
    assert m["labels"] == {"n_labels": m["n_panels"], "sheet": "2500x1250"}
    assert m["options"] == {"sheet": "2500x1250"}
    assert m["classes"]["B1"]["count"] == m["n_black"]
    assert {e["class"] for e in m["panels"]} == {"B1", "W1"}
    rows = list(csv.DictReader(open(out / "manifest.csv", newline="")))[:-1]
    assert [r["class"] for r in rows] == [e["class"] for e in m["panels"]]  # the BOM's column
    assert (out / "labels.txt").read_text().splitlines()[0] == "black_0"
    self_consistent(out)


def test_a_disabled_exporter_writes_nothing(tmp_path, with_labels):
    pattern, normals, metrics, _ = small_pattern(2, 2)
    write_kit(tmp_path / "out", pattern, normals, 2.0, options={"labels": False})
    assert CALLS == [] and not (tmp_path / "out" / "labels.txt").exists()

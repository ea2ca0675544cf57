"""The kit's files re-read with independent code: kit.step (OCP), kit.stl and kit.3mf
(trimesh), manifest.csv (csv), the sha256 of manifest.json (hashlib), byte-reproducibility."""

from __future__ import annotations

import csv

import numpy as np
import pytest

pytest.importorskip("OCP")
trimesh = pytest.importorskip("trimesh")

from checker_cad.fabrication import KIT_FILES, write_kit  # noqa: E402
from tests.fabrication._kit_helpers import (  # noqa: E402
    folder_bytes,
    manifest,
    occ_valid,
    occ_volume,
    self_consistent,
    sha256,
    small_pattern,
    step_parts,
)

DENSITY = 2.7e-3


@pytest.fixture(scope="module")
def kit_dir(tmp_path_factory):
    pattern, normals, metrics, mesh = small_pattern()
    out = tmp_path_factory.mktemp("kit") / "out"
    write_kit(out, pattern, normals, 8.0, metrics, preview=True, control=mesh, density=DENSITY)
    return out


def test_every_file_is_listed_and_its_sha256_matches(kit_dir):
    m = manifest(kit_dir)
    assert sorted(p.name for p in kit_dir.iterdir()) == sorted(KIT_FILES.values())
    assert m["files"] == {k: v for k, v in KIT_FILES.items() if k != "manifest"}
    listed = sorted(f.relative_to(kit_dir).as_posix() for name in m["files"].values()
                    for f in ([kit_dir / name] if (kit_dir / name).is_file()
                              else (kit_dir / name).rglob("*")) if f.is_file())
    assert sorted(m["sha256"]) == listed  # a folder (panels/) stands for its files
    assert len(m["run_id"]) == 16
    self_consistent(kit_dir)


def test_step_solids_are_the_manifest_s_panels(kit_dir):
    m = manifest(kit_dir)
    parts = step_parts(kit_dir / "kit.step")
    assert len(parts) == m["n_panels"] == len(m["panels"])
    assert [name for name, _ in parts] == [f"{e['kind']}_{e['id']}" for e in m["panels"]]
    for (name, shape), entry in zip(parts, m["panels"]):
        assert occ_valid(shape), name
        volume = occ_volume(shape)
        assert volume > 0
        assert volume == pytest.approx(entry["volume"], rel=1e-6), name


def test_stl_and_3mf_are_watertight_with_the_manifest_s_volumes(kit_dir):
    m = manifest(kit_dir)
    stl = trimesh.load(kit_dir / "kit.stl")
    assert stl.is_watertight
    assert stl.volume == pytest.approx(m["total_volume"], rel=1e-5)  # float32 coordinates
    scene = trimesh.load(kit_dir / "kit.3mf")
    geoms = list(scene.geometry.values())
    assert len(geoms) == m["n_panels"]
    assert sorted(scene.geometry) == sorted(f"{e['kind']}_{e['id']}" for e in m["panels"])
    by_name = {f"{e['kind']}_{e['id']}": e for e in m["panels"]}
    for name, g in scene.geometry.items():
        assert g.is_watertight, name
        assert g.volume == pytest.approx(by_name[name]["volume"], rel=1e-9), name
    assert m["3mf"] == {"n_objects": m["n_panels"], "unit": "millimeter"}


def test_bill_of_materials(kit_dir):
    m = manifest(kit_dir)
    with open(kit_dir / "manifest.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    panels, total = rows[:-1], rows[-1]
    assert len(panels) == m["n_panels"] and total["id"] == "total"
    for row, entry in zip(panels, m["panels"]):
        assert int(row["id"]) == entry["id"] and row["kind"] == entry["kind"]
        assert float(row["volume"]) == pytest.approx(entry["volume"], rel=1e-12)
        assert float(row["mass"]) == pytest.approx(DENSITY * entry["volume"], rel=1e-12)
        assert float(row["thickness"]) == 8.0
        if entry["kind"] == "black":
            w, h = float(row["width"]), float(row["height"])
            assert w >= h > 0 and (w, h) == (entry["width"], entry["height"])
            # the plate as cut: the rectangle inset by half the gap on each side
            assert w * h == pytest.approx(entry["volume"] / 8.0, rel=1e-4)  # near-rectangles
            assert w * h < entry["area"]
        else:
            assert row["width"] == row["height"] == ""
    assert float(total["volume"]) == pytest.approx(m["total_volume"], rel=1e-12)
    assert float(total["mass"]) == pytest.approx(DENSITY * m["total_volume"], rel=1e-12)
    assert float(total["area"]) == pytest.approx(m["total_area"], rel=1e-12)


def test_the_same_kit_twice_is_the_same_bytes(tmp_path, monkeypatch):
    pattern, normals, metrics, mesh = small_pattern(3, 3)
    for name in ("a", "b"):
        write_kit(tmp_path / name, pattern, normals, 6.0, metrics, preview=True, control=mesh)
    a, b = folder_bytes(tmp_path / "a"), folder_bytes(tmp_path / "b")
    assert sorted({name.split("/")[0] for name in a}) == sorted(KIT_FILES.values())
    assert a == b  # every file, byte for byte
    assert b"2026-01-01T00:00:00" in a["kit.step"][:400]  # the fixed header time
    # another option is another kit, with another run id
    write_kit(tmp_path / "c", pattern, normals, 7.0, metrics)
    assert manifest(tmp_path / "c")["run_id"] != manifest(tmp_path / "a")["run_id"]
    # SOURCE_DATE_EPOCH sets the STEP header's time
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    write_kit(tmp_path / "d", pattern, normals, 6.0, metrics, preview=True, control=mesh)
    assert b"2023-11-14T22:13:20" in (tmp_path / "d" / "kit.step").read_bytes()[:400]
    assert sha256(tmp_path / "d" / "kit.stl") == sha256(tmp_path / "a" / "kit.stl")


def test_3mf_zip_members_carry_the_fixed_date(kit_dir):
    import zipfile

    with zipfile.ZipFile(kit_dir / "kit.3mf") as z:
        dates = {info.date_time for info in z.infolist()}
        assert z.namelist() == ["[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"]
    assert dates == {(2026, 1, 1, 0, 0, 0)}


def test_bom_mass_is_blank_without_density(tmp_path):
    pattern, normals, metrics, _ = small_pattern(2, 2)
    write_kit(tmp_path / "k", pattern, normals, 2.0, formats=("bom",))
    rows = list(csv.DictReader(open(tmp_path / "k" / "manifest.csv", newline="")))
    assert all(r["mass"] == "" for r in rows)
    assert sorted(p.name for p in (tmp_path / "k").iterdir()) == ["manifest.csv", "manifest.json"]
    assert np.isclose(sum(float(r["volume"]) for r in rows[:-1]), float(rows[-1]["volume"]))

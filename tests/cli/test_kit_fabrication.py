"""checker-cad kit: joints, offset, cut sheets, panel STLs and congruence options."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("OCP")

from checker_cad.cli import main  # noqa: E402

from tests.fabrication.kitfab_cases import tiler_pattern  # noqa: E402


@pytest.fixture(scope="module")
def facade(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tile")
    tiler_pattern(folder, "12gon:1")
    return folder / "pattern.json"


def test_kit_mitre_sheet_and_stl_per_panel(facade, tmp_path, capsys):
    out = tmp_path / "kit"
    code = main(["kit", str(facade), "--thickness", "0.1", "--out", str(out), "--joint", "mitre",
                 "--offset", "centred", "--sheet", "6", "3", "--stl-per", "panel"])
    assert code == 0
    text = capsys.readouterr().out
    m = json.loads((out / "manifest.json").read_text())
    assert m["joint"] == "mitre" and m["offset"] == "centred" and m["clash"]["ok"]
    assert m["classes"]["n_black_classes"] == 3
    assert f"{m['classes']['n_classes']} congruence classes (3 black)" in text
    assert f"cut sheets: {m['cutsheets']['n_sheets']}" in text
    assert m["cutsheets"]["sheet"] == [6.0, 3.0]
    assert len(list((out / "panels").glob("*.stl"))) == m["n_panels"]
    # centred: the flat facade is the panels' mid-plane
    assert min(min(p["centroid"][2] for p in m["panels"]), 0.0) == pytest.approx(0.0, abs=1e-9)


def test_kit_refuses_a_gap_with_mitred_joints_and_keeps_the_old_kit(facade, tmp_path):
    out = tmp_path / "kit"
    assert main(["kit", str(facade), "--thickness", "0.1", "--out", str(out)]) == 0
    before = (out / "manifest.json").read_bytes()
    code = main(["kit", str(facade), "--thickness", "0.1", "--out", str(out), "--joint", "mitre",
                 "--gap", "0.01"])
    assert code == 2
    assert (out / "manifest.json").read_bytes() == before

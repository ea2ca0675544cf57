"""Issue 17 item 6: ``kit``, ``panelize`` and ``demo`` take the same kit options (defined once,
``cli._args.add_kit_options``), and panelize / demo write the kit those options ask for.

The kits are re-read independently: OCP for the STEP, trimesh for STL, ezdxf for the cut
sheets, csv for the bill of materials."""

from __future__ import annotations

import argparse
import csv
import json

import pytest

pytest.importorskip("OCP")
bd = pytest.importorskip("build123d")

from checker_cad.cli import main  # noqa: E402
from checker_cad.cli._kit_args import KIT_FLAGS  # noqa: E402
from tests.fabrication._kit_helpers import (  # noqa: E402
    occ_valid,
    occ_volume,
    self_consistent,
    step_parts,
)


def _kit_actions(command: str) -> dict[str, tuple]:
    import importlib

    from checker_cad.cli import COMMANDS

    sub = argparse.ArgumentParser().add_subparsers()
    parser = importlib.import_module(COMMANDS[command]).register(sub)
    wanted = {*KIT_FLAGS, "gap", "density"}
    return {a.dest: (tuple(a.option_strings), a.choices, a.type, a.nargs, a.default, a.help)
            for a in parser._actions if a.dest in wanted}


def test_the_three_commands_share_one_definition_of_the_kit_options():
    kit = _kit_actions("kit")
    assert set(kit) == {*KIT_FLAGS, "gap", "density"}
    assert _kit_actions("panelize") == kit
    assert _kit_actions("demo") == kit
    assert kit["joint"][1] == ("gap", "mitre") and kit["sheet"][3] == 2


@pytest.fixture(scope="module")
def flat_face(tmp_path_factory):
    """A flat 3000 x 1500 face: mitred panels meet exactly (on the curved facade the mitre
    corners' mismatch overlaps beyond the clash tolerance, docs/known-limits.md)."""
    from checker_cad.adapters.inputs import write_brep

    path = tmp_path_factory.mktemp("in") / "flat.brep"
    write_brep(bd.Face.make_rect(3000.0, 1500.0).wrapped, path)
    return path


def _check_kit(out, *, joint: str, offset: str | None, sheet, stl_per: str,
               density: float | None) -> dict:
    """The kit in ``out`` re-read: its manifest's options, STEP solids, panels/, cut sheets, BOM."""
    import ezdxf

    m = json.loads((out / "manifest.json").read_text())
    self_consistent(out)
    assert m["joint"] == joint and m["options"]["joint"] == joint
    assert m["options"]["stl_per"] == stl_per
    if offset is not None:
        assert m["offset"] == offset
    parts = step_parts(out / "kit.step")
    assert [name for name, _ in parts] == [f"{p['kind']}_{p['id']}" for p in m["panels"]]
    for (_, shape), p in zip(parts, m["panels"]):
        assert occ_valid(shape) and occ_volume(shape) == pytest.approx(p["volume"], rel=1e-6)
    n_stls = len(list((out / "panels").glob("*.stl")))
    assert n_stls == (m["n_panels"] if stl_per == "panel" else m["classes"]["n_classes"])
    if sheet is not None:
        assert m["cutsheets"]["sheet"] == list(sheet)
    doc = ezdxf.readfile(out / "cutsheets.dxf")
    outlines = [e for e in doc.modelspace() if e.dxftype() == "LWPOLYLINE" and e.closed]
    assert len(outlines) >= m["n_black"]
    with open(out / "manifest.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    total = rows[-1]
    if density is None:
        assert total["mass"] == ""
    else:
        assert float(total["mass"]) == pytest.approx(density * m["total_volume"], rel=1e-9)
    return m


def test_panelize_with_mitred_joints_and_the_kit_options(flat_face, tmp_path):
    out = tmp_path / "mitre"
    code = main(["panelize", str(flat_face), "--edge-length", "500", "--max-iter", "20",
                 "--thickness", "30", "--joint", "mitre", "--sheet", "3000", "1500",
                 "--stl-per", "panel", "--density", "2.7e-6", "--out", str(out),
                 "--no-progress"])
    assert code in (0, 1)  # 1: the optimizer's targets; the kit is written either way
    m = _check_kit(out, joint="mitre", offset=None, sheet=(3000.0, 1500.0), stl_per="panel",
                   density=2.7e-6)
    assert m["clash"]["ok"]
    gap = tmp_path / "gap"
    assert main(["panelize", str(flat_face), "--edge-length", "500", "--max-iter", "20",
                 "--thickness", "30", "--out", str(gap), "--no-progress"]) in (0, 1)
    g = _check_kit(gap, joint="gap", offset=None, sheet=None, stl_per="class", density=None)
    assert g["n_panels"] == m["n_panels"] and g["gap"] > 0
    # mitred plates fill the joints: the flat kit's volume is the face's area x thickness
    assert m["total_volume"] == pytest.approx(3000.0 * 1500.0 * 30.0, rel=1e-9)
    assert g["total_volume"] < m["total_volume"]


def test_demo_passes_its_kit_options_to_the_kit(tmp_path):
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--edge-length", "900", "--width", "4000",
                 "--height", "2000", "--depth", "400", "--max-iter", "30", "--thickness", "30",
                 "--offset", "centred", "--stl-per", "panel", "--sheet", "2500", "2000",
                 "--mirror", "--density", "2.7e-6", "--no-progress"])
    assert code in (0, 1)
    # (the sheet fits the largest plate: the cone route's quads at 900 are 1.15 m wide)
    m = _check_kit(out, joint="gap", offset="centred", sheet=(2500.0, 2000.0), stl_per="panel",
                   density=2.7e-6)
    assert m["options"]["mirror"] is True and m["density"] == 2.7e-6


def test_a_bad_kit_option_from_python_is_refused_before_any_work(tmp_path):
    from checker_cad.errors import ParameterError
    from checker_cad.pipeline.demo import run_demo

    with pytest.raises(ParameterError, match="joint = 'butt': choose from gap, mitre"):
        run_demo(tmp_path / "o", kit_options={"joint": "butt"})
    assert not (tmp_path / "o").exists()

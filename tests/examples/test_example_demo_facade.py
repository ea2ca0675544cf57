"""examples/demo_facade.py runs and its kit re-reads as one solid per panel."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("build123d")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "demo_facade.py"


@pytest.mark.slow
def test_demo_facade_example(tmp_path):
    spec = importlib.util.spec_from_file_location("demo_facade_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    figures = module.run(tmp_path, edge_length=1100.0, thickness=25.0)
    assert figures["max_corner_error_deg"] <= 1e-6
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["n_panels"] == figures["panels"]
    from checker_cad.fabrication import read_step_solids

    assert len(read_step_solids(tmp_path / "kit.step")) == figures["panels"]
    from checker_cad.fabrication.kit import KIT_FILES

    # the files written before write_kit stay beside the kit
    assert {p.name for p in tmp_path.iterdir()} == {"control.obj", "pattern.json", *KIT_FILES.values()}

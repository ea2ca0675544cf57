"""``examples/optimize_mesh.py`` runs and writes what it says."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "optimize_mesh.py"


def test_optimize_mesh_example(tmp_path):
    mod = runpy.run_path(str(EXAMPLE))
    results = mod["run"](None, tmp_path)
    assert results["orth"].success and results["planar"].success
    for name in ("orth", "planar"):
        pat = json.loads((tmp_path / name / "pattern.json").read_text())
        P = np.array(pat["vertices"])
        Q = P[np.array(pat["black"])]
        a = np.roll(Q, 1, axis=1) - Q
        b = np.roll(Q, -1, axis=1) - Q
        cos = np.einsum("ijk,ijk->ij", a, b) / np.linalg.norm(a, axis=2) / np.linalg.norm(b, axis=2)
        assert np.abs(cos).max() < 1e-8  # black faces are rectangles
        assert pat["optimizer"]["success"] is True

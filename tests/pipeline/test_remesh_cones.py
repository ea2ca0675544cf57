"""``panelize --planar --remesher principal`` on a face with umbilics takes the cone route:
checked from the written files (control.obj, pattern.json, report.json) with code of its own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.adapters.test_cone_remesh import small_facade, valences
from tests.adapters.test_umbilic_split import curvature_gap, read_obj_plain
from tests.cli._checks import corner_angles_deg, occ_distance
from tests.cli.test_panelize_principal import planar_figures

bd = pytest.importorskip("build123d")


def test_planar_run_on_the_cone_mesh_from_written_files(tmp_path):
    """Measured (edge 250, 98 quads, 81 LM steps): every interior white face planar to 5e-14 of
    its edge, black corners orthogonal, the mesh 1.6e-3 x bbox off the face, black aspect up to
    4.3; the boundary white faces and the pentagons of the cones are not flat (named, exit 1)."""
    face = small_facade()
    step = tmp_path / "facade.step"
    bd.export_step(face, str(step))
    out = tmp_path / "out"
    code = main(["panelize", str(step), "--planar", "--remesher", "principal", "--edge-length", "250",
                 "--max-iter", "150", "--out", str(out), "--no-progress"])
    assert code in (0, 1)
    report = json.loads((out / "report.json").read_text())
    rem = report["remesh"]
    assert rem["method"] == "principal" and rem["route"] == "cones"
    U = np.asarray(rem["umbilics"], dtype=float)
    assert U.shape == (2, 3) and curvature_gap(face, U).max() < 1e-4
    assert rem["alignment"]["interior_quads"]["median_deg"] < 1.0
    assert 0.99 <= rem["coverage"] <= 1.01
    # the control mesh: valence-5 vertices near each umbilic, and on the reported list
    V, F = read_obj_plain(out / "control.obj")
    val, bnd = valences(F, len(V))
    v5 = V[(val == 5) & ~bnd]
    assert (np.linalg.norm(v5[:, None] - U[None], axis=2).min(axis=0) < 1.5 * 250.0).all()
    assert len(rem["irregular_vertices"]) == int(((val != 4) & ~bnd).sum())
    bb = face.bounding_box()
    diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
    assert occ_distance(face.wrapped, V).max() <= 2e-3 * diag
    # the pattern: black rectangles, and every white face flat but the named ones
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    black = np.asarray(pattern["black"], dtype=np.int64)
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() < 1e-6
    plan, _ = planar_figures(pattern)
    named = {w["white"]: w["kind"] for w in report["flatness"]["non_flat"]}
    assert set(named.values()) <= {"boundary", "n-gon"}
    flat = np.array([k not in named for k in range(len(plan))])
    assert flat.sum() >= 0.6 * len(plan) and plan[flat].max() <= 1e-6
    assert code == (0 if not named else 1)

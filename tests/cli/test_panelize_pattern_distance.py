"""``panelize --planar`` on a B-rep: the pattern (not only the control mesh) within issue 14's
1e-3 x bbox diagonal of the face. The pattern's vertices are the control edges' midpoints,
which sag below a curved surface by about ``h^2 k / 8``; the solver holds the interior edges'
midpoints on the B-rep too. Checked from the written files with OCP, with code of its own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.cli._checks import occ_distance
from tests.cli.test_panelize_principal import hypar

bd = pytest.importorskip("build123d")


def small_hypar():
    """The hypar of tests/cli/test_panelize_principal.py at 1/1000 of its size (a 4 x 3 face
    in millimetres at edge 0.3): the same figures show the schedule is unit-free. Measured:
    pattern 1.22e-3 x bbox off the B-rep without the midpoint rows (control mesh 4.0e-4),
    7.1e-4 with them (control mesh 3.3e-4)."""
    return hypar(4.0, 3.0, 0.5)


def bbox_diagonal(shape) -> float:
    """The diagonal of the shape's tight bounding box (OCP)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return float(np.linalg.norm([x1 - x0, y1 - y0, z1 - z0]))


@pytest.fixture(scope="module")
def hypar_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("small_hypar")
    face = small_hypar()
    step = d / "face.step"
    bd.export_step(face, str(step))
    out = d / "out"
    code = main(["panelize", str(step), "--edge-length", "0.3", "--planar", "--remesher",
                 "principal", "--out", str(out), "--no-progress"])
    return face, out, code


def test_pattern_within_the_tolerance_of_the_brep(hypar_run):
    face, out, code = hypar_run
    from checker_cad.io import read_obj

    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    control = read_obj(out / "control.obj")
    diag = bbox_diagonal(face.wrapped)
    d_pattern = occ_distance(face.wrapped, P)
    d_control = occ_distance(face.wrapped, control.V)
    # issue 14's target: control mesh and pattern within 1e-3 x bbox diagonal of the B-rep
    assert d_control.max() <= 1e-3 * diag
    assert d_pattern.max() <= 1e-3 * diag
    # the interior edges' midpoints: their sag if only the control vertices were held on the
    # face would be about h^2 k / 8 (k the normal curvature along the edge); measured here, the
    # midpoints of edges with no boundary vertex are within the bound too, and the report
    # states the pattern's distance as measured
    F = control.F
    E = np.unique(np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1),
                  axis=0)
    inner = E[~control.boundary_vertex_mask[E].any(axis=1)]
    assert inner.shape[0] > 50
    mid = 0.5 * (control.V[inner[:, 0]] + control.V[inner[:, 1]])
    assert occ_distance(face.wrapped, mid).max() <= 1e-3 * diag
    dist = report["distance"]
    assert dist["pattern_max_distance"] == pytest.approx(d_pattern.max(), rel=1e-6, abs=1e-9 * diag)
    assert dist["bbox_diagonal"] == pytest.approx(diag, rel=1e-2)
    assert dist["pattern_max_distance_rel"] == pytest.approx(d_pattern.max() / diag, rel=1e-2)
    # and every black corner still at 90 degrees, the run's exit code consistent with it
    from tests.cli._checks import corner_angles_deg

    black = np.asarray(pattern["black"], dtype=np.int64)
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() < 1e-6
    assert code == 0 and report["success"] and report["flatness"]["n_non_flat"] == 0

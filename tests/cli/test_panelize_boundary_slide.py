"""``panelize --planar`` on an umbilic-free B-spline face (issue 14, the direct principal route's
boundary white faces): every white panel flat, exit 0. The boundary vertices slide along the
exact boundary curves in the planar stage (held, the white faces of boundary vertices in three
quads stayed bent). Checked from the written files with independent code."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.cli._checks import corner_angles_deg, occ_distance, planar_panelize, read_run
from tests.cli.test_panelize_principal import (aspect_from, boundary_edge_distance, face_area,
                                               grid_face, planar_figures, polygon_area)

bd = pytest.importorskip("build123d")


def saddle_m():
    """The saddle 4 x 3 m of tests/cli/test_panelize_principal.py, in metres (no umbilics; its
    sides follow its curvature lines, so they cross the lattice rows)."""
    return grid_face(lambda s, t: 0.6 * ((s - 0.45) ** 2 - 0.8 * (t - 0.55) ** 2) + 0.06 * s * t,
                     4.0, 3.0)


#: face, edge length (the same saddle in mm at edge 200 exits 0 in test_panelize_principal.py;
#: the elliptic bump 3 x 1.8 m at edge 100 does too, measured, but takes over a minute)
CASES = {"saddle_m": (saddle_m, 0.2)}


@pytest.fixture(scope="module", params=sorted(CASES))
def run(request, tmp_path_factory):
    make, h = CASES[request.param]
    face = make()
    out, code = planar_panelize(face, tmp_path_factory.mktemp(request.param), h)
    return face, out, code


def test_every_white_panel_flat_and_exit_0(run):
    face, out, code = run
    report, pattern, control, P, black = read_run(out)
    rem = report["remesh"]
    assert rem["method"] == "principal" and rem["umbilics"] == [] and rem["irregular_vertices"] == []
    # the boundary crosses lattice rows: boundary vertices in three quads exist (their white
    # faces are the ones that stayed bent with the boundary held)
    val = np.bincount(control.F.ravel(), minlength=control.n_vertices)
    assert int((val[control.boundary_vertex_mask] == 3).sum()) >= 4
    # every white face of the pattern planar within 1e-6 x its mean edge (own SVD fit)
    pl, _ = planar_figures(pattern)
    assert pl.max() <= 1e-6
    # black corners at 90 degrees
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() <= 1e-6
    # control mesh and pattern on the B-rep (OCP distance), boundary vertices on its edges
    diag = report["distance"]["bbox_diagonal"]
    assert occ_distance(face.wrapped, control.V).max() <= 1e-3 * diag
    assert occ_distance(face.wrapped, P).max() <= 1e-3 * diag
    bv = control.V[control.boundary_vertex_mask]
    assert boundary_edge_distance(face, bv).max() <= 1e-5 * diag
    # black aspect, in the pattern and as cut (manifest)
    assert aspect_from(P, black).max() <= 4.0
    manifest = json.loads((out / "manifest.json").read_text())
    cut = [max(p["width"], p["height"]) / min(p["width"], p["height"])
           for p in manifest["panels"] if p["kind"] == "black"]
    assert max(cut) <= 4.0
    # coverage: pattern area against BRepGProp's face area
    cov = polygon_area(P, [*pattern["black"], *pattern["white"]]) / face_area(face)
    assert 0.99 <= cov <= 1.01
    # the planar stage slid the boundary on its curves, within its step budget
    from checker_cad.pipeline.optimising import CURVE_ROUND_MAX_ITER, CURVE_ROUND_RESTARTS

    assert report["closeness"]["boundary_rounds"] == "curve"
    rounds = report["closeness"]["all_faces_rounds"]
    assert sum(r["iterations"] for r in rounds) <= CURVE_ROUND_MAX_ITER * (1 + CURVE_ROUND_RESTARTS)
    assert report["flatness"]["non_flat"] == [] and report["optimizer"]["success"]
    assert code == 0

"""``panelize --planar`` on the demo facade 12 x 6 m (cone route, two umbilics) at edge 350
(issue 14): the curve round without a closeness pull makes every white face flat but ends
1.7e-3 x bbox off the surface; once more from the interior-only result with a decaying pull it
ends 7.4e-4 x bbox off, every white face flat, exit 0 (before: 2 bent white faces, exit 1).
Checked from the written files with independent code."""

from __future__ import annotations


import numpy as np
import pytest

from tests.cli._checks import corner_angles_deg, occ_distance, planar_panelize, read_run
from tests.cli.test_panelize_principal import (aspect_from, boundary_edge_distance, face_area,
                                               planar_figures, polygon_area)

bd = pytest.importorskip("build123d")

pytestmark = pytest.mark.slow  # about 45 s on a loaded 2-core machine


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from checker_cad.adapters.build123d_surface import facade_surface

    face = facade_surface(12000.0, 6000.0, 1200.0)  # the demo's facade
    out, code = planar_panelize(face, tmp_path_factory.mktemp("facade"), 350.0)
    return face, out, code


def test_cone_facade_every_white_flat_on_the_surface(run):
    face, out, code = run
    report, pattern, control, P, black = read_run(out)
    rem = report["remesh"]
    assert rem["method"] == "principal" and len(rem["umbilics"]) >= 1
    val = np.bincount(control.F.ravel(), minlength=control.n_vertices)
    assert (val[~control.boundary_vertex_mask] != 4).any()  # irregular vertices (n-gon whites)
    # every white face of the pattern (boundary and n-gon ones too) planar within 1e-6 x edge
    pl, _ = planar_figures(pattern)
    assert pl.max() <= 1e-6
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() <= 1e-6
    # control mesh and pattern within 1e-3 x bbox of the B-rep (OCP), boundary on its edges
    diag = report["distance"]["bbox_diagonal"]
    assert occ_distance(face.wrapped, control.V).max() <= 1e-3 * diag
    assert occ_distance(face.wrapped, P).max() <= 1e-3 * diag
    bv = control.V[control.boundary_vertex_mask]
    assert boundary_edge_distance(face, bv).max() <= 1e-5 * diag
    assert aspect_from(P, black).max() <= 4.0
    cov = polygon_area(P, [*pattern["black"], *pattern["white"]]) / face_area(face)
    assert 0.99 <= cov <= 1.01
    # the curve round ran twice: without the pull (flat, too far) and with it (kept)
    clo = report["closeness"]
    assert clo["boundary_rounds"] == "curve" and len(clo["all_faces_rounds"]) >= 2
    first = clo["all_faces_rounds"][0]
    assert first["max_distance_rel"] > 1e-3
    assert report["flatness"]["non_flat"] == [] and report["optimizer"]["success"]
    assert code == 0

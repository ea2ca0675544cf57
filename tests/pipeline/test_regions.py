"""Smooth regions: sharp-edged shapes are split, smooth ones keep the one-surface path."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")


def _n_faces(shape):
    from checker_cad.adapters.inputs import shape_faces

    return len(shape_faces(shape))


@pytest.mark.parametrize(
    "make, sizes",
    [
        (lambda: bd.Box(2000, 1000, 800), [1] * 6),
        (lambda: bd.Cylinder(500, 1500), [1, 1, 1]),
        (lambda: bd.Sphere(300), [1]),
        (lambda: bd.Torus(500, 100), [1]),
        (lambda: bd.fillet(bd.Box(100, 100, 100).edges(), 10), [26]),  # all edges tangent
        (lambda: bd.Box(100, 100, 100).faces()[0], [1]),
    ],
)
def test_smooth_regions(make, sizes):
    from checker_cad.adapters.regions import smooth_regions

    assert [_n_faces(r) for r in smooth_regions(make())] == sizes


def test_split_regions_is_none_for_one_region_and_mesh_methods():
    from checker_cad.pipeline.regions import split_regions

    assert split_regions(bd.Sphere(300)) is None
    assert len(split_regions(bd.Box(2, 1, 1))) == 6
    assert split_regions(bd.Box(2, 1, 1), "as-is") is None


def test_single_region_takes_the_one_surface_path(monkeypatch):
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import CheckerboardResult, checkerboard, regions, remesh_and_optimise

    def boom(*a, **k):
        raise AssertionError("a one-region shape must not be split")

    monkeypatch.setattr(regions, "checkerboard_regions", boom)
    face = facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)
    res = checkerboard(face, edge_length=400.0)
    assert type(res) is CheckerboardResult
    _, opt = remesh_and_optimise(face, edge_length=400.0)  # the path as it was
    assert res.mesh.n_faces == opt.mesh.n_faces
    assert res.optimised.iterations == opt.iterations
    np.testing.assert_allclose(res.mesh.V, opt.mesh.V)


def test_box_checkerboard_merges_regions():
    from checker_cad.mesh import checkerboard_pattern
    from checker_cad.pipeline import checkerboard
    from checker_cad.pipeline.regions import RegionsResult

    res = checkerboard(bd.Box(2000, 1000, 800), edge_length=300.0, thickness=20.0)
    assert isinstance(res, RegionsResult) and len(res.regions) == 6 and res.success
    assert res.mesh.n_faces == sum(r.mesh.n_faces for r in res.regions) == res.pattern.n_black
    assert res.pattern.n_white == sum(r.pattern.n_white for r in res.regions)
    assert len(res.panels) == res.pattern.n_black + res.pattern.n_white
    assert res.metrics.max_angle_dev_deg < 1e-6 and res.max_distance_rel < 1e-9
    # the merged indices point where the regions' did: black faces and edge points
    alone = checkerboard_pattern(res.mesh, lam=0.5)
    np.testing.assert_allclose(res.pattern.vertices[res.pattern.edge_points],
                               alone.vertices[alone.edge_points])
    np.testing.assert_allclose(res.pattern.vertices[res.pattern.black], alone.vertices[alone.black])
    # normals point out of the box
    c = res.pattern.vertices
    assert np.all(np.einsum("ij,ij->i", res.normals, c) > 0)
    rep = res.report()
    assert rep["iterations"] == sum(r.optimised.iterations for r in res.regions)
    assert rep["meshing"]["n_regions"] == 6 and len(rep["regions"]) == 6


def test_capped_cylinder_is_split_at_its_rims():
    from checker_cad.pipeline import checkerboard

    res = checkerboard(bd.Cylinder(500, 1500), edge_length=200.0)
    assert len(res.regions) == 3 and res.success
    assert res.metrics.max_angle_dev_deg < 1e-6
    P = res.pattern.vertices
    tol = 1e-6 * res.bbox_diagonal
    on_cap = np.abs(np.abs(P[:, 2]) - 750.0) <= tol
    # edge points on the side are chord midpoints, inside the cylinder by the sag (~10 here)
    off_cap = np.hypot(P[:, 0], P[:, 1]) >= 500.0 - 25.0
    for f in [*res.pattern.black, *res.pattern.white]:
        top, bottom = on_cap[f] & (P[f, 2] > 0), on_cap[f] & (P[f, 2] < 0)
        assert np.all(top) or np.all(bottom) or np.all(off_cap[f]), f


def test_small_capped_cylinder_panels_have_area_along_the_surface():
    """A cylinder meshed by diamonds (diagonals along its rulings): the white faces of its
    rim vertices would be slivers in the rim's plane, edge-on to the surface (the panel
    maker refused them with volume 0); they are not made, and every panel is."""
    from checker_cad.pipeline import checkerboard

    res = checkerboard(bd.Cylinder(25, 80), edge_length=25.0, thickness=2.0)
    assert res.success and res.metrics.max_angle_dev_deg < 1e-9
    assert len(res.panels) == res.pattern.n_black + res.pattern.n_white
    P, N = res.pattern.vertices, res.normals
    for f in [*res.pattern.black, *res.pattern.white]:
        Q = P[f] - P[f][0]
        area = 0.5 * np.cross(Q, np.roll(Q, -1, axis=0)).sum(axis=0) @ N[f].mean(axis=0)
        assert area > 1.0  # mm^2, along the outward normal (blacks about 90 here)
    est = res.report()["region_plan"]["estimated_quads"]
    assert 0.75 * est <= res.mesh.n_faces <= 1.25 * est


def test_principal_panels_a_smooth_multi_face_shell_face_by_face(tmp_path):
    """``--method principal`` on a shell of two tangent-continuous B-spline faces (one smooth
    region) is no longer refused ("needs exactly one face"): each face is its own region, every
    region of the report names one source face, and the kit is written."""
    import json

    import numpy as np

    bd = pytest.importorskip("build123d")
    from checker_cad.cli import main

    def patch(x0: float):
        pts = [[bd.Vector((x0 + x) * 1000, y * 1000,
                          200 * np.sin((x0 + x) * 1.1) + 100 * np.cos(y * 1.4))
                for x in np.linspace(0, 1.5, 5)] for y in np.linspace(0, 2, 5)]
        return bd.Face.make_surface_from_array_of_points(pts)

    src = tmp_path / "two.step"
    bd.export_step(bd.Shell([patch(0.0), patch(1.5)]), str(src))
    out = tmp_path / "out"
    code = main(["panelize", str(src), "--method", "principal", "--edge-length", "300",
                 "--max-iter", "100", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())
    assert code in (0, 1) and len(report["regions"]) == 2
    assert sorted(f for r in report["regions"] for f in r["faces"]) == [1, 2]
    assert all(r["n_source_faces"] == 1 for r in report["regions"])
    assert "kit.step" in report["files"] and (out / "kit.step").exists()

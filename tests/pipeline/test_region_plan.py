"""Issue 15 item 1: narrow smooth regions are merged, meshed finer or skipped, before meshing."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("build123d")

from tests.pipeline import _issue15_shapes as shapes


def _plan(shape, h):
    from checker_cad.adapters.regions import face_graph, smooth_groups
    from checker_cad.pipeline.region_plan import plan_regions

    graph = face_graph(shape)
    return graph, plan_regions(graph, smooth_groups(graph), h, units="mm")


def test_face_graph_measures_areas_lengths_and_angles():
    graph, _ = _plan(shapes.narrow_strip(), 20.0)
    assert len(graph.faces) == 8
    assert graph.area.sum() == pytest.approx(124560.0, rel=1e-6)
    sharp = [k for k, kind in enumerate(graph.kind) if kind == "sharp"]
    assert sharp and all(graph.dihedral_deg(k) == pytest.approx(90.0, abs=1e-6) for k in sharp)


def test_a_nearly_tangent_narrow_strip_is_merged_into_its_neighbour():
    graph, plan = _plan(shapes.kinked_strip(2.0), 20.0)
    assert [k for k in graph.kind if k not in ("free",)] == ["sharp"]  # CAD says C0
    assert len(plan.regions) == 1 and plan.regions[0].faces == [0, 1]
    assert plan.merged == [{"region": 2, "into": 1, "angle_deg": pytest.approx(2.0, abs=1e-6),
                            "width": pytest.approx(8.0)}]
    assert plan.skipped == [] and plan.regions[0].edge_length == 20.0


def test_a_narrow_strip_at_a_sharp_edge_is_skipped_and_named():
    _, plan = _plan(shapes.kinked_strip(20.0), 20.0)
    assert len(plan.regions) == 1 and plan.merged == []
    (skip,) = plan.skipped
    assert skip["faces"] == [2] and skip["area"] == pytest.approx(1600.0)
    assert skip["area_units"] == "mm^2" and "8 mm wide" in skip["reason"]


def test_narrow_strip_solid_gets_a_finer_region_and_a_skipped_one():
    _, plan = _plan(shapes.narrow_strip(), 20.0)
    # the 20 high riser: meshed at half its height; the 6 wide step: skipped (< 0.5 x 20)
    assert [(f["width"], f["edge_length"]) for f in plan.finer] == [(pytest.approx(20.0),
                                                                      pytest.approx(10.0))]
    (skip,) = plan.skipped
    assert skip["area"] == pytest.approx(1200.0) and skip["width"] == pytest.approx(6.0)
    assert len(plan.regions) == 7
    areas = [r.area for r in plan.regions]
    assert areas == sorted(areas, reverse=True)
    want = sum(r.area / r.edge_length ** 2 for r in plan.regions)
    assert plan.estimate_quads() == pytest.approx(want)
    # at a fine edge length nothing is narrow
    _, fine = _plan(shapes.narrow_strip(), 2.0)
    assert fine.finer == [] and fine.skipped == [] and len(fine.regions) == 8


def test_closed_and_filleted_regions_are_wide():
    from checker_cad.pipeline.region_plan import region_widths

    for shape, faces in ((shapes.fillet_box(), 26), (shapes.nurbs_torus(), 1)):
        graph, plan = _plan(shape, 30.0)
        assert len(graph.faces) == faces and len(plan.regions) == 1 and not plan.skipped
        _, width = region_widths(graph, [list(range(faces))])
        assert width[0] == pytest.approx(np.sqrt(graph.area.sum()))  # no boundary


def test_a_300_face_shell_is_planned_without_meshing():
    graph, plan = _plan(shapes.patch_shell(15, 20), 300.0)
    assert len(graph.faces) == 300 and plan.n_smooth_regions == 300
    # 100-wide patches at edge length 300: most are joined across their small kinks
    assert len(plan.merged) > 200
    assert sum(len(r.faces) for r in plan.regions) + sum(len(s["faces"]) for s in plan.skipped) == 300
    assert all(s["reason"] and s["area"] > 0 for s in plan.skipped)


def test_checkerboard_panels_the_rest_of_a_model_with_a_skipped_region():
    from checker_cad.pipeline import checkerboard

    res = checkerboard(shapes.narrow_strip(), edge_length=20.0, max_iter=5)
    assert len(res.regions) == 7 and len(res.skipped) == 1
    assert not res.success and "not panelled" in res.message
    rep = res.report()
    assert rep["skipped_regions"][0]["area"] == pytest.approx(1200.0)
    assert rep["finer_regions"][0]["edge_length"] == pytest.approx(10.0)
    est = rep["region_plan"]["estimated_quads"]
    assert 0.75 * est <= res.mesh.n_faces <= 1.25 * est
    assert res.mesh.n_faces == sum(r["n_faces"] for r in rep["regions"])


def test_nothing_panellable_is_one_clean_refusal():
    from checker_cad.errors import NothingPanellableError
    from checker_cad.pipeline import checkerboard

    with pytest.raises(NothingPanellableError) as err:
        checkerboard(shapes.narrow_strip(), edge_length=5000.0, max_faces=None)
    assert err.value.skipped and all(s["area"] > 0 for s in err.value.skipped)


def _box_and_cylinder(radius: float):
    import build123d as bd

    box = bd.Box(200, 150, 100)
    cyl = bd.Cylinder(radius, 200).moved(bd.Location((400, 0, 0)))
    return bd.Compound(children=[box, cyl])


def test_a_cylinder_tighter_than_the_edge_length_is_meshed_finer_or_skipped():
    import math

    from checker_cad.pipeline.region_plan import EDGE_PER_RADIUS, MIN_LOCAL_FRACTION

    graph, plan = _plan(_box_and_cylinder(20.0), 30.0)
    assert sorted(set(np.round(graph.radius, 9))) == [20.0, math.inf]
    side = next(r for r in plan.regions if len(r.faces) == 1 and r.area == pytest.approx(
        2 * math.pi * 20.0 * 200.0, rel=1e-3))
    assert side.edge_length == pytest.approx(EDGE_PER_RADIUS * 20.0)
    assert any(f.get("radius") == pytest.approx(20.0) for f in plan.finer)
    # the box's faces keep the model's edge length
    assert sum(r.edge_length == 30.0 for r in plan.regions) == 6
    # radius 4 at edge length 30: under a quarter of it, skipped and named with the reason
    h = 4.0 / (EDGE_PER_RADIUS * MIN_LOCAL_FRACTION) + 1.0
    _, plan = _plan(_box_and_cylinder(4.0), h)
    assert any("radius of curvature 4" in s["reason"] for s in plan.skipped)
    assert all(r.edge_length == h for r in plan.regions)


def test_folded_black_faces_are_counted():
    from types import SimpleNamespace

    from checker_cad.pipeline.regions import _folded_blacks

    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0.0]])
    pattern = SimpleNamespace(vertices=V, black=np.array([[0, 1, 2, 3], [1, 2, 5, 4]]))
    up = np.tile([0.0, 0.0, 1.0], (6, 1))
    assert _folded_blacks(pattern, up) == 1  # the second runs clockwise seen from +z
    assert _folded_blacks(pattern, -up) == 1
    pattern.black = pattern.black[:1]
    assert _folded_blacks(pattern, up) == 0

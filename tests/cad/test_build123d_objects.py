"""Panels as build123d objects (checker_cad.cad.build123d_objects)."""

from __future__ import annotations

import numpy as np
import pytest

bd = pytest.importorskip("build123d")

from checker_cad.cad.build123d_objects import CheckerboardPanels, panels_compound  # noqa: E402


@pytest.fixture(scope="module")
def saddle():
    pts = [[(x * 100.0, y * 100.0, 25.0 * ((x - 2) ** 2 - (y - 1.5) ** 2) / 4) for y in range(4)] for x in range(5)]
    return bd.Face.make_surface_from_array_of_points(pts)


@pytest.fixture(scope="module")
def panels(saddle):
    return CheckerboardPanels(saddle, edge_length=80.0, thickness=6.0)


def test_part_object_is_named_coloured_solids(panels):
    res = panels.result
    assert isinstance(panels, bd.BasePartObject)
    n = res.pattern.n_black + res.pattern.n_white
    assert len(panels.solids()) == n == len(panels.children)
    labels = [c.label for c in panels.children]
    assert labels[: res.pattern.n_black] == [f"black-{i}" for i in range(res.pattern.n_black)]
    assert all(lbl.startswith("white-") for lbl in labels[res.pattern.n_black:])
    black_rgb = tuple(panels.children[0].color)[:3]
    white_rgb = tuple(panels.children[-1].color)[:3]
    assert sum(black_rgb) < 0.5 and sum(white_rgb) > 2.5
    # every solid is valid; volumes add up to the panels' own (manifold3d) volumes
    vols = np.array([s.volume for s in panels.solids()])
    assert np.all(vols > 0) and all(s.is_valid for s in panels.solids())
    np.testing.assert_allclose(vols.sum(), sum(p.volume for p in res.panels), rtol=1e-6)


def test_builder_and_algebra_modes(saddle, panels):
    slab = bd.Pos(200, 150, -200) * bd.Box(600, 500, 20)
    with bd.BuildPart() as bp:
        bd.insert(slab)
        CheckerboardPanels(saddle, edge_length=120.0, thickness=6.0, mode=bd.Mode.ADD)
    added = bp.part
    assert added.volume > slab.volume
    # algebra mode: the panel object behaves like any Part
    cut = (bd.Pos(200, 150, 0) * bd.Box(600, 500, 300)) - panels
    assert cut.volume == pytest.approx(600 * 500 * 300 - panels.volume, rel=1e-6)


def test_faces_without_thickness(saddle):
    obj = CheckerboardPanels(saddle, edge_length=100.0)
    res = obj.result
    assert res.panels is None
    assert len(obj.children) == res.pattern.n_black + res.pattern.n_white
    # black faces are planar rectangles: the build123d face areas equal |d1||d2| / 4 per quad
    V, F = res.mesh.V, res.mesh.F
    d1 = np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1)
    d2 = np.linalg.norm(V[F[:, 3]] - V[F[:, 1]], axis=1)
    areas = np.array([c.area for c in obj.children[: res.pattern.n_black]])
    np.testing.assert_allclose(areas, d1 * d2 / 4, rtol=1e-9)


def test_compound_from_pattern(panels):
    comp = panels_compound(panels.result.pattern)
    assert isinstance(comp, bd.Compound)
    assert len(comp.children) == panels.result.pattern.n_black + panels.result.pattern.n_white


def test_nearly_flat_polygon_is_judged_by_opencascades_absolute_tolerance():
    # 1e-7 of its size off plane (within the old relative test) but 2.5e-5 model units off:
    # OpenCASCADE refuses it as a planar face, so it must come back as a fan shell, not raise
    import numpy as np
    from build123d import Face, Shell

    from checker_cad.cad.build123d_objects import OCC_CONFUSION, _polygon_shape

    for size in (1.0, 1000.0, 250_000.0):  # m-, mm- and um-sized models
        flat = np.array([[0, 0, 0], [size, 0, 0], [size, size, 0], [0, size, 0]], dtype=float)
        assert isinstance(_polygon_shape(flat, 1e-6), Face)
        bent = flat.copy()
        bent[2, 2] = 1e-7 * size + 4 * OCC_CONFUSION * 500  # plane distance ~ 1/4 of the lift
        shape = _polygon_shape(bent, 1e-6)
        assert isinstance(shape, (Face, Shell))
        assert shape.area == pytest.approx(size * size, rel=1e-6)
        if bent[2, 2] / 4 > OCC_CONFUSION:
            assert isinstance(shape, Shell)

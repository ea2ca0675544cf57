"""build123d and cadquery share one OCP in one process and exchange shapes."""

from __future__ import annotations

import pytest

bd = pytest.importorskip("build123d")
cq = pytest.importorskip("cadquery")


def test_build123d_solid_to_cadquery_and_back():
    part = (bd.Box(30, 20, 10) - bd.Cylinder(5, 10)).solid()
    assert isinstance(part, bd.Solid)
    shape = cq.Shape.cast(part.wrapped)  # same TopoDS object, cadquery wrapper
    assert isinstance(shape, cq.Solid)
    assert shape.isValid()
    assert shape.Volume() == pytest.approx(part.volume, rel=1e-12)
    expected = 30 * 20 * 10 - 3.141592653589793 * 25 * 10
    assert part.volume == pytest.approx(expected, rel=1e-9)

    assert shape.wrapped.IsSame(part.wrapped)
    wp = cq.Workplane("XY").add(shape).faces(">Z").workplane(centerOption="CenterOfBoundBox")
    wp = wp.center(10, 0).hole(4)
    back = bd.Solid(wp.val().wrapped)
    assert back.is_valid
    assert back.volume == pytest.approx(expected - 3.141592653589793 * 4 * 10, rel=1e-9)


def test_cadquery_workplane_to_build123d():
    wp = cq.Workplane("XY").box(10, 20, 30).edges("|Z").fillet(2)
    solid = bd.Solid(wp.val().wrapped)
    assert solid.volume == pytest.approx(wp.val().Volume(), rel=1e-12)
    assert len(solid.faces()) == len(wp.val().Faces())
    moved = solid.moved(bd.Location((100, 0, 0)))
    assert cq.Shape.cast(moved.wrapped).Center().x == pytest.approx(100.0, abs=1e-9)

"""Symmetry imposed exactly as T_x = T_R(x): every symmetric solution maps onto itself."""

import pytest

from checker_cad.errors import SymmetryError
from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.solve import tile
from checker_cad.tiling.symmetry import group_closure, parse_symmetry, resolve_symmetry

COLD = TilingParams(time_limit=60, warm_start=False)


def test_parse_errors_and_missing_symmetry():
    with pytest.raises(SymmetryError, match="valid names"):
        parse_symmetry("rot5")
    with pytest.raises(SymmetryError, match="does not have"):
        resolve_symmetry(shape_boundary("rectangle:4x2"), "rot4")
    with pytest.raises(SymmetryError, match="does not have"):
        resolve_symmetry(shape_boundary("hexagon:2"), "rot4")
    assert [g[0] for g in parse_symmetry("mirror-x,mirror@30")] == ["mirror-x", "mirror@30"]


def test_group_orders():
    b = shape_boundary("12gon:2")
    assert len(group_closure(resolve_symmetry(b, "rot4"))) == 4
    assert len(group_closure(resolve_symmetry(b, "rot3,mirror-x"))) == 6
    assert len(group_closure(resolve_symmetry(b, "rot12,mirror-y"))) == 24


@pytest.mark.parametrize(
    "sym", ["rot2", "rot3", "rot4", "rot6", "mirror-x", "mirror-y", "mirror-d", "mirror@30", "rot4,mirror-x"]
)
def test_cp_sat_symmetric_solutions_map_onto_themselves(sym):
    b = shape_boundary("12gon:2")
    r = tile(b, symmetry=sym, params=COLD)
    assert r.stats.method == "cp-sat"
    assert r.check().ok
    for iso in resolve_symmetry(b, sym):
        assert r.symmetric_under(iso), (sym, iso.name)
    # a generic (unconstrained) tiling is not symmetric, so the test can fail
    assert r.symmetry == tuple(s for s in sym.split(","))


@pytest.mark.parametrize("sym", ["rot4", "rot3", "rot12", "rot6,mirror-x"])
def test_constructive_symmetric_tiling_12gon_side4(sym):
    b = shape_boundary("12gon:4")
    r = tile(b, symmetry=sym, triangles=True)
    assert r.stats.method == "constructive" and r.stats.proven and r.stats.triangles == 0
    assert r.check().ok
    for iso in resolve_symmetry(b, sym):
        assert r.symmetric_under(iso)


def test_unconstrained_tiling_is_not_rot4_symmetric():
    b = shape_boundary("12gon:2")
    iso = resolve_symmetry(b, "rot4")[0]
    r = tile(b)
    assert not r.symmetric_under(iso)

"""tile(): Tokyo 2020 emblem ring, local control, K solutions, time-outs, results."""

import numpy as np
import pytest

from checker_cad.errors import TilingError
from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.result import tile_directions
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.solve import tile, tile_solutions

# 12-gon of side 2 minus the central 12-gon of side 1 (clockwise hole from its lowest-left vertex)
TOKYO_HOLE = "1,0,2,1:5,4,3,2,1,0,11,10,9,8,7,6"


def _sq_len(v):
    """Exact squared length of 4D vectors as (p, q): p + q sqrt3."""
    A, B, C, D = v[..., 0], v[..., 1], v[..., 2], v[..., 3]
    return A * A + 3 * B * B + C * C + 3 * D * D, 2 * (A * B + C * D)


def test_tokyo_ring_has_45_rectangles_of_exactly_three_kinds():
    ring = Boundary(shape_boundary("12gon:2").dirs, (TOKYO_HOLE,))
    r = tile(ring, params=TilingParams(time_limit=30))
    assert r.check().ok
    assert r.stats.tiles == 45 and r.stats.triangles == 0
    # exact rectangle sides: half diagonals of each rhombus (lambda = 1/2)
    V = r.vertices4d
    Q = V[r.quads]  # (45, 4, 4)
    d1 = Q[:, 2] - Q[:, 0]
    d2 = Q[:, 3] - Q[:, 1]
    p1, q1 = _sq_len(d1)
    p2, q2 = _sq_len(d2)
    a = np.stack([p1, q1], 1)
    b = np.stack([p2, q2], 1)
    key = {tuple(sorted([tuple(x), tuple(y)])) for x, y in zip(a.tolist(), b.tolist())}
    assert len(key) == 3  # three rectangle kinds, exactly
    pat = r.pattern()
    assert len(pat.black) == 45
    # the black rectangles' side lengths (floats) also fall into exactly three classes
    P = pat.vertices[pat.black]
    s = np.sort(np.stack([np.linalg.norm(P[:, 1] - P[:, 0], axis=1), np.linalg.norm(P[:, 2] - P[:, 1], axis=1)], 1), 1)
    assert len(np.unique(np.round(s, 9), axis=0)) == 3
    # rectangles: diagonals of equal length
    np.testing.assert_allclose(np.linalg.norm(P[:, 2] - P[:, 0], axis=1), np.linalg.norm(P[:, 3] - P[:, 1], axis=1))
    assert r.kind_counts() == {"square": 9, "rhombus60": 18, "rhombus30": 18, "triangle": 0}


def test_local_control_enforce_forbid_and_weights():
    b = shape_boundary("12gon:2")
    base = tile(b)
    V = base.vertices4d
    t0 = V[base.tiles[0]]
    r = tile(b, forbid=[t0], params=TilingParams(time_limit=20))
    keys = {tuple(sorted(map(tuple, r.vertices4d[t].tolist()))) for t in r.tiles}
    assert tuple(sorted(map(tuple, t0.tolist()))) not in keys and r.check().ok
    # enforce a tile of another tiling
    other = r.vertices4d[r.tiles[5]]
    e = tile(b, enforce=[other], params=TilingParams(time_limit=20))
    keys = {tuple(sorted(map(tuple, e.vertices4d[t].tolist()))) for t in e.tiles}
    assert tuple(sorted(map(tuple, other.tolist()))) in keys
    # a soft reward pulls the tile in, a penalty pushes it out
    w = tile(b, weights=[(t0, -5)], params=TilingParams(time_limit=20))
    keys = {tuple(sorted(map(tuple, w.vertices4d[t].tolist()))) for t in w.tiles}
    assert tuple(sorted(map(tuple, t0.tolist()))) not in keys
    with pytest.raises(TilingError, match="not a placement"):
        tile(b, enforce=[t0 + np.array([100, 0, 0, 0])])


def test_k_constructive_solutions_are_distinct():
    res = tile_solutions(shape_boundary("12gon:3"), 3)
    keys = [frozenset(tuple(sorted(map(tuple, r.vertices4d[t].tolist()))) for t in r.tiles) for r in res]
    assert len(res) == 3 and len(set(keys)) == 3
    assert all(r.check().ok for r in res)


def test_time_out_returns_a_complete_unproven_tiling():
    b = shape_boundary("12gon:4")
    r = tile(b, style="smooth", params=TilingParams(time_limit=1.0))
    assert r.stats.status == "FEASIBLE" and not r.stats.proven
    assert r.check().ok and r.stats.tiles == 240


def test_result_geometry_is_ccw_and_control_mesh_is_a_quad_mesh():
    r = tile(shape_boundary("12gon:2"), symmetry="rot3")
    V, F, T = r.control_mesh()
    assert F.shape == (60, 4) and T.shape == (0, 3)
    x, y = V[F][..., 0], V[F][..., 1]
    area = 0.5 * (x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1)
    assert (area > 0).all()
    from checker_cad.mesh import QuadMesh

    QuadMesh(V, F)  # validates orientation and manifoldness
    assert (tile_directions(r.vertices4d[F]) >= 0).all()


def test_tokyo_example_run(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "tiling_tokyo.py"
    spec = importlib.util.spec_from_file_location("tiling_tokyo", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    r = mod.run(tmp_path / "tokyo")
    assert len(r.pattern().black) == 45 and mod.rectangle_kinds(r) == 3
    from checker_cad.tiling.tiling_json import read_tiling_json

    back = read_tiling_json(tmp_path / "tokyo" / "tiling.json")
    assert back.check().ok and len(back.tiles) == 45
    assert (tmp_path / "tokyo" / "pattern.svg").is_file()


@pytest.mark.slow
def test_auto_space_falls_back_to_4d_when_p2_misplaces_a_hole():
    # QA F2: in P^2 this hole keeps lifting to the wrong place; 'auto' must switch to 4D itself
    from checker_cad.tiling import Boundary, shape_boundary, tile

    b = Boundary(shape_boundary("12gon:3").dirs, holes=["4,0,8,0:3,0,9,6"])
    # the time limit is only a safety cap (a loaded machine is slower): the results are asserted
    r = tile(b, params=TilingParams(time_limit=600))
    assert r.stats.space == "4d"
    assert r.check().ok and r.stats.triangles == 0

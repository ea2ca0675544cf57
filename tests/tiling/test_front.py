"""The quick first tiling, the triangle lower bound and the size guard (issue 16).

Outlines drawn here: the letter F (an SVG outline), an elliptic blob with a square hole, a
facade elevation with three windows, each at two sizes. Every result is re-checked with
independent exact integer code: the slices around every vertex and the area in Z[sqrt3].
"""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.tiling import TilingParams, tile
from checker_cad.tiling.boundary import Boundary, Hole
from checker_cad.tiling.lattice import loop_vertices

# direction vectors (A, B, C, D) of the 12 half-edges, written out again (independent check)
_D4 = np.array([[2, 0, 0, 0], [0, 1, 1, 0], [1, 0, 0, 1], [0, 0, 2, 0], [-1, 0, 0, 1],
                [0, -1, 1, 0], [-2, 0, 0, 0], [0, -1, -1, 0], [-1, 0, 0, -1], [0, 0, -2, 0],
                [1, 0, 0, -1], [0, 1, -1, 0]])


def _dir(v: np.ndarray) -> int:
    hit = np.flatnonzero((_D4 == v).all(axis=1))
    assert len(hit) == 1, f"edge {v} is no half-edge"
    return int(hit[0])


def _twice_area(P: np.ndarray) -> tuple[int, int]:
    A, B, C, D = (P[:, i].astype(object) for i in range(4))
    An, Bn, Cn, Dn = (np.roll(x, -1) for x in (A, B, C, D))
    return (int(sum(A * Cn + 3 * B * Dn - An * C - 3 * Bn * D)),
            int(sum(A * Dn + B * Cn - An * D - Bn * C)))


def _corner_slices(d_out: int, d_in: int) -> set[int]:
    n = (d_in + 6 - d_out) % 12
    return {(d_out + j) % 12 for j in range(n)}


def assert_exact_cover(b: Boundary, result) -> None:
    """Slices around every vertex and the exact area, from the result's 4D data alone."""
    V = np.asarray(result.vertices4d, dtype=np.int64)
    used: dict[tuple, list[int]] = {}
    p = q = 0
    for t in result.tiles:
        P = V[np.asarray(t)]
        a, c = _twice_area(P)
        assert (a, c) in ((8, 0), (4, 0), (0, 4), (0, 2)), "not a tile of the set"
        p, q = p + a, q + c
        d = [_dir(P[(i + 1) % len(P)] - P[i]) for i in range(len(P))]
        for i in range(len(P)):
            used.setdefault(tuple(P[i]), []).extend(_corner_slices(d[i], d[i - 1]))
    want = _twice_area(loop_vertices(b.dirs)[:-1])
    for h in b.holes:
        hp = _twice_area(loop_vertices(h.dirs, h.start)[:-1])
        want = (want[0] + hp[0], want[1] + hp[1])  # holes run clockwise: negative areas
    assert (p, q) == want, "tile areas do not add up to the domain's area"
    need = {}
    for start, dirs in [((0, 0, 0, 0), b.dirs)] + [(h.start, h.dirs) for h in b.holes]:
        L = loop_vertices(dirs, start)[:-1]
        for i in range(len(L)):
            need[tuple(L[i])] = _corner_slices(int(dirs[i]) % 12, int(dirs[i - 1]) % 12)
    for v, sl in used.items():
        assert len(sl) == len(set(sl)), f"overlapping tiles at {v}"
        assert set(sl) == need.get(v, set(range(12))), f"gap at {v}"
    assert set(need) <= set(used), "a boundary vertex is no tiling vertex"


def facade(s: int) -> Boundary:
    """A facade elevation 14s x 8s edges with three windows 2s x 3s (holes run clockwise)."""
    holes = tuple(Hole((4 * s + 8 * s * i, 0, 6 * s, 0), (3,) * 3 * s + (0,) * 2 * s + (9,) * 3 * s
                       + (6,) * 2 * s) for i in range(3))
    return Boundary((0,) * 14 * s + (3,) * 8 * s + (6,) * 14 * s + (9,) * 8 * s, holes)


def blob_with_hole(a: int, b: int) -> Boundary:
    """An elliptic blob with a square hole near its middle."""
    from checker_cad.tiling.shapes import shape_boundary

    e = shape_boundary(f"ellipse:{a}x{b}")
    c = loop_vertices(e.dirs)[:-1].mean(axis=0)
    A, C = int(round(c[0] / 2)) * 2, int(round(c[2] / 2)) * 2
    return Boundary(e.dirs, (Hole((A - 2, 0, C - 2, 0), (3, 3, 0, 0, 9, 9, 6, 6)),))


LETTER_F = [(0, 0), (30, 0), (30, 60), (70, 60), (70, 85), (30, 85), (30, 115), (80, 115),
            (80, 140), (0, 140)]


def letter(size: int) -> Boundary:
    from checker_cad.tiling.outline import outline_boundary

    P = np.array(LETTER_F, dtype=float)
    P[:, 1] *= -1  # drawn y-down, as in an SVG file
    return outline_boundary(P[::-1], size=size)


CASES = {
    "letter-32": lambda: letter(32), "letter-40": lambda: letter(40),
    "blob-hole-5x4": lambda: blob_with_hole(5, 4), "blob-hole-6x4": lambda: blob_with_hole(6, 4),
    "facade-1": lambda: facade(1), "facade-2": lambda: facade(2),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_complete_exact_cover_and_bound(name):
    b = CASES[name]()
    r = tile(b, triangles=True, params=TilingParams(time_limit=20, workers=1))
    assert r.stats.success
    assert_exact_cover(b, r)
    assert r.stats.lower_bound is not None and r.stats.triangles >= r.stats.lower_bound
    assert r.stats.gap == r.stats.triangles - r.stats.lower_bound
    assert r.stats.triangles == sum(1 for k in r.kinds if k == "triangle")


@pytest.mark.parametrize("name", ["facade-1", "blob-hole-6x4", "letter-40"])
def test_front_tiling_alone_is_complete(name):
    """The sweep alone, bounded by its window count (deterministic: one CP-SAT worker and a
    deterministic limit per window), ends in a complete exact cover, the same one twice."""
    from checker_cad.tiling.placements import enumerate_placements
    from checker_cad.tiling.front import front_tiling
    import time

    b = CASES[name]()
    pl = enumerate_placements(b, triangles=True)
    ids, fs = front_tiling(pl, deadline=time.perf_counter() + 600, max_windows=200)
    assert ids is not None and fs.reason == "" and fs.windows <= 200
    again, _ = front_tiling(pl, deadline=time.perf_counter() + 600, max_windows=200)
    assert np.array_equal(np.sort(ids), np.sort(again))
    # every needed slice row covered exactly once by the chosen placements
    sel = np.zeros(pl.n_placements, bool)
    sel[ids] = True
    cover = np.bincount(pl.cover_rows[sel[pl.cover_cols]], minlength=12 * pl.n_points)
    pts = np.repeat(np.arange(pl.n_points), 12)
    need = (pl.allowed[pts] >> np.tile(np.arange(12), pl.n_points)) & 1
    assert (cover == need).all()


def test_zone_balance_lower_bound():
    from checker_cad.tiling.bounds import triangle_lower_bound
    from checker_cad.tiling.shapes import shape_boundary

    assert triangle_lower_bound(shape_boundary("12gon:3")).value == 0
    tri = triangle_lower_bound(shape_boundary("triangle:4"))
    assert tri.value == 4  # the triangle of side 4 needs 4 triangles (its minimum)
    r = tile(shape_boundary("triangle:4"), triangles=True, params=TilingParams(time_limit=20, workers=1))
    assert r.stats.triangles == r.stats.lower_bound == 4 and r.stats.gap == 0 and r.stats.proven


def test_zonogon_is_proven_triangle_free():
    from checker_cad.tiling.shapes import shape_boundary

    r = tile(shape_boundary("12gon:3"), triangles=True, params=TilingParams(time_limit=20, workers=1))
    assert r.stats.triangles == 0 and r.stats.lower_bound == 0 and r.stats.proven


def test_huge_shape_refused_before_enumeration():
    from checker_cad.errors import TilingSizeError
    from checker_cad.tiling.solve import check_size
    from checker_cad.tiling.shapes import shape_boundary

    with pytest.raises(TilingSizeError) as err:
        check_size(shape_boundary("12gon:80"), triangles=False, memory=4 * 2**30)
    assert err.value.estimate.placements > 1_000_000 and 0 < err.value.scale < 1
    assert "placements" in str(err.value) and "GiB" in str(err.value)
    check_size(shape_boundary("12gon:4"), triangles=True, memory=4 * 2**30)  # fits: no error


def _notched_square() -> Boundary:
    """A 3 x 3 edge square whose bottom has a triangular notch (2, 10 replaces one 0)."""
    return Boundary((0, 2, 10, 0) + (3,) * 3 + (6,) * 3 + (9,) * 3)


def test_exact_area_proves_no_tiling():
    """Twice the area is p + q sqrt3 with q = 4 n_60 + 2 n_tri >= 0: the notched square has
    q = -2, so no tiling exists, even with triangles; refused before any search."""
    from checker_cad.errors import TilingInfeasibleError
    from checker_cad.tiling.bounds import area_obstruction

    b = _notched_square()
    assert _twice_area(loop_vertices(b.dirs)[:-1]) == (72, -2)  # independent shoelace
    assert "q = -2" in area_obstruction(b)
    assert area_obstruction(Boundary((0,) * 3 + (3,) * 3 + (6,) * 3 + (9,) * 3)) is None
    with pytest.raises(TilingInfeasibleError, match="exact area"):
        tile(b, triangles=True, params=TilingParams(time_limit=20, workers=1))


@pytest.mark.parametrize("name,size", [("letter", 80), ("facade", 80), ("facade", 120)])
def test_outline_fits_pass_the_area_test(name, size):
    """The shipped letter and facade outlines fit (before the refits) to loops whose exact area
    rules out any tiling at these sizes; the fitter refits until the area allows one."""
    from pathlib import Path

    from checker_cad.tiling.bounds import area_obstruction
    from checker_cad.tiling.outline import fit_outline

    src = Path(__file__).resolve().parents[2] / "examples" / "data" / "outlines" / f"{name}.svg"
    raw = fit_outline(src, size=size, tileable=False).boundary
    fit = fit_outline(src, size=size)
    assert area_obstruction(fit.boundary) is None
    assert fit.hausdorff_edges < 2.0 and abs(fit.n_edges - size) <= size // 10 + 3
    P = loop_vertices(fit.boundary.dirs)[:-1]
    p, q = _twice_area(P)
    for h in fit.boundary.holes:
        hp, hq = _twice_area(loop_vertices(h.dirs, h.start)[:-1])
        p, q = p + hp, q + hq
    assert q >= 0 and p >= 0  # independently
    assert area_obstruction(raw) is not None  # what the refits repaired

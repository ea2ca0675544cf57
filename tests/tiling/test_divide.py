"""The divide-and-conquer first tiling (issue 16): lattice-path cuts and pieces.

Outlines drawn here: a Fourier blob with an elliptic hole, a facade with a segmental arched
top and three windows, and a letter "C" (an annulus sector with round ends), each fitted to
an admissible loop at a size of a few hundred tiles. Every tiling is re-checked with
independent code (each needed slice row covered exactly once from the placements'
incidence; the exact area in Z[sqrt3] of the lifted 4D tiles against the boundary's) and
against the zone-balance bound. Budgets are depth-first node and run counts with no
deadline (``deadline=inf``), never wall-clock time.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from checker_cad.tiling.bounds import triangle_lower_bound
from checker_cad.tiling.divide import (
    DivideParams,
    divide_domain,
    divide_tiling,
    lattice_path,
    path_length,
)
from checker_cad.tiling.lattice import DIRECTIONS_4D, loop_vertices, twice_area_z3
from checker_cad.tiling.placements import enumerate_placements
from tests.tiling.test_cover_dfs import _exact_rows, fourier_blob
from tests.tiling.test_cover_dfs import blob_boundary as _blob
from tests.tiling.test_front import _twice_area


def _ellipse(cx: float, cy: float, rx: float, ry: float, m: int = 120, cw: bool = False) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    t = -t if cw else t
    return np.stack([cx + rx * np.cos(t), cy + ry * np.sin(t)], axis=1)


def blob_with_hole(size: int):
    """A Fourier blob (seed 3) with an elliptic hole off its centre."""
    from checker_cad.tiling.outline import fit_outline

    return fit_outline(fourier_blob(3), size=size,
                       holes=[_ellipse(0.05, 0.0, 0.32, 0.22, cw=True)]).boundary


def facade(size: int):
    """A facade 3 x 2 with a segmental arched top and three windows 0.5 x 0.8."""
    from checker_cad.tiling.outline import fit_outline

    t = np.linspace(0.0, np.pi, 40)[1:-1]
    top = np.stack([1.5 + 1.5 * np.cos(t), 2.0 + 0.35 * np.sin(t)], axis=1)
    outer = np.vstack([[0.0, 0.0], [3.0, 0.0], [3.0, 2.0], top, [0.0, 2.0]])
    windows = [np.array([[x, 0.7], [x, 1.5], [x + 0.5, 1.5], [x + 0.5, 0.7]])  # clockwise
               for x in (0.35, 1.25, 2.15)]
    return fit_outline(outer, size=size, holes=windows).boundary


def letter_c(size: int):
    """A letter C: an annulus sector from 40 to 320 degrees with round ends."""
    from checker_cad.tiling.outline import fit_outline

    a = np.radians(np.linspace(40.0, 320.0, 60))
    R, r = 1.0, 0.55
    m, w = (R + r) / 2.0, (R - r) / 2.0
    s = np.linspace(0.0, np.pi, 12)[1:-1]
    c1, c0 = np.radians(320.0), np.radians(40.0)
    end1 = np.stack([m * np.cos(c1) + w * np.cos(c1 + s), m * np.sin(c1) + w * np.sin(c1 + s)], axis=1)
    end0 = np.stack([m * np.cos(c0) + w * np.cos(c0 + np.pi + s),
                     m * np.sin(c0) + w * np.sin(c0 + np.pi + s)], axis=1)
    pts = np.vstack([np.stack([R * np.cos(a), R * np.sin(a)], axis=1), end1,
                     np.stack([r * np.cos(a[::-1]), r * np.sin(a[::-1])], axis=1), end0])
    return fit_outline(pts, size=size).boundary


def test_path_length_is_the_shortest_lattice_path():
    """Breadth-first search over the 12 half-edges from the origin: the closed form of
    :func:`path_length` equals the true graph distance of every vector within 5 steps."""
    dist = {(0, 0, 0, 0): 0}
    front = [(0, 0, 0, 0)]
    for k in range(1, 6):
        nxt = []
        for v, d in itertools.product(front, DIRECTIONS_4D.tolist()):
            w = tuple(a + b for a, b in zip(v, d))
            if w not in dist:
                dist[w] = k
                nxt.append(w)
        front = nxt
    vecs = np.array(list(dist), dtype=np.int64)
    want = np.array(list(dist.values()))
    assert (path_length(vecs) == want).all()


def test_lattice_path_reaches_its_target_and_is_simple():
    """A path's steps sum to the 4D displacement and its vertices are distinct."""
    rng = np.random.default_rng(0)
    done = 0
    for _ in range(60):
        steps = DIRECTIONS_4D[rng.integers(0, 12, rng.integers(4, 30))]
        delta = steps.sum(axis=0)
        if not delta.any():
            continue
        from checker_cad.tiling.divide import _path_options

        a, b = _path_options(delta, (0, 0), (0, 0))[0]
        D = lattice_path(delta, a, b)
        if D is None:
            continue
        V = loop_vertices(D)
        assert (V[-1] == delta).all()
        assert len(D) == path_length(delta)  # the shortest option
        assert len(np.unique(V, axis=0)) == len(V)
        done += 1
    assert done >= 40


def _exact_area(pl, ids: np.ndarray, b) -> None:
    """Lift the cover to 4D (holes in place) and compare the tiles' exact area (object
    integers) with the outer loop's minus the holes'."""
    from checker_cad.tiling._solve_problem import _lift_p2

    pos = _lift_p2(pl, ids, b)
    assert pos is not None, "the cover does not lift"
    p = q = 0
    for c in pl.corners[ids]:
        a, bq = _twice_area(pos[c[c >= 0]])
        assert (a, bq) in ((8, 0), (4, 0), (0, 4), (0, 2))
        p, q = p + a, q + bq
    want_p, want_q = _twice_area(loop_vertices(b.dirs)[:-1])
    for h in b.holes:
        hp, hq = _twice_area(loop_vertices(h.dirs, h.start)[:-1])
        want_p, want_q = want_p + hp, want_q + hq
    assert (p, q) == (want_p, want_q)


def _check(b, params: DivideParams):
    pl = enumerate_placements(b, space="p2", triangles=True)
    ids, ds = divide_tiling(b, pl, deadline=np.inf, params=params)
    assert ids is not None, ds.reason
    _exact_rows(pl, ids)  # every slice row exactly once
    _exact_area(pl, ids, b)  # lifts, with the holes in place, and the exact area adds up
    tri = int(pl.is_triangle[ids].sum())
    assert tri == ds.triangles >= triangle_lower_bound(b).value
    assert ds.pieces >= 2
    return ds


def test_divide_tiles_a_blob_with_a_hole():
    b = blob_with_hole(90)
    assert len(b.holes) == 1
    _check(b, DivideParams(max_runs=20))


def test_divide_tiles_a_facade_with_three_windows():
    b = facade(100)
    assert len(b.holes) == 3
    _check(b, DivideParams(max_runs=20))


def test_divide_tiles_a_letter():
    _check(letter_c(90), DivideParams(target_tiles=100, max_runs=20))


def test_pieces_partition_the_domain_exactly():
    """The pieces of a holed domain are simply connected loops whose exact areas add up to
    the domain's, each at most the target size or not splittable further."""
    b = blob_with_hole(90)
    pieces = divide_domain(b, DivideParams(target_tiles=150))
    assert pieces is not None and len(pieces) >= 3
    p = q = 0
    for pc in pieces:
        a, c = twice_area_z3(pc.vertices())
        p, q = p + a, q + c
    assert (p, q) == b.twice_area()


@pytest.mark.parametrize("tile_limit", [15.0])
def test_tile_on_a_holed_outline_is_complete_and_bounded(tile_limit):
    """The whole run (``tile``) on a holed outline: a complete exact cover from the 4D data
    and ``triangles >= lower_bound`` (the time limit bounds the run; nothing is asserted on
    time)."""
    from checker_cad.tiling import TilingParams, tile
    from tests.tiling.test_front import assert_exact_cover

    b = blob_with_hole(90)
    r = tile(b, triangles=True, params=TilingParams(time_limit=tile_limit, workers=1))
    assert_exact_cover(b, r)
    s = r.stats
    assert s.triangles >= s.lower_bound >= triangle_lower_bound(b).value


def test_triangle_repair_keeps_an_exact_cover_with_fewer_triangles():
    """Rhombus windows on a divided tiling: still a complete exact cover that lifts, with
    fewer triangles (never below the bound); bounded by a window count, no deadline."""
    from checker_cad.tiling.divide import repair_triangles

    b = _blob(0, 80)
    pl = enumerate_placements(b, space="p2", triangles=True)
    ids, ds = divide_tiling(b, pl, deadline=np.inf, params=DivideParams(max_runs=20))
    assert ids is not None
    new, removed = repair_triangles(pl, ids, deadline=np.inf, max_windows=80)
    _exact_rows(pl, new)
    _exact_area(pl, new, b)
    tri = int(pl.is_triangle[new].sum())
    assert removed > 0 and tri == ds.triangles - removed >= triangle_lower_bound(b).value


def test_float_precheck_rejects_only_pieces_the_exact_checks_reject():
    """The vectorised float pre-check of a cut (:func:`_new_edges_clear`) against the exact
    ones (a :class:`Boundary`: closed, simple, CCW; simple in P^2 and under every
    order-preserving projection) on the cut pieces of many chords and paths of a letter C:
    it never rejects a piece they accept, and both verdicts occur."""
    from checker_cad.errors import BoundaryError
    from checker_cad.tiling._solve_problem import _p2_ok
    from checker_cad.tiling.divide import (
        Piece,
        _chords,
        _new_edges_clear,
        _path_options,
        _simple_projections,
    )

    b = letter_c(90)
    piece = Piece((0, 0, 0, 0), tuple(b.dirs))
    V, D = piece.vertices(), np.asarray(piece.dirs, np.int64)
    verdicts = []
    for i, j in itertools.islice(_chords(piece), 8):
        delta = V[j] - V[i]
        for a, c in _path_options(delta, (0, 0), (0, 0), slack=4)[:6]:
            for phase in (0.5, 0.0):
                P = lattice_path(delta, a, c, phase)
                if P is None:
                    continue
                arc = D[i:j]
                A = Piece(tuple(int(x) for x in V[i]), tuple(int(x) for x in np.concatenate([arc, (P[::-1] + 6) % 12])))
                quick = _new_edges_clear(A, np.arange(len(arc), len(A.dirs)))
                try:
                    exact = _p2_ok(A.boundary()) and _simple_projections(A.vertices())
                except BoundaryError:
                    exact = False
                verdicts.append((quick, exact))
    assert not any(e and not q for q, e in verdicts)
    assert any(q for q, _ in verdicts) and any(not q for q, _ in verdicts)

"""Smooth / fractured styles: pair counting checked independently, objective direction."""

import pytest

from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.result import tile_directions
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.solve import tile
from checker_cad.tiling.style import parse_style


def _smooth_pairs_independent(r) -> int:
    """Count smooth adjacent pairs from the 4D tiles only (no placement tables)."""
    V = r.vertices4d
    info = {}
    for t, kind in zip(r.tiles, r.kinds):
        if len(t) != 4:
            continue
        d = tile_directions(V[t][None])[0]
        lines = frozenset({int(d[0]) % 6, int(d[1]) % 6})
        for i in range(4):
            a, b = int(t[i]), int(t[(i + 1) % 4])
            info.setdefault(frozenset((a, b)), []).append((kind, lines))
    n = 0
    for pair in info.values():
        if len(pair) != 2:
            continue
        (k1, l1), (k2, l2) = pair
        if {k1, k2} == {"square"} or {k1, k2} == {"square", "rhombus60"}:
            n += 1
        elif k1 == k2 and k1 in ("rhombus60", "rhombus30") and l1 == l2:
            n += 1
    return n


def test_parse_style():
    assert parse_style(None) is None and parse_style("Smooth") == "smooth"
    with pytest.raises(Exception, match="unknown style"):
        parse_style("wavy")


def test_smooth_beats_fractured_and_counts_agree():
    b = shape_boundary("12gon:2")
    # one worker and a deterministic CP-SAT limit: the same search under any machine load (the
    # wall-clock limit is only a safety net)
    p = TilingParams(time_limit=60, workers=1, deterministic_time=3.0)
    s = tile(b, style="smooth", params=p)
    f = tile(b, style="fractured", params=p)
    base = tile(b)
    for r in (s, f, base):
        assert r.check().ok
        assert r.stats.smooth_pairs == _smooth_pairs_independent(r)
    # the style objective moves the count in its direction (the unstyled tiling may already be
    # smooth-optimal, so only the smooth/fractured gap is strict; a time limit keeps it robust)
    assert s.stats.smooth_pairs >= base.stats.smooth_pairs >= f.stats.smooth_pairs
    assert s.stats.smooth_pairs > f.stats.smooth_pairs
    assert s.stats.objective == -s.stats.smooth_pairs
    assert f.stats.objective == f.stats.smooth_pairs


def test_lns_improves_style_on_a_large_model():
    b = shape_boundary("12gon:5")
    first = tile(b).stats.smooth_pairs  # the constructive tiling LNS starts from
    r = tile(b, style="smooth", params=TilingParams(time_limit=6, lns_threshold=1000))
    assert r.stats.method == "constructive+lns" and not r.stats.proven
    assert r.check().ok
    assert r.stats.smooth_pairs > first
    assert r.stats.smooth_pairs == _smooth_pairs_independent(r)


def test_lns_keeps_symmetry():
    from checker_cad.tiling.symmetry import resolve_symmetry

    b = shape_boundary("12gon:4")
    first = tile(b, symmetry="rot4").stats.smooth_pairs
    r = tile(b, symmetry="rot4", style="smooth", params=TilingParams(time_limit=5, lns_threshold=1000))
    assert r.check().ok and r.stats.method == "constructive+lns"
    assert all(r.symmetric_under(iso) for iso in resolve_symmetry(b, "rot4"))
    assert r.stats.smooth_pairs >= first

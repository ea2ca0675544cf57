"""A Paralympic-like "fractured" variant of the Tokyo 2020 construction.

The Paralympic emblem re-arranges the same three rectangle kinds into a looser, broken
figure. Here the ring of :mod:`tiling_tokyo` and a 12-gon of side 3 are tiled with the
*fractured* global style (paper Eq. 10, Fig. 14 d): CP-SAT minimises the number of adjacent
tile pairs that continue each other (two squares, square + 60 degree rhombus, two translated
rhombi), so the rectangles change direction as often as possible. The smooth style is run
for comparison.

Run::

    python examples/tiling_paralympic.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path


def run(out_dir: str | Path = "out/tiling_paralympic", *, time_limit: float = 20.0):
    """Write ``ring_fractured``, ``ring_smooth`` and ``12gon3_fractured`` into ``out_dir``."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from tiling_tokyo import tokyo_ring

    from checker_cad.pipeline.tile import write_outputs
    from checker_cad.tiling import TilingParams, shape_boundary, tile

    out = Path(out_dir)
    params = TilingParams(time_limit=time_limit)
    results = {}
    for name, b, style in (
        ("ring_fractured", tokyo_ring(), "fractured"),
        ("ring_smooth", tokyo_ring(), "smooth"),
        ("12gon3_fractured", shape_boundary("12gon:3"), "fractured"),
    ):
        r = tile(b, style=style, params=params)
        write_outputs(r, out / name)
        results[name] = r
        print(f"{name}: {r.stats.tiles} tiles, {r.stats.smooth_pairs} smooth pairs "
              f"({r.stats.status}{', proven' if r.stats.proven else ''}, {r.stats.solve_s:.1f} s)")
    return results


if __name__ == "__main__":
    run(*sys.argv[1:2])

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

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/tiling_paralympic beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("tiling_paralympic", globals().get("__file__"))


def run(out_dir: str | Path = OUT, *, time_limit: float = 20.0):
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


def show(results: dict, out_dir: str | Path = OUT) -> None:
    """Show each design's pattern as black and white faces, side by side, in CQ-editor or
    ocp_vscode; else say where the files are."""
    from checker_cad.cad import show as show_result

    x = 0.0
    for name, result in results.items():
        P = result.pattern().vertices
        show_result(result, name=name, out_dir=Path(out_dir) / name, offset=(x - P[:, 0].min(), 0.0, 0.0))
        x += 1.2 * float(P[:, 0].max() - P[:, 0].min())


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    show(run(out), out)

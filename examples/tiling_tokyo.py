"""The Tokyo 2020 emblem construction: a ring of 45 rectangles of exactly three kinds.

The emblem's artist arranged 60 rhombi of 90, 60 and 30 degrees in a circle - a 12-gon of
side 2 - and removed 15 of them. Here the 15 removed rhombi are the central 12-gon of side 1
(3 squares, 6 + 6 rhombi), so the domain is a ring: the 12-gon of side 2 with a clockwise
12-gon hole of side 1 around the same centre. Every tiling of the ring has 45 rhombi
(9 squares, 18 of 60 and 18 of 30 degrees, forced by the exact area), and the checkerboard
pattern puts one black rectangle in each: 45 rectangles of exactly three kinds.

Run::

    python examples/tiling_tokyo.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/tiling_tokyo beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("tiling_tokyo", globals().get("__file__"))

#: CW hole: the 12-gon of side 1 whose lowest-left vertex is (1, 0, 2, 1) - the ring's centre
#: (2, 0, 4, 2) minus the half-sum (1, 0, 2, 1) of the six half-turn directions
TOKYO_HOLE = "1,0,2,1:5,4,3,2,1,0,11,10,9,8,7,6"


def tokyo_ring():
    """The ring domain: 12-gon of side 2 minus the central 12-gon of side 1."""
    from checker_cad.tiling import Boundary, shape_boundary

    return Boundary(shape_boundary("12gon:2").dirs, (TOKYO_HOLE,))


def rectangle_kinds(result) -> int:
    """Number of distinct black rectangles (exact squared half-diagonals of each rhombus)."""
    V = result.vertices4d[result.quads]
    kinds = set()
    for q in V:
        d = []
        for a, b in ((0, 2), (1, 3)):
            A, B, C, D = (q[b] - q[a]).tolist()
            d.append((A * A + 3 * B * B + C * C + 3 * D * D, 2 * (A * B + C * D)))
        kinds.add(tuple(sorted(d)))
    return len(kinds)


def run(out_dir: str | Path = OUT, *, seed: int = 0):
    """Tile the ring, write tiling.json, control.obj and the pattern files; return the result."""
    from checker_cad.pipeline.tile import write_outputs
    from checker_cad.tiling import TilingParams, tile

    result = tile(tokyo_ring(), params=TilingParams(time_limit=30, seed=seed))
    write_outputs(result, Path(out_dir))
    n_rect = len(result.pattern().black)
    print(f"Tokyo ring: {n_rect} rectangles of {rectangle_kinds(result)} kinds "
          f"{result.kind_counts()} ({result.stats.status}, {result.stats.solve_s:.2f} s) -> {out_dir}")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the pattern as black and white faces in CQ-editor or ocp_vscode, else say where."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="Tokyo ring", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    show(run(out), out)

"""A hyperbolic paraboloid roof with black rectangles AND planar white quads (flat glass).

    python examples/cad_hypar_planar.py [OUT_DIR]

z = x y / c is doubly ruled: a control grid along its rulings has diagonals along the
principal directions, so the pattern can become a principal mesh (paper Sec. 3.3) while
staying close to the roof surface. Every panel is then a flat plate.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_hypar_planar beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_hypar_planar", globals().get("__file__"))


def make_hypar(a: float = 6000.0, b: float = 4000.0, c: float = 6000.0):
    """The roof surface z = x y / c over [-a/2, a/2] x [-b/2, b/2] (a build123d B-spline face)."""
    import numpy as np
    from build123d import Face

    xs = np.linspace(-a / 2, a / 2, 5)
    ys = np.linspace(-b / 2, b / 2, 5)
    return Face.make_surface_from_array_of_points([[(x, y, x * y / c) for y in ys] for x in xs])


def run(out_dir: str | Path = OUT, *, edge_length: float = 500.0, thickness: float = 30.0):
    """Hypar roof 6 m x 4 m -> CheckerboardResult with planar white faces (files in ``out_dir``)."""
    from checker_cad.pipeline import checkerboard, save

    roof = make_hypar()
    # the UV grid of this face runs along the rulings: its diagonals are already principal
    # (planar's automatic choice, the principal remesher, is for faces without such a grid)
    result = checkerboard(roof, edge_length=edge_length, planar=True, thickness=thickness,
                          method="uv-grid")
    save(result, out_dir, title="hypar roof, planar white faces")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the panels in CQ-editor or ocp_vscode (black and white), else say where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="roof", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    res = run(out)
    print(res.summary())
    show(res, out)

"""A hyperbolic paraboloid roof with black rectangles AND planar white quads (flat glass).

    python examples/cad_hypar_planar.py [OUT_DIR]

z = x y / c is doubly ruled: a control grid along its rulings has diagonals along the
principal directions, so the pattern can become a principal mesh (paper Sec. 3.3) while
staying close to the roof surface. Every panel is then a flat plate.
"""

from __future__ import annotations

import sys
from pathlib import Path


def make_hypar(a: float = 6000.0, b: float = 4000.0, c: float = 6000.0):
    """The roof surface z = x y / c over [-a/2, a/2] x [-b/2, b/2] (a build123d B-spline face)."""
    import numpy as np
    from build123d import Face

    xs = np.linspace(-a / 2, a / 2, 5)
    ys = np.linspace(-b / 2, b / 2, 5)
    return Face.make_surface_from_array_of_points([[(x, y, x * y / c) for y in ys] for x in xs])


def run(out_dir: str | Path = "out/cad_hypar_planar", *, edge_length: float = 500.0, thickness: float = 30.0):
    """Hypar roof 6 m x 4 m -> CheckerboardResult with planar white faces (files in ``out_dir``)."""
    from checker_cad.pipeline import checkerboard, save

    roof = make_hypar()
    result = checkerboard(roof, edge_length=edge_length, planar=True, thickness=thickness)
    save(result, out_dir, title="hypar roof, planar white faces")
    return result


def _surface(result):
    """The input surface as a build123d shape (for display)."""
    from build123d import Shape

    return Shape.cast(result.control.source)


def show(result) -> None:
    from checker_cad.cad.build123d_objects import panels_compound

    shower = globals().get("show_object")
    if shower is None:
        try:
            from ocp_vscode import show_object as shower  # type: ignore[no-redef]
        except ImportError:
            return
    shower(_surface(result), name="roof", options={"alpha": 0.3})
    shower(panels_compound(result), name="panels")


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    res = run(sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else "out/cad_hypar_planar")
    print(res.summary())
    show(res)

"""A spherical dome (trimmed sphere face with a pole) meshed all-quad by gmsh, then panelled.

    python examples/cad_dome.py [OUT_DIR]

The dome is a build123d sphere cut by a box: one trimmed face with a pole, which a UV grid
cannot mesh, so the pipeline falls back to gmsh (run in a subprocess).
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_dome beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_dome", globals().get("__file__"))


def make_dome(radius: float = 5000.0, rise: float = 2500.0):
    """The dome surface: the part of a sphere of ``radius`` above ``z = radius - rise``."""
    from build123d import Box, GeomType, Pos, Sphere

    cut = Sphere(radius) & (Pos(0, 0, radius - rise + radius) * Box(3 * radius, 3 * radius, 2 * radius))
    return cut.faces().filter_by(GeomType.SPHERE)[0]


def run(out_dir: str | Path = OUT, *, edge_length: float = 750.0, thickness: float = 50.0):
    """Dome of radius 5 m rising 2.5 m -> CheckerboardResult (files in ``out_dir``)."""
    from checker_cad.pipeline import checkerboard, save

    dome = make_dome()
    result = checkerboard(dome, edge_length=edge_length, thickness=thickness)
    save(result, out_dir, title="dome")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the panels in CQ-editor or ocp_vscode (black and white), else say where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="dome", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    res = run(out)
    print(res.summary())
    show(res, out)

"""A spherical dome (trimmed sphere face with a pole) meshed all-quad by gmsh, then panelled.

    python examples/cad_dome.py [OUT_DIR]

The dome is a build123d sphere cut by a box: one trimmed face with a pole, which a UV grid
cannot mesh, so the pipeline falls back to gmsh (run in a subprocess).
"""

from __future__ import annotations

import sys
from pathlib import Path


def make_dome(radius: float = 5000.0, rise: float = 2500.0):
    """The dome surface: the part of a sphere of ``radius`` above ``z = radius - rise``."""
    from build123d import Box, GeomType, Pos, Sphere

    cut = Sphere(radius) & (Pos(0, 0, radius - rise + radius) * Box(3 * radius, 3 * radius, 2 * radius))
    return cut.faces().filter_by(GeomType.SPHERE)[0]


def run(out_dir: str | Path = "out/cad_dome", *, edge_length: float = 750.0, thickness: float = 50.0):
    """Dome of radius 5 m rising 2.5 m -> CheckerboardResult (files in ``out_dir``)."""
    from checker_cad.pipeline import checkerboard, save

    dome = make_dome()
    result = checkerboard(dome, edge_length=edge_length, thickness=thickness)
    save(result, out_dir, title="dome")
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
    shower(_surface(result), name="dome", options={"alpha": 0.3})
    shower(panels_compound(result), name="panels")


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    res = run(sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else "out/cad_dome")
    print(res.summary())
    show(res)

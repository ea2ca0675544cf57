"""A closed torus: a periodic quad mesh without boundary, one white face per control vertex.

    python examples/cad_torus.py [OUT_DIR] [--gmsh]

By default the torus face gets a periodic UV grid (seams merged); ``--gmsh`` meshes it
with gmsh instead (closed all-quad, outward oriented).
"""

from __future__ import annotations

import sys
from pathlib import Path


def run(out_dir: str | Path = "out/cad_torus", *, edge_length: float = 350.0, thickness: float = 25.0,
        method: str = "auto"):
    """Torus R = 1.6 m, r = 0.5 m -> CheckerboardResult (files in ``out_dir``)."""
    from build123d import Torus

    from checker_cad.pipeline import checkerboard, save

    torus = Torus(1600.0, 500.0)
    result = checkerboard(torus, edge_length=edge_length, thickness=thickness, method=method)
    save(result, out_dir, title="closed torus")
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
    shower(panels_compound(result), name="panels")


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    args = [a for a in sys.argv[1:] if not a.startswith("--")] if __name__ == "__main__" else []
    res = run(args[0] if args else "out/cad_torus", method="gmsh" if "--gmsh" in sys.argv else "auto")
    print(res.summary())
    show(res)

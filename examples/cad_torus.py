"""A closed torus: a periodic quad mesh without boundary, one white face per control vertex.

    python examples/cad_torus.py [OUT_DIR] [--gmsh]

By default the torus face gets a periodic UV grid (seams merged); ``--gmsh`` meshes it
with gmsh instead (closed all-quad, outward oriented).
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_torus beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_torus", globals().get("__file__"))


def run(out_dir: str | Path = OUT, *, edge_length: float = 350.0, thickness: float = 25.0,
        method: str = "auto"):
    """Torus R = 1.6 m, r = 0.5 m -> CheckerboardResult (files in ``out_dir``)."""
    from build123d import Torus

    from checker_cad.pipeline import checkerboard, save

    torus = Torus(1600.0, 500.0)
    result = checkerboard(torus, edge_length=edge_length, thickness=thickness, method=method)
    save(result, out_dir, title="closed torus")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the panels in CQ-editor or ocp_vscode (black and white), else say where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="torus", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    args = [a for a in sys.argv[1:] if not a.startswith("--")] if __name__ == "__main__" else []
    out = args[0] if args else OUT
    res = run(out, method="gmsh" if "--gmsh" in sys.argv else "auto")
    print(res.summary())
    show(res, out)

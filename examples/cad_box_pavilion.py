"""A box pavilion with a chamfered roof edge: a solid with sharp edges, panelled region by region.

    python examples/cad_box_pavilion.py [OUT_DIR]

A box's faces meet at 90-degree edges, where no panel can fold over. checker_cad splits such a
shape into its smooth regions (faces joined across tangent edges), makes one control mesh per
region at a common edge length, and joins the patterns and panels into one kit; no panel
crosses a sharp edge.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_box_pavilion beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_box_pavilion", globals().get("__file__"))


def make_pavilion(width: float = 3000.0, depth: float = 2000.0, height: float = 2400.0,
                  chamfer: float = 500.0):
    """A box with one chamfered roof edge (build123d ``Part``)."""
    from build123d import Axis, Box, chamfer as make_chamfer

    box = Box(width, depth, height)
    roof_edge = box.edges().filter_by(Axis.X).sort_by(Axis.Z)[-1]
    return make_chamfer(roof_edge, chamfer)


def run(out_dir: str | Path = OUT, *, edge_length: float = 250.0,
        thickness: float = 20.0):
    """Pavilion -> a region-by-region checkerboard with panels (files in ``out_dir``)."""
    from checker_cad.pipeline import checkerboard, save

    pavilion = make_pavilion()
    result = checkerboard(pavilion, edge_length=edge_length, thickness=thickness)
    save(result, out_dir, title="box pavilion, one pattern per smooth region")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the panels in CQ-editor or ocp_vscode (black and white), else say where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="pavilion", out_dir=out_dir, surface=make_pavilion())


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    res = run(out)
    print(res.summary())
    show(res, out)

"""A doubly curved B-spline facade (build123d) as a checkerboard panel kit, in one call.

    python examples/cad_facade.py [OUT_DIR]

Writes control.obj, pattern.json, report.json, kit.step, kit.stl, manifest.json and
preview.png. In CQ-editor (``show_object``) or VS Code with ocp_vscode the facade and the
coloured panels are shown.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_facade beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_facade", globals().get("__file__"))


def run(out_dir: str | Path = OUT, *, edge_length: float = 600.0, thickness: float = 40.0):
    """Facade 9 m x 4.5 m, bulge 0.7 m -> CheckerboardResult (files in ``out_dir``)."""
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import checkerboard, save

    face = facade_surface(9000.0, 4500.0, 700.0)
    result = checkerboard(face, edge_length=edge_length, thickness=thickness)
    save(result, out_dir, title="freeform facade")
    return result


def show(result, out_dir: str | Path = OUT):
    """Show the panels in CQ-editor or ocp_vscode (black and white), else say where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="facade", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    res = run(out)
    print(res.summary())
    show(res, out)

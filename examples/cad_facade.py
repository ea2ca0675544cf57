"""A doubly curved B-spline facade (build123d) as a checkerboard panel kit, in one call.

    python examples/cad_facade.py [OUT_DIR]

Writes control.obj, pattern.json, report.json, kit.step, kit.stl, manifest.json and
preview.png. In CQ-editor (``show_object``) or VS Code with ocp_vscode the facade and the
coloured panels are shown.
"""

from __future__ import annotations

import sys
from pathlib import Path


def run(out_dir: str | Path = "out/cad_facade", *, edge_length: float = 600.0, thickness: float = 40.0):
    """Facade 9 m x 4.5 m, bulge 0.7 m -> CheckerboardResult (files in ``out_dir``)."""
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import checkerboard, save

    face = facade_surface(9000.0, 4500.0, 700.0)
    result = checkerboard(face, edge_length=edge_length, thickness=thickness)
    save(result, out_dir, title="freeform facade")
    return result


def _surface(result):
    """The input surface as a build123d shape (for display)."""
    from build123d import Shape

    return Shape.cast(result.control.source)


def show(result) -> None:
    """Display in CQ-editor or ocp_vscode when available."""
    from checker_cad.cad.build123d_objects import panels_compound

    shower = globals().get("show_object")
    if shower is None:
        try:
            from ocp_vscode import show_object as shower  # type: ignore[no-redef]
        except ImportError:
            return
    shower(_surface(result), name="facade", options={"alpha": 0.3})
    shower(panels_compound(result), name="panels")


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    res = run(sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else "out/cad_facade")
    print(res.summary())
    show(res)

"""A doubly curved facade as a checkerboard panel kit, stage by stage (the Python API tour).

This is what ``checker-cad demo`` does, written out so that every stage can be changed:

1. a build123d B-spline facade (``facade_surface``);
2. an arc-length-spaced quad control mesh over its UV domain (``uv_grid_mesh``);
3. diagonal orthogonality by Levenberg-Marquardt, kept on the B-rep (``optimize``);
4. the checkerboard pattern with black rectangles (``checkerboard_pattern``);
5. panels thickened along the surface normals, written as ``kit.step`` / ``kit.stl`` /
   ``manifest.json`` / ``preview.png`` (``write_kit``).

Run::

    python examples/demo_facade.py [OUT_DIR]

In CQ-editor (``show_object``) or VS Code with ocp_vscode the facade and the re-imported
panel kit are shown as well.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/demo_facade beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("demo_facade", globals().get("__file__"))


def run(out_dir: str | Path = OUT, *, edge_length: float = 500.0,
        thickness: float = 30.0, lam: float = 0.5) -> dict:
    """Build the kit into ``out_dir``; return the headline figures (and check them)."""
    import numpy as np

    from checker_cad.adapters import facade_surface, surface_normals, uv_grid_mesh
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.fabrication import write_kit
    from checker_cad.io import write_obj, write_pattern_json
    from checker_cad.mesh import black_corner_angles, checkerboard_pattern, pattern_metrics
    from checker_cad.solve import optimize

    out = Path(out_dir)
    face = facade_surface(width=9000.0, height=4500.0, depth=1000.0)       # 1. build123d Face
    mesh, grid = uv_grid_mesh(face, edge_length=edge_length)               # 2. QuadMesh + info
    result = optimize(mesh, close=1.0, decay=0.5, reference=BrepProjector(face),
                      boundary="slide")                                     # 3. on the surface
    pattern = checkerboard_pattern(result.mesh, lam=lam)                    # 4. the pattern
    metrics = pattern_metrics(pattern, result.mesh)
    normals = surface_normals(face, pattern.vertices)                       # (p, 3) unit normals
    write_obj(out / "control.obj", result.mesh)
    write_pattern_json(out / "pattern.json", pattern, extra={"units": "mm"})
    kit = write_kit(out, pattern, normals, thickness, metrics, preview=True,  # 5. the kit
                    control=result.mesh, title="checker_cad: facade panel kit")

    angles = black_corner_angles(pattern.vertices, pattern.black)
    figures = {
        "quads": grid.n_faces,
        "iterations": result.iterations,
        "max_abs_cos": result.max_abs_cos,
        "max_corner_error_deg": float(np.abs(angles - 90.0).max()),
        "panels": kit.n_panels,
        "gap_mm": kit.gap,
        "volume_m3": kit.total_volume / 1e9,
    }
    assert result.success, result.message
    assert figures["max_corner_error_deg"] <= 1e-6
    print(", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                    for k, v in figures.items()))
    show(kit.panels, face, out)
    return figures


def show(panels, face, out_dir: str | Path = OUT) -> str:
    """The panels (black and white) on the facade in CQ-editor or ocp_vscode, else a line
    saying where the files are."""
    from checker_cad.cad import show as show_result

    return show_result(panels, name="facade kit", surface=face, out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    run(*sys.argv[1:2])

"""A planar 2D checkerboard pattern lifted onto a sphere cap and a hyperbolic paraboloid.

    python examples/cad_lifted_pattern.py [OUT_DIR]

The planar control meshes are a rhombic grid with two rhombus (rectangle) types and a
rhombic tiling of a 12-gon by the 2D tiler (three types). On each surface every rectangle
keeps its type's aspect ratio (E_ratio) while its size is free: a discrete conformal map
(paper Sec. 3.2, 6.4, Figs. 21-22). Each case gets its own folder with control.obj,
pattern.json, report.json and preview.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/cad_lifted_pattern beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("cad_lifted_pattern", globals().get("__file__"))


def surfaces():
    """The target faces: a sphere cap (R 6 m) and a hypar (z = x y / 4500), in mm."""
    import numpy as np
    from build123d import Face

    R = 6000.0
    g = np.linspace(-3000.0, 3000.0, 9)
    cap = Face.make_surface_from_array_of_points([[(x, y, np.sqrt(R * R - x * x - y * y)) for y in g] for x in g])
    hyp = Face.make_surface_from_array_of_points(
        [[(x, y, x * y / 4500.0) for y in np.linspace(-2500, 2500, 5)] for x in np.linspace(-3500, 3500, 5)]
    )
    return {"sphere_cap": cap, "hypar": hyp}


def _tiling():
    """A rhombic tiling of a 12-gon by the 2D tiler (squares and two rhombi), or None."""
    try:
        from checker_cad.tiling import shape_boundary, tile

        return tile(shape_boundary("12gon:3"))
    except Exception as err:  # the tiler is optional for this example
        print(f"(2D tiler unavailable, lifting the rhombic grid only: {err})")
        return None


def run(out_dir: str | Path = OUT, *, n_u: int = 14, n_v: int = 10) -> dict:
    """Lift a rhombic grid onto both surfaces -> {name: LiftResult} (files in ``out_dir/name``)."""
    import numpy as np

    from checker_cad.adapters.lift import lift_pattern, rhombic_grid
    from checker_cad.io import atomic_write_json, write_obj, write_pattern_json
    from checker_cad.render import render_preview

    grid = rhombic_grid(n_u, n_v, angles_deg=(60.0, 90.0), row_angle_deg=120.0)
    cases = [(name, face, grid) for name, face in surfaces().items()]
    tiling = _tiling()
    if tiling is not None:  # the 2D tiler's rhombic tiling (three rectangle types) on the cap
        cases.append(("tiling_on_cap", surfaces()["sphere_cap"], tiling))
    out = Path(out_dir)
    results = {}
    for name, face, planar in cases:
        res = lift_pattern(planar, face)
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        write_obj(d / "control.obj", res.mesh, header=f"lifted rhombic grid on {name}")
        write_pattern_json(d / "pattern.json", res.pattern, extra={"units": "mm"})
        atomic_write_json(d / "report.json", {
            "surface": name,
            "optimizer": {k: v for k, v in res.result.to_dict().items() if k != "history"},
            "n_types": int(len(np.unique(res.types))),
            "max_ratio_error": res.max_ratio_error,
            "max_distance": res.max_distance,
            "max_distance_rel": res.max_distance_rel,
            "scale_range": list(res.scale_range),
            "pattern": res.metrics.to_dict(),
        })
        render_preview(d / "preview.png", res.pattern, control=res.mesh, title=f"lifted pattern: {name}")
        results[name] = res
    return results


def show(results: dict, out_dir: str | Path = OUT) -> None:
    """Show each lifted pattern (black and white faces), side by side, in CQ-editor or
    ocp_vscode; else say where the files are."""
    from checker_cad.cad import show as show_result

    x = 0.0
    for name, res in results.items():
        P = res.pattern.vertices
        show_result(res, name=name, out_dir=Path(out_dir) / name, offset=(x - P[:, 0].min(), 0.0, 0.0))
        x += 1.2 * float(P[:, 0].max() - P[:, 0].min())


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    all_res = run(out)
    for key, r in all_res.items():
        print(key, r.summary())
    show(all_res, out)

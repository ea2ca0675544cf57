"""A planar 2D checkerboard pattern lifted onto a sphere cap and a hyperbolic paraboloid.

    python examples/cad_lifted_pattern.py [OUT_DIR]

The planar control mesh is a rhombic grid with two rhombus (rectangle) types. On each
surface every rectangle keeps its type's aspect ratio (E_ratio) while its size is free: a
discrete conformal map (paper Sec. 3.2, 6.4, Figs. 21-22). Each surface gets its own folder
with control.obj, pattern.json, report.json and preview.png.
"""

from __future__ import annotations

import sys
from pathlib import Path


def surfaces():
    """The two target faces: a sphere cap (R 6 m) and a hypar (z = x y / 4500), in mm."""
    import numpy as np
    from build123d import Face

    R = 6000.0
    g = np.linspace(-3000.0, 3000.0, 9)
    cap = Face.make_surface_from_array_of_points([[(x, y, np.sqrt(R * R - x * x - y * y)) for y in g] for x in g])
    hyp = Face.make_surface_from_array_of_points(
        [[(x, y, x * y / 4500.0) for y in np.linspace(-2500, 2500, 5)] for x in np.linspace(-3500, 3500, 5)]
    )
    return {"sphere_cap": cap, "hypar": hyp}


def run(out_dir: str | Path = "out/cad_lifted_pattern", *, n_u: int = 14, n_v: int = 10) -> dict:
    """Lift a rhombic grid onto both surfaces -> {name: LiftResult} (files in ``out_dir/name``)."""
    import numpy as np

    from checker_cad.adapters.lift import lift_pattern, rhombic_grid
    from checker_cad.io import atomic_write_json, write_obj, write_pattern_json
    from checker_cad.render import render_preview

    planar = rhombic_grid(n_u, n_v, angles_deg=(60.0, 90.0), row_angle_deg=120.0)
    out = Path(out_dir)
    results = {}
    for name, face in surfaces().items():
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


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    all_res = run(sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else "out/cad_lifted_pattern")
    for key, r in all_res.items():
        print(key, r.summary())
    shower = globals().get("show_object")
    if shower is None:
        try:
            from ocp_vscode import show_object as shower  # type: ignore[no-redef]
        except ImportError:
            shower = None
    if shower is not None:
        from checker_cad.adapters.build123d_objects import panels_compound

        for key, r in all_res.items():
            shower(panels_compound(r.pattern), name=key)

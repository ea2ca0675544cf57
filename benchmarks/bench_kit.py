"""Benchmarks of the panel-kit path: surface evaluation, UV grids, thickening, STEP/STL, preview.

Run::

    python benchmarks/bench_kit.py [--large]

Prints a markdown table (the ``## Panel kit`` section of BENCHMARKS.md).  ``--large`` adds a
~5k-quad grid (about 10k panels).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def main(large: bool = False) -> list[tuple[str, str]]:
    import numpy as np

    from checker_cad.adapters import SurfaceEvaluator, facade_surface, surface_normals, uv_grid_mesh
    from checker_cad.fabrication import thicken_pattern, write_step, write_stl
    from checker_cad.mesh import checkerboard_pattern
    from checker_cad.render import render_preview

    rows: list[tuple[str, str]] = []
    face = facade_surface()
    ev = SurfaceEvaluator(face)
    u0, u1, v0, v1 = ev.bounds
    rng = np.random.default_rng(0)
    n = 50_000
    u, v = rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)
    _, t = _timed(ev.d1, u, v)
    rows.append(("Geom_Surface.D1 loop, 50k points", f"{t:.2f} s ({1e6 * t / n:.1f} us/point)"))
    P = ev.points(u[:5000], v[:5000]) + 20.0 * ev.normals(u[:5000], v[:5000])
    _, t = _timed(ev.project, P)
    rows.append(("projection (ShapeAnalysis_Surface, warm start), 5k points",
                 f"{t:.2f} s ({1e6 * t / 5000:.0f} us/point)"))

    sizes = [350.0, 125.0] if large else [350.0]
    with tempfile.TemporaryDirectory() as tmp:
        for h in sizes:
            (mesh, info), t = _timed(uv_grid_mesh, face, edge_length=h)
            rows.append((f"uv_grid_mesh, edge {h:g} mm: {info.n_u} x {info.n_v} = {mesh.n_faces} quads",
                         f"{t:.2f} s (aspect {info.aspect_min:.3f}..{info.aspect_max:.3f})"))
            pattern = checkerboard_pattern(mesh)
            normals, t = _timed(surface_normals, face, pattern.vertices)
            rows.append((f"surface_normals at {len(pattern.vertices)} pattern vertices", f"{t:.2f} s"))
            panels, t = _timed(thicken_pattern, pattern, normals, 40.0)
            rows.append((f"thicken_pattern + manifold3d checks, {len(panels)} panels",
                         f"{t:.2f} s (gap {panels[0].gap:.2f} mm)"))
            step = Path(tmp) / "kit.step"
            info_step, t = _timed(write_step, step, panels)
            rows.append((f"write_step (named XCAF assembly), {len(panels)} solids",
                         f"{t:.2f} s, {step.stat().st_size / 1e6:.1f} MB"))
            _, t = _timed(write_step, step, panels, names=False)
            rows.append((f"write_step (plain compound), {len(panels)} solids",
                         f"{t:.2f} s, {step.stat().st_size / 1e6:.1f} MB"))
            _, t = _timed(write_stl, Path(tmp) / "kit.stl", panels)
            rows.append((f"write_stl, {len(panels)} panels", f"{t:.2f} s"))
            _, t = _timed(render_preview, Path(tmp) / "preview.png", pattern, control=mesh)
            rows.append((f"render_preview, {len(panels)} faces", f"{t:.2f} s"))
    return rows


if __name__ == "__main__":
    table = main(large="--large" in sys.argv[1:])
    print("| stage | time |\n|---|---|")
    for name, value in table:
        print(f"| {name} | {value} |")

"""Optimise a quad mesh for a checkerboard pattern with black rectangles and planar white quads.

    python examples/optimize_mesh.py [MESH.obj] [OUT_DIR]

Without a mesh, a doubly curved 24 x 16 grid (sheared and perturbed, so far from orthogonal) is
used. Runs the optimizer twice, E_orth alone and E_orth + E_plan, and writes ``control.obj``
and ``pattern.json`` of each into ``OUT_DIR/orth`` and ``OUT_DIR/planar``. The same as
``checker-cad optimize MESH.obj --out DIR [--planar]`` from Python.
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/optimize_mesh beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("optimize_mesh", globals().get("__file__"))

import numpy as np


def freeform_grid(nx: int = 24, ny: int = 16, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A sheared, doubly curved, randomly perturbed quad grid ``(V (n,3), F (m,4))``."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="ij")
    V = np.stack([u + 0.3 * v, v, 2.0 * np.sin(u / 8.0) * np.cos(v / 6.0)], -1).reshape(-1, 3)
    V[:, :2] += rng.uniform(-0.25, 0.25, (V.shape[0], 2))
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F


def run(mesh_path: str | Path | None = None, out_dir: str | Path = OUT) -> dict:
    """Optimise ``mesh_path`` (or the built-in grid); returns ``{"orth": res, "planar": res}``."""
    from checker_cad.io import read_obj, write_obj, write_pattern_json
    from checker_cad.mesh import QuadMesh, checkerboard_pattern
    from checker_cad.solve import optimize

    mesh = read_obj(mesh_path) if mesh_path else QuadMesh(*freeform_grid())
    out = Path(out_dir)
    results = {}
    for name, planar in (("orth", 0.0), ("planar", 1.0)):
        res = optimize(mesh, planar=planar, reference="input", close=1.0, decay=0.5)
        write_obj(out / name / "control.obj", res.mesh)
        write_pattern_json(out / name / "pattern.json", checkerboard_pattern(res.mesh),
                           extra={"optimizer": {k: v for k, v in res.to_dict().items()
                                                if k != "history"}})
        print(f"{name:7s} {res.message}; {res.iterations} iterations, max|cos| "
              f"{res.max_abs_cos_initial:.3g} -> {res.max_abs_cos:.2e}, planarity "
              f"{res.max_planarity:.2e}, {res.wall_s:.2f} s")
        results[name] = res
    return results


if __name__ == "__main__":
    args = sys.argv[1:]
    run(args[0] if args else None, args[1] if len(args) > 1 else OUT)

"""Fig. 8: an isothermic pattern: every black quad a square and every white quad planar, from
a control grid on a sphere cap (a quadric, so isothermic surfaces exist near it).

    python examples/gallery/fig08_isothermic.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, input_preview, panels

PNG = DOCS / "fig08_isothermic.png"


def cap_grid(n: int = 12, radius: float = 10.0, span: float = 8.0):
    """A sheared n x n quad grid projected onto a sphere of ``radius``: ``(V (m, 3), F (k, 4))``."""
    import numpy as np

    u, v = np.meshgrid(np.linspace(-span / 2, span / 2, n + 1), np.linspace(-span / 2, span / 2, n + 1))
    x, y = u + 0.25 * v, v
    z = np.sqrt(radius**2 - x**2 - y**2) - radius
    V = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    return V, F


def run(png: str | Path = PNG, *, n: int = 12, max_iter: int = 200) -> dict:
    """(a) the input grid's pattern, (b) squares + planar white faces -> the figures."""
    from checker_cad.io import write_obj
    from checker_cad.mesh import QuadMesh
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    work = Path(tempfile.mkdtemp(prefix="gallery_fig08_"))
    write_obj(work / "cap.obj", QuadMesh(*cap_grid(n)))
    a = input_preview(work / "cap.obj", work / "input.png", "sphere-cap grid, input")
    r = optimize_mesh(work / "cap.obj", work / "b", planar=True, ratios="1", max_iter=max_iter,
                      preview=True)
    b = r.to_json()
    pics = [(work / "input.png", f"(a) input control mesh: max |cos| {a['max_abs_cos']:.2f}"),
            (work / "b" / "preview.png", (f"(b) squares, planar white: "
             f"{'converged' if r.success else 'NOT converged'}, max |cos| {b['max_abs_cos']:.1e},"
             f" ratio error {b['max_ratio_error']:.1e}, planarity {b['max_planarity']:.1e}"))]
    panels(png, pics, "Fig. 8: a discrete isothermic pattern (black squares, planar white faces)",
           ncols=2)
    return {"png": Path(png), "success": r.success, "max_planarity": b["max_planarity"]}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

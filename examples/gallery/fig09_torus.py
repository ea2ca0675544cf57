"""Fig. 9: a torus with elongated quads, optimised for orthogonal diagonals by LM and by the
extension (Laplacian-preconditioned, ``--method sobolev``): iterations, time, smoothness.

    python examples/gallery/fig09_torus.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, input_preview, panels

PNG = DOCS / "fig09_torus.png"


def elongated_torus(n_big: int = 40, n_small: int = 10, R: float = 3.0, r: float = 1.0,
                    twist: float = 0.5):
    """A torus grid whose quads are long around the big circle and sheared by ``twist`` (so the
    diagonals start far from orthogonal): ``(V (n_big n_small, 3), F (n_big n_small, 4))``."""
    import numpy as np

    i, j = np.meshgrid(np.arange(n_big), np.arange(n_small), indexing="ij")
    t = 2 * np.pi * i / n_big
    s = 2 * np.pi * (j + twist * i) / n_small
    V = np.stack([(R + r * np.cos(s)) * np.cos(t), (R + r * np.cos(s)) * np.sin(t), r * np.sin(s)],
                 axis=-1).reshape(-1, 3)
    idx = np.arange(n_big * n_small).reshape(n_big, n_small)
    F = np.stack([idx, np.roll(idx, -1, 0), np.roll(np.roll(idx, -1, 0), -1, 1), np.roll(idx, -1, 1)],
                 axis=-1).reshape(-1, 4)
    return V, F


def run(png: str | Path = PNG, *, max_iter: int = 100) -> dict:
    """(a) the input, (b) LM, (c) the extension -> their figures."""
    from checker_cad.io import write_obj
    from checker_cad.mesh import QuadMesh
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    work = Path(tempfile.mkdtemp(prefix="gallery_fig09_"))
    write_obj(work / "torus.obj", QuadMesh(*elongated_torus()))
    a = input_preview(work / "torus.obj", work / "input.png", "torus, input")
    pics = [(work / "input.png", f"(a) input: max |cos| {a['max_abs_cos']:.2f}")]
    figures = {}
    for tag, method in (("b", "lm"), ("c", "sobolev")):
        # reference="surface": no automatic retry with the other method (the comparison)
        r = optimize_mesh(work / "torus.obj", work / tag, method=method, max_iter=max_iter,
                          reference="surface", preview=True)
        d = r.to_json()
        figures[method] = {"success": r.success, "iterations": d["iterations"],
                           "wall_s": d["wall_s_total"], "max_abs_cos": d["max_abs_cos"]}
        pics.append((work / tag / "preview.png",
                     (f"({tag}) {method}: {d['iterations']} iterations, {d['wall_s_total']:.2f} s, "
                     f"max |cos| {d['max_abs_cos']:.1e}")))
    panels(png, pics, "Fig. 9: elongated torus, LM against the extension")
    return {"png": Path(png), "runs": figures}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

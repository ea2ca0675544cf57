"""Fig. 23: black rectangles with planar white faces: (a) all squares on a hyperbolic
paraboloid roof, (b) free rectangles on it, (c) three prescribed ratios 1, sqrt 2, sqrt 3 at
random with planar white faces (``optimize --planar --ratios random:...``).

    python examples/gallery/fig23_planar.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, example, panels

PNG = DOCS / "fig23_planar.png"


def _caption(tag: str, what: str, report: dict) -> str:
    return (f"({tag}) {what}: {'converged' if report.get('success') else 'NOT converged'}, "
            f"max |cos| {report['max_abs_cos']:.1e}, planarity {report['max_planarity']:.1e}")


def run(png: str | Path = PNG, *, edge_length: float = 800.0, max_iter: int = 150) -> dict:
    """The three panels -> their reports' figures."""
    from checker_cad.pipeline import checkerboard, save
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    roof = example("cad_hypar_planar")["make_hypar"]()
    work = Path(tempfile.mkdtemp(prefix="gallery_fig23_"))
    pics, figures = [], {}
    for tag, what, ratio in (("a", "squares", 1.0), ("b", "free rectangles", None)):
        res = checkerboard(roof, edge_length=edge_length, planar=True, ratio=ratio,
                           max_iter=max_iter)
        rep = save(res, work / tag, kit=False, title=f"hypar, planar white faces, {what}")
        d = rep.to_json()
        d["success"] = bool(res.success)
        figures[tag] = d
        pics.append((work / tag / "preview.png", _caption(tag, what, d)))
    r = optimize_mesh(work / "b" / "control.obj", work / "c", planar=True,
                      ratios="random:1,1.414,1.732:0", max_iter=max_iter, preview=True)
    d = r.to_json()
    figures["c"] = d
    pics.append((work / "c" / "preview.png", _caption("c", "ratios 1, 1.414, 1.732", d)))
    panels(png, pics, "Fig. 23: black rectangles and planar white faces")
    return {"png": Path(png), "success": {k: bool(v.get("success")) for k, v in figures.items()}}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

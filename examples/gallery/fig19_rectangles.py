"""Fig. 19: 2D patterns with arbitrary rectangles. A rhombic tiling (three rectangle kinds) is the
control mesh; every black rectangle then gets its own aspect ratio, drawn at random from
1, sqrt 2 and sqrt 3 (``checker-cad optimize --ratios random:...``), and the free boundary
changes shape with it.

    python examples/gallery/fig19_rectangles.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, panels

PNG = DOCS / "fig19_rectangles.png"


def run(png: str | Path = PNG, *, shape: str = "12gon:2", seeds: tuple[int, ...] = (0, 1)) -> dict:
    """Tile ``shape``, then optimise its control mesh for random ratios (one run per seed)."""
    from checker_cad.pipeline.optimize_mesh import optimize_mesh
    from checker_cad.pipeline.tile import tile_to_folder

    work = Path(tempfile.mkdtemp(prefix="gallery_fig19_"))
    tile_to_folder(work / "tiling", shape=shape, time_limit=20)
    pics = [(work / "tiling" / "pattern.png", f"(a) the tiling of {shape}: three kinds")]
    figures = {}
    for k, seed in enumerate(seeds):
        out = work / f"ratios_{seed}"
        r = optimize_mesh(work / "tiling" / "control.obj", out,
                          ratios=f"random:1,1.414,1.732:{seed}", boundary="free", preview=True)
        d = r.to_json()
        figures[seed] = {"success": r.success, "max_abs_cos": d["max_abs_cos"],
                         "max_ratio_error": d["max_ratio_error"]}
        pics.append((out / "preview.png", (f"({'bcd'[k]}) ratios 1, 1.414, 1.732 at random (seed "
                     f"{seed}): max |cos| {d['max_abs_cos']:.1e}, ratio error "
                     f"{d['max_ratio_error']:.1e}")))
    panels(png, pics, "Fig. 19: arbitrary rectangles from one rhombic control mesh")
    return {"png": Path(png), "runs": figures}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

"""Fig. 14: symmetric patterns on a 12-gon: mirror, two mirrors, 3-fold, and 4-fold rotation in
the fractured and the smooth style (the symmetries imposed exactly by the tiler).

    python examples/gallery/fig14_symmetric.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, example, panels

PNG = DOCS / "fig14_symmetric.png"


def run(png: str | Path = PNG, *, side: int = 4, time_limit: float = 20.0) -> dict:
    """examples/tiling_fig14.py's five designs on a 12-gon of ``side`` -> their figures."""
    fig14 = example("tiling_fig14")
    work = Path(tempfile.mkdtemp(prefix="gallery_fig14_"))
    results = fig14["run"](work, side=side, time_limit=time_limit)  # checks each symmetry
    pics = [(work / name / "pattern.png",
             (f"({name[0]}) {sym}{'' if style is None else ', ' + style}: {results[name].stats.tiles}"
             f" tiles, {results[name].stats.smooth_pairs} smooth pairs"))
            for name, sym, style in fig14["SET"]]
    panels(png, pics, f"Fig. 14: symmetric patterns on a 12-gon of side {side}")
    return {"png": Path(png), "designs": len(results)}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

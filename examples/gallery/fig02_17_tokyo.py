"""Figs. 2 and 17: the Tokyo 2020 emblem (a ring of 45 rectangles of three kinds) and variants
of it with the emblem's true 3-fold rotational symmetry, imposed exactly by the tiler.

    python examples/gallery/fig02_17_tokyo.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, example, panels

PNG = DOCS / "fig02_17_tokyo.png"


def run(png: str | Path = PNG, *, variants: int = 3, time_limit: float = 20.0) -> dict:
    """The emblem and ``variants`` distinct rot3 tilings of the ring -> their figures."""
    from checker_cad.pipeline.tile import write_outputs
    from checker_cad.tiling import TilingParams, resolve_symmetry
    from checker_cad.tiling.solve import tile_solutions

    tokyo = example("tiling_tokyo")
    ring = tokyo["tokyo_ring"]()
    work = Path(tempfile.mkdtemp(prefix="gallery_tokyo_"))
    emblem = tokyo["run"](work / "emblem")
    pics = [(work / "emblem" / "pattern.png",
             (f"(a) emblem: {len(emblem.pattern().black)} rectangles, "
             f"{tokyo['rectangle_kinds'](emblem)} kinds"))]
    sols = tile_solutions(ring, variants, symmetry="rot3",
                          params=TilingParams(time_limit=time_limit, seed=1))
    isos = resolve_symmetry(ring, "rot3")
    for k, r in enumerate(sols, start=1):
        assert all(r.symmetric_under(iso) for iso in isos)  # exactly 3-fold
        write_outputs(r, work / f"rot3_{k}", solution=k)
        pics.append((work / f"rot3_{k}" / "pattern.png",
                     (f"({'bcd'[k - 1]}) rot3 variant {k}: {tokyo['rectangle_kinds'](r)} kinds, "
                     f"{r.stats.status}")))
    panels(png, pics, "Figs. 2, 17: the Tokyo 2020 ring and its 3-fold symmetric variants",
           ncols=2)
    return {"png": Path(png), "variants": len(sols), "rectangles": len(emblem.pattern().black)}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

"""Figs. 21-22: 2D patterns lifted to a sphere cap and to a hyperbolic paraboloid; every
rectangle keeps its type's aspect ratio, its size is free (examples/cad_lifted_pattern.py).

    python examples/gallery/fig21_22_lifts.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, example, panels

PNG = DOCS / "fig21_22_lifts.png"


def run(png: str | Path = PNG, *, n_u: int = 12, n_v: int = 8) -> dict:
    """Lift the rhombic grid (and the 12-gon tiling) -> their figures."""
    lifted = example("cad_lifted_pattern")
    work = Path(tempfile.mkdtemp(prefix="gallery_lift_"))
    results = lifted["run"](work, n_u=n_u, n_v=n_v)
    pics = [(work / name / "preview.png",
             (f"{name}: ratio error {res.max_ratio_error:.1e}, distance "
             f"{res.max_distance_rel:.1e} x bbox"))
            for name, res in results.items()]
    panels(png, pics, "Figs. 21-22: patterns lifted to a sphere cap and a hyperbolic paraboloid")
    return {"png": Path(png), "lifts": {n: float(r.max_ratio_error) for n, r in results.items()}}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

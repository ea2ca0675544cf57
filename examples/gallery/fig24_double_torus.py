"""Fig. 24: a double torus's change of shape when its black parallelograms are made squares.

Not reproduced yet: the project has no genus-2 quad control mesh (no double-torus generator,
and no example mesh of one). With such a mesh the figure is
``checker-cad optimize double_torus.obj --ratios 1 --reference positions``, and its drift
figure measures the change of shape. This script writes a card saying so, rather than a fake.

    python examples/gallery/fig24_double_torus.py [PNG]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, not_landed

PNG = DOCS / "fig24_double_torus.png"

REASON = ("the project has no genus-2 (double torus) quad control mesh yet; with one, "
          "`checker-cad optimize MESH --ratios 1` shows the shape change")


def run(png: str | Path = PNG) -> dict:
    not_landed(png, "Fig. 24: double torus, shape change due to topology", REASON)
    return {"png": Path(png), "landed": False, "reason": REASON}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

"""Shared by the gallery scripts: where the PNGs go, panels of pictures with captions, and the
honest placeholder of a figure whose feature has not landed."""

from __future__ import annotations

import math
import runpy
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
EXAMPLES = HERE.parent
#: the committed pictures (docs/gallery/NAME.png)
DOCS = EXAMPLES.parent / "docs" / "gallery"


def example(name: str) -> dict[str, Any]:
    """The namespace of ``examples/NAME.py`` (its ``run`` and helpers), without running it."""
    return runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="checker_cad_gallery")


def panels(png: str | Path, pictures: Sequence[tuple[Path | None, str]], title: str,
           *, ncols: int | None = None) -> Path:
    """A row-major grid of ``(picture, caption)`` (a missing picture shows its caption only),
    written atomically to ``png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from checker_cad.io.atomic import atomic_path

    n = len(pictures)
    ncols = ncols or min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 4.0 * nrows + 0.6), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (pic, caption) in zip(axes.ravel(), pictures):
        if pic is not None and Path(pic).is_file():
            ax.imshow(mpimg.imread(str(pic)))
        ax.set_title(textwrap.fill(caption, 52), fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return Path(png)


def not_landed(png: str | Path, title: str, reason: str) -> Path:
    """A plain card saying which figure this is and why it is not reproduced (yet)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checker_cad.io.atomic import atomic_path

    fig, ax = plt.subplots(figsize=(6, 2.4))
    ax.axis("off")
    ax.text(0.5, 0.72, title, ha="center", va="center", fontsize=11, weight="bold")
    ax.text(0.5, 0.35, "NOT REPRODUCED YET: " + reason, ha="center", va="center", fontsize=8,
            wrap=True)
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return Path(png)


def parquet_rows(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()


def input_preview(obj: str | Path, png: str | Path, title: str) -> dict[str, Any]:
    """The preview of a control mesh as it is (its pattern before any optimisation) and the
    largest |cos| of its diagonal angles."""
    import numpy as np

    from checker_cad.io import read_obj
    from checker_cad.mesh import checkerboard_pattern
    from checker_cad.render import render_preview

    mesh = read_obj(obj)
    Q = mesh.V[mesh.F]
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    cos = np.abs((d1 * d2).sum(1)) / (np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))
    render_preview(png, checkerboard_pattern(mesh), control=mesh, title=title)
    return {"max_abs_cos": float(cos.max())}

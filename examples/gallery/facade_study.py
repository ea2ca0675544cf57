"""A real facade study: the gable facade of examples/data/facade.dxf (two windows as holes)
tiled for every combination of lambda and style, on a local Dask cluster, with
``checker-cad study``'s spec (this file's SPEC); the picture is its contact sheet.

    python examples/gallery/facade_study.py [PNG]
    checker-cad study examples/gallery/facade_study.toml --out facade_study   # the same
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, HERE, parquet_rows  # noqa: E402

PNG = DOCS / "facade_study.png"
SPEC = HERE / "facade_study.toml"


def run(png: str | Path = PNG, *, workers: int = 2) -> dict:
    """Run the study in a temporary folder and copy its contact sheet to ``png``."""
    from checker_cad.cli.study import load_spec
    from checker_cad.io.atomic import atomic_path
    from checker_cad.pipeline.study import run_study

    out = Path(tempfile.mkdtemp(prefix="gallery_facade_study_"))
    report = run_study(load_spec(SPEC), out=out, workers=workers)
    rows = parquet_rows(out / "results.parquet")
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(png) as tmp:
        shutil.copyfile(out / "contact_sheet.png", tmp)
    return {"png": Path(png), "out": out, "counts": report.counts, "rows": len(rows)}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))

"""A real facade study: the built-in doubly curved facade (``checker-cad demo``: pattern and
panel kit) for every combination of control-mesh density and lambda, on a local Dask cluster,
from ``facade_study.toml`` (the spec ``checker-cad study`` reads); the picture is its contact
sheet.

    python examples/gallery/facade_study.py [PNG]
    checker-cad study examples/gallery/facade_study.toml --out facade_study   # the same
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, HERE, parquet_rows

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

"""``tile_to_folder`` on a curved outline drawn here (an SVG of a Fourier-series blob): the
written ``tiling.json`` is re-read with plain json and checked as an exact cover with
integer arithmetic (slices at every vertex, exact area in Z[sqrt3]); issue 16."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np

from tests.tiling.test_cover_dfs import fourier_blob
from tests.tiling.test_front import assert_exact_cover


def _svg(path, pts: np.ndarray) -> None:
    P = 100.0 * pts
    d = "M " + " L ".join(f"{x:.3f},{-y:.3f}" for x, y in P) + " Z"
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="-200 -200 400 400">'
                    f'<path d="{d}"/></svg>')


def test_tile_to_folder_on_a_curved_svg_outline(tmp_path):
    from checker_cad.pipeline.tile import tile_to_folder

    svg = tmp_path / "blob.svg"
    _svg(svg, fourier_blob(4))
    rep = tile_to_folder(tmp_path / "out", outline=svg, outline_size=32, triangles=True,
                         time_limit=30, workers=1)
    data = json.loads((tmp_path / "out" / "tiling.json").read_text())
    b = SimpleNamespace(dirs=tuple(data["boundary"]), holes=())
    res = SimpleNamespace(vertices4d=np.asarray(data["vertices4d"], dtype=np.int64),
                          tiles=[t["vertices"] for t in data["tiles"]])
    assert_exact_cover(b, res)
    st = data["stats"]
    assert st["triangles"] == sum(t["kind"] == "triangle" for t in data["tiles"])
    assert st["triangles"] >= st["lower_bound"] >= 0
    assert rep.results[0].stats.tiles == len(data["tiles"])

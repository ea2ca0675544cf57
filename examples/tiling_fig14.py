"""The paper's Fig. 14 symmetric set, on a 12-gon of side 4 (240 rhombi).

(a) left-right reflective symmetry, (b) left-right and up-down symmetries, (c) three-way
rotational symmetry, (d) and (e) four-way rotational symmetry with the fractured and the
smooth style. Every symmetry is imposed exactly as ``T_x = T_R(x)`` on the lattice: the
90 degree ones act on P^2, the 120 degree one on the 4D placement space - no advancing
front is needed (paper 5.2 a, type 2). Each result is checked to map onto itself.

Run::

    python examples/tiling_fig14.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/tiling_fig14 beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("tiling_fig14", globals().get("__file__"))

SET = (
    ("a_mirror_lr", "mirror-y", None),
    ("b_mirror_lr_ud", "mirror-y,mirror-x", None),
    ("c_rot3", "rot3", None),
    ("d_rot4_fractured", "rot4", "fractured"),
    ("e_rot4_smooth", "rot4", "smooth"),
)


def run(out_dir: str | Path = OUT, *, side: int = 4, time_limit: float = 20.0):
    """Tile the five designs and write each into ``out_dir/<name>``; return the results."""
    from checker_cad.pipeline.tile import write_outputs
    from checker_cad.tiling import TilingParams, resolve_symmetry, shape_boundary, tile

    b = shape_boundary(f"12gon:{side}")
    out = Path(out_dir)
    results = {}
    for name, sym, style in SET:
        r = tile(b, symmetry=sym, style=style, params=TilingParams(time_limit=time_limit))
        assert all(r.symmetric_under(iso) for iso in resolve_symmetry(b, sym))
        write_outputs(r, out / name)
        results[name] = r
        print(f"{name}: {r.stats.tiles} tiles, {r.stats.smooth_pairs} smooth pairs, "
              f"{r.stats.method} [{r.stats.space}] {r.stats.solve_s:.1f} s")
    return results


def show(results: dict, out_dir: str | Path = OUT) -> None:
    """Show each design's pattern as black and white faces, side by side, in CQ-editor or
    ocp_vscode; else say where the files are."""
    from checker_cad.cad import show as show_result

    x = 0.0
    for name, result in results.items():
        P = result.pattern().vertices
        show_result(result, name=name, out_dir=Path(out_dir) / name, offset=(x - P[:, 0].min(), 0.0, 0.0))
        x += 1.2 * float(P[:, 0].max() - P[:, 0].min())


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    show(run(out), out)

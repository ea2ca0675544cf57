"""A facade outline from a DXF drawing -> admissible boundary -> rhombic tiling -> DXF pattern.

The facade (in millimetres) is a 9 m wide gable wall (eaves at 4.2 m, a 45-degree roof up
to the ridge at 8.7 m) with a recessed entrance, drawn as one closed LWPOLYLINE, and two
windows (closed LWPOLYLINEs inside it) that become holes. ``examples/data/facade.dxf``
is written by :func:`make_facade_dxf` when it is missing (it is also committed).

The outline is approximated by an admissible boundary with one lattice edge = 600 mm (the
panel module). A balanced approximation (every direction as often as its opposite) is tried
with the three rhombi first; if it does not tile, the most faithful approximation is tiled
with triangles allowed (and minimised: each triangle is a spot without a black panel). The
checkerboard pattern is written back in millimetres on the drawing's coordinates
(``pattern.dxf``), plus SVG and PNG previews.

Run::

    python examples/tiling_facade_dxf.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/tiling_facade_dxf beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("tiling_facade_dxf", globals().get("__file__"))

HERE = Path(__file__).resolve().parent
DXF = HERE / "data" / "facade.dxf"


def make_facade_dxf(path: Path = DXF) -> Path:
    """Write the example facade outline (mm) as a closed LWPOLYLINE with an arched top."""
    import ezdxf

    from checker_cad.io.atomic import atomic_path

    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4  # millimetres
    msp = doc.modelspace()
    # (x, y, start width, end width, bulge): a gable wall with a 45-degree roof and a recessed
    # entrance
    pts = [
        (0, 0, 0, 0, 0),
        (3600, 0, 0, 0, 0),
        (3600, 1200, 0, 0, 0),  # recessed entrance, 1.8 m wide and 1.2 m deep
        (5400, 1200, 0, 0, 0),
        (5400, 0, 0, 0, 0),
        (9000, 0, 0, 0, 0),
        (9000, 4200, 0, 0, 0),  # eaves
        (4500, 8700, 0, 0, 0),  # ridge
        (0, 4200, 0, 0, 0),
    ]
    msp.add_lwpolyline(pts, format="xyseb", close=True, dxfattribs={"layer": "FACADE"})
    # two upper-floor windows (1.2 m x 1.8 m): holes of the tiling
    for x0 in (1200, 6600):
        msp.add_lwpolyline([(x0, 1800), (x0 + 1200, 1800), (x0 + 1200, 3600), (x0, 3600)],
                           close=True, dxfattribs={"layer": "WINDOWS"})
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    return path


def run(out_dir: str | Path = OUT, *, module_mm: float = 600.0,
        time_limit: float = 90.0) -> dict:
    """Run the example; returns a summary dict (also printed)."""
    from checker_cad.io.pattern2d import write_pattern_dxf, write_pattern_svg
    from checker_cad.render.pattern2d import render_pattern_png
    from checker_cad.tiling import TilingParams, tile
    from checker_cad.tiling.boundary import format_dirs
    from checker_cad.tiling.outline import fit_outline

    from checker_cad.errors import TilingInfeasibleError, TilingTimeoutError

    if not DXF.exists():
        make_facade_dxf()
    out = Path(out_dir)
    params = TilingParams(time_limit=time_limit, seed=0, workers=2)
    quick = TilingParams(time_limit=min(20.0, time_limit), seed=0, workers=2)
    # 1) a balanced outline (each direction as often as its opposite) with rhombi only: three
    #    rectangle kinds, if the zigzags that balance it still admit a rhombus tiling;
    # 2) otherwise the most faithful outline, with triangles allowed (and minimised).
    result = None
    for spread in (False, True):  # corrections where cheapest, then spread along the loop
        fit = fit_outline(DXF, edge_length=module_mm, balanced=True, spread=spread)
        print(f"balanced outline{' (spread)' if spread else ''}: {fit.message}")
        try:
            if fit.balanced:
                result = tile(fit.boundary, params=quick)
                break
        except (TilingInfeasibleError, TilingTimeoutError) as err:
            print(f"  rhombi only: {err}")
    if result is None:
        fit = fit_outline(DXF, edge_length=module_mm)
        print(f"faithful outline: {fit.message}")
        result = tile(fit.boundary, triangles=True, params=params)
    b = fit.boundary
    print(f"boundary: {format_dirs(b.dirs)}")
    s = result.stats
    print(f"tiling: {s.tiles} tiles, {s.triangles} triangles, status {s.status}, {s.solve_s:.2f} s")
    if s.triangles:
        from checker_cad.mesh import QuadMesh, checkerboard_pattern

        from checker_cad.tiling.geometry2d import split_pinched_vertices

        V, F, _ = result.control_mesh()  # without the triangles: pinched vertices possible
        pattern = checkerboard_pattern(QuadMesh(*split_pinched_vertices(V, F)), 0.5)
    else:
        pattern = result.pattern(0.5)
    tiles = [result.vertices[t] for t in result.tiles]
    # back to millimetres on the drawing
    write_pattern_dxf(out / "pattern.dxf", pattern, tiles=tiles, boundary=b,
                      scale=1.0 / fit.scale, offset=fit.origin)
    write_pattern_svg(out / "pattern.svg", pattern, tiles=tiles, boundary=b)
    render_pattern_png(out / "pattern.png", pattern, tiles=tiles, boundary=b,
                       title=f"gable facade 9 m wide, module {module_mm:g} mm: {pattern.n_black} black panels")
    summary = {
        "edges": b.n_edges,
        "hausdorff_mm": fit.hausdorff,
        "tiles": s.tiles,
        "triangles": s.triangles,
        "black": pattern.n_black,
        "status": s.status,
        "out": str(out),
    }
    print(summary)
    summary["pattern"] = pattern  # for show(): the pattern's faces
    return summary


def show(result, out_dir: str | Path = OUT):
    """Show the pattern as black and white faces in CQ-editor or ocp_vscode, else say where."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="gable facade", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    show(run(out), out)

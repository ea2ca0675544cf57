"""A turtle-shaped boundary built by a series of editing operations (paper Fig. 27, Eq. 12).

Start from a convex shell (the best admissible approximation of an ellipse, a zonogon), then
replace stretches of it with convex runs of a signed magnitude: a round head (magnitude 4,
"circular": every direction of the run used), four flippers (magnitude 3), and a pointed
tail (magnitude 2). Every edit keeps the boundary admissible -- closed exactly, simple and
counter-clockwise -- which is re-checked after each step. Edits keep the 4D closure but not
the balance of opposite directions, so the turtle is tiled with triangles allowed (their
number minimised; each one is a white spot without a black rectangle) and written as pattern
SVG / PNG / DXF, plus ``construction.png`` showing the boundary after each edit.

Run::

    python examples/tiling_turtle.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from checker_cad.cad.viewers import example_out_dir

#: where the files go: examples/out/tiling_turtle beside this script (gitignored), or $CHECKER_CAD_OUT
OUT = example_out_dir("tiling_turtle", globals().get("__file__"))

#: (name, start, stop, magnitude, circular): half-edge ranges of the initial shell. They are
#: applied from the last to the first, so that the indices of the others stay valid.
EDITS = [
    ("head", 16, 19, 4, True),
    ("front left flipper", 21, 23, 3, False),
    ("front right flipper", 11, 13, 3, False),
    ("back left flipper", 29, 31, 3, False),
    ("back right flipper", 3, 5, 3, False),
    ("tail", 0, 0, 2, False),
]


def turtle_boundary(verbose: bool = True):
    """The turtle boundary: ``ellipse(5, 6)`` edited by :data:`EDITS`.

    Returns
    -------
    boundary : Boundary
    history : list of (name, Boundary)
        The boundary after each edit (for drawing the construction like Fig. 27).
    """
    from checker_cad.tiling.boundary import format_dirs
    from checker_cad.tiling.edit import edit_boundary
    from checker_cad.tiling.shapes import ellipse

    b = ellipse(5, 6)
    history = [("shell", b)]
    if verbose:
        print(f"shell: {b.n_edges} edges  {format_dirs(b.dirs)}")
    for name, start, stop, magnitude, circular in sorted(EDITS, key=lambda e: -e[1]):
        b = edit_boundary(b, start, stop, magnitude, circular=circular)
        history.append((name, b))
        if verbose:
            p, q = b.twice_area()
            print(f"{name:20s} {start:2d}..{stop:2d} x{magnitude:+d}{' circular' if circular else ''}: "
                  f"{b.n_edges} edges, 2*area = {p} + {q}*sqrt3")
    return b, history


def draw_history(path: str | Path, history) -> Path:
    """A strip of small drawings of the boundary after each edit (PNG, atomic)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from checker_cad.io.atomic import atomic_path

    fig = Figure(figsize=(2.2 * len(history), 2.6), dpi=120)
    FigureCanvasAgg(fig)
    for i, (name, b) in enumerate(history):
        ax = fig.add_subplot(1, len(history), i + 1)
        xy = b.vertices_xy()
        ax.fill(xy[:, 0], xy[:, 1], facecolor="#e9e4d8", edgecolor="#1d3557", linewidth=1.0)
        ax.set_title(name, fontsize=8)
        ax.set_aspect("equal")
        ax.set_axis_off()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)


def run(out_dir: str | Path = OUT, *, time_limit: float = 120.0) -> dict:
    """Build, tile and write the turtle; returns a summary dict (also printed)."""
    from checker_cad.errors import TilingInfeasibleError, TilingTimeoutError
    from checker_cad.io.pattern2d import write_pattern_dxf, write_pattern_svg
    from checker_cad.render.pattern2d import render_pattern_png
    from checker_cad.tiling import TilingParams, tile

    out = Path(out_dir)
    b, history = turtle_boundary()
    draw_history(out / "construction.png", history)
    params = TilingParams(time_limit=time_limit, seed=0, workers=2)
    result = None
    if b.is_balanced():  # otherwise no tiling with rhombi only exists
        try:
            quick = TilingParams(time_limit=min(30.0, time_limit), seed=0, workers=2)
            result = tile(b, params=quick)
        except (TilingInfeasibleError, TilingTimeoutError) as err:
            print(f"rhombi only: {err}")
    else:
        print("the edited boundary is not balanced (each direction as often as its opposite): "
              "a rhombus tiling needs triangles")
    if result is None:
        result = tile(b, triangles=True, params=params)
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
    write_pattern_svg(out / "pattern.svg", pattern, tiles=tiles, boundary=b)
    write_pattern_dxf(out / "pattern.dxf", pattern, tiles=tiles, boundary=b)
    render_pattern_png(out / "pattern.png", pattern, boundary=b,
                       title=f"turtle: {pattern.n_black} black rectangles")
    summary = {"edges": b.n_edges, "tiles": s.tiles, "triangles": s.triangles,
               "black": pattern.n_black, "status": s.status, "out": str(out)}
    print(summary)
    summary["pattern"] = pattern  # for show(): the pattern's faces
    return summary


def show(result, out_dir: str | Path = OUT):
    """Show the pattern as black and white faces in CQ-editor or ocp_vscode, else say where."""
    from checker_cad.cad import show as show_result

    return show_result(result, name="turtle", out_dir=out_dir)


if __name__ in ("__main__", "__cq_main__") or "show_object" in globals():
    out = sys.argv[1] if len(sys.argv) > 1 and __name__ == "__main__" else OUT
    show(run(out), out)

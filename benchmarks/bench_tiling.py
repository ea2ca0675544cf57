"""Benchmark of the rhombic tiler, a table like the paper's Table 1.

Run ``python benchmarks/bench_tiling.py [--quick] [--markdown]``. Every row is verified
with the exact cover check. Columns: placements (model variables), tiles, triangles,
status, method (``constructive``: de Bruijn zonogon tiling, proven optimal by its 0
triangles; ``cp-sat``: the model alone; ``+hint``/``+lns``: warm-started / improved by
large-neighbourhood search), smooth pairs and wall time (enumeration + model + search).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from checker_cad.errors import TilingError
from checker_cad.tiling.boundary import Boundary
from checker_cad.tiling.model import TilingParams
from checker_cad.tiling.shapes import shape_boundary
from checker_cad.tiling.solve import tile

TOKYO_HOLE = "1,0,2,1:5,4,3,2,1,0,11,10,9,8,7,6"
NOTCH = Boundary("0x8,3x5,6x2,9x2,6x2,3x2,6x4,9x5", ("4,0,2,0:3x1,0x1,9x1,6x1",))


def cases(quick: bool):
    cold = lambda t: TilingParams(time_limit=t, warm_start=False)
    warm = lambda t: TilingParams(time_limit=t)
    q = quick
    rows = []
    for n in (2, 3, 4, 6, 8, 16) + (() if q else (24,)):
        rows.append((f"12-gon side {n}", shape_boundary(f"12gon:{n}"), {}, warm(60)))
    for n in (2, 3, 4) + (() if q else (6,)):
        rows.append((f"12-gon side {n}, CP-SAT only", shape_boundary(f"12gon:{n}"), {}, cold(10 if q else 60)))
    rows.append(("12-gon side 4, triangles, CP-SAT only", shape_boundary("12gon:4"), {"triangles": True}, cold(10 if q else 60)))
    rows.append(("12-gon side 4, rot4, triangles", shape_boundary("12gon:4"), {"symmetry": "rot4", "triangles": True}, warm(60)))
    rows.append(("12-gon side 4, rot4, triangles, CP-SAT only", shape_boundary("12gon:4"), {"symmetry": "rot4", "triangles": True}, cold(10 if q else 60)))
    rows.append(("12-gon side 4, rot3 (4D)", shape_boundary("12gon:4"), {"symmetry": "rot3"}, warm(60)))
    rows.append(("12-gon side 3, rot3 (4D), CP-SAT only", shape_boundary("12gon:3"), {"symmetry": "rot3"}, cold(30 if q else 60)))
    rows.append(("12-gon side 4, rot3 (4D), CP-SAT only", shape_boundary("12gon:4"), {"symmetry": "rot3"}, cold(10 if q else 60)))
    rows.append(("12-gon side 2, rot12, CP-SAT only", shape_boundary("12gon:2"), {"symmetry": "rot12"}, cold(30)))
    rows.append(("12-gon side 8, rot6", shape_boundary("12gon:8"), {"symmetry": "rot6"}, warm(60)))
    rows.append(("12-gon side 4, smooth", shape_boundary("12gon:4"), {"style": "smooth"}, warm(5 if q else 30)))
    rows.append(("12-gon side 4, fractured", shape_boundary("12gon:4"), {"style": "fractured"}, warm(5 if q else 30)))
    rows.append(("12-gon side 4, rot4, smooth", shape_boundary("12gon:4"), {"symmetry": "rot4", "style": "smooth"}, warm(5 if q else 30)))
    rows.append(("12-gon side 8, smooth (LNS)", shape_boundary("12gon:8"), {"style": "smooth"}, warm(10 if q else 30)))
    rows.append(("12-gon side 16, smooth (LNS)", shape_boundary("12gon:16"), {"style": "smooth"}, warm(15 if q else 100)))
    for n in (4, 8) + (() if q else (24,)):
        rows.append((f"hexagon side {n}", shape_boundary(f"hexagon:{n}"), {}, warm(60)))
    rows.append(("hexagon side 4, CP-SAT only", shape_boundary("hexagon:4"), {}, cold(30)))
    rows.append(("triangle side 4, triangles (min 4)", shape_boundary("triangle:4"), {"triangles": True}, cold(30)))
    rows.append(("Tokyo ring (12-gon 2 minus 12-gon 1)", Boundary(shape_boundary("12gon:2").dirs, (TOKYO_HOLE,)), {}, cold(30)))
    rows.append(("notched rectangle with hole, triangles", NOTCH, {"triangles": True}, cold(30)))
    try:  # outline fitting and boundary editing belong to the boundary layer
        from checker_cad.tiling.outline import fit_outline

        facade = fit_outline(Path(__file__).resolve().parents[1] / "examples" / "data" / "facade.dxf",
                             edge_length=600.0).boundary
        rows.append(("facade DXF outline, 2 holes, triangles", facade, {"triangles": True}, warm(60)))
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
        from tiling_turtle import turtle_boundary

        rows.append(("turtle (edited boundary), triangles", turtle_boundary(verbose=False)[0],
                     {"triangles": True}, warm(60)))
    except Exception as err:  # pragma: no cover - reported, not fatal
        print(f"(outline/turtle cases skipped: {err})")
    rows += outline_cases(quick)
    return rows


#: the paper's Table 1 (Gurobi, 16 cores) for the sizes the outline rows mimic
PAPER = {"Fig. 18(a)": "211 tiles, 5.9 s", "Fig. 17(c)": "180 tiles, 49.6 s",
         "Fig. 21(b)": "1,068 tiles, 53.5 s"}


def outline_cases(quick: bool):
    """Outlines for issue 16 (non-zonogon, non-convex, with holes) at several sizes, next to the
    paper's Table 1 sizes: the shipped SVG outlines (curved blob with a hole, letter, facade
    with three windows) fitted at 40 / 80 / 120 edges, and lattice facades up to 3,384 tiles."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from checker_cad.tiling.outline import fit_outline
    from tests.tiling.test_front import blob_with_hole, facade, letter

    svg = Path(__file__).resolve().parents[1] / "examples" / "data" / "outlines"
    p = lambda s: TilingParams(time_limit=s, workers=2)
    tri = {"triangles": True}
    rows = [
        ("letter F, outline 40, triangles", letter(40), tri, p(10)),
        ("blob 6x4 with a hole, triangles", blob_with_hole(6, 4), tri, p(10)),
        ("facade 14x8, 3 windows, triangles", facade(1), tri, p(10)),
        ("facade 28x16, 3 windows (~Fig. 18(a) size)", facade(2), tri, p(10)),
    ]
    sizes = (40, 80) if quick else (40, 80, 120)
    for name in ("blob_hole", "letter", "facade"):
        for n in sizes:
            try:
                b = fit_outline(svg / f"{name}.svg", size=n).boundary
            except TilingError as err:
                print(f"({name}.svg at {n} edges skipped: {err})")
                continue
            rows.append((f"{name}.svg, outline {n}, triangles", b, tri, p(10 if n <= 40 else 30)))
    if not quick:
        rows += [
            ("facade 42x24, 3 windows (~Fig. 21(b) size)", facade(3), tri, p(30)),
            ("facade 84x48, 3 windows (3,000+ tiles)", facade(6), tri, p(30)),
            ("blob 10x7 with a hole, triangles", blob_with_hole(10, 7), tri, p(30)),
        ]
    return rows


def issue16_cases():
    """Curved outlines for issue 16 item 1: Fourier-series blobs (no hole) at 40-240 edges
    (180: ~3,000 tiles), the shipped blob with a hole at 40-240 edges, the letter at 120;
    30 s per run, CP-SAT 2 workers."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from checker_cad.tiling.outline import fit_outline
    from tests.tiling.test_cover_dfs import fourier_blob

    svg = Path(__file__).resolve().parents[1] / "examples" / "data" / "outlines"
    p = TilingParams(time_limit=30, workers=2)
    tri = {"triangles": True}
    rows = [(f"Fourier blob, outline {n}", fit_outline(fourier_blob(0), size=n).boundary, tri, p)
            for n in (40, 48, 80, 100, 120, 160, 180, 240)]
    rows += [(f"blob_hole.svg, outline {n}", fit_outline(svg / "blob_hole.svg", size=n).boundary,
              tri, p) for n in (40, 80, 120, 240)]
    rows.append(("letter.svg, outline 120", fit_outline(svg / "letter.svg", size=120).boundary, tri, p))
    return rows


def run_isolated(name: str, b, kw: dict, params) -> list:
    """One row in a child process: its figures, the time to the first complete tiling and the
    child's peak memory (MB)."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    q = ctx.Queue()
    proc = ctx.Process(target=_child, args=(q, name, b, kw, params))
    proc.start()
    row = q.get()
    proc.join()
    return row


def _child(q, name, b, kw, params) -> None:
    import resource

    first = []

    def on_progress(phase: str, fig: dict) -> None:
        if fig.get("triangles") is not None and not first:
            first.append(fig["elapsed"])

    t = time.perf_counter()
    try:
        r = tile(b, params=params, on_progress=on_progress, **kw)
        ok = r.check().ok
        s = r.stats
        row = [name, s.placements, s.tiles, s.triangles, s.lower_bound,
               s.status + ("" if ok else " BAD COVER") + (" proven" if s.proven else ""), s.method,
               f"{first[0]:.2f}" if first else "", f"{time.perf_counter() - t:.2f}"]
        tiles = s.tiles
    except TilingError as err:
        from checker_cad.tiling.bounds import estimate_size, triangle_lower_bound

        est = estimate_size(b, triangles=True)
        row = [name, f"~{est.placements}", f"~{est.tiles}", "", triangle_lower_bound(b).value,
               type(err).__name__, "", "", f"{time.perf_counter() - t:.2f}"]
        tiles = None
    row.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
    row.append(paper_column(name, tiles))
    q.put(row)


def paper_column(name: str, tiles) -> str:
    """The paper's Table 1 row nearest in size to an outline row (Gurobi, 16 cores)."""
    if not isinstance(tiles, int) or "outline" not in name and "facade" not in name and "blob" not in name:
        return ""
    ref = min(((k, int(v.split()[0].replace(",", ""))) for k, v in PAPER.items()),
              key=lambda kv: abs(kv[1] - tiles))
    return f"{ref[0]}: {PAPER[ref[0]]}" if abs(ref[1] - tiles) <= 0.35 * ref[1] else ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer and shorter cases")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--only", default=None, help="run only the cases whose name contains this")
    ap.add_argument("--issue16", action="store_true",
                    help="the curved outlines of issue 16, each in its own process (peak memory)")
    args = ap.parse_args(argv)
    if args.issue16:
        head = ["case", "placements", "tiles", "triangles", "bound", "status", "method",
                "first tiling s", "time s", "peak MB", "paper, Table 1"]
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for name, b, kw, params in issue16_cases():
            if args.only and args.only not in name:
                continue
            row = run_isolated(name, b, kw, params)
            print("| " + " | ".join(str(x) for x in row) + " |", flush=True)
        return 0
    head = ["case", "space", "placements", "tiles", "triangles", "bound", "status", "method", "smooth",
            "time s", "paper, Table 1"]
    out = []
    for name, b, kw, params in cases(args.quick):
        if args.only and args.only not in name:
            continue
        t = time.perf_counter()
        try:
            r = tile(b, params=params, **kw)
            ok = r.check().ok
            s = r.stats
            row = [name, s.space, s.placements, s.tiles, s.triangles, s.lower_bound,
                   s.status + ("" if ok else " BAD COVER") + (" proven" if s.proven else ""),
                   s.method, s.smooth_pairs, f"{time.perf_counter() - t:.2f}"]
            row.append(paper_column(name, s.tiles))
        except TilingError as err:
            row = [name, "", "", "", "", "", type(err).__name__, "", "", f"{time.perf_counter() - t:.2f}", ""]
        out.append(row)
        if args.markdown:
            if len(out) == 1:
                print("| " + " | ".join(head) + " |")
                print("|" + "---|" * len(head))
            print("| " + " | ".join(str(x) for x in row) + " |", flush=True)
        else:
            print("  ".join(f"{x!s:>{w}}" for x, w in zip(row, (44, 3, 7, 5, 4, 4, 16, 17, 6, 7, 1))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

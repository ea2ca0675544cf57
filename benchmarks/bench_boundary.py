"""Benchmark of the boundary layer: exact validation, shape builders, outline fitting, edits.

Prints a markdown table (the ``## Boundary design`` section of BENCHMARKS.md). Wall times on
the shared 2-core machine; every figure is recomputed here, nothing is hard-coded.

Run::

    python benchmarks/bench_boundary.py
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _t(fn, repeat: int = 1):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def main() -> list[tuple[str, str, str]]:
    from checker_cad.tiling.boundary import validate_loop
    from checker_cad.tiling.edit import edit_boundary
    from checker_cad.tiling.outline import fit_outline
    from checker_cad.tiling.shapes import circle, dodecagon, ellipse

    rows: list[tuple[str, str, str]] = []
    for n in (4, 16, 64):
        d = dodecagon(n).dirs
        _, t = _t(lambda: validate_loop(d), repeat=3)
        rows.append((f"`validate_loop`, 12-gon side {n} ({len(d)} edges)", f"{t * 1e3:.1f} ms",
                     "closure, simplicity, orientation (exact)"))
    from checker_cad.tiling.shapes import convex_hausdorff

    for r in (4, 16, 64):
        b, t = _t(lambda: circle(r))
        runs = np.bincount(np.asarray(b.dirs), minlength=12)[:6]
        H = float(convex_hausdorff(runs, r, r)) / 2.0
        rows.append((f"`circle({r})` zonogon", f"{t * 1e3:.0f} ms",
                     f"{b.n_edges} edges, Hausdorff {H:.3f} edges ({100 * H / r:.1f} % of r)"))
    b, t = _t(lambda: ellipse(12, 5))
    runs = np.bincount(np.asarray(b.dirs), minlength=12)[:6]
    H = float(convex_hausdorff(runs, 12, 5)) / 2.0
    rows.append(("`ellipse(12, 5)` zonogon", f"{t * 1e3:.0f} ms", f"{b.n_edges} edges, Hausdorff {H:.3f} edges"))

    tt = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    circ = np.c_[np.cos(tt), np.sin(tt)]
    tri = np.array([[0.0, 0.0], [10 * np.sqrt(3), 0.0], [0.0, 10.0]])
    cases = [("circle outline", circ, 48), ("circle outline", circ, 200), ("circle outline", circ, 800),
             ("30-60-90 triangle (irrational legs)", tri, 60), ("30-60-90 triangle (irrational legs)", tri, 240)]
    for name, src, n in cases:
        for bal in (False, True):
            r, t = _t(lambda: fit_outline(src, size=n, balanced=bal))
            rows.append((f"`fit_outline` {name}, size {n}{', balanced' if bal else ''}", f"{t:.2f} s",
                         f"{r.n_edges} edges, Hausdorff {r.hausdorff_edges:.3f} edges, mean "
                         f"{r.mean_deviation_edges:.3f}{', balanced' if r.balanced else ''}"))
    dxf = ROOT / "examples" / "data" / "facade.dxf"
    if dxf.exists():
        for mod in (600.0, 300.0, 150.0):
            r, t = _t(lambda: fit_outline(dxf, edge_length=mod))
            rows.append((f"`fit_outline` facade DXF, module {mod:.0f} mm", f"{t:.2f} s",
                         f"{r.n_edges} edges, Hausdorff {r.hausdorff:.0f} mm ({r.hausdorff_edges:.3f} edges)"))
    b0 = dodecagon(8)
    _, t = _t(lambda: edit_boundary(b0, 0, 15, 4, circular=True))
    rows.append(("`edit_boundary` 12-gon side 8, 16 edges, x4 circular", f"{t * 1e3:.0f} ms", "CP-SAT (Eq. 12) + re-validation"))
    return rows


if __name__ == "__main__":
    rows = main()
    print("| case | time | result |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")

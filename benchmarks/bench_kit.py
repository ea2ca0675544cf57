"""Benchmark of the full fabrication kit at 1k / 10k / 100k panels, direct STEP vs OCP's.

Each case runs in its own subprocess (so its peak memory, ``ru_maxrss``, is its own): a bent
``n x n`` control grid -> checkerboard pattern (about ``2 n^2`` panels) -> ``write_kit`` with
every kit file (kit.step by the direct writer, kit.stl, kit.3mf, manifest.csv, cutsheets.dxf,
panels/, kit_preview.png, preview.png, manifest.json).  The baseline in the same run is OCP's
STEP translator (``write_step``) on the same panels.

Run::

    python benchmarks/bench_kit.py [--large] [--no-ocp-10k] [--parallel | --serial]
                                   [--baseline REV] [--baseline-large]

``--large`` adds the 100k-panel case; ``--baseline REV`` also runs every case (the 100k one
only with ``--baseline-large``) on the code of git revision ``REV`` (exported with
``git archive`` into a temporary folder, never checked out), alternated with this code, so the
table compares both in the same run (wall, CPU and peak memory); ``--parallel`` / ``--serial`` force the kit's renderers
into child processes or keep them in one (default: the kit's ``auto``).  Prints a markdown
table (BENCHMARKS.md, "Panel kit"); each case also records its CPU seconds (its own and its
children's) and the load average, since on a shared machine the wall time is mostly the share.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the kit's ``parallel`` option (``--parallel`` / ``--serial`` force the renderers' fork on/off)
PARALLEL = True if "--parallel" in sys.argv else False if "--serial" in sys.argv else "auto"


def _grid_pattern(n: int, h: float = 100.0, bend: float = 2e-5):
    """Pattern and exact normals of an ``n x n`` grid bent into ``z = bend (x^2 - y^2 / 2)``."""
    import numpy as np

    from checker_cad.mesh import QuadMesh, checkerboard_pattern

    x, y = np.meshgrid(np.arange(n + 1) * h, np.arange(n + 1) * h, indexing="ij")
    x, y = x - x.mean(), y - y.mean()
    V = np.stack([x, y, bend * (x**2 - 0.5 * y**2)], axis=-1).reshape(-1, 3)
    idx = np.arange(V.shape[0]).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    pattern = checkerboard_pattern(QuadMesh(V, F))
    P = pattern.vertices
    N = np.stack([-2 * bend * P[:, 0], bend * P[:, 1], np.ones(len(P))], axis=1)
    return pattern, N / np.linalg.norm(N, axis=1)[:, None]


def run_case(n: int, ocp: bool) -> dict:
    """One case in this process: the full kit, then (``ocp``) OCP's STEP writer alone."""
    import resource

    from checker_cad.fabrication import write_kit, write_step

    t0 = time.perf_counter()
    pattern, normals = _grid_pattern(n)
    t_pattern = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        kit = write_kit(Path(tmp) / "kit", pattern, normals, 8.0, preview=True,
                        options={"sheet": (2500.0, 1250.0), "parallel": PARALLEL})
        t_kit = time.perf_counter() - t0
        sizes = {f.name: f.stat().st_size for f in (Path(tmp) / "kit").iterdir() if f.is_file()}
        # the renderers' forked child (fabrication.kit_lanes) counts too: self + child peaks
        rss_kit = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                   + resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0
        me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        out = {"n": n, "panels": kit.n_panels, "pattern_s": t_pattern, "kit_s": t_kit,
               "cpu_s": me.ru_utime + me.ru_stime, "cpu_children_s": kids.ru_utime + kids.ru_stime,
               "load": os.getloadavg()[0],
               "stages": kit.timings, "peak_mb": rss_kit, "step_mb": sizes["kit.step"] / 1e6,
               "classes": kit.manifest["classes"]["n_classes"],
               "sheets": kit.manifest["cutsheets"]["n_sheets"]}
        if ocp:
            t0 = time.perf_counter()
            write_step(Path(tmp) / "ocp.step", kit.panels)
            out["ocp_step_s"] = time.perf_counter() - t0
            out["ocp_step_mb"] = (Path(tmp) / "ocp.step").stat().st_size / 1e6
    return out


def _export(rev: str, dest: Path) -> Path:
    """The package of git revision ``rev`` exported into ``dest`` (``git archive``)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "checker_cad"],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _one(n: int, ocp: bool, root: Path, lanes: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, __file__, "--case", str(n), *lanes,
                           *(["--ocp"] if ocp else [])],
                          capture_output=True, text=True, env=env, timeout=3600)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    print(json.dumps(row), file=sys.stderr, flush=True)  # progress: one case done
    return row


def main(large: bool = False, ocp_10k: bool = True, baseline: str | None = None,
         baseline_large: bool = False) -> list[dict]:
    cases = [(22, True), (70, ocp_10k)] + ([(223, False)] if large else [])
    rows = []
    lanes = [a for a in sys.argv[1:] if a in ("--parallel", "--serial")]
    with tempfile.TemporaryDirectory() as tmp:
        base_root = _export(baseline, Path(tmp)) if baseline else None
        for k, (n, ocp) in enumerate(cases):
            runs = [("new", ROOT, ocp)]
            if base_root is not None and (n < 200 or baseline_large):
                runs.append((baseline, base_root, False))
            if k % 2:  # alternate which code runs first
                runs.reverse()
            done = {label: _one(n, o, root, lanes) for label, root, o in runs}
            row = done["new"]
            if baseline in done:
                row["baseline"] = {"rev": baseline, **{key: done[baseline][key] for key in
                                   ("kit_s", "cpu_s", "cpu_children_s", "peak_mb", "stages",
                                    "load")}}
            rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| panels | full kit | direct STEP | OCP STEP (baseline) | STL | 3MF | cut sheets | "
             "panels/ | kit preview | preview | clash + thicken | CPU (children) | load | "
             "peak RSS | classes / sheets | baseline: kit / CPU / peak |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["stages"]
        ocp = f"{r['ocp_step_s']:.1f} s ({r['ocp_step_s'] / s['step']:.0f}x)" if "ocp_step_s" in r else "not run"
        lines.append(
            f"| {r['panels']:,} | **{r['kit_s']:.1f} s** | {s['step']:.2f} s ({r['step_mb']:.0f} MB) | "
            f"{ocp} | {s.get('stl', 0):.2f} s | {s.get('3mf', 0):.2f} s | {s.get('cutsheets', 0):.2f} s | "
            f"{s.get('panel_stls', 0):.2f} s | {s.get('kit_preview', 0):.2f} s | "
            f"{s.get('preview', 0):.2f} s | {s['thicken']:.2f} s | "
            f"{r['cpu_s']:.1f} s ({r['cpu_children_s']:.1f} s) | {r['load']:.1f} | "
            f"{r['peak_mb']:.0f} MB | "
            f"{r['classes']} / {r['sheets']} | {_baseline_cell(r)} |")
    return "\n".join(lines)


def _baseline_cell(r: dict) -> str:
    b = r.get("baseline")
    if not b:
        return "not run"
    return (f"`{b['rev']}`: {b['kit_s']:.1f} s / {b['cpu_s']:.1f} s / {b['peak_mb']:.0f} MB "
            f"(step {b['stages'].get('step', 0):.2f} s)")


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--case" in args:
        n = int(args[args.index("--case") + 1])
        print(json.dumps(run_case(n, "--ocp" in args)))
    else:
        rev = args[args.index("--baseline") + 1] if "--baseline" in args else None
        result = main(large="--large" in args, ocp_10k="--no-ocp-10k" not in args,
                      baseline=rev, baseline_large="--baseline-large" in args)
        print(table(result))

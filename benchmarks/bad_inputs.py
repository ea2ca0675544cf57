"""Issue 18's outside check, re-run from outside: every class of bad input, as a new user types
it, through the installed ``checker-cad`` command in a fresh process.

Each case must end with exit code 2, one ``checker-cad CMD: error: ...`` line (no traceback)
and nothing written: the output folder absent afterwards, or, when it existed, unchanged.

Run: ``PYTHONPATH=. python benchmarks/bad_inputs.py [--only optimize] [--keep DIR]``; it prints
one row per case and a summary, and exits 1 if any case failed. Not part of the test suite
(each case starts a process: about 2-5 s each); the classes and their tests are in
RELIABILITY.md.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Case:
    """One bad input: its class, the command line (``{d}`` is the data folder, ``{o}`` the
    output folder) and the files to create first (name -> bytes, or a folder for ``None``)."""

    klass: str
    argv: list[str]
    files: dict[str, bytes | None] = field(default_factory=dict)
    expect: int = 2
    out_exists: bool = False  # the output folder exists before (it must be left unchanged)


def grid_obj(n: int = 3) -> bytes:
    x = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), 0.1 * (X.ravel() - 0.5) ** 2]
    k = lambda i, j: i * (n + 1) + j
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in V.tolist()]
    lines += [f"f {k(i, j) + 1} {k(i + 1, j) + 1} {k(i + 1, j + 1) + 1} {k(i, j + 1) + 1}"
              for i in range(n) for j in range(n)]
    return ("\n".join(lines) + "\n").encode()


QUAD = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
PATTERN = (b'{"vertices": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]], "black": [[0,1,2,3]], '
           b'"white": [], "control_face": [0]}')
PATTERN2 = (b'{"vertices": [[0,0,0],[1,0,0],[2,0,0],[0,1,0],[1,1,0],[2,1,0]], '
            b'"black": [[0,1,4,3],[1,2,5,4]], "white": [], "control_face": [0,1]}')


def cases() -> list[Case]:
    g = {"m.obj": grid_obj()}
    opt = ["optimize", "{d}/m.obj", "--out", "{o}", "--max-iter", "2"]
    pan = ["panelize", "{d}/m.obj", "--method", "as-is", "--out", "{o}", "--max-iter", "2"]
    tile = ["tile", "--shape", "hexagon:2", "--out", "{o}", "--time-limit", "5"]
    demo = ["demo", "--out", "{o}"]
    kit = ["kit", "{d}/p.json", "--thickness", "0.01", "--out", "{o}"]
    pj = {"p.json": PATTERN}
    out: list[Case] = []
    add = lambda k, argv, files=None, **kw: out.append(Case(k, argv, files or {}, **kw))
    # input files
    add("not a text OBJ", opt, {"m.obj": "v 0 0 0\n".encode("utf-16")})
    add("not a text OBJ", opt, {"m.obj": bytes(range(256)) * 4})
    add("not a text OBJ", opt, {"m.obj": b"solid x\nfacet normal 0 0 1\nendsolid x\n"})
    add("not a text OBJ", pan, {"m.obj": "v 0 0 0\n".encode("utf-16")})
    add("unparsable OBJ", opt, {"m.obj": b"v 0 0 zero\nf 1 2 3 4\n"})
    add("unparsable OBJ", opt, {"m.obj": QUAD + b"f 0 1 2 3\n"})
    add("unparsable OBJ", opt, {"m.obj": QUAD + b"f 1 2 3 9\n"})
    add("unparsable OBJ", ["optimize", "{d}/missing.obj", "--out", "{o}"])
    add("unparsable OBJ", opt, {"m.obj": b""})
    add("not quads", opt, {"m.obj": QUAD + b"f 1 2 3\n"})
    add("not quads", opt, {"m.obj": QUAD + b"v 2 2 0\nf 1 2 5 3 4\n"})
    add("degenerate quad", opt, {"m.obj": b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3 4\n"})
    add("degenerate quad", pan, {"m.obj": b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3 4\n"})
    add("degenerate quad", opt, {"m.obj": b"v 0 0 0\nv 1 1 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 4\n"})
    add("corrupted mesh", opt, {"m.obj": b"v 0 0 0\nv 1 0 nan\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"})
    add("corrupted mesh", opt, {"m.obj": QUAD + b"f 1 2 2 4\n"})
    add("corrupted mesh", opt, {"m.obj": QUAD + b"f 1 2 3 4\nf 1 2 3 4\n"})
    # options
    for a in (["--seed", "-7"], ["--seed", "2147483648"], ["--style-weight", "-1"],
              ["--style-weight", "1000000000000000000"], ["--lam", "1.5"], ["--solutions", "0"],
              ["--time-limit", "nan"], ["--workers", "0"]):
        add("option value", tile + a)
    for a in (["--depth", "nan"], ["--depth", "inf"], ["--width", "nan"], ["--edge-length", "0"],
              ["--lam", "0"], ["--max-quads", "0"], ["--time-limit", "-1"], ["--gap", "0"],
              ["--thickness", "nan"]):
        add("option value", demo + a)
    for r in ("1e-9", "1e6", "0", "-2", "nan"):
        add("aspect ratio", pan + ["--ratio", r], g)
        add("aspect ratio", opt + ["--ratios", r], g)
    for a in (["--ratios", "1,,2"], ["--ratios", "random:1,5000"], ["--decay", "2"],
              ["--lambda", "1"], ["--min-diagonal", "1"], ["--fix", "a,b"],
              ["--max-iter", "-1"], ["--planar-weight", "-1"]):
        add("option value", opt + a, g)
    for a in (["--thickness", "0"], ["--gap", "0"], ["--density", "-1"],
              ["--time-limit", "0"], ["--max-quads", "0"]):
        add("option value", ["kit", "{d}/p.json", "--out", "{o}"]
            + (a if a[0] == "--thickness" else ["--thickness", "0.01", *a]), pj)
    for a in (["--boundary", "0x4,1x4"], ["--boundary", "garbage"], ["--shape", "nogon:3"],
              ["--shape", "hexagon:-2"], ["--outline", "{d}/missing.svg"],
              ["--shape", "hexagon:3", "--hole", "1,2:0x1"],
              ["--shape", "hexagon:3", "--symmetry", "rot5"]):
        add("tile domain", ["tile", *a, "--out", "{o}", "--time-limit", "5"])
    add("tile domain", ["tile", "--outline", "{d}/o.svg", "--out", "{o}"], {"o.svg": b"<svg>"})
    for a in (["--n-faces", "0"], ["--edge-length", "0"], ["--edge-length", "nan"],
              ["--thickness", "-1"], ["--tolerance", "2"], ["--max-aspect", "0"]):
        add("option value", ["panelize", "{d}/m.obj", "--out", "{o}", *a], g)
    add("unparsable OBJ", ["panelize", "{d}/missing.step", "--out", "{o}"])
    add("option value", opt + ["--fix", "999"], g)
    # pattern files
    add("bad pattern file", kit, {"p.json": b"not json"})
    add("bad pattern file", kit, {"p.json": b'{"vertices": []}'})
    add("bad pattern file", kit, {"p.json": PATTERN.replace(b"[1,1,0]", b"[1,1,NaN]")})
    add("bad pattern file", kit, {"p.json": PATTERN.replace(b"[0,1,2,3]", b"[0,1,2,9]")})
    add("bad pattern file", ["kit", "{d}/missing.json", "--thickness", "1", "--out", "{o}"])
    # limits
    add("density", demo + ["--edge-length", "2"])
    add("density", demo + ["--edge-length", "100", "--max-quads", "1000"])
    add("size", opt + ["--max-quads", "4"], g)
    add("size", kit + ["--max-quads", "1"], {"p.json": PATTERN2})
    # 40,000 quads: refused from the face count before reading, on any machine (a 1,600-quad
    # grid fits in the 2 s slack of a fast machine: it then runs one step and exits 1)
    add("time limit", opt + ["--time-limit", "0.000001"], {"m.obj": grid_obj(200)})
    # study and verify
    add("study spec", ["study", "{d}/missing.toml", "--out", "{o}"])
    add("study spec", ["study", "{d}/s.toml", "--out", "{o}"], {"s.toml": b"[base\n"})
    add("study spec", ["study", "{d}/s.toml", "--out", "{o}"],
        {"s.toml": b'[base]\ntile = "hexagon:2"\n[grid]\nnot_an_option = [1, 2]\n'})
    add("study spec", ["study", "{d}/s.toml", "--out", "{o}"],
        {"s.toml": b'[base]\ntile = "hexagon:2"\n[grid]\nseed = ['
         + b",".join(str(i).encode() for i in range(200)) + b"]\nstyle_weight = ["
         + b",".join(str(i).encode() for i in range(60)) + b"]\n"})
    add("verify", ["verify", "{d}/missing"])
    add("verify", ["verify", "{d}/empty"], {"empty": None})
    # output folders
    for argv, files in ((opt, g), (tile, {}), (demo, {}), (pan, g), (kit, pj)):
        add("unusable --out", [a if a != "{o}" else "{d}/file" for a in argv],
            {**files, "file": b"x"})
        add("unusable --out", [a if a != "{o}" else "{d}/file/sub" for a in argv],
            {**files, "file": b"x"})
        add("unusable --out", [a if a != "{o}" else "/proc/x" for a in argv], files)
    add("folder in the way", opt, {**g, "out/control.obj": None}, out_exists=True)
    add("folder in the way", tile, {"out/tiling.json": None}, out_exists=True)
    add("folder in the way", kit, {**pj, "out/kit.step": None}, out_exists=True)
    add("folder in the way", demo, {"out/control.obj": None}, out_exists=True)
    add("folder in the way", pan, {**g, "out/pattern.json": None}, out_exists=True)
    return out


def snapshot(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` with the sha256 of its bytes ("dir" for folders)."""
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): "dir" if p.is_dir() else
            hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*"))}


def run_case(case: Case, root: Path) -> tuple[bool, str, int, float]:
    """Run one case in a fresh folder; (ok, why, exit code, seconds)."""
    d = Path(tempfile.mkdtemp(dir=root))
    for name, data in case.files.items():
        p = d / name
        if data is None:
            p.mkdir(parents=True, exist_ok=True)
        else:
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
    o = d / "out"
    before = snapshot(o)
    argv = [a.replace("{d}", str(d)).replace("{o}", str(o)) for a in case.argv]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    p = subprocess.run(["checker-cad", *argv, "--no-progress"] if _has_progress(argv) else
                       ["checker-cad", *argv], capture_output=True, text=True, env=env,
                       timeout=300, check=False)
    dt = time.perf_counter() - t0
    err = p.stderr.strip().splitlines()
    last = err[-1] if err else ""
    if "Traceback" in p.stderr:
        return False, "traceback", p.returncode, dt
    if p.returncode != case.expect:
        return False, f"exit {p.returncode}: {last[:120]}", p.returncode, dt
    if "error:" not in last:
        return False, f"no one-line error: {last[:120]}", p.returncode, dt
    if snapshot(o) != before:
        return False, "wrote into the output folder", p.returncode, dt
    return True, last, p.returncode, dt


def _has_progress(argv: list[str]) -> bool:
    return argv[0] in ("optimize", "demo", "panelize", "tile", "study")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="only the cases of this command")
    ap.add_argument("--keep", type=Path, default=None, help="work folder (default: a temp one)")
    a = ap.parse_args()
    root = a.keep or Path(tempfile.mkdtemp(prefix="bad-inputs-"))
    root.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cases() if a.only is None or c.argv[0] == a.only]
    failed, by_class = 0, {}
    t0 = time.perf_counter()
    for c in todo:
        ok, why, code, dt = run_case(c, root)
        failed += not ok
        n_ok, n = by_class.get(c.klass, (0, 0))
        by_class[c.klass] = (n_ok + ok, n + 1)
        print(f"{'ok  ' if ok else 'FAIL'} {code} {dt:5.1f}s {c.klass:<18} "
              f"{' '.join(c.argv)[:70]:<70} | {why[:150]}", flush=True)
    print(f"\n{len(todo) - failed} of {len(todo)} cases handled cleanly in "
          f"{time.perf_counter() - t0:.0f} s")
    for k, (n_ok, n) in by_class.items():
        print(f"  {k:<18} {n_ok}/{n}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

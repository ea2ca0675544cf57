"""Benchmark of the Section 4 optimizer against ``scipy.optimize.least_squares`` (trf).

Both solvers get the same residuals and the same analytic sparse Jacobian (the term classes
of ``checker_cad.solve.residuals``: E_orth + the orientation hinge, plus E_plan and the unit
normal term with ``planar``), the same start and the same stopping target
(``max |cos| <= 1e-10`` and, with planarity, white-face planarity ``<= 1e-8`` x mean edge).
Ours is the public ``optimize()`` call (with its decaying closeness regulariser); scipy gets
the hard residuals only (a fixed regulariser would stop it from reaching the target) and is
stopped by its callback as soon as an iterate meets the target, or after a time cap. Both
are timed from the input arrays: ours is the whole ``optimize()`` call (checks, set-up, LM,
report), scipy's time includes building its residual objects (the ``setup s`` column, part of
its wall time). On the E_orth cases a third row, ``checker_cad run_lm, same problem``, runs
our LM (``checker_cad.solve.lm.run_lm``) on the very problem object scipy gets, timed the same
way: the two solvers without our interface around them (its checks, the regulariser, the
report).

Inputs: freeform grids of about 1k, 10k and 100k quads (sheared, bumped and randomly
perturbed far from orthogonal) and every mesh in ``../shared/data/meshes``. Every case runs
in its own subprocess, so that the peak resident memory (``ru_maxrss``) is that case's.
Runs shorter than ``REPEAT_BELOW_S`` (45 s) and not stopped by the time cap are made three
times in that process, for both solvers alike, and the median is reported (the table's wall
time; the three times are in the JSON and the table's last column). PARDISO's analysis is
dropped before each repeat, so that every run pays for it. Before the first case, the rate at
which this machine backs fresh memory is measured (``--memory-probe``, see
:func:`probe_memory`) and printed in the header: on a virtual machine whose host backs guest
memory on first touch (and takes freed memory back within seconds), every case pays for the
memory it touches first, and the first of its three runs shows it.

Usage::

    python benchmarks/bench_optimize.py            # full run (< 10 minutes on 2 cores)
    python benchmarks/bench_optimize.py --quick    # 1k/10k grids and the meshes, short caps
    python benchmarks/bench_optimize.py --out bench.md
    python benchmarks/bench_optimize.py --memory-probe 0  # no memory probe

Prints a Markdown table (and writes it with ``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from checker_cad.mesh.primitives import jittered_grid

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO.parent / "shared" / "data" / "meshes"
TOL_COS = 1e-10
TOL_PLAN = 1e-8
#: runs shorter than this (and not stopped by the time cap) are repeated three times and their
#: median is reported
REPEAT_BELOW_S = 45.0


def freeform_grid(nx: int, ny: int, seed: int = 0, shear: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A doubly curved grid perturbed far from orthogonal (max |cos| ~ 0.75).

    ``shear > 0`` also shears it; with E_plan a sheared grid typically needs a fold (the
    orientation limit then stops the optimizer with status -4), so the default is 0.
    """
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="ij")
    h = 1.0 / max(nx, ny)
    x = u + shear * v
    y = v
    z = 0.25 * np.sin(3.0 * u) * np.cos(2.0 * v) + 0.1 * u * v
    V = np.stack([x, y, z], -1).reshape(-1, 3)
    V[:, :2] += rng.uniform(-0.3 * h, 0.3 * h, (V.shape[0], 2))
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


def hard_case(name: str) -> tuple[np.ndarray, np.ndarray]:
    """``saddle<n>-j<pct>-s<seed>``, ``shear<n>-h<pct>-j<pct>-s<seed>`` (sheared saddle grid)
    and ``wave<n>`` (the parallelogram facade on a wave: shear 0.5, 5 % jitter)."""
    parts = name.split("-")
    kw = {p[0]: int(p[1:]) for p in parts[1:]}
    if parts[0].startswith("saddle"):
        return jittered_grid(int(parts[0][6:]), kw["j"] / 100.0, kw.get("s", 0))
    if parts[0].startswith("shear"):
        return jittered_grid(int(parts[0][5:]), kw["j"] / 100.0, kw.get("s", 0),
                             shear=kw["h"] / 100.0)
    return jittered_grid(int(parts[0][4:]), 0.05, 0, shear=0.5, curve="wave")


def load_case(name: str) -> tuple[np.ndarray, np.ndarray]:
    if name.startswith(("saddle", "shear", "wave")):
        return hard_case(name)
    if name.startswith("grid"):
        n = int(name[4:])
        return freeform_grid(n, n)
    from checker_cad.io import read_obj

    m = read_obj(MESHES / f"{name}.obj")
    return m.V, m.F


def _hard_problem(V: np.ndarray, F: np.ndarray, planar: bool) -> tuple[Any, np.ndarray, Any]:
    """The hard residuals of ``optimize`` in its scaled units: (problem, x0, measure)."""
    from checker_cad.solve.inputs import mean_edge_length
    from checker_cad.solve.problem import Problem
    from checker_cad.solve.residuals.base import Layout
    from checker_cad.solve.residuals.orth import OrientTerm, OrthTerm, diagonal_cos
    from checker_cad.solve.residuals.planar import (
        PlanarTerm,
        UnitNormalTerm,
        initial_normals,
        ring_planarity,
    )
    from checker_cad.solve.residuals.stars import white_quads

    n = V.shape[0]
    X0 = (V - V.mean(axis=0)) / mean_edge_length(V, F)
    terms: list[Any] = [OrthTerm(F, normalized=planar), OrientTerm(X0, F, tau=0.03)]
    wq = white_quads(F, n, boundary=False) if planar else None
    k = wq.center.shape[0] if wq is not None else 0
    layout = Layout(n, wq.center if k else np.zeros(0, np.int64))
    x0 = X0.ravel()
    if k:
        terms += [PlanarTerm(wq, n, normalized=True), UnitNormalTerm(k, n)]
        x0 = np.concatenate([x0, initial_normals(X0, wq.poly).ravel()])
    problem = Problem(layout, terms, {t.name: 1.0 for t in terms}, np.ones(layout.n_vars, bool))

    def measure(x: np.ndarray) -> tuple[float, float]:
        Vx, _ = layout.split(x)
        c = float(np.max(np.abs(diagonal_cos(Vx, F))))
        p = float(ring_planarity(Vx, wq.poly)[0].max()) if k else 0.0
        return c, p

    return problem, x0, measure


def run_ours(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float) -> dict[str, Any]:
    from checker_cad.solve import optimize

    res = optimize(V, F, planar=1.0 if planar else 0.0, tol_cos=TOL_COS, tol_planarity=TOL_PLAN,
                   max_iter=200, time_limit=cap_s)
    return {
        "solver": "checker_cad LM",
        "status": res.status,
        "success": res.success,
        "wall_s": res.wall_s,
        "iterations": res.iterations,
        "per_iter_s": res.wall_s / max(res.iterations, 1),
        "max_abs_cos": res.max_abs_cos,
        "max_planarity": res.max_planarity,
        "flipped": res.extra["flipped_faces"],
        "factorizations": res.extra.get("factorizations"),
        "linear_solver": res.extra.get("linear_solver"),
        "capped": res.status == -5,
        **_geometry(V, F, res.V),
    }


def run_core(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float) -> dict[str, Any]:
    """Our LM (``run_lm``) on the very problem object scipy gets (the hard residuals only, no
    regulariser, no input checks, no report), timed from the arrays like scipy: the solvers
    compared without the interface around them."""
    from checker_cad.solve.lm import LMSettings, run_lm

    t0 = time.perf_counter()
    problem, x0, measure = _hard_problem(V, F, planar)

    def figures(x: np.ndarray) -> dict[str, float]:
        c, p = measure(x)
        return {"max_abs_cos": c, "max_planarity": p, "merit": problem.cost(x)}

    out = run_lm(problem, x0, soft_weights={}, measure=figures,
                 converged=lambda f: f["max_abs_cos"] <= TOL_COS and f["max_planarity"] <= TOL_PLAN,
                 settings=LMSettings(max_iter=200, time_limit=cap_s))
    wall = time.perf_counter() - t0
    c, p = measure(out.x)
    return {
        "solver": "checker_cad run_lm, same problem",
        "status": out.status,
        "success": bool(c <= TOL_COS and p <= TOL_PLAN),
        "wall_s": wall,
        "iterations": out.iterations,
        "per_iter_s": wall / max(out.iterations, 1),
        "max_abs_cos": c,
        "max_planarity": p,
        "capped": out.status == -5,
    }


def _geometry(V: np.ndarray, F: np.ndarray, X: np.ndarray) -> dict[str, Any]:
    """Figures of a result ``X`` against its input ``V``, measured independently of the
    solvers: flipped quads, drift to the input surface (/ bounding-box diagonal) and the
    smallest diagonal length fraction."""
    from checker_cad.solve.projector import TriangleMeshProjector

    def cross_n(P: np.ndarray) -> np.ndarray:
        return np.cross(P[F[:, 2]] - P[F[:, 0]], P[F[:, 3]] - P[F[:, 1]])

    def diag(P: np.ndarray) -> np.ndarray:
        return np.stack([np.linalg.norm(P[F[:, 2]] - P[F[:, 0]], axis=1),
                         np.linalg.norm(P[F[:, 3]] - P[F[:, 1]], axis=1)], 1)

    flips = int(np.count_nonzero(np.einsum("ij,ij->i", cross_n(X), cross_n(V)) <= 0.0))
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    drift = TriangleMeshProjector(V, F).max_distance(X) / bbox
    d = diag(X)
    # long / short diagonal per quad (the black rectangle's aspect): a sliver shows here
    ratio = d.max(axis=1) / np.maximum(d.min(axis=1), 1e-300)
    return {"flipped": flips, "drift_rel_bbox": float(drift),
            "min_diagonal_fraction": float((d / diag(V)).min()),
            "diag_ratio_max": float(ratio.max()),
            "diag_ratio_p99": float(np.percentile(ratio, 99))}


def run_cli(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float) -> dict[str, Any]:
    """The command line's default path: ``pipeline.optimize_mesh`` on an OBJ file (read, the
    retry ladder with surface closeness, pattern, files; no preview), timed as a whole; the
    target is the benchmark's (``tol_cos`` 1e-10 instead of the command's 1e-12)."""
    import tempfile

    from checker_cad.io import read_obj, write_obj
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in.obj"
        write_obj(src, V, F)
        t0 = time.perf_counter()
        # without preview.png (rendering is no optimisation: 6 s of the 2.5k-quad facade's 8 s;
        # the command renders it by default up to 5k quads)
        rep = optimize_mesh(src, Path(tmp) / "out", planar=planar, tol_cos=TOL_COS,
                            time_limit=cap_s, preview=False)
        wall = time.perf_counter() - t0
        X = read_obj(Path(tmp) / "out" / "control.obj").V
    res = rep.outcome.result
    attempts = (rep.outcome.fallback or {}).get("attempts", [])
    # ``attempts`` lists the attempts that did not stand (the first one included)
    steps = sum(a["iterations"] for a in attempts)
    out = {"solver": "checker-cad optimize (CLI path)", "status": res.status,
           "success": bool(res.success), "wall_s": wall, "iterations": res.iterations + steps,
           "per_iter_s": wall / max(res.iterations + steps, 1), "max_abs_cos": res.max_abs_cos,
           "max_planarity": res.max_planarity, "capped": res.status == -5,
           "attempts": 1 + len(attempts), "solver_s": res.wall_s}
    out.update(_geometry(V, F, X))
    return out


def run_cmd(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float) -> dict[str, Any]:
    """The command itself, ``checker-cad optimize in.obj --out DIR --tol-cos 1e-10`` (its
    defaults otherwise: no preview above 5k quads), as a fresh process timed from its start to
    its exit: interpreter start-up, imports, reading, the ladder, pattern, every file. The
    honest user-facing figure; scipy's rows are timed from arrays already in memory."""
    import tempfile

    from checker_cad.io import read_obj, write_obj

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in.obj"
        write_obj(src, V, F)
        cmd = [sys.executable, "-m", "checker_cad.cli", "optimize", str(src), "--out",
               str(Path(tmp) / "out"), "--tol-cos", str(TOL_COS), "--no-progress",
               "--time-limit", str(cap_s)] + (["--planar"] if planar else [])
        t0 = time.perf_counter()
        p = subprocess.run(cmd, check=False, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        rep = json.loads((Path(tmp) / "out" / "report.json").read_text())
        X = read_obj(Path(tmp) / "out" / "control.obj").V
    steps = rep["iterations"] + sum(a["iterations"] for a in
                                    ((rep.get("fallback") or {}).get("attempts") or []))
    out = {"solver": "checker-cad optimize (command, cold)", "status": rep["status"],
           "success": p.returncode == 0, "wall_s": wall, "iterations": steps,
           "per_iter_s": wall / max(steps, 1), "max_abs_cos": rep["max_abs_cos"],
           "max_planarity": rep["max_planarity"], "capped": rep["status"] == -5,
           "solver_s": rep["wall_s"], "exit": p.returncode}
    out.update(_geometry(V, F, X))
    return out


def run_scipy_close(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float,
                    close: float = 1.0, decay: float = 0.5) -> dict[str, Any]:
    """``least_squares`` (trf, lsmr, analytic sparse Jacobian) on the hard residuals plus a
    closeness to the input positions of weight ``close``, multiplied by ``decay`` at every
    Jacobian evaluation (what the issue measured against)."""
    import scipy.sparse as sp
    from scipy.optimize import least_squares

    from checker_cad.solve.inputs import mean_edge_length

    t0 = time.perf_counter()
    problem, x0, measure = _hard_problem(V, F, planar)
    n = x0.shape[0]
    eye = sp.identity(n, format="csr")
    state: dict[str, Any] = {"w": close, "nit": 0, "met": False, "capped": False}

    def fun(x: np.ndarray) -> np.ndarray:
        return np.concatenate([problem.residual(x), math.sqrt(state["w"]) * (x - x0)])

    def jac(x: np.ndarray) -> Any:
        J = sp.vstack([problem.evaluate(x)[1], math.sqrt(state["w"]) * eye], format="csr")
        state["w"] *= decay
        return J

    def callback(intermediate_result: Any) -> None:
        state["nit"] += 1
        c, p = measure(intermediate_result.x)
        if c <= TOL_COS and p <= TOL_PLAN:
            state["met"] = True
            raise StopIteration
        if time.perf_counter() - t0 > cap_s:
            state["capped"] = True
            raise StopIteration

    res = least_squares(fun, x0, jac=jac, method="trf", tr_solver="lsmr", x_scale="jac",
                        ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=2000, callback=callback)
    wall = time.perf_counter() - t0
    c, p = measure(res.x)
    Vx = res.x[: 3 * V.shape[0]].reshape(-1, 3) * mean_edge_length(V, F) + V.mean(axis=0)
    out = {"solver": "scipy least_squares trf + decaying closeness", "status": res.status,
           "success": bool(state["met"] or (c <= TOL_COS and p <= TOL_PLAN)), "wall_s": wall,
           "iterations": state["nit"], "per_iter_s": wall / max(state["nit"], 1),
           "max_abs_cos": c, "max_planarity": p, "capped": state["capped"],
           "nfev": int(res.nfev)}
    out.update(_geometry(V, F, Vx))
    return out


class _Done(Exception):
    pass


def run_scipy(V: np.ndarray, F: np.ndarray, planar: bool, cap_s: float) -> dict[str, Any]:
    from scipy.optimize import least_squares

    from checker_cad.solve.inputs import mean_edge_length

    # timed from the arrays, like ours (whose optimize() builds the same problem inside it):
    # scaling, the white quads and the residual objects with their sparsity pattern
    t0 = time.perf_counter()
    problem, x0, measure = _hard_problem(V, F, planar)
    setup = time.perf_counter() - t0
    state: dict[str, Any] = {"nit": 0, "x": x0, "met": False, "capped": False}

    def fun(x: np.ndarray) -> np.ndarray:
        return problem.residual(x)

    def jac(x: np.ndarray) -> Any:
        return problem.evaluate(x)[1]

    def callback(intermediate_result: Any) -> None:
        state["nit"] += 1
        state["x"] = intermediate_result.x
        c, p = measure(intermediate_result.x)
        if c <= TOL_COS and p <= TOL_PLAN:
            state["met"] = True
            raise StopIteration
        if time.perf_counter() - t0 > cap_s:
            state["capped"] = True
            raise StopIteration

    res = least_squares(fun, x0, jac=jac, method="trf", tr_solver="lsmr", x_scale="jac",
                        ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=2000, callback=callback)
    wall = time.perf_counter() - t0
    c, p = measure(res.x)
    return {
        "solver": "scipy least_squares trf",
        "status": res.status,
        "success": bool(state["met"] or (c <= TOL_COS and p <= TOL_PLAN)),
        "wall_s": wall,
        "iterations": state["nit"],
        "per_iter_s": wall / max(state["nit"], 1),
        "max_abs_cos": c,
        "max_planarity": p,
        "capped": state["capped"],
        "nfev": int(res.nfev),
        "setup_s": setup,
        **_geometry(V, F, res.x[: 3 * V.shape[0]].reshape(-1, 3) * mean_edge_length(V, F)
                    + V.mean(axis=0)),
    }


def _fresh(run: Any) -> Any:
    """``run`` after dropping the shared PARDISO analysis (if PARDISO was used)."""
    from checker_cad.solve import pardiso

    for solver in pardiso._SHARED_PARDISO:
        solver.reset()
    return run


def child(case: str, planar: bool, solver: str, cap_s: float) -> None:
    Vw, Fw = freeform_grid(4, 4, seed=1)  # warm-up: imports and first-call costs
    run = {"ours": run_ours, "core": run_core, "scipy": run_scipy, "cli": run_cli,
           "scipy_close": run_scipy_close, "cmd": run_cmd}[solver]
    run(Vw, Fw, planar, cap_s)
    if solver == "ours" and planar:
        # once per process: importing pypardiso and setting up its solver (~0.9 s; the 4x4
        # warm-up is too small to use it). Measured separately and reported as pardiso_init_s.
        from checker_cad.solve.linsolve import shared_pardiso

        t_init = time.perf_counter()
        shared_pardiso()
        pardiso_init_s = time.perf_counter() - t_init
    else:
        pardiso_init_s = 0.0
    V, F = load_case(case)
    out = run(V, F, planar, cap_s)
    if out["wall_s"] < REPEAT_BELOW_S and not out.get("capped"):
        # single runs are noisy (shared machine, first-call effects): the median of three, the
        # same for both solvers; all three wall times are kept in the row. PARDISO's analysis
        # is dropped before each repeat, so every run pays for it like the first one
        runs = [out] + [_fresh(run)(V, F, planar, cap_s) for _ in range(2)]
        walls = [r["wall_s"] for r in runs]
        out = sorted(runs, key=lambda r: r["wall_s"])[1]
        out["wall_s_runs"] = walls
        out["per_iter_s"] = out["wall_s"] / max(out["iterations"], 1)
    out.update(case=case, n_faces=int(F.shape[0]), planar=planar, pardiso_init_s=pardiso_init_s,
               peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    print("RESULT " + json.dumps(out))


def spawn(case: str, planar: bool, solver: str, cap_s: float, timeout: float,
          baseline: str | None = None) -> dict[str, Any]:
    """One case in a fresh process. ``solver`` ``"X@base"``: solver ``X`` with the checkout
    ``baseline`` first on ``PYTHONPATH`` (the code before a change, in the same run)."""
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    if solver.endswith("@base"):
        if not baseline:
            return {"case": case, "solver": solver, "planar": planar,
                    "error": "X@base needs --baseline DIR"}
        solver = solver[:-5]
        env["PYTHONPATH"] = os.pathsep.join([baseline] + [p for p in (
            os.environ.get("PYTHONPATH", ""),) if p])
    cmd = [sys.executable, __file__, "--child", case, "--solver", solver, "--cap", str(cap_s)]
    if planar:
        cmd.append("--planar")
    try:
        p = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=timeout,
                           env=env)
    except subprocess.TimeoutExpired:
        return {"case": case, "solver": solver, "planar": planar, "error": f"timeout {timeout}s"}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"case": case, "solver": solver, "planar": planar,
            "error": (p.stderr.strip().splitlines() or ["no output"])[-1][:120]}


def probe_memory(gb: float) -> tuple[float, float]:
    """Touch ``gb`` GB of fresh memory in a throw-away process; ``(seconds, MB/s)``.

    On the virtual machines we benchmark on, guest memory is backed by the host on first
    touch, at 100-180 MB/s instead of 2-5 GB/s: 80 MB blocks took 0.02 s each up to about
    300 MB, then 0.4-0.8 s each. Memory freed by a process is cold again within 20 s (the
    host takes it back), so touching memory up front does not warm it for later cases; the
    rate only tells the reader what the first run of each large case paid (the 100k E_plan
    run peaks at 2.1 GB: its first run took 29-30 s against 22-24 s for the repeats).
    """
    if gb <= 0:
        return 0.0, math.nan
    code = ("import numpy as np\n"
            f"k = [np.ones(32 * 1024 * 1024) for _ in range({max(1, int(gb * 4))})]\n")
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=False, timeout=900)
    dt = time.perf_counter() - t
    return dt, max(1, int(gb * 4)) * 256.0 / dt


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="1k/10k grids and the meshes only")
    ap.add_argument("--out", default=None, help="also write the Markdown table here")
    ap.add_argument("--memory-probe", type=float, default=0.5, metavar="GB",
                    help="measure the first-touch rate of this much memory before the runs "
                         "(see probe_memory; default 0.5, 0 to skip)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--solver", default="ours", help=argparse.SUPPRESS)
    ap.add_argument("--planar", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cap", type=float, default=60.0,
                    help="with --hard: the time cap of each run, seconds (default 60)")
    ap.add_argument("--cases", default=None,
                    help="with --hard: only these comma-separated cases (e.g. saddle100-j20-s0)")
    ap.add_argument("--solvers", default=None,
                    help="with --hard: only these comma-separated solvers (cli, cmd, ours, "
                         "scipy, scipy_close)")
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="with --hard: a checkout (e.g. from git archive) for the solvers "
                         "named X@base (cli@base, ours@base): the code before, same run")
    ap.add_argument("--hard", action="store_true",
                    help="the hard inputs (jittered, sheared, wave facade) against scipy")
    args = ap.parse_args()
    if args.child:
        child(args.child, args.planar, args.solver, args.cap)
        return
    if args.hard:
        hard_main(args)
        return
    cap = 20.0 if args.quick else 60.0
    grids = ["grid32", "grid100"] + ([] if args.quick else ["grid316"])
    meshes = sorted(p.stem for p in MESHES.glob("*.obj")) if MESHES.is_dir() else []
    plan: list[tuple[str, bool, str]] = []
    for g in grids:
        plan += [(g, False, "ours"), (g, False, "scipy")]
    for g in grids:
        if g == "grid32" or not args.quick or g == "grid100":
            plan += [(g, True, "ours")]
            if g != "grid316":
                plan += [(g, True, "scipy")]
    for m in meshes:
        plan += [(m, False, "ours"), (m, False, "scipy")]
    # our LM on scipy's problem object (E_orth cases): the solvers without the interface
    plan = [q for p in plan for q in ([p, (p[0], False, "core")]
                                      if p[2] == "scipy" and not p[1] else [p])]
    plan.sort(key=lambda p: p[0] == "grid316" and p[1])  # the heaviest case last
    t0 = time.perf_counter()
    probe_s, probe_rate = probe_memory(args.memory_probe)
    if args.memory_probe > 0:
        print(f"  memory probe: {args.memory_probe:g} GB of fresh memory in {probe_s:.1f} s "
              f"({probe_rate:.0f} MB/s)", file=sys.stderr, flush=True)
    rows = []
    for case, planar, solver in plan:
        # the 100k planar case gets a longer cap so that its real time to the target shows
        # (scipy is not run on it: at 10k it does not reach the target in 60 s)
        c = 150.0 if (case == "grid316" and planar and not args.quick) else cap
        r = spawn(case, planar, solver, c, timeout=c * 3 + 120)
        r["solver"] = {"scipy": "scipy least_squares trf", "ours": "checker_cad LM",
                       "core": "checker_cad run_lm, same problem"}[solver]
        r["_short"] = solver
        rows.append(r)
        print(f"  {case:34s} {'plan' if planar else 'orth'} {solver:5s} "
              f"{_fmt(r.get('wall_s'))} s status {r.get('status', r.get('error'))}",
              file=sys.stderr, flush=True)
    md = table_rows(rows)
    cpu = _cpu_model()
    header = (f"Machine: {cpu}, {os.cpu_count()} cores; Python {platform.python_version()}; "
              f"date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; total "
              f"{time.perf_counter() - t0:.0f} s; target max|cos| <= {TOL_COS:g}, planarity "
              f"<= {TOL_PLAN:g} x mean edge; fresh memory backed at "
              + (f"{probe_rate:.0f} MB/s" if args.memory_probe > 0 else "(not probed)")
              + ".\n\n")
    text = header + md + "\n"
    print(text)
    if args.out:
        out = Path(args.out)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out)


def table_rows(rows: list[dict[str, Any]]) -> str:
    pairs: dict[tuple[str, bool], dict[str, dict[str, Any]]] = {}
    for r in rows:
        pairs.setdefault((r["case"], r["planar"]), {})[r["_short"]] = r
    head = ("| case | quads | terms | solver | status | wall s | iters | s/iter | max abs cos "
            "| planarity | peak RSS MB | ours / scipy time | runs s | setup s |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        terms = "orth+plan" if r["planar"] else "orth"
        if "error" in r:
            lines.append(f"| {r['case']} | - | {terms} | {r['solver']} | {r['error']} |"
                         + " - |" * 9)
            continue
        ratio = "-"
        pair = pairs[(r["case"], r["planar"])]
        if r["_short"] != "scipy" and "scipy" in pair and "wall_s" in pair["scipy"]:
            s = pair["scipy"]
            ratio = f"{r['wall_s'] / s['wall_s']:.3f}"
            if not s.get("success"):
                ratio += " (scipy missed target)"
        status = f"{r['status']} {'ok' if r.get('success') else 'FAIL'}"
        if r.get("capped"):
            status += " (time cap)"
        lines.append(
            f"| {r['case']} | {r['n_faces']} | {terms} | {r['solver']} | {status} | "
            f"{_fmt(r['wall_s'])} | {r['iterations']} | {_fmt(r['per_iter_s'])} | "
            f"{_fmt(r['max_abs_cos'], '.1e')} | {_fmt(r['max_planarity'], '.1e')} | "
            f"{_fmt(r['peak_rss_mb'], '.0f')} | {ratio} | "
            f"{', '.join(_fmt(w) for w in r.get('wall_s_runs', [r['wall_s']]))} | "
            f"{_fmt(r['setup_s'], '.2g') if 'setup_s' in r else 'in wall'} |"
        )
    return "\n".join(lines)


HARD_CASES = (["saddle100-j20-s0", "saddle100-j20-s1", "saddle100-j20-s2",
               "saddle100-j10-s0", "saddle100-j10-s1", "saddle100-j30-s0", "saddle100-j30-s1",
               "shear100-h50-j10-s0", "shear100-h100-j10-s0", "wave50"])
"""The hard inputs of ``--hard`` (10k quads, the wave facade 2.5k), each run by the CLI's
default path, by ``optimize()`` with its defaults, by scipy on the hard residuals and by scipy
with the decaying closeness; then the 100k jittered grid (E_orth, ``optimize()`` and scipy)."""


def hard_main(args: Any) -> None:
    """``--hard``: the table of the hard inputs (each run capped at ``--cap`` s, 60 s by
    default)."""
    cap = float(args.cap)
    cases = HARD_CASES if not args.cases else args.cases.split(",")
    solvers = (args.solvers.split(",") if args.solvers
               else ["cli", "cmd", "ours", "scipy", "scipy_close"])
    # interleaved (case by case, solver by solver): a change of machine load hits both sides
    plan = [(c, s) for c in cases for s in solvers]
    if not args.quick and not args.cases:
        plan += [("saddle316-j20-s0", s) for s in ("ours", "cli", "scipy")]
    t0 = time.perf_counter()
    rows = []
    for case, solver in plan:
        r = spawn(case, False, solver, cap, timeout=cap * 3 + 120, baseline=args.baseline)
        r["_short"] = solver
        r.setdefault("solver", solver)
        rows.append(r)
        print(f"  {case:24s} {solver:11s} {_fmt(r.get('wall_s'))} s status "
              f"{r.get('status', r.get('error'))} iters {r.get('iterations')}",
              file=sys.stderr, flush=True)
    header = (f"Machine: {_cpu_model()}, {os.cpu_count()} cores; Python "
              f"{platform.python_version()}; date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
              f"; load average at the end {os.getloadavg()[0]:.1f}; total "
              f"{time.perf_counter() - t0:.0f} s; target max|cos| <= {TOL_COS:g}.\n\n")
    text = header + hard_table(rows) + "\n"
    print(text)
    if args.out:
        out = Path(args.out)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out)


def hard_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of ``--hard``: time ratios against scipy with closeness (``/ scipy+c``)
    and on the hard residuals alone (``/ scipy``); ``solver s`` is the optimizer's own time
    inside the CLI rows (``wall s`` is the whole path)."""
    by = {(r["case"] if "case" in r else "?", r["_short"]): r for r in rows}
    head = ("| case | quads | solver | status | wall s | solver s | steps | max abs cos | flips "
            "| drift / bbox | min diag frac | diag ratio max (p99) | / scipy+c | solver / scipy+c "
            "| / scipy | runs s |")
    lines = [head, "|" + "---|" * 16]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | - | {r['_short']} | {r['error']} |" + " - |" * 12)
            continue
        ratios = []
        for ref, key in (("scipy_close", "wall_s"), ("scipy_close", "solver_s"),
                         ("scipy", "wall_s")):
            s = by.get((r["case"], ref))
            ok = (s is not None and "wall_s" in s and r.get(key) is not None
                  and r["_short"] not in ("scipy", "scipy_close"))
            ratios.append(f"{r[key] / s['wall_s']:.2f}" + ("" if s.get("success") else " (x)")
                          if ok else "-")
        status = f"{r['status']} {'ok' if r.get('success') else 'FAIL'}"
        lines.append(
            f"| {r['case']} | {r['n_faces']} | {r['_short']} | {status} | {_fmt(r['wall_s'])} | "
            f"{_fmt(r.get('solver_s'))} | "
            f"{r['iterations']} | {_fmt(r['max_abs_cos'], '.1e')} | {r.get('flipped', '-')} | "
            f"{_fmt(r.get('drift_rel_bbox'), '.1e')} | {_fmt(r.get('min_diagonal_fraction'), '.3f')}"
            f" | {_fmt(r.get('diag_ratio_max'), '.3g')} ({_fmt(r.get('diag_ratio_p99'), '.3g')})"
            f" | {ratios[0]} | {ratios[1]} | {ratios[2]} | "
            f"{', '.join(_fmt(w) for w in r.get('wall_s_runs', [r['wall_s']]))} |")
    return "\n".join(lines)


def _cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], check=False, capture_output=True, text=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


if __name__ == "__main__":
    main()

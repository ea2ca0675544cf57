"""Studies on real Dask clusters: a LocalCluster of 2 worker processes, a study killed with
SIGKILL half-way and resumed, and a scheduler with two workers started as subprocesses.

Every file is re-read independently (pyarrow, csv, json, numpy, matplotlib's PNG reader)."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from checker_cad.cli.study import load_spec  # noqa: E402
from checker_cad.pipeline.study import StudyError, run_study  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "checker_cad.cli", "study", *map(str, args)],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)


def _rows_on_disk(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "rows").glob("*.json")}


def _runs(out: Path, key: str) -> dict:
    return json.loads((out / "variants" / key / "study_runs.json").read_text())


def _corner_dev(pattern_json: Path) -> float:
    d = json.loads(pattern_json.read_text())
    P = np.asarray(d["vertices"], dtype=float)
    worst = 0.0
    for f in d["black"]:
        Q = P[f]
        a, b = np.roll(Q, 1, axis=0) - Q, np.roll(Q, -1, axis=0) - Q
        c = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        worst = max(worst, float(np.abs(np.degrees(np.arccos(np.clip(c, -1, 1))) - 90).max()))
    return worst


def test_six_variants_on_a_local_cluster(tmp_path):
    """rot4 is no symmetry of the hexagon: those two variants fail, are recorded, and the
    study goes on; re-running the spec runs nothing."""
    import matplotlib.image as mpimg
    import pyarrow.parquet as pq

    spec = load_spec({"base": {"tile": "hexagon:2"},
                      "grid": {"lam": [0.4, 0.6], "symmetry": ["none", "rot2", "rot4"]},
                      "options": {"time_limit": 5, "workers": 1},
                      "report": {"sort_by": "max_angle_dev_deg", "pareto": ["classes", "wall_s"]}})
    out = tmp_path / "study"
    states = []
    report = run_study(spec, out=out, workers=2, on_progress=states.append)
    assert report.total == 6 and report.skipped == 0 and not report.lost
    assert report.counts == {"ok": 4, "failed": 2} and not report.success
    assert states[-1]["done"] == 6 and states[-1]["failed"] == 2

    table = pq.read_table(out / "results.parquet").to_pylist()
    with open(out / "results.csv", newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(table) == len(csv_rows) == 6
    assert [r["key"] for r in table] == [r["key"] for r in csv_rows] == [v.key for v in spec.variants]
    workers = set()
    for r, v in zip(table, spec.variants):
        folder = out / "variants" / v.key
        assert r["lam"] == v.params["lam"] and r["symmetry"] == v.params["symmetry"]
        assert _runs(out, v.key) == {"starts": 1, "completions": 1}
        workers.add(r["worker"])
        if v.params["symmetry"] == "rot4":
            assert r["status"] == "failed" and "SymmetryError" in r["error"] and "rot4" in r["error"]
            assert r["max_angle_dev_deg"] is None and not (folder / "tiling.json").exists()
            continue
        assert r["status"] == "ok" and r["error"] is None
        # the files `checker-cad tile` writes, re-read
        for name in ("tiling.json", "control.obj", "pattern.json", "pattern.svg", "pattern.png",
                     "pattern.dxf"):
            assert (folder / name).stat().st_size > 0, name
        assert abs(r["max_angle_dev_deg"] - _corner_dev(folder / "pattern.json")) < 1e-9
        assert r["n_black"] == len(json.loads((folder / "pattern.json").read_text())["black"])
        assert r["tiles"] == len(json.loads((folder / "tiling.json").read_text())["tiles"])
        assert float(csv_rows[r["variant"] - 1]["lam"]) == v.params["lam"]
    assert len(workers) == 2 and all(w.startswith("tcp://") for w in workers)
    for png in ("contact_sheet.png", "pareto.png"):
        img = mpimg.imread(str(out / png))
        assert img.shape[0] > 200 and img.std() > 0.05  # a picture, not a blank page

    again = run_study(spec, out=out, workers=2)
    assert again.skipped == 6 and again.counts == {"ok": 4, "failed": 2}
    assert all(_runs(out, v.key)["starts"] == 1 for v in spec.variants)

    other = load_spec({"base": {"tile": "hexagon:2"}, "grid": {"lam": [0.5]}})
    with pytest.raises(StudyError, match="holds another study's results.*--force"):
        run_study(other, out=out)
    took = run_study(other, out=out, force=True)
    assert took.counts == {"ok": 1} and len(_rows_on_disk(out)) == 1
    assert sorted(p.name for p in (out / "variants").iterdir()) == [other.variants[0].key]


SLOW_SPEC = """
[base]
tile = "12gon:2"
[grid]
lam = [0.4, 0.6]
time_limit = [0.5, 1.0, 1.5]
[options]
style = "smooth"
workers = 1
"""


def _children(pid: int) -> list:
    import psutil

    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def test_killed_study_resumes_and_loses_nothing(tmp_path):
    import psutil
    import pyarrow.parquet as pq

    spec_path = tmp_path / "slow.toml"
    spec_path.write_text(SLOW_SPEC)
    out = tmp_path / "study"
    proc = _cli(spec_path, "--out", out, "--workers", 2, "--no-progress")
    before: dict = {}
    kids: list = []
    while proc.poll() is None:
        kids = _children(proc.pid) or kids
        before = _rows_on_disk(out) if (out / "rows").is_dir() else {}
        if before:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()  # still running with a first row on disk
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(kids, timeout=60)
    assert not alive  # the cluster's worker processes die with the client
    before = _rows_on_disk(out)
    assert 1 <= len(before) < 6
    assert not list((out / "rows").glob(".*"))  # no half-written row left behind

    proc = _cli(spec_path, "--out", out, "--workers", 2, "--no-progress")
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert f"{len(before)} finished earlier (skipped)" in stdout
    after = _rows_on_disk(out)
    assert len(after) == 6  # none lost
    for key, row in after.items():
        runs = _runs(out, key)
        assert runs["completions"] == 1  # no variant ran to the end twice
        if key in before:
            assert runs["starts"] == 1 and row == before[key]  # finished ones were not re-run
        assert row["status"] == "ok"
    assert sorted(r["key"] for r in pq.read_table(out / "results.parquet").to_pylist()) == sorted(after)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout="60s") as c:
        c.wait_for_workers(n, timeout=120)


def test_study_on_a_scheduler_and_two_worker_subprocesses(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=ENV,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL))
        _wait_for_workers(address, 2)
        spec_path = tmp_path / "s.toml"
        spec_path.write_text('[base]\ntile = "hexagon:2"\n[grid]\nlam = [0.3, 0.5, 0.7]\n'
                             '[options]\ntime_limit = 5\nworkers = 1\n')
        out = tmp_path / "study"
        proc = _cli(spec_path, "--out", out, "--scheduler", address, "--no-progress")
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
        rows = _rows_on_disk(out)
        assert len(rows) == 3 and {r["status"] for r in rows.values()} == {"ok"}
        assert sorted(r["lam"] for r in rows.values()) == [0.3, 0.5, 0.7]
        # the tasks ran in the worker subprocesses, not in the client
        assert all(r["worker"].startswith("tcp://127.0.0.1:") for r in rows.values())
        assert all(r["worker"] != address for r in rows.values())
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()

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

from checker_cad.cli.study import load_spec
from checker_cad.pipeline.study import StudyError, run_study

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


SPEC = """
[base]
tile = "12gon:2"
[grid]
lam = [0.4, 0.6]
symmetry = ["none", "rot2", "rot5"]   # rot5 is no symmetry: those two variants raise
[options]
style = "smooth"
time_limit = 1.5
workers = 1
[report]
sort_by = "max_angle_dev_deg"
pareto = ["rect_classes", "wall_s"]
"""


def _children(pid: int) -> list:
    import psutil

    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _wait_for_first_row(proc, out: Path, more_than: int = 0) -> list:
    """Wait until ``proc`` has more than ``more_than`` rows on disk; its child processes."""
    kids: list = []
    while proc.poll() is None and not ((out / "rows").is_dir()
                                       and len(_rows_on_disk(out)) > more_than):
        kids = _children(proc.pid) or kids
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()  # still running with a first row on disk
    return _children(proc.pid) or kids


def test_six_variants_killed_half_way_and_resumed(tmp_path):
    """A 6-variant study on a LocalCluster of 2 workers, interrupted (SIGINT) after its first
    row, SIGKILLed after a further row and run again: every variant has exactly one completed
    run, finished ones never start again, failures are rows, the files are there."""
    import matplotlib.image as mpimg
    import psutil
    import pyarrow.parquet as pq

    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    spec = load_spec(spec_path)
    out = tmp_path / "study"
    proc = _cli(spec_path, "--out", out, "--workers", 2, "--no-progress")
    _wait_for_first_row(proc, out)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130 and "interrupted by SIGINT" in stderr, stderr
    interrupted = _rows_on_disk(out)
    assert 1 <= len(interrupted) < 6

    proc = _cli(spec_path, "--out", out, "--workers", 2, "--no-progress")
    kids = _wait_for_first_row(proc, out, more_than=len(interrupted))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _, alive = psutil.wait_procs(kids, timeout=60)
    assert not alive  # the cluster's worker processes die with the client
    before = _rows_on_disk(out)
    # on an idle machine the variants in flight may finish before the kill lands (the two
    # failing ones fail at once): all 6 may be done, the resume below then skips them all
    assert len(interrupted) < len(before) <= 6
    assert all(before[k] == r for k, r in interrupted.items())
    assert not list((out / "rows").glob(".*"))  # no half-written row left behind

    proc = _cli(spec_path, "--out", out, "--workers", 2, "--no-progress")
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 1, stderr  # two variants failed
    assert f"6: 2 failed, 4 ok; {len(before)} finished earlier (skipped)" in stdout
    after = _rows_on_disk(out)
    assert sorted(after) == sorted(v.key for v in spec.variants)  # none lost
    for key, row in after.items():
        runs = _runs(out, key)
        assert runs["completions"] == 1  # no variant ran to the end twice
        if key in before:
            assert runs["starts"] == 1 and row == before[key]  # finished ones were not re-run

    table = pq.read_table(out / "results.parquet").to_pylist()
    with open(out / "results.csv", newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert [r["key"] for r in table] == [r["key"] for r in csv_rows] == [v.key for v in spec.variants]
    workers = set()
    for r, v in zip(table, spec.variants):
        folder = out / "variants" / v.key
        assert r["lam"] == v.params["lam"] and r["symmetry"] == v.params["symmetry"]
        assert float(csv_rows[r["variant"] - 1]["lam"]) == v.params["lam"]
        workers.add(r["worker"])
        if v.params["symmetry"] == "rot5":
            assert r["status"] == "failed" and "rot5" in r["error"], r["error"]
            assert r["max_angle_dev_deg"] is None and not (folder / "tiling.json").exists()
            assert "Traceback" in (folder / "error.txt").read_text()
            continue
        assert r["status"] == "ok" and r["error"] is None
        for name in ("tiling.json", "control.obj", "pattern.json", "pattern.svg", "pattern.png",
                     "pattern.dxf"):  # the files `checker-cad tile` writes
            assert (folder / name).stat().st_size > 0, name
        assert abs(r["max_angle_dev_deg"] - _corner_dev(folder / "pattern.json")) < 1e-9
        assert r["n_black"] == len(json.loads((folder / "pattern.json").read_text())["black"])
        assert r["tiles"] == len(json.loads((folder / "tiling.json").read_text())["tiles"])
    assert len(workers) >= 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
    for png in ("contact_sheet.png", "pareto.png"):
        img = mpimg.imread(str(out / png))
        assert img.shape[0] > 200 and img.std() > 0.05  # a picture, not a blank page

    proc = _cli(spec_path, "--out", out, "--no-progress")  # all finished: nothing runs
    stdout, _ = proc.communicate(timeout=300)
    assert "6 finished earlier (skipped)" in stdout
    assert all(_runs(out, k)["starts"] == after[k]["starts"] for k in after)


def test_force_takes_over_another_study(tmp_path):
    from distributed import Client, LocalCluster

    out = tmp_path / "study"
    kit = {"thickness": 0.05, "density": 2.5}  # `checker-cad kit` of each tiling
    first = load_spec({"base": {"tile": "hexagon:2"}, "grid": {"lam": [0.6]},
                       "options": {"time_limit": 5, "workers": 1}, "kit": kit})
    other = load_spec({"base": {"tile": "hexagon:2"}, "grid": {"lam": [0.6, 0.5]},
                       "options": {"time_limit": 5, "workers": 1}, "kit": kit})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster, \
            Client(cluster) as client:
        states = []
        r = run_study(first, client, out=out, on_progress=states.append)
        assert r.counts == {"ok": 1} and r.success and states[-1]["done"] == 1
        with pytest.raises(StudyError, match="holds another study's results.*--force"):
            run_study(other, client, out=out)
        r = run_study(other, client, out=out, force=True)
    shared = first.variants[0].key  # lam 0.6 is in both: kept, not run again
    assert other.variants[0].key == shared and r.skipped == 1 and r.counts == {"ok": 2}
    assert _runs(out, shared)["starts"] == 1
    assert sorted(_rows_on_disk(out)) == sorted(v.key for v in other.variants)
    assert sorted(p.name for p in (out / "variants").iterdir() if p.is_dir()
                  and not p.name.startswith(".")) == sorted(v.key for v in other.variants)
    import trimesh

    for key, row in _rows_on_disk(out).items():
        kit_dir = out / "variants" / key / "kit"
        manifest = json.loads((kit_dir / "manifest.json").read_text())
        stl = trimesh.load(kit_dir / "kit.stl", force="mesh")
        assert stl.is_watertight and abs(stl.volume - manifest["total_volume"]) < 1e-6 * stl.volume
        assert row["n_panels"] == manifest["n_panels"] == row["n_black"] + row["n_white"]
        assert row["mass"] == pytest.approx(2.5 * stl.volume, rel=1e-6)
        assert row["total_area"] == pytest.approx(manifest["total_area"])
        assert row["classes"] == len(manifest["classes"]["classes"]) >= 1  # the kit's classes
        assert row["rect_classes"] >= 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_dask(port: int, n_workers: int = 2) -> list:
    """``dask scheduler`` on 127.0.0.1:port and ``n_workers`` ``dask worker`` subprocesses."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], env=ENV,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs += [subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads",
                                "1", "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL) for _ in range(n_workers)]
    with Client(address, timeout="60s") as c:
        c.wait_for_workers(n_workers, timeout=120)
    return procs


def _stop(procs: list, sig: int = signal.SIGTERM) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(sig)
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_scheduler_and_workers_as_subprocesses_lost_and_resumed(tmp_path):
    """--scheduler with a real scheduler and two workers; the scheduler SIGKILLed after the
    first row: the study says what was lost, and a re-run on a new scheduler finishes it with
    no variant run twice."""
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC.replace('"rot2", "rot5"', '"rot2"')  # 4 variants, all fine
                         .replace("time_limit = 1.5", "time_limit = 1.0"))
    out = tmp_path / "study"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = _start_dask(port)
    try:
        proc = _cli(spec_path, "--out", out, "--scheduler", address, "--no-progress")
        _wait_for_first_row(proc, out)
        procs[0].kill()  # the scheduler dies
        stdout, stderr = proc.communicate(timeout=300)
        _stop(procs[1:], signal.SIGKILL)  # its workers die too, with whatever they ran
        first = _rows_on_disk(out)
        if len(first) < 4:  # (the workers may finish everything before they hear of it)
            assert proc.returncode == 1 and "LOST" in stdout, (stdout, stderr)
        procs = _start_dask(port)
        proc = _cli(spec_path, "--out", out, "--scheduler", address, "--no-progress")
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
    finally:
        _stop(procs)
    rows = _rows_on_disk(out)
    assert len(rows) == 4 and {r["status"] for r in rows.values()} == {"ok"}
    assert sorted((r["lam"], r["symmetry"]) for r in rows.values()) == [
        (0.4, "none"), (0.4, "rot2"), (0.6, "none"), (0.6, "rot2")]
    for key, row in rows.items():
        assert _runs(out, key)["completions"] == 1
        # the tasks ran in the worker subprocesses, not in the client or the scheduler
        assert row["worker"].startswith("tcp://127.0.0.1:") and row["worker"] != address
        if key in first:
            assert row == first[key]


def test_kit_options_vary_in_a_study(tmp_path):
    """Issue 20: a `checker-cad kit` option varies in [grid] (joint = gap, mitre): one row per
    joint, and each variant's kit/ was made with its own joint (manifest, STL volumes)."""
    import trimesh
    from distributed import Client, LocalCluster

    spec = load_spec({"base": {"tile": "hexagon:2"}, "grid": {"joint": ["gap", "mitre"]},
                      "options": {"time_limit": 5, "workers": 1},
                      "kit": {"thickness": 0.05, "density": 2.0}})
    out = tmp_path / "study"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster, \
            Client(cluster) as client:
        r = run_study(spec, client, out=out)
    assert r.counts == {"ok": 2}
    rows = {row["joint"]: row for row in _rows_on_disk(out).values()}
    assert sorted(rows) == ["gap", "mitre"]
    with open(out / "results.csv", newline="") as fh:
        assert sorted(row["joint"] for row in csv.DictReader(fh)) == ["gap", "mitre"]
    volume = {}
    for joint, row in rows.items():
        kit_dir = Path(row["folder"]) / "kit"
        manifest = json.loads((kit_dir / "manifest.json").read_text())
        assert manifest["joint"] == joint and row["n_panels"] == manifest["n_panels"]
        stl = trimesh.load(kit_dir / "kit.stl", force="mesh", process=False)
        volume[joint] = float(stl.volume)
        assert volume[joint] == pytest.approx(manifest["total_volume"], rel=1e-6)
        assert row["mass"] == pytest.approx(2.0 * volume[joint], rel=1e-6)
    assert rows["gap"]["n_panels"] == rows["mitre"]["n_panels"]
    assert volume["mitre"] > volume["gap"]  # mitred panels fill the joints the gaps leave

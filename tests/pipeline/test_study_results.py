"""A study's figures from pattern.json, its tables (mixed columns) and its Pareto front."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from checker_cad.pipeline.study_variant import pattern_figures
from checker_cad.render.study_plots import pareto_front


def test_pattern_figures_of_known_faces(tmp_path):
    V = [[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0],            # a 2 x 1 rectangle
         [5, 0, 0], [6, 0, 0], [6, 1, 0], [5, 1, 0],            # a unit square
         [8, 0, 0], [9, 0, 0], [9, 2, 0], [8, 2, 0],            # 1 x 2: congruent to the first
         [0, 5, 0], [1, 5, 0], [1.5, 6, 0], [0.5, 6, 0]]        # a parallelogram
    p = tmp_path / "pattern.json"
    p.write_text(json.dumps({"vertices": V, "black": [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]],
                             "white": [[12, 13, 14, 15]]}))
    f = pattern_figures(p)
    assert f["n_black"] == 3 and f["n_white"] == 1
    assert f["rect_classes"] == 2 and f["max_angle_dev_deg"] < 1e-9
    assert f["aspect_min"] == pytest.approx(1.0) and f["aspect_max"] == pytest.approx(2.0)
    # the same file with the parallelogram black: its corners are 63.4 / 116.6 degrees
    d = json.loads(p.read_text())
    d["black"].append(d["white"].pop())
    p.write_text(json.dumps(d))
    dev = 90 - np.degrees(np.arctan2(1.0, 0.5))
    assert pattern_figures(p)["max_angle_dev_deg"] == pytest.approx(dev)
    assert pattern_figures(tmp_path / "missing.json") == {}


def test_tables_keep_one_type_per_column(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    from checker_cad.io.study_results import write_results_csv, write_results_parquet

    rows = [{"key": "a", "tolerance": "none", "lam": 0.3, "n": 1, "ok": True},
            {"key": "b", "tolerance": 0.001, "lam": 1, "n": None, "ok": False, "extra": "x"}]
    write_results_parquet(tmp_path / "r.parquet", rows)
    write_results_csv(tmp_path / "r.csv", rows)
    t = pq.read_table(tmp_path / "r.parquet")
    types = {f.name: str(f.type) for f in t.schema}
    assert types == {"key": "string", "tolerance": "string", "lam": "double", "n": "int64",
                     "ok": "bool", "extra": "string"}
    assert t.column("tolerance").to_pylist() == ["none", "0.001"]
    assert t.column("lam").to_pylist() == [0.3, 1.0] and t.column("extra").to_pylist() == [None, "x"]
    with open(tmp_path / "r.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    assert got[0]["extra"] == "" and got[1]["tolerance"] == "0.001" and got[0]["ok"] == "True"


def test_pareto_front_minimises_both():
    x = [1, 2, 3, 1, 4]
    y = [5, 2, 1, 6, 1]
    assert pareto_front(x, y) == [0, 1, 2]  # (1, 6) and (4, 1) are dominated

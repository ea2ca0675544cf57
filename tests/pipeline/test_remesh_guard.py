"""The remesh check (checker_cad.pipeline.remesh_guard): every principal route's control mesh
is checked before it is optimised; a route that fails it is rejected, its reason recorded in
report.json, and the next route taken. Checked from the written files with code of its own."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from checker_cad.pipeline.remesh_guard import FOLD_COVERAGE_BAND, check_control_mesh
from tests.adapters.test_umbilic_split import read_obj_plain
from tests.cli._checks import occ_distance


def grid(n: int = 5, h: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat ``n x n`` quad grid in z = 0 (vertices (n+1)^2, quads counter-clockwise)."""
    x = np.arange(n + 1) * h
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    idx = np.arange(V.shape[0]).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return V, F


def flat_check(V: np.ndarray, F: np.ndarray, n: int = 5):
    """The check on the plane z = 0, square [0, n]^2: distances |z|, normals +z."""
    return check_control_mesh(V, F, face_area=float(n * n), distances=np.abs(V[:, 2]),
                              normals=np.tile([0.0, 0.0, 1.0], (len(F), 1)),
                              bbox_diagonal=float(np.hypot(n, n)))


def test_validator_accepts_a_clean_grid_and_rejects_the_bad_ones():
    V, F = grid()
    ok = flat_check(V, F)
    assert ok.ok and ok.reason == "" and abs(ok.coverage - 1.0) < 1e-12
    assert ok.n_flipped == ok.n_folded == ok.n_nonmanifold_edges == 0
    # one interior vertex moved far off the face: distance and coverage fail
    far = V.copy()
    far[14, 2] = 50.0
    bad = flat_check(far, F)
    assert not bad.ok and bad.gross and bad.max_distance == pytest.approx(50.0)
    assert "off the face" in bad.reason and "coverage" in bad.reason and bad.coverage > 1.1
    # a flipped quad (its corners reversed): flipped and its edges mis-oriented
    flip = F.copy()
    flip[7] = flip[7, ::-1]
    bad = flat_check(V, flip)
    assert not bad.ok and bad.n_flipped == 1 and bad.n_nonmanifold_edges > 0
    assert "flipped" in bad.reason and bad.gross  # the mis-oriented edges make it gross
    # a fold-over: an interior vertex pushed in the plane past its neighbours
    fold = V.copy()
    fold[14, :2] += [1.6, 0.0]
    bad = flat_check(fold, F)
    assert not bad.ok and bad.n_folded >= 1 and "folded" in bad.reason and not bad.gross
    # its cells lie twice over the plane (104.8 %): the cone and split routes' band fails that too
    bad = check_control_mesh(fold, F, face_area=25.0, distances=np.abs(fold[:, 2]),
                             normals=np.tile([0.0, 0.0, 1.0], (len(F), 1)), bbox_diagonal=float(np.hypot(5, 5)),
                             band=FOLD_COVERAGE_BAND)
    assert bad.gross and "coverage" in bad.reason and bad.coverage > 1.02
    # a merely non-convex quad is not a fold
    dent = V.copy()
    dent[14, :2] += [0.6, 0.6]
    assert flat_check(dent, F).ok
    # a non-finite vertex fails, it does not pass silently
    nan = V.copy()
    nan[3, 0] = np.nan
    assert not check_control_mesh(nan, F, face_area=25.0, distances=np.full(len(V), np.nan),
                                  normals=np.tile([0.0, 0.0, 1.0], (len(F), 1)),
                                  bbox_diagonal=7.0).ok


def monkey_saddle(c: float = 2e7):
    """z = (x^3 - 3 x y^2) / c over a 4 m square (mm), from a 9 x 9 grid: an umbilic at 0."""
    bd = pytest.importorskip("build123d")
    xs = np.linspace(-2000.0, 2000.0, 9)
    pts = [[bd.Vector(x, y, (x**3 - 3 * x * y**2) / c) for x in xs] for y in xs]
    return bd.Face.make_surface_from_array_of_points(pts)


def test_monkey_saddle_keeps_no_broken_control_mesh(tmp_path, caplog):
    """Measured (edge 350, 5 LM steps): the cone route's mesh covers 23 % of the face with
    flipped quads; it is rejected and named, the split route is taken (112 quads, coverage
    0.999, 1.3e-3 x bbox off the face). Before the check the cone mesh was optimised as it was
    (at edge 250: a non-manifold refusal, exit 2; with c = 1e7 a coverage of 85 %, no kit)."""
    bd = pytest.importorskip("build123d")
    from checker_cad.cli import main

    face = monkey_saddle()
    step = tmp_path / "saddle.step"
    bd.export_step(face, str(step))
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING, logger="checker_cad"):
        code = main(["panelize", str(step), "--planar", "--remesher", "principal", "--edge-length",
                     "350", "--max-iter", "5", "--out", str(out), "--no-progress"])
    assert code in (0, 1)
    rem = json.loads((out / "report.json").read_text())["remesh"]
    bb = face.bounding_box()
    diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
    # the accepted control mesh is inside the band, by the report and by our own measurement
    g = rem["guard"]
    assert g["ok"] and 0.9 <= g["coverage"] <= 1.1 and g["max_distance_rel"] <= 0.02
    assert g["n_flipped"] == g["n_folded"] == g["n_nonmanifold_edges"] == 0
    assert 0.9 <= rem["coverage"] <= 1.1
    V, F = read_obj_plain(out / "control.obj")
    assert np.isfinite(V).all() and 100 <= len(F) <= 200
    assert occ_distance(face.wrapped, V).max() <= 0.02 * diag
    # every rejected route is named with its reason, and the fallback says why
    assert rem["rejected_routes"] and rem["rejected_routes"][0]["route"] == "cones"
    warned = " ".join(m.getMessage() for m in caplog.records)
    assert "route's control mesh is rejected" in warned or "cone route not possible" in warned
    for r in rem["rejected_routes"]:
        assert r["route"] in ("lattice", "cones", "split") and r["reason"]
        if "ok" in r:  # measured and failed: its figures are out of the band
            assert not r["ok"]
    if rem["method"] == "uv-grid":
        assert rem["requested"] == "principal" and rem["fallback_reason"]
        assert rem["rejected_routes"]
        warned = " ".join(m.getMessage() for m in caplog.records)
        assert "will NOT follow the principal curvature directions" in warned
        assert "planar white panels are unlikely" in warned


def test_uv_grid_fallback_of_principal_says_the_diagonals_are_not_principal(monkeypatch, caplog):
    """With the cone and split routes refused, the saddle falls back to the UV grid: the report's
    info names both, the guard's figures are in the band, the warning says planar panels are
    unlikely."""
    pytest.importorskip("build123d")
    from checker_cad.pipeline import remesh, remeshing

    monkeypatch.setattr(remeshing, "_cones_or_reason", lambda *a: "the cone route is off in this test")
    monkeypatch.setattr(remeshing, "_split_or_reason", lambda *a: "the split route is off in this test")
    face = monkey_saddle()
    with caplog.at_level(logging.WARNING, logger="checker_cad"):
        c = remesh(face, edge_length=350.0, method="principal")
    assert c.method == "uv-grid" and c.info["requested"] == "principal"
    assert "the split route is off" in c.info["fallback_reason"]
    g = c.info["guard"]
    assert g["ok"] and 0.9 <= g["coverage"] <= 1.1 and g["max_distance_rel"] <= 0.02
    warned = " ".join(m.getMessage() for m in caplog.records)
    assert "will NOT follow the principal curvature directions" in warned
    assert "planar white panels are unlikely" in warned


def test_a_mesh_folded_over_itself_at_108_percent_is_rejected():
    """A boundary strip of cells lying twice over the face (a layer folded back onto the surface:
    every cell keeps its orientation, no bow tie, no mis-oriented edge) covers 108 % of the
    face's area: the cone and split routes' coverage band (its upper end 1.02) rejects it, where
    90-110 % let such a 108.8 % cone mesh through."""
    V, F = grid(n=5)
    # the outer row x in [4, 5] again, as a second layer of cells on new vertices at the same place
    row = F[np.all(V[F][:, :, 0] >= 4.0 - 1e-12, axis=1)]
    assert len(row) == 5
    used = np.unique(row)
    V2 = np.concatenate([V, V[used]])
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = len(V) + np.arange(len(used))
    overlap = np.concatenate([F, remap[row[:2]]])  # two of its cells doubled: 27 / 25 = 108 %
    assert flat_check(V2, overlap).ok  # the plain lattice's band (0.9-1.1) lets it through
    bad = check_control_mesh(V2, overlap, face_area=25.0, distances=np.abs(V2[:, 2]),
                             normals=np.tile([0.0, 0.0, 1.0], (len(overlap), 1)),
                             bbox_diagonal=float(np.hypot(5, 5)), band=FOLD_COVERAGE_BAND)
    assert bad.n_flipped == bad.n_folded == bad.n_nonmanifold_edges == 0
    assert bad.coverage == pytest.approx(27 / 25) and not bad.ok and "coverage" in bad.reason

"""``checker-cad optimize``: files, report keys, exit codes and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from checker_cad.cli import main
from checker_cad.errors import TargetError
from checker_cad.pipeline.optimize_mesh import parse_ratios  # moved from the CLI
from tests.conftest import shared_mesh_dir

MESHES = shared_mesh_dir()


def _grid_obj(path: Path, n: int = 8, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    V = np.stack([x + 0.3 * y, y, 0.4 * np.sin(x / 2.0) * np.cos(y / 3.0)], -1).reshape(-1, 3)
    V[:, :2] += rng.uniform(-0.25, 0.25, (V.shape[0], 2))
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    lines = [f"v {a:.17g} {b:.17g} {c:.17g}" for a, b, c in V]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    V, F = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            V.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("f "):
            F.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.array(V), np.array(F)


def _angles_deg(P: np.ndarray, quads: np.ndarray) -> np.ndarray:
    out = []
    for k in range(4):
        a = P[quads[:, (k - 1) % 4]] - P[quads[:, k]]
        b = P[quads[:, (k + 1) % 4]] - P[quads[:, k]]
        c = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        out.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    return np.stack(out, 1)


def test_optimize_writes_control_pattern_report(tmp_path, capsys):
    src = _grid_obj(tmp_path / "in.obj")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("not ours")
    rc = main(["optimize", str(src), "--out", str(out), "--no-progress"])
    assert rc == 0
    assert (out / "keep.txt").read_text() == "not ours"
    # manifest.json: the run's id and every file's sha256 (issue 17)
    assert sorted(p.name for p in out.iterdir()) == ["control.obj", "keep.txt", "manifest.json",
                                                      "pattern.json", "preview.png", "report.json"]
    V0, F0 = _read_obj(src)
    V, F = _read_obj(out / "control.obj")
    np.testing.assert_array_equal(F, F0)
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    cos = np.abs(np.einsum("ij,ij->i", d1, d2)) / np.linalg.norm(d1, axis=1) / np.linalg.norm(d2, axis=1)
    report = json.loads((out / "report.json").read_text())
    for key in ("status", "iterations", "max_abs_cos", "max_planarity", "wall_s", "message",
                "success", "history", "max_abs_cos_initial", "max_ratio_error", "flipped_faces",
                "n_faces"):
        assert key in report
    assert report["status"] == 1 and report["success"] is True
    assert report["max_abs_cos"] <= 1e-10 and cos.max() <= 1e-10
    assert report["n_faces"] == len(F) and report["flipped_faces"] == 0
    pat = json.loads((out / "pattern.json").read_text())
    P = np.array(pat["vertices"])
    black = np.array(pat["black"])
    assert len(black) == len(F) and pat["control_face"] == list(range(len(F)))
    np.testing.assert_allclose(_angles_deg(P, black), 90.0, atol=1e-6)
    # diagonal guard figures (QA F10), against an independent measure of control.obj
    L = np.stack([np.linalg.norm(d1, axis=1), np.linalg.norm(d2, axis=1)], 1)
    e1, e2 = V0[F[:, 2]] - V0[F[:, 0]], V0[F[:, 3]] - V0[F[:, 1]]
    L0 = np.stack([np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)], 1)
    assert report["max_diagonal_ratio"] == pytest.approx((L.max(1) / L.min(1)).max(), rel=1e-6)
    assert report["min_diagonal_fraction"] == pytest.approx((L / L0).min(), rel=1e-6)
    assert report["min_diagonal_fraction"] >= 0.1 * (1 - 1e-6)
    assert report["n_diagonal_guard"] >= 0 and report["options"]["min_diagonal"] == 0.1
    text = capsys.readouterr().out
    assert "converged" in text and "long/short" in text
    assert report["warnings"] == [] and "WARNING" not in text
    assert report["max_surface_distance_rel_bbox"] <= 0.01
    # the pattern's distance to the input mesh (issue 14: its vertices are edge midpoints),
    # against a brute-force point-to-triangle distance of its own
    d = _distance_to_triangles(P, V0, np.concatenate([F0[:, [0, 1, 2]], F0[:, [0, 2, 3]]]))
    assert report["pattern_max_surface_distance"] == pytest.approx(d.max(), rel=1e-6, abs=1e-12)
    bbox = np.linalg.norm(V0.max(axis=0) - V0.min(axis=0))
    assert report["pattern_max_surface_distance_rel_bbox"] == pytest.approx(d.max() / bbox, rel=1e-6)
    assert "; pattern " in text


def _distance_to_triangles(P: np.ndarray, V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Distance of every point ``P (k, 3)`` to the triangles ``T (t, 3)`` over ``V``: the
    plane distance where the foot is inside, else the nearest of the three edge segments."""
    A, B, C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    n = np.cross(B - A, C - A)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    X = P[:, None, :]
    h = np.einsum("ktj,tj->kt", X - A, n)
    foot = X - h[..., None] * n
    inside = np.ones(h.shape, dtype=bool)
    seg = np.full(h.shape, np.inf)
    for a, b, c in ((A, B, C), (B, C, A), (C, A, B)):
        side = np.einsum("ktj,tj->kt", np.cross(b - a, foot - a), n) >= 0
        inside &= side
        ab = b - a
        u = np.clip(np.einsum("ktj,tj->kt", X - a, ab) / np.einsum("tj,tj->t", ab, ab), 0, 1)
        seg = np.minimum(seg, np.linalg.norm(X - (a + u[..., None] * ab), axis=2))
    return np.where(inside, np.abs(h), seg).min(axis=1)


def test_preview_is_a_picture_of_the_pattern_and_can_be_switched(tmp_path, monkeypatch):
    import matplotlib.image

    import checker_cad.pipeline.optimize_mesh as cli_opt  # the preview rule lives in the pipeline

    src = _grid_obj(tmp_path / "in.obj")
    assert main(["optimize", str(src), "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert report["preview"] == "preview.png"
    image = matplotlib.image.imread(tmp_path / "a" / "preview.png")[..., :3]
    lum = image.mean(axis=2)
    assert image.shape[0] > 100 and (lum < 0.3).mean() > 0.02 and (lum > 0.6).mean() > 0.2
    assert main(["optimize", str(src), "--out", str(tmp_path / "b"), "--no-progress",
                 "--no-preview"]) == 0
    assert not (tmp_path / "b" / "preview.png").exists()
    assert json.loads((tmp_path / "b" / "report.json").read_text())["preview"] is None
    # above the size limit only on request
    monkeypatch.setattr(cli_opt, "PREVIEW_MAX_FACES", 1)
    assert main(["optimize", str(src), "--out", str(tmp_path / "c"), "--no-progress"]) == 0
    assert not (tmp_path / "c" / "preview.png").exists()
    assert main(["optimize", str(src), "--out", str(tmp_path / "d"), "--no-progress",
                 "--preview"]) == 0
    assert (tmp_path / "d" / "preview.png").stat().st_size > 1000


def _tube_obj(path: Path, nu: int = 24, nv: int = 10) -> Path:
    t = np.arange(nu) * 2 * np.pi / nu
    T, Z = np.meshgrid(t, np.linspace(0.0, 2.0, nv + 1), indexing="ij")
    V = np.stack([np.cos(T), np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(nu * (nv + 1)).reshape(nu, nv + 1)
    nxt = np.roll(idx, -1, axis=0)
    F = np.stack([idx[:, :-1], nxt[:, :-1], nxt[:, 1:], idx[:, 1:]], -1).reshape(-1, 4)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in V] + [
        "f " + " ".join(str(i + 1) for i in q) for q in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_drift_from_the_input_surface_is_warned(tmp_path, capsys):
    """QA F11: --planar --free-shape on an open tube (r = 1, h = 2) converges but changes the
    radius by far more than 1 % of the bbox diagonal: exit code and status stay 'converged',
    and the summary and report.json say that the mesh drifted (without --free-shape the run
    is held near the surface instead: test_optimize_planar_priorities)."""
    src = _tube_obj(tmp_path / "tube.obj")
    out = tmp_path / "o"
    rc = main(["optimize", str(src), "--out", str(out), "--planar", "--free-shape",
               "--no-progress"])
    r = json.loads((out / "report.json").read_text())
    V, _ = _read_obj(out / "control.obj")
    bbox = np.sqrt(2.0**2 + 2.0**2 + 2.0**2)
    # independent measure: radial distance of the vertices from the cylinder that the input
    # quads are inscribed in (the quads lie within 1 - cos(pi/24) < 0.01 of it)
    drift = np.abs(np.linalg.norm(V[:, :2], axis=1) - 1.0).max()
    assert drift > 0.02 * bbox
    assert rc == 0 and r["status"] == 1 and r["success"] is True  # status semantics kept
    assert r["max_surface_distance_rel_bbox"] > 0.01
    assert len(r["warnings"]) == 1 and "drifted from the input surface" in r["warnings"][0]
    text = capsys.readouterr().out
    assert "warning(s)" in text.splitlines()[0] and "WARNING" in text and "drifted" in text


def test_optimize_planar_and_ratios(tmp_path):
    src = _grid_obj(tmp_path / "in.obj", n=8, seed=1)
    out = tmp_path / "o"
    # every white face flat needs 1.9 % of shape change here: with --free-shape it is allowed
    # (without, the run is held within 1 % and names the boundary white faces, exit 1)
    rc = main(["optimize", str(src), "--out", str(out), "--planar", "--free-shape",
               "--no-progress"])
    r = json.loads((out / "report.json").read_text())
    # every white face: the 49 interior ones and the boundary ones (4-point windows)
    assert rc == 0 and r["max_planarity"] <= 1e-8 and r["n_planar_faces"] > 49
    assert r["flatness"]["n_non_flat"] == 0 and r["flatness"]["n_white"] == 81
    out2 = tmp_path / "o2"
    rc = main(["optimize", str(src), "--out", str(out2), "--ratios", "random:1,1.414,1.732:3",
               "--no-progress", "--max-iter", "200"])
    r2 = json.loads((out2 / "report.json").read_text())
    assert rc == 0 and r2["max_ratio_error"] <= 1e-8
    assert r2["options"]["ratios"] == "random:1,1.414,1.732:3"


def test_not_converged_exit_code_1(tmp_path):
    src = _grid_obj(tmp_path / "in.obj", seed=2)
    out = tmp_path / "o"
    rc = main(["optimize", str(src), "--out", str(out), "--max-iter", "1", "--no-progress"])
    r = json.loads((out / "report.json").read_text())
    assert rc == 1 and r["success"] is False and r["status"] == 0
    assert r["max_abs_cos"] < r["max_abs_cos_initial"]


@pytest.mark.parametrize("bad", [["--ratios", "0"], ["--ratios", "1,-2"], ["--ratios", "abc"],
                                 ["--ratios", "1,,2"], ["--ratios", "1e-300"],
                                 ["--ratios", "random:1,5000"],
                                 ["--max-iter", "-1"], ["--lambda", "2"],
                                 ["--min-diagonal", "1"]])
def test_bad_options_exit_2(tmp_path, bad, capsys):
    src = _grid_obj(tmp_path / "in.obj")
    rc = main(["optimize", str(src), "--out", str(tmp_path / "o"), "--no-progress", *bad])
    assert rc == 2
    assert "checker-cad optimize: error:" in capsys.readouterr().err
    assert not (tmp_path / "o" / "report.json").exists()


def test_bad_mesh_files_exit_2(tmp_path, capsys):
    rc = main(["optimize", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "o")])
    assert rc == 2
    tri = tmp_path / "tri.obj"
    tri.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\nf 1 2 3\n")
    assert main(["optimize", str(tri), "--out", str(tmp_path / "o")]) == 2
    assert "face 1" in capsys.readouterr().err
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert main(["optimize", str(nan), "--out", str(tmp_path / "o")]) == 2


def test_parse_ratios():
    np.testing.assert_array_equal(parse_ratios("1.5", 3), [1.5, 1.5, 1.5])
    np.testing.assert_array_equal(parse_ratios("1,2", 5), [1, 2, 1, 2, 1])
    r = parse_ratios("random:1,2,3:7", 200)
    assert set(np.unique(r)) == {1.0, 2.0, 3.0}
    np.testing.assert_array_equal(r, parse_ratios("random:1,2,3:7", 200))
    assert parse_ratios(None, 4) is None
    for bad in ("0", "-1", "random:", "random:1,0", "1,,x", "random:1:2:3"):
        with pytest.raises(TargetError):
            parse_ratios(bad, 4)


@pytest.mark.skipif(not MESHES.is_dir(), reason="shared meshes not available")
def test_real_mesh_through_cli(tmp_path):
    out = tmp_path / "spot"
    # closeness to the input positions: with the default surface closeness, spot only met
    # orthogonality by collapsing diagonals to 0.7% of their length (QA F10), which the
    # default diagonal guard now refuses
    rc = main(["optimize", str(MESHES / "spot_quadrangulated.obj"), "--out", str(out),
               "--no-progress", "--reference", "positions"])
    r = json.loads((out / "report.json").read_text())
    assert rc == 0 and r["max_abs_cos"] <= 1e-10 and r["flipped_faces"] == 0
    assert r["min_diagonal_fraction"] >= 0.1 * (1 - 1e-6)


@pytest.mark.skipif(not MESHES.is_dir(), reason="shared meshes not available")
def test_failed_planar_run_reports_the_principal_directions(tmp_path, capsys):
    out = tmp_path / "bubble"
    rc = main(["optimize", str(MESHES / "botanic-garden-bubble-0.obj"), "--out", str(out), "--planar",
               "--no-progress", "--max-iter", "30"])
    r = json.loads((out / "report.json").read_text())
    assert rc == 1 and r["status"] != 1
    med = r["diagonal_principal_angle_median_deg"]
    assert 20.0 < med <= 45.0 and med <= r["diagonal_principal_angle_p90_deg"] <= 45.0
    assert f"median {med:.1f} deg" in capsys.readouterr().out


def test_auto_reference_falls_back_to_positions_and_says_so(tmp_path):
    # the closed catmark torus stalls with surface closeness under the diagonal guard; the
    # automatic reference retries with closeness to the input positions and records it
    from tests.conftest import shared_mesh_dir

    src = shared_mesh_dir() / "catmark_torus.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    import checker_cad.solve.api as api

    # with the smoothed first steps (issue 21) the surface attempt converges on the torus
    # (2.8 % drift; the low-drift retry is tried and the first result stands): the ladder is
    # exercised with plain damping
    out0 = tmp_path / "o0"
    assert main(["optimize", str(src), "--out", str(out0), "--no-progress"]) == 0
    first = json.loads((out0 / "report.json").read_text())
    assert first["status"] == 1 and first["options"]["reference"] == "surface"
    assert first["fallback"] is None and first["flipped_faces"] == 0
    out = tmp_path / "o"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(api, "SMOOTH_WEIGHT", 0.0)
        mp.setattr(api, "BARRIER_GUARD", False)
        # and the diagonal guard's rows only below its limit: with its band (issue 21) the
        # plain surface attempt converges on the torus too
        from checker_cad.solve.residuals.orth import DiagonalGuardTerm

        mp.setattr(DiagonalGuardTerm, "BAND", 0.0)
        assert main(["optimize", str(src), "--out", str(out), "--no-progress"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == 1 and report["options"]["reference"] == "positions"
    assert report["fallback"]["reference"] == "surface" and report["fallback"]["status"] != 1
    # the smoothed-damping rung (the same surface closeness, issue 21; plain here, with the
    # smoothing weight patched to 0) and the low-drift rung (Sobolev, constant pull to the
    # surface) were tried in between; the latter was abandoned by its progress watch (the
    # torus gets more skewed than its input first)
    tried = report["fallback"]["attempts"]
    assert [a["method"] for a in tried[:3]] == ["lm", "smooth", "sobolev"]
    assert tried[1]["reference"] == "surface" and tried[1]["status"] != 1
    # (by the progress watch, or as a stall: steps accepted, none better than the input)
    assert tried[2]["decay"] == 1.0 and any(w in tried[2]["reason"] for w in ("no progress", "stalled"))
    # after the fallback no advice points back to the reference that failed
    assert not any("--reference surface" in w for w in report.get("warnings", []))
    # independent check on the written control mesh: orthogonal diagonals
    from checker_cad.io import read_obj

    m = read_obj(out / "control.obj")
    V, F = m.V, m.F
    d1 = V[F[:, 2]] - V[F[:, 0]]
    d2 = V[F[:, 3]] - V[F[:, 1]]
    cos = np.abs(np.einsum("ij,ij->i", d1, d2)) / (np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))
    assert cos.max() <= 1e-10


def test_time_limit_is_not_retried(tmp_path):
    # a run stopped by --time-limit is reported as it is: no fallback attempt spends the
    # time limit again
    from tests.conftest import shared_mesh_dir

    src = shared_mesh_dir() / "spot_quadrangulated.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    out = tmp_path / "o"
    main(["optimize", str(src), "--out", str(out), "--no-progress", "--time-limit", "0.01",
          "--max-iter", "50"])
    report = json.loads((out / "report.json").read_text())
    assert report["status"] in (-5, 1) and report["fallback"] is None
    assert report["flipped_faces"] == 0


def test_time_limit_covers_every_attempt(tmp_path):
    # the automatic fallback may retry, but --time-limit bounds the whole run
    from tests.conftest import shared_mesh_dir

    src = shared_mesh_dir() / "costa_mesh_free2.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    out = tmp_path / "o"
    main(["optimize", str(src), "--out", str(out), "--no-progress", "--time-limit", "0.5"])
    report = json.loads((out / "report.json").read_text())
    # the budget bounds every attempt: the kept run stopped on the time limit, and so did any
    # fallback attempt (none starts with a fresh budget). No wall-clock bound: the machine may
    # be loaded; the solver's own limit is what is checked
    assert report["status"] == -5
    for attempt in (report.get("fallback") or {}).get("attempts", []):
        assert attempt["status"] == -5, attempt
    assert report["options"]["orient"] == 1.0


def _sampled_surface_distance(V_in, F, P, k=12):
    """Distance of the points P to dense samples of the input quads (two triangles each): an
    upper bound of the true distance to the input surface, independent of the solver's."""
    from scipy.spatial import cKDTree

    u = np.linspace(0.0, 1.0, k + 1)
    U, W = np.meshgrid(u, u)
    keep = U + W <= 1.0
    U, W = U[keep], W[keep]
    pts = []
    for a, b, c in ((0, 1, 2), (0, 2, 3)):
        A, B, C = V_in[F[:, a]], V_in[F[:, b]], V_in[F[:, c]]
        pts.append((A[:, None] + (B - A)[:, None] * U[None, :, None]
                    + (C - A)[:, None] * W[None, :, None]).reshape(-1, 3))
    return cKDTree(np.concatenate(pts)).query(P)[0]


def test_disk_like_bubble_stays_on_its_surface_with_defaults(tmp_path):
    # the botanic-garden bubble (disk-like, max|cos| 0.916): plain LM with surface closeness
    # folds in its first steps and stalls; the positions fallback converged 2.9 % of the bbox
    # diagonal off the surface. The low-drift rung keeps it on the surface (issue 3: <= 1 %)
    src = MESHES / "botanic-garden-bubble-0.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    out = tmp_path / "o"
    assert main(["optimize", str(src), "--out", str(out), "--no-progress"]) == 0
    report = json.loads((out / "report.json").read_text())
    # the outcome, not the rung: whichever attempt is kept converged on the surface, unwarned
    # (with some BLAS / MKL builds the first LM attempt converges, with others the retry does)
    if report["fallback"] is not None:
        assert report["options"]["method"] == "sobolev" and report["options"]["decay"] == 1.0
        assert report["fallback"]["status"] != 1
    assert report["status"] == 1 and report["warnings"] == []
    V0, F0 = _read_obj(src)
    V, F = _read_obj(out / "control.obj")
    np.testing.assert_array_equal(F, F0)
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    cos = np.abs(np.einsum("ij,ij->i", d1, d2)) / (np.linalg.norm(d1, axis=1)
                                                   * np.linalg.norm(d2, axis=1))
    assert cos.max() <= 1e-10
    bbox = np.linalg.norm(V0.max(0) - V0.min(0))
    assert _sampled_surface_distance(V0, F0, V).max() <= 0.01 * bbox
    # no quad flipped against the input (independent: sum of the two triangle normals)
    def normals(X):
        return (np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])
                + np.cross(X[F[:, 2]] - X[F[:, 0]], X[F[:, 3]] - X[F[:, 0]]))
    assert np.all(np.einsum("ij,ij->i", normals(V0), normals(V)) > 0)


def test_drift_retry_that_fails_keeps_the_first_result(tmp_path, monkeypatch):
    # six_quad converges at once with surface closeness but 1.59 % off the surface; with the
    # retry's budget cut to 5 steps the retry cannot converge, so the first result stands,
    # with its drift warning and the retry on record
    import checker_cad.pipeline.retry as cli_opt  # the retry ladder lives in the pipeline

    src = MESHES / "planarizednormalized_six_quad.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    monkeypatch.setattr(cli_opt, "SOBOLEV_MAX_ITER", 5)
    # with the step bounds under the smoothed damping (as before issue 21's sheared grids):
    # without them six_quad's first attempt converges 0.72 % off the surface (2.3 % with
    # them), within the 1 % drift limit, and no retry is made
    import checker_cad.solve.api as api

    monkeypatch.setattr(api, "BARRIER_WITH_SMOOTH", True)
    out = tmp_path / "o"
    assert main(["optimize", str(src), "--out", str(out), "--no-progress"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["fallback"] is None
    assert report["options"]["method"] == "lm" and report["options"]["decay"] == 0.5
    retry = report["drift_retry"]
    assert len(retry) == 1 and retry[0]["method"] == "sobolev" and retry[0]["status"] == 0
    assert report["max_surface_distance_rel_bbox"] > 0.01
    (w,) = report["warnings"]
    assert "drifted" in w and "was tried: see drift_retry" in w and "--method sobolev --" not in w
    V0, F0 = _read_obj(src)
    V, _ = _read_obj(out / "control.obj")
    bbox = np.linalg.norm(V0.max(0) - V0.min(0))
    # the written mesh is the drifted first result (sampled distance bounds the true one)
    assert _sampled_surface_distance(V0, F0, V).max() >= 0.0099 * bbox


def test_low_drift_retry_has_its_own_time_budget(tmp_path, monkeypatch):
    # a budget too small for the Sobolev rung: it counts as failed and the ladder goes on to
    # the positions fallback. The first attempt is made to fail deterministically (2 steps),
    # whatever the machine's sparse solver makes of the bubble.
    import dataclasses

    from checker_cad.pipeline import retry  # the retry ladder lives in the pipeline

    src = MESHES / "botanic-garden-bubble-0.obj"
    if not src.is_file():
        pytest.skip("shared meshes not available")
    monkeypatch.setattr(retry, "RUNG_MIN_S", 0.05)
    monkeypatch.setattr(retry, "RUNG_TIME_FACTOR", 0.0)
    run, calls = retry.Attempts.run, []

    def first_fails(self, rung, *args, **kwargs):
        calls.append(rung)
        if len(calls) == 1:
            rung = dataclasses.replace(rung, max_iter=2)
        return run(self, rung, *args, **kwargs)

    monkeypatch.setattr(retry.Attempts, "run", first_fails)
    out = tmp_path / "o"
    assert main(["optimize", str(src), "--out", str(out), "--no-progress"]) == 0
    report = json.loads((out / "report.json").read_text())
    tried = report["fallback"]["attempts"]
    # both low-drift rungs (smoothed damping, then Sobolev) ran out of their own budget
    assert [a["method"] for a in tried[1:3]] == ["smooth", "sobolev"]
    assert all("time budget" in a["reason"] for a in tried[1:3])
    assert report["options"]["reference"] == "positions"

"""``optimize --planar`` priorities (issue 21): orthogonal diagonals are hard targets; with
``--free-shape`` the surface may change shape (paper Fig. 24). On a 50 x 50 parallelogram
facade on a wave, whose diagonals are ~34 deg off the principal directions, checked from the
written files with numpy and trimesh."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from checker_cad.cli import main

trimesh = pytest.importorskip("trimesh")


def wave_facade(path: Path, n: int = 50, shear: float = 0.5, amp: float = 5.0,
                period: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
    """A sheared grid (parallelograms) on ``z = amp sin(2 pi x / period)``, written as OBJ."""
    i, j = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    x, y = i + shear * j, j
    V = np.stack([x, y, amp * np.sin(2 * np.pi * x / period)], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    path.write_text("".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in V)
                    + "".join("f " + " ".join(str(k + 1) for k in q) + "\n" for q in F))
    return V, F


def read_obj(path: Path) -> np.ndarray:
    return np.array([[float(t) for t in line.split()[1:4]] for line in path.read_text().splitlines()
                     if line.startswith("v ")])


def max_abs_cos(V: np.ndarray, F: np.ndarray) -> float:
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    c = np.einsum("ij,ij->i", d1, d2) / (np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))
    return float(np.abs(c).max())


def white_planarity(pattern: dict) -> np.ndarray:
    P = np.asarray(pattern["vertices"], dtype=float)
    out = []
    for f in pattern["white"]:
        Q = P[np.asarray(f)]
        C = Q - Q.mean(axis=0)
        e = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
        out.append(np.abs(C @ np.linalg.svd(C)[2][-1]).max() / e if len(f) > 3 else 0.0)
    return np.array(out)


def surface_drift(V0: np.ndarray, F: np.ndarray, V: np.ndarray) -> float:
    """Largest distance of ``V`` from the input quads (triangulated), / bbox diagonal."""
    tri = np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]])
    _, d, _ = trimesh.proximity.closest_point(trimesh.Trimesh(V0, tri, process=False), V)
    return float(d.max() / np.linalg.norm(V0.max(axis=0) - V0.min(axis=0)))


@pytest.fixture(scope="module")
def wave(tmp_path_factory):
    d = tmp_path_factory.mktemp("wave")
    V0, F = wave_facade(d / "wave.obj")
    return d, V0, F


def test_free_shape_reaches_both_targets_and_reports_the_drift(wave):
    d, V0, F = wave
    out = d / "free"
    rc = main(["optimize", str(d / "wave.obj"), "--planar", "--free-shape", "--out", str(out),
               "--no-progress"])
    r = json.loads((out / "report.json").read_text())
    V = read_obj(out / "control.obj")
    assert rc == 0 and r["status"] == 1 and r["success"] is True
    assert max_abs_cos(V, F) <= 1e-10 and r["max_abs_cos"] <= 1e-10
    pl = white_planarity(json.loads((out / "pattern.json").read_text()))
    assert pl.max() <= 1e-6  # every white face, the boundary ones too
    assert r["flatness"]["n_non_flat"] == 0 and r["flatness"]["n_white"] == len(pl)
    assert r["iterations"] <= 50  # interior faces 41 steps, then every white face 9
    drift = surface_drift(V0, F, V)
    assert drift > 0.01  # the shape changed (paper Fig. 24), and the report says how much
    assert r["max_surface_distance_rel_bbox"] == pytest.approx(drift, rel=1e-3)


def test_planar_near_the_surface_keeps_orthogonality_and_says_why(wave, capsys):
    d, V0, F = wave
    out = d / "near"
    rc = main(["optimize", str(d / "wave.obj"), "--planar", "--out", str(out), "--no-progress"])
    r = json.loads((out / "report.json").read_text())
    V = read_obj(out / "control.obj")
    assert rc == 1 and r["success"] is False
    # orthogonal diagonals are hard targets: met although planarity is not
    assert max_abs_cos(V, F) <= 1e-10
    pl = white_planarity(json.loads((out / "pattern.json").read_text()))
    fl = r["flatness"]
    assert pl.max() > 1e-6 and fl["max"] == pytest.approx(pl.max(), rel=1e-6)
    assert sorted(x["white"] for x in fl["non_flat"]) == np.flatnonzero(pl > 1e-6).tolist()
    # held near the input surface; what the free shape needed is on record
    assert surface_drift(V0, F, V) <= 0.01
    pr = r["planar_priorities"]
    assert pr["free_shape_needed"]["max_distance_rel"] > 0.01
    # near the surface E_plan converges on the white faces that can be flat there (2,405 of
    # 2,601 measured: the boundary ones are left out) since the diagonal guard's band (issue
    # 21; before it E_plan stalled with 69 flat and E_orth was polished from the best planar
    # state: 177 + 338 steps)
    assert r["status"] == 1 and int(np.count_nonzero(pl <= 1e-6)) >= 2000
    # 200 steps with one all-faces run in the band; 418 with the per-face rounds there (three
    # rounds of ~30 steps after ~75 pull steps each, stopped as they stall: 8.5e-3, 2.4e-3,
    # 2.2e-3), for the same 2,405 flat here (they name 6 of 40 instead of 33 on the 6 m
    # facade's control mesh, tests/cli/test_panelize_per_face.py). The count was not the same
    # from run to run: 418 at OMP_NUM_THREADS=1, 597 at 2 (the suite's figure), from the LM's
    # BLAS ddot sums; with thread-independent sums (solve._sparse.dot) it is 691 at 1 and at
    # 2 threads (issue 21): a bound only a few steps above it
    assert r["iterations"] <= 700
    assert "--free-shape" in r["message"] and "could not be made flat" in r["message"]
    # the "before" figure is the input's, not that of the state the polish started from
    assert r["max_abs_cos_initial"] == pytest.approx(max_abs_cos(V0, F), rel=1e-9)
    text = capsys.readouterr().out
    assert "NOT flat" in text and "--free-shape" in text


def test_a_planar_state_that_traps_e_orth_still_ends_orthogonal(tmp_path, capsys):
    """A 24 x 24 wave grid sheared by 1.0 with 30 % jitter: E_orth from the best planar state
    stalls there, so the polish starts again from the input (Laplacian-preconditioned, pulled
    into the band round the input surface). Re-measured from control.obj: max |cos| <= 1e-10,
    on the input surface within 1 % of the bbox, and the report says where the polish began."""
    from checker_cad.mesh.primitives import jittered_grid
    from checker_cad.solve.projector import TriangleMeshProjector

    V0, F = jittered_grid(24, 0.3, seed=1, shear=1.0, curve="wave")
    obj = tmp_path / "trap.obj"
    obj.write_text("".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in V0)
                   + "".join("f " + " ".join(str(k + 1) for k in q) + "\n" for q in F))
    code = main(["optimize", str(obj), "--planar", "--out", str(tmp_path / "o"), "--no-progress"])
    V = read_obj(tmp_path / "o" / "control.obj")
    assert max_abs_cos(V, F) <= 1e-10
    bbox = float(np.linalg.norm(np.ptp(V0, axis=0)))
    assert TriangleMeshProjector(V0, F).max_distance(V) <= 0.01 * bbox
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    first = report["planar_priorities"]["orthogonality_first"]
    assert first["from"] in ("the best planar state",
                             "the input (E_orth stalled from the best planar state)")
    assert code == (0 if report["success"] else 1)


def test_polished_figures_are_measured_against_the_command_input():
    """The polished result's shortest diagonal, guard count and flips are the change from the
    command's input mesh (``solve.measure`` alone compares a mesh with itself: 1 x, 0, 0)."""
    import numpy as np

    from checker_cad.mesh.primitives import grid
    from checker_cad.pipeline.planar_mesh import _against_input

    mesh = grid(4, 3)
    V = np.array(mesh.V, dtype=np.float64)
    F = np.asarray(mesh.F)
    q = F[5]  # shrink one quad's first diagonal to 5 % of its length about its midpoint
    mid = 0.5 * (V[q[0]] + V[q[2]])
    V[q[0]] = mid + 0.05 * (V[q[0]] - mid)
    V[q[2]] = mid + 0.05 * (V[q[2]] - mid)
    got = _against_input(mesh, V, {"min_diagonal": 0.1})
    assert got["min_diagonal_fraction"] == pytest.approx(0.05, rel=1e-9)
    assert got["n_diagonal_guard"] >= 1 and got["flipped_faces"] == 0
    same = _against_input(mesh, np.asarray(mesh.V), {})
    assert same == {"min_diagonal_fraction": 1.0, "n_diagonal_guard": 0, "flipped_faces": 0}

"""The command's default path (``pipeline.optimize_mesh`` on an OBJ file: surface closeness,
the retry ladder, the files) on noisy and sheared meshes (issue 21).

Every figure is re-measured from the written ``control.obj`` with numpy and scipy alone (not
the package's reader or projector); step counts are asserted, never times.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from checker_cad.io import write_obj
from checker_cad.mesh.primitives import jittered_grid
from checker_cad.pipeline.optimize_mesh import optimize_mesh


def _read_obj_plain(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """An independent OBJ reader (``v`` and quad ``f`` records only)."""
    V, F = [], []
    for line in path.read_text().splitlines():
        tok = line.split()
        if tok and tok[0] == "v":
            V.append([float(t) for t in tok[1:4]])
        elif tok and tok[0] == "f":
            F.append([int(t.split("/")[0]) - 1 for t in tok[1:]])
    return np.array(V), np.array(F)


def _abs_cos(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    d1, d2 = V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]]
    return np.abs(np.einsum("ij,ij->i", d1, d2)) / (np.linalg.norm(d1, axis=1)
                                                    * np.linalg.norm(d2, axis=1))


def _n_flipped(V0: np.ndarray, V: np.ndarray, F: np.ndarray) -> int:
    def area(P: np.ndarray) -> np.ndarray:
        return np.cross(P[F[:, 2]] - P[F[:, 0]], P[F[:, 3]] - P[F[:, 1]])
    return int(np.count_nonzero(np.einsum("ij,ij->i", area(V0), area(V)) <= 0))


def _diagonal_fractions(V0: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``|d| / |d^0|`` of both diagonals of every quad, ``(m, 2)``."""
    def lengths(P: np.ndarray) -> np.ndarray:
        return np.stack([np.linalg.norm(P[F[:, 2]] - P[F[:, 0]], axis=1),
                         np.linalg.norm(P[F[:, 3]] - P[F[:, 1]], axis=1)], axis=1)
    return lengths(V) / lengths(V0)


def _surface_distance(V0: np.ndarray, F: np.ndarray, P: np.ndarray, k: int = 40) -> np.ndarray:
    """Distance of ``P`` to dense samples of the input's triangles (>= the true distance)."""
    a, b = np.meshgrid(np.linspace(0, 1, k), np.linspace(0, 1, k), indexing="ij")
    keep = a + b <= 1
    a, b = a[keep], b[keep]
    pts = []
    for t in (F[:, [0, 1, 2]], F[:, [0, 2, 3]]):
        A, B, C = V0[t[:, 0]], V0[t[:, 1]], V0[t[:, 2]]
        pts.append((A[:, None] + a[None, :, None] * (B - A)[:, None]
                    + b[None, :, None] * (C - A)[:, None]).reshape(-1, 3))
    return cKDTree(np.concatenate(pts)).query(P)[0]


def _run(tmp_path: Path, V: np.ndarray, F: np.ndarray, **options):
    src = write_obj(tmp_path / "in.obj", V, F)
    rep = optimize_mesh(src, tmp_path / "out", preview=False, **options)
    X, FX = _read_obj_plain(tmp_path / "out" / "control.obj")
    assert np.array_equal(FX, F)
    return rep, X


# measured 7-8 steps each (CLI defaults, max |cos| <= 1e-12); 10 each before the
# closeness faded faster near the solution (solve.api.NEAR_SURFACE_DECAY)
@pytest.mark.parametrize("jitter, seed, shear", [(0.1, 0, 0.0), (0.2, 0, 0.0), (0.2, 1, 0.0),
                                                 (0.3, 0, 0.0), (0.1, 0, 0.5)])
def test_cli_path_converges_on_jittered_and_sheared_grids(tmp_path, jitter, seed, shear):
    V, F = jittered_grid(30, jitter, seed, shear=shear)
    rep, X = _run(tmp_path, V, F)
    res = rep.outcome.result
    assert res.success and res.status == 1
    assert not (rep.outcome.fallback or {}).get("attempts")  # the first attempt
    assert res.iterations <= 9
    assert _abs_cos(X, F).max() <= 1e-12
    assert _n_flipped(V, X, F) == 0
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    # the sampling adds at most ~1.3e-3 (k=40, edges up to 0.1 here), under 1e-3 x bbox (3.2)
    assert _surface_distance(V, F, X).max() <= 1e-3 * bbox


def test_cli_path_to_the_benchmark_target_in_fewer_steps(tmp_path):
    """To max |cos| 1e-10 (the benchmark's target) the 20 % grid takes 7-8 steps."""
    V, F = jittered_grid(30, 0.2, 2)
    rep, X = _run(tmp_path, V, F, tol_cos=1e-10)
    assert rep.outcome.result.success and rep.outcome.result.iterations <= 8
    assert _abs_cos(X, F).max() <= 1e-10 and _n_flipped(V, X, F) == 0


def test_cli_path_on_a_grid_sheared_by_one(tmp_path):
    """Shear 1 (diagonals 63 deg apart): the first attempt converges within the ladder's drift
    limit (22 steps measured, 0.70 % of the bbox off the surface: the boundary strips of quads
    rest at the diagonal guard). Before the guard's band and without the step bounds under
    smoothed damping (issue 21) it left the surface by 2.2 % and the ladder's Sobolev rung took
    28 + 121 steps (to 1e-3 x bbox)."""
    from checker_cad.pipeline.retry import DRIFT_LIMIT

    V, F = jittered_grid(30, 0.1, 1, shear=1.0)
    rep, X = _run(tmp_path, V, F, tol_cos=1e-10)
    res = rep.outcome.result
    assert res.success and not (rep.outcome.fallback or {}).get("attempts")
    assert not rep.outcome.drift_retry and res.iterations <= 30
    assert _abs_cos(X, F).max() <= 1e-10 and _n_flipped(V, X, F) == 0
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    # the ladder's limit, + the sampling's ~1.3e-3 (k=40, edges up to 0.1 here)
    assert _surface_distance(V, F, X).max() <= DRIFT_LIMIT * bbox + 1.3e-3
    assert res.extra["max_surface_distance_rel_bbox"] <= DRIFT_LIMIT
    frac = _diagonal_fractions(V, X, F)
    assert frac.min() >= 0.1 * (1 - 1e-6)  # the diagonal guard holds


def test_free_shape_planar_run_on_the_jittered_wave_facade(tmp_path):
    """``--planar --free-shape`` on the 50 x 50 parallelogram facade on a wave (5 % jitter):
    275 steps with plain LM and 589 of 2,601 white faces flat (exit 1); with the Laplacian in
    the damping every white face is flat and the diagonals orthogonal in 22 (14 + 8)."""
    V, F = jittered_grid(50, 0.05, 0, shear=0.5, curve="wave")
    rep, X = _run(tmp_path, V, F, planar=True, free_shape=True)
    res = rep.outcome.result
    assert res.success and res.status == 1
    assert res.iterations <= 30
    assert _abs_cos(X, F).max() <= 1e-10 and _n_flipped(V, X, F) == 0
    assert res.max_planarity <= 1e-8
    rounds = rep.priorities["all_faces_rounds"]  # the boundary white faces too
    assert rounds and rounds[-1]["status"] == 1
    # the shape changed (paper Fig. 24) and the report says by how much
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    drift = float(_surface_distance(V, F, X).max()) / bbox
    assert drift > 0.01
    assert res.extra["max_surface_distance_rel_bbox"] == pytest.approx(drift, abs=2e-3)


def test_cli_path_on_a_larger_grid_sheared_by_one(tmp_path):
    """A 70 x 70 grid sheared by 1 (10 % jitter): the first attempt converges on the surface
    (23 steps measured, 0.73 % drift). It stalled at its input before the guard's band and
    without the step bounds under smoothed damping (issue 21: the bounds refused the steps of
    the quads at the guard), and the ladder's ``method="smooth"`` rung took 26 + 32 steps."""
    from checker_cad.pipeline.retry import DRIFT_LIMIT

    V, F = jittered_grid(70, 0.1, 0, shear=1.0)
    rep, X = _run(tmp_path, V, F, tol_cos=1e-10)
    res = rep.outcome.result
    assert res.success and not (rep.outcome.fallback or {}).get("attempts")
    assert res.extra["method"] == "lm" and res.iterations <= 30
    assert _abs_cos(X, F).max() <= 1e-10 and _n_flipped(V, X, F) == 0
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    assert _surface_distance(V, F, X).max() <= DRIFT_LIMIT * bbox + 1.3e-3
    assert _diagonal_fractions(V, X, F).min() >= 0.1 * (1 - 1e-6)


def test_cli_path_without_the_smoothed_damping(tmp_path, monkeypatch):
    """The command's path above ``solve.api.SMOOTH_MAX_FACES`` quads (100k: no smoothed
    damping; it stalled at its input there, status -5 after 43 steps), on a 50 x 50 grid with
    the limit lowered: the first attempt converges on the surface in 7 steps (38 before, with
    4.7e-3 x bbox of drift)."""
    from checker_cad.solve import api

    monkeypatch.setattr(api, "SMOOTH_MAX_FACES", 0)
    V, F = jittered_grid(50, 0.3, 1)
    rep, X = _run(tmp_path, V, F, tol_cos=1e-10)
    res = rep.outcome.result
    assert res.success and res.status == 1 and res.iterations <= 13
    assert not (rep.outcome.fallback or {}).get("attempts")  # the first attempt stands
    assert _abs_cos(X, F).max() <= 1e-10 and _n_flipped(V, X, F) == 0
    bbox = float(np.linalg.norm(np.ptp(V, axis=0)))
    assert _surface_distance(V, F, X).max() <= 1e-3 * bbox

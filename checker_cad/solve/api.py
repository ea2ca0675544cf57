"""Public interface of the Section 4 optimizer: :func:`optimize`."""

from __future__ import annotations

import logging
import math
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from checker_cad.errors import (
    DegenerateFaceError,
    EmptyMeshError,
    IndexOutOfRangeError,
    NonFiniteError,
    NonQuadFaceError,
    SolverError,
)
from checker_cad.solve.lm import IterationInfo, LMSettings, run_lm
from checker_cad.solve.problem import Problem
from checker_cad.solve.residuals.base import Layout
from checker_cad.solve.residuals.close import AnchorTerm
from checker_cad.solve.residuals.orth import OrthTerm, diagonal_cos
from checker_cad.solve.result import OptimizeResult, Status

__all__ = ["optimize", "IterationInfo"]

log = logging.getLogger("checker_cad.solve.api")


def _as_arrays(mesh_or_V: Any, F: Any) -> tuple[np.ndarray, np.ndarray, Any]:
    """Accept a QuadMesh (anything with ``.V`` and ``.F``) or raw ``(V, F)`` arrays."""
    mesh = None
    if F is None and hasattr(mesh_or_V, "V") and hasattr(mesh_or_V, "F"):
        mesh = mesh_or_V
        V, F = mesh_or_V.V, mesh_or_V.F
    else:
        V = mesh_or_V
        if F is None:
            raise SolverError("optimize(V, F): the faces F are missing (or pass a QuadMesh)")
    V = np.array(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3:
        raise SolverError(f"V has shape {V.shape}, expected (n_vertices, 3)")
    if F.size == 0 or V.shape[0] == 0:
        raise EmptyMeshError("the mesh is empty: it needs at least one quad and four vertices")
    if F.ndim != 2 or F.shape[1] != 4:
        raise NonQuadFaceError(
            f"F has shape {F.shape}, expected (n_faces, 4): the optimizer needs a pure quad mesh"
        )
    if not np.issubdtype(F.dtype, np.integer):
        if not np.all(np.equal(np.mod(F, 1), 0)):
            raise SolverError("F must hold integer vertex indices")
    F = F.astype(np.int64)
    bad = np.flatnonzero((F < 0).any(axis=1) | (F >= V.shape[0]).any(axis=1))
    if bad.size:
        raise IndexOutOfRangeError(
            f"face {bad[0]} refers to a vertex index outside 0..{V.shape[0] - 1}",
            faces=bad[:10],
        )
    nonfinite = np.flatnonzero(~np.isfinite(V).all(axis=1))
    if nonfinite.size:
        raise NonFiniteError(
            f"vertex {nonfinite[0]} has a non-finite coordinate {V[nonfinite[0]].tolist()}; "
            "fix or remove it before optimising",
            vertices=nonfinite[:10],
        )
    return V, F, mesh


def _mean_edge_length(V: np.ndarray, F: np.ndarray) -> float:
    e = np.stack([F, np.roll(F, -1, axis=1)], axis=-1).reshape(-1, 2)
    e = np.unique(np.sort(e, axis=1), axis=0)
    return float(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1).mean())


def _check_diagonals(V: np.ndarray, F: np.ndarray) -> None:
    d1 = np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1)
    d2 = np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1)
    bad = np.flatnonzero(np.minimum(d1, d2) <= 1e-12 * max(float(np.max(d1)), 1e-300))
    if bad.size:
        raise DegenerateFaceError(
            f"face {bad[0]} has a zero-length diagonal (vertices {F[bad[0]].tolist()}); "
            "merge or remove degenerate quads first",
            faces=bad[:10],
        )


def _quad_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return np.cross(V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]])


def _fixed_mask(fixed: Any, n: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    if fixed is None:
        return mask
    arr = np.asarray(fixed)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise SolverError(f"fixed mask has shape {arr.shape}, expected ({n},)")
        return arr.copy()
    arr = arr.astype(np.int64).ravel()
    if arr.size and (arr.min() < 0 or arr.max() >= n):
        raise IndexOutOfRangeError(
            f"fixed vertex index out of range 0..{n - 1}", vertices=arr[(arr < 0) | (arr >= n)][:10]
        )
    mask[arr] = True
    return mask


def optimize(
    mesh_or_V: Any,
    F: np.ndarray | None = None,
    *,
    orth: float = 1.0,
    ratio: Any = None,
    planar: float = 0.0,
    fair: float = 0.0,
    close: float = 1e-2,
    reference: Any = None,
    fixed: Any = None,
    method: str = "lm",
    max_iter: int = 100,
    tol_cos: float = 1e-12,
    callback: Callable[[IterationInfo], Any] | None = None,
    verbose: bool = False,
) -> OptimizeResult:
    """Optimise a quad control mesh for orthogonal diagonals (paper Sec. 4).

    Minimises ``orth * E_orth + close * E_close`` by damped Levenberg-Marquardt on an analytic
    sparse Jacobian. The mesh is scaled to mean edge length 1 (about its centroid) for the
    solve and restored afterwards, so weights are comparable between meshes.

    Parameters
    ----------
    mesh_or_V : QuadMesh or (n, 3) float64
        The control mesh, or its vertex coordinates (then ``F`` is required).
    F : (m, 4) int64, optional
        Quads, when ``mesh_or_V`` is an array.
    orth : float
        Weight of E_orth (Eq. 1), ``sum_k ((v_k1 - v_k3) . (v_k2 - v_k4))^2``. A hard term.
    ratio, planar, fair
        Reserved for the ratio, planarity and fairness terms (not in this version: must be
        ``None`` / 0).
    close : float
        Initial weight of the closeness regulariser ``sum_i |v_i - v_i^0|^2`` (scaled units).
        It is a soft term: its weight is multiplied by 0.25 after every accepted step and set
        to 0 below 1e-9, so that it never stops E_orth from converging.
    reference : None
        Reserved for a reference surface (not in this version).
    fixed : (k,) int or (n,) bool, optional
        Vertices that must not move.
    method : {"lm"}
    max_iter : int
        Maximum number of LM steps (accepted or rejected).
    tol_cos : float
        Convergence: ``max_k |cos(angle(d1_k, d2_k))| <= tol_cos``.
    callback : callable, optional
        ``callback(info: IterationInfo)`` after every step; raising ``StopIteration`` or
        returning ``True`` stops the run with status -1 (``Status.CALLBACK``).
    verbose : bool
        Log every iteration at INFO level on ``checker_cad.solve``.

    Returns
    -------
    OptimizeResult
        ``status``: 1 converged, 0 ``max_iter`` reached, -1 stopped by callback, -2 stalled
        (damping overflow / every step rejected), -3 diverged (non-finite energy), -4
        stationary with residual (the targets conflict). On every status other than 1 the
        best iterate (lowest hard energy) is returned; the geometry is never NaN.

    Notes
    -----
    Stopping tests, checked after every step (and once before the first):

    1. converged: ``max |cos| <= tol_cos`` -> status 1 (zero iterations if the input meets it);
    2. the callback asked to stop -> status -1;
    3. ``mu > 1e16`` or 40 consecutive rejected steps -> status -2;
    4. with every soft weight at 0, the hard energy decreased by less than a relative 1e-12
       over the last 8 accepted steps -> status -4;
    5. ``max_iter`` steps taken -> status 0.

    Raises
    ------
    EmptyMeshError, NonQuadFaceError, IndexOutOfRangeError, NonFiniteError
        Invalid input arrays.
    DegenerateFaceError
        A quad with a zero-length diagonal.
    SolverError
        Invalid option values.
    """
    t_start = time.perf_counter()
    V_in, F, mesh = _as_arrays(mesh_or_V, F)
    if ratio is not None or planar or fair or reference is not None:
        raise SolverError("ratio, planar, fair and reference are not available in this version")
    if method not in ("lm",):
        raise SolverError(f"unknown method {method!r}: expected 'lm'")
    for name, w in (("orth", orth), ("close", close)):
        if not (math.isfinite(w) and w >= 0):
            raise SolverError(f"weight {name}={w!r} must be finite and >= 0")
    if max_iter < 0:
        raise SolverError(f"max_iter={max_iter} must be >= 0")
    _check_diagonals(V_in, F)
    n = V_in.shape[0]
    center = V_in.mean(axis=0)
    scale = _mean_edge_length(V_in, F)
    X0 = (V_in - center) / scale

    layout = Layout(n, np.zeros(0, dtype=np.int64))
    fixed_v = _fixed_mask(fixed, n)
    free = np.repeat(~fixed_v, 3)
    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    free &= np.repeat(used, 3)  # unreferenced vertices stay where they are

    terms = [OrthTerm(F)]
    soft: dict[str, float] = {}
    if close > 0:
        terms.append(AnchorTerm(X0, np.flatnonzero(used & ~fixed_v), name="close"))
        soft["close"] = close
    problem = Problem(layout, terms, {"orth": orth, **soft}, free)
    term_names = [t.name for t in terms]

    def measure(x: np.ndarray) -> dict[str, float]:
        Vx, _ = layout.split(x)
        c = np.abs(diagonal_cos(Vx, F))
        en = problem.energies(x)
        figs = {k: en[k] for k in term_names}
        figs["max_abs_cos"] = float(np.max(c)) if np.all(np.isfinite(c)) else math.inf
        figs["merit"] = orth * en["orth"]
        figs["total"] = sum(problem.weights[k] * en[k] for k in term_names)
        return figs

    def converged(figs: dict[str, float]) -> bool:
        return figs["max_abs_cos"] <= tol_cos

    def _cb(info: IterationInfo) -> Any:
        if verbose:
            log.info(
                "iter %d %s max|cos|=%.3e E=%.3e mu=%.1e",
                info.iteration,
                "ok " if info.accepted else "rej",
                info.figures["max_abs_cos"],
                info.figures["total"],
                info.figures["mu"],
            )
        if callback is not None:
            return callback(info)
        return None

    settings = LMSettings(max_iter=max_iter, method=method, callback=_cb)
    x0 = X0.ravel().copy()
    cos0 = float(np.max(np.abs(diagonal_cos(X0, F))))
    out = run_lm(problem, x0, soft_weights=soft, measure=measure, converged=converged,
                 settings=settings)
    Xs, _ = layout.split(out.x)
    V_out = Xs * scale + center
    n0 = _quad_normals(V_in, F)
    n1 = _quad_normals(V_out, F)
    flipped = int(np.count_nonzero(np.einsum("ij,ij->i", n0, n1) <= 0))
    cos1 = float(np.max(np.abs(diagonal_cos(V_out, F))))
    status = out.status
    message = out.message
    if status == Status.CONVERGED and not cos1 <= tol_cos:
        # the scaling round-trip can add a few ulps; report honestly
        message += f" (max|cos| {cos1:.2e} after restoring the scale)"
    out_mesh = None
    if mesh is not None and hasattr(mesh, "copy"):
        out_mesh = mesh.copy(V=V_out)
    wall = time.perf_counter() - t_start
    extra = {
        "n_faces": int(F.shape[0]),
        "flipped_faces": flipped,
        "accepted_steps": int(out.accepted),
        "method": method,
        "scale": scale,
        "solve_s": out.solve_s,
        "n_fixed": int(fixed_v.sum()),
    }
    return OptimizeResult(
        V=V_out,
        mesh=out_mesh,
        status=int(status),
        message=message,
        success=status > 0,
        iterations=int(out.iterations),
        history=out.history,
        max_abs_cos=cos1,
        max_abs_cos_initial=cos0,
        max_planarity=0.0,
        max_planarity_face=0.0,
        max_ratio_error=0.0,
        wall_s=wall,
        extra=extra,
    )

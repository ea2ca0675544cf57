"""Input checks and option parsing of :func:`checker_cad.solve.optimize`."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from checker_cad.errors import (
    DegenerateFaceError,
    EmptyMeshError,
    IndexOutOfRangeError,
    NonFiniteError,
    NonQuadFaceError,
    SolverError,
    TargetError,
)
from checker_cad.limits import RATIO_MAX, RATIO_MIN, ratio_problem

__all__ = [
    "as_arrays",
    "mean_edge_length",
    "check_diagonals",
    "quad_normals",
    "fixed_mask",
    "sobolev_matrix",
    "resolve_ratio",
    "random_ratios",
    "resolve_reference",
]

SQRT_RATIOS = (1.0, math.sqrt(2.0), math.sqrt(3.0))


def as_arrays(mesh_or_V: Any, F: Any) -> tuple[np.ndarray, np.ndarray, Any]:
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


def unique_edges(F: np.ndarray) -> np.ndarray:
    """The undirected edges of the faces, once each: ``(m, k) -> (e, 2)`` int64, ``a < b``.

    One int64 key per edge and a 1D sort (5x faster than ``np.unique(axis=0)``
    on the sorted pairs: 4 ms against 20 ms at 10k quads).
    """
    F = np.asarray(F, dtype=np.int64)
    a, b = F.ravel(), np.roll(F, -1, axis=1).ravel()
    n = int(F.max()) + 1 if F.size else 1
    key = np.sort(np.minimum(a, b) * n + np.maximum(a, b))
    # the distinct keys of the sorted array (np.unique's hash path: 0.29 s at 100k quads,
    # this 0.025 s, the same result)
    first = np.ones(key.shape, dtype=bool)
    np.not_equal(key[1:], key[:-1], out=first[1:])
    key = key[first]
    return np.stack([key // n, key % n], axis=1)


def mean_edge_length(V: np.ndarray, F: np.ndarray) -> float:
    e = unique_edges(F)
    return float(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1).mean())


def check_diagonals(V: np.ndarray, F: np.ndarray) -> None:
    d1 = np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1)
    d2 = np.linalg.norm(V[F[:, 1]] - V[F[:, 3]], axis=1)
    bad = np.flatnonzero(np.minimum(d1, d2) <= 1e-12 * max(float(np.max(d1)), 1e-300))
    if bad.size:
        raise DegenerateFaceError(
            f"face {bad[0]} has a zero-length diagonal (vertices {F[bad[0]].tolist()}); "
            "merge or remove degenerate quads first",
            faces=bad[:10],
        )


def quad_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return np.cross(V[F[:, 2]] - V[F[:, 0]], V[F[:, 3]] - V[F[:, 1]])


def fixed_mask(fixed: Any, n: int) -> np.ndarray:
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


def sobolev_matrix(F: np.ndarray, n: int, free: np.ndarray, eps: float = 1e-2) -> Any:
    """``(L + eps I) kron I_3`` restricted to the free unknowns (graph Laplacian of the edges)."""
    import scipy.sparse as sp

    e = unique_edges(F)
    A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    A = (A + A.T).tocsr()
    L = sp.diags(np.asarray(A.sum(axis=1)).ravel() + eps) - A
    L3 = sp.kron(L, sp.identity(3), format="csr")
    idx = np.flatnonzero(free)
    return L3[idx][:, idx]


def random_ratios(
    n_faces: int, choices: Any = SQRT_RATIOS, seed: int | None = 0
) -> np.ndarray:
    """Random target ratio per face among ``choices`` (default 1, sqrt 2, sqrt 3; Fig. 23c).

    Parameters
    ----------
    n_faces : int
    choices : sequence of float
        Admissible ratios, each > 0.
    seed : int or None

    Returns
    -------
    (n_faces,) float64
    """
    c = np.asarray(list(choices), dtype=np.float64)
    if c.size == 0 or not np.all(np.isfinite(c)) or np.any(c <= 0):
        raise TargetError(f"ratio choices {c.tolist()} must be finite and > 0")
    for x in c:
        if ratio_problem(float(x)):
            raise TargetError(f"ratio choice {float(x):g}: {ratio_problem(float(x))}")
    rng = np.random.default_rng(seed)
    return c[rng.integers(0, c.size, size=n_faces)]


def resolve_ratio(ratio: Any, face_types: Any, m: int) -> np.ndarray | None:
    """Target diagonal ratio per face ``(m,)`` from a number, an array or a type mapping.

    ``ratio`` is ``None`` (no ratio term), a number (every face), an ``(m,)`` array, or a
    mapping ``type -> ratio`` used with ``face_types (m,)``.

    Raises
    ------
    TargetError
        A ratio <= 0 or non-finite, a face type missing from the mapping, a wrong length.
    """
    if ratio is None:
        return None
    if isinstance(ratio, Mapping):
        if face_types is None:
            raise TargetError("a ratio mapping type -> ratio needs face_types (one type per face)")
        types = np.asarray(face_types).ravel()
        if types.shape[0] != m:
            raise TargetError(f"face_types has {types.shape[0]} entries, expected {m} (one per face)")
        missing = sorted({t.item() if hasattr(t, "item") else t for t in np.unique(types)}
                         - set(ratio.keys()))
        if missing:
            raise TargetError(f"face types {missing} have no ratio in the mapping")
        r = np.array([float(ratio[t.item() if hasattr(t, "item") else t]) for t in types])
    else:
        r = np.asarray(ratio, dtype=np.float64)
        if r.ndim == 0:
            r = np.full(m, float(r))
        r = r.ravel()
        if r.shape[0] != m:
            raise TargetError(f"ratio has {r.shape[0]} entries, expected {m} (one per face)")
    bad = np.flatnonzero(~np.isfinite(r) | (r <= 0))
    if bad.size:
        raise TargetError(
            f"target ratio {r[bad[0]]!r} of face {bad[0]} is unreachable: ratios must be finite "
            "and > 0"
        )
    out = np.flatnonzero((r < RATIO_MIN) | (r > RATIO_MAX))  # the one bound (checker_cad.limits)
    if out.size:
        raise TargetError(f"target ratio of face {out[0]}: {ratio_problem(float(r[out[0]]))}")
    return r


def resolve_reference(
    reference: Any, V_in: np.ndarray, F: np.ndarray
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None:
    """A projector ``P (k,3) -> (foot, normal)`` in input units, or None.

    ``reference`` is None, ``"input"`` (the input mesh), a callable projector, or a mesh:
    anything with ``.V``/``.F`` or ``.vertices``/``.faces`` (triangles or quads).
    """
    from checker_cad.solve.projector import TriangleMeshProjector

    if reference is None:
        return None
    if isinstance(reference, str):
        if reference != "input":
            raise SolverError(f"reference={reference!r}: expected 'input', a mesh or a callable")
        return TriangleMeshProjector(V_in, F)
    for a, b in (("V", "F"), ("vertices", "faces")):
        if hasattr(reference, a) and hasattr(reference, b):
            return TriangleMeshProjector(np.asarray(getattr(reference, a)),
                                         np.asarray(getattr(reference, b)))
    if callable(reference):
        return reference
    raise SolverError(
        f"reference of type {type(reference).__name__} is not a projector callable or a mesh"
    )

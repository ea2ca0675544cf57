"""Random corruptions of valid quad meshes: a specific MeshValidationError (naming the face or
vertex where it can) or a correct result, never another exception or a numpy warning; and the
optimiser's result transforms with its input under scaling and rigid motions (issue 18)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from checker_cad.errors import (
    DegenerateFaceError,
    IndexOutOfRangeError,
    MeshValidationError,
    NonFiniteError,
    NonManifoldError,
    OrientationError,
    RepeatedVertexError,
)
from checker_cad.mesh import QuadMesh, checkerboard_pattern
from checker_cad.solve import optimize

pytestmark = pytest.mark.hypothesis_long


def grid(nu: int, nv: int, amp: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A jittered, curved nu x nv quad grid (numpy only)."""
    rng = np.random.default_rng(seed)
    X, Y = np.meshgrid(np.arange(nu + 1.0), np.arange(nv + 1.0), indexing="ij")
    Z = 0.15 * ((X - nu / 2) ** 2 - (Y - nv / 2) ** 2) / max(nu, nv)
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    V[:, :2] += amp * rng.uniform(-1, 1, (len(V), 2))
    k = lambda i, j: i * (nv + 1) + j
    F = np.array([[k(i, j), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)]
                  for i in range(nu) for j in range(nv)], dtype=np.int64)
    return V, F


def independent_valid(V: np.ndarray, F: np.ndarray) -> bool:
    """Indices in range, finite, four distinct corners, each edge in at most two faces and
    traversed in opposite directions by them (plain Python)."""
    if not np.isfinite(V).all() or F.min() < 0 or F.max() >= len(V):
        return False
    seen: dict[tuple[int, int], int] = {}
    for f in F.tolist():
        if len(set(f)) != 4:
            return False
        for a, b in zip(f, f[1:] + f[:1]):
            if (a, b) in seen:
                return False  # same direction twice: flipped or duplicated
            seen[(a, b)] = 1
    und: dict[tuple[int, int], int] = {}
    for a, b in seen:
        key = (min(a, b), max(a, b))
        und[key] = und.get(key, 0) + 1
    return max(und.values()) <= 2


CORRUPTIONS = ["index_high", "index_negative", "nan", "inf", "repeat", "flip", "nonmanifold",
               "duplicate_face", "collinear", "folded", "none"]

#: the error each corruption must raise (any MeshValidationError is accepted for "none")
EXPECTED = {
    "index_high": IndexOutOfRangeError, "index_negative": IndexOutOfRangeError,
    "nan": NonFiniteError, "inf": NonFiniteError, "repeat": RepeatedVertexError,
    "flip": OrientationError, "nonmanifold": NonManifoldError,
    "duplicate_face": (NonManifoldError, OrientationError), "collinear": DegenerateFaceError,
    "folded": DegenerateFaceError,
}


def corrupt(V: np.ndarray, F: np.ndarray, kind: str, face: int, corner: int,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    V, F = V.copy(), F.copy()
    f = F[face]
    if kind == "index_high":
        F[face, corner] = len(V) + int(rng.integers(0, 5))
    elif kind == "index_negative":
        F[face, corner] = -1 - int(rng.integers(0, 5))
    elif kind in ("nan", "inf"):
        V[f[corner], int(rng.integers(0, 3))] = np.nan if kind == "nan" else -np.inf
    elif kind == "repeat":
        F[face, corner] = F[face, (corner + 1 + int(rng.integers(0, 3))) % 4]
    elif kind == "flip":
        F[face] = F[face, ::-1]
    elif kind == "nonmanifold":
        a, b = f[corner], f[(corner + 1) % 4]
        extra = np.array([[b, a, len(V), len(V) + 1]]) if rng.integers(0, 2) else \
            np.array([[a, b, len(V), len(V) + 1]])
        p = V[[a, b]].mean(0)
        V = np.vstack([V, p + [0, 0, 1], p + [0.3, 0, 1]])
        F = np.vstack([F, extra, extra[:, [1, 0, 3, 2]]])  # a third and a fourth face on a-b
    elif kind == "duplicate_face":
        F = np.vstack([F, F[face:face + 1]])
    elif kind == "collinear":
        p, q = V[f[0]], V[f[2]]
        t = np.sort(rng.uniform(0.1, 0.9, 2))
        V[f[1]], V[f[3]] = p + t[0] * (q - p), p + t[1] * (q - p)
        V[f[1]], V[f[2]] = V[f[2]].copy(), V[f[1]].copy()  # 4 collinear corners, in order
    elif kind == "folded":
        V[f[3]] = V[f[1]] + 1e-3 * (V[f[2]] - V[f[0]]) / np.linalg.norm(V[f[2]] - V[f[0]])
        V[f[3]] = V[f[1]] + (V[f[2]] - V[f[0]])  # diagonal 1-3 parallel to 0-2: a bow-tie
    return V, F


@given(st.integers(2, 5), st.integers(2, 5), st.sampled_from(CORRUPTIONS), st.data())
def test_corrupted_meshes(nu, nv, kind, data):
    seed = data.draw(st.integers(0, 2**16), label="seed")
    V, F = grid(nu, nv, 0.2, seed)
    face = data.draw(st.integers(0, len(F) - 1), label="face")
    corner = data.draw(st.integers(0, 3), label="corner")
    V, F = corrupt(V, F, kind, face, corner, np.random.default_rng(seed))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning may leak out
        try:
            mesh = QuadMesh(V, F)
        except MeshValidationError as err:
            assert kind != "none", err
            assert isinstance(err, EXPECTED[kind]), (kind, type(err), err)
            assert str(err)
            if kind in ("repeat", "collinear", "folded", "index_high", "index_negative"):
                assert face in err.faces
            if kind in ("nan", "inf"):
                assert err.vertices
            return
        assert kind in ("none",) or kind not in EXPECTED, f"{kind} was accepted"
        assert independent_valid(mesh.V, mesh.F)
        res = optimize(mesh, max_iter=3, reference=None, decay=0.5)
        assert np.isfinite(res.V).all() and res.V.shape == V.shape
        pat = checkerboard_pattern(res.mesh, lam=0.5)
        assert np.isfinite(pat.vertices).all()


def rotation(q: np.ndarray) -> np.ndarray:
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@given(st.floats(-3, 6), st.lists(st.floats(-1, 1), min_size=4, max_size=4),
       st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3), st.integers(0, 2**16))
def test_optimiser_is_equivariant(log_scale, quat, shift, seed):
    q = np.asarray(quat, dtype=np.float64)
    if np.linalg.norm(q) < 1e-3:
        q = np.array([1.0, 0, 0, 0])
    R, s = rotation(q), 10.0 ** log_scale
    t = np.asarray(shift) * s
    V, F = grid(3, 3, 0.25, seed)
    kw = {"max_iter": 4, "reference": None, "decay": 0.5, "planar": 1.0}
    a = optimize(V, F, **kw)
    b = optimize(s * V @ R.T + t, F, **kw)
    assert a.iterations == b.iterations
    expected = s * a.V @ R.T + t
    size = s * np.linalg.norm(V.max(0) - V.min(0))
    assert np.abs(b.V - expected).max() <= 1e-6 * size, (s, np.abs(b.V - expected).max() / size)
    assert b.max_abs_cos == pytest.approx(a.max_abs_cos, rel=1e-5, abs=1e-9)

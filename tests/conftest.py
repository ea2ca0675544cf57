"""Shared fixtures: small exact meshes and the real meshes in ../shared/data/meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_mesh_dir() -> Path:
    """The folder of real quad meshes (``../shared/data/meshes`` beside the repository)."""
    env = os.environ.get("CHECKER_CAD_MESHES")
    if env:
        return Path(env)
    return REPO.parent / "shared" / "data" / "meshes"


def shared_meshes() -> list[Path]:
    d = shared_mesh_dir()
    return sorted(d.glob("*.obj")) if d.is_dir() else []


@pytest.fixture
def unit_square():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    F = np.array([[0, 1, 2, 3]], dtype=np.int64)
    return V, F


@pytest.fixture
def cube():
    V = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=np.float64,
    )
    F = np.array(
        [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]],
        dtype=np.int64,
    )
    return V, F


def grid_obj(path, n: int = 3):
    """An ``n x n`` quad grid on a gentle paraboloid written as OBJ text to ``path`` (returned):
    the small valid input of the CLI's bad-input and limit tests."""
    import numpy as np

    x = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), 0.1 * (X.ravel() - 0.5) ** 2]
    k = lambda i, j: i * (n + 1) + j  # noqa: E731
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in V.tolist()]
    lines += [f"f {k(i, j) + 1} {k(i + 1, j) + 1} {k(i + 1, j + 1) + 1} {k(i, j + 1) + 1}"
              for i in range(n) for j in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path

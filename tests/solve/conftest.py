"""Fixtures of the optimizer tests: small grids built in numpy."""

from __future__ import annotations

import numpy as np
import pytest


def grid_mesh(nx: int, ny: int, *, amp: float = 0.0, bump: float = 0.0, seed: int = 0,
              shear: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """An ``nx x ny`` quad grid, optionally sheared, bumped in z and randomly perturbed."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="ij")
    z = bump * np.sin(x / 3.0) * np.cos(y / 4.0)
    V = np.stack([x + shear * y, y, z], -1).reshape(-1, 3)
    V[:, :2] += rng.uniform(-amp, amp, (V.shape[0], 2))
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


def rhombic_grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """A planar grid of congruent rhombi (60 degree): its diagonals are orthogonal."""
    i, j = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="ij")
    a = np.array([1.0, 0.0])
    b = np.array([0.5, np.sqrt(3.0) / 2.0])
    P = i[..., None] * a + j[..., None] * b
    V = np.concatenate([P.reshape(-1, 2), np.zeros(((nx + 1) * (ny + 1), 1))], axis=1)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    F = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    return V, F.astype(np.int64)


@pytest.fixture
def grid():
    return grid_mesh


@pytest.fixture
def rhombi():
    return rhombic_grid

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

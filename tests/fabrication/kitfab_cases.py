"""Shared cases of the kit-geometry tests: a tiler facade and panels made by hand."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np


def tiler_pattern(folder: Path, shape: str = "12gon:1"):
    """The 2D pattern ``checker-cad tile --shape SHAPE`` writes (squares, 60 and 30 degree
    rhombi), read back from its pattern.json."""
    from checker_cad.io.pattern_json import read_pattern_json
    from checker_cad.pipeline.tile import tile_to_folder

    tile_to_folder(folder, shape=shape, solutions=1, workers=1)
    return read_pattern_json(folder / "pattern.json")


def flat_normals(pattern) -> np.ndarray:
    return np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def ring_panel(pid: int, bottom: np.ndarray, top: np.ndarray, kind: str = "white"):
    """A stand-in panel with only the fields the congruence code reads."""
    k = len(bottom)
    return SimpleNamespace(id=pid, kind=kind, V=np.concatenate([bottom, top]),
                           pattern_face=np.arange(k), area=1.0)

"""Small sparse-matrix helpers shared by the factorisation backends."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["same_pattern"]


def same_pattern(pattern: tuple[np.ndarray, np.ndarray] | None, M: sp.spmatrix) -> bool:
    """Whether the compressed matrix ``M`` has the stored sparsity ``(indptr, indices)``."""
    return (pattern is not None and pattern[0].shape == M.indptr.shape
            and pattern[1].shape == M.indices.shape
            and np.array_equal(pattern[0], M.indptr) and np.array_equal(pattern[1], M.indices))

"""Small helpers shared by the solver: sparsity patterns, and an inner product whose result
does not depend on the BLAS thread count."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["same_pattern", "dot"]


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` of two ``(n,)`` float64 vectors, the same bits at any BLAS thread count.

    ``a @ b`` goes to BLAS ``ddot``, which OpenBLAS splits over its threads from 10k entries
    on: the sum then depends on the thread count (a 30k vector: 1e-11 apart at 1 and 2
    threads). The LM's costs, predicted decreases and stall tests are made of such sums, and
    the 400-step planar rounds of the wave facade took 597 steps in a run of the suite (BLAS
    threads unset) and 418-450 alone (``OMP_NUM_THREADS=1``). ``einsum`` sums in numpy's own
    loop, one order at any thread count.
    """
    return float(np.einsum("i,i->", a, b))


def same_pattern(pattern: tuple[np.ndarray, np.ndarray] | None, M: sp.spmatrix) -> bool:
    """Whether the compressed matrix ``M`` has the stored sparsity ``(indptr, indices)``."""
    return (pattern is not None and pattern[0].shape == M.indptr.shape
            and pattern[1].shape == M.indices.shape
            and np.array_equal(pattern[0], M.indptr) and np.array_equal(pattern[1], M.indices))

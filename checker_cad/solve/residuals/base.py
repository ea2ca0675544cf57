"""Base class of the least-squares terms.

A term owns a block of residual rows ``r(x)`` and the fixed sparsity of its Jacobian. The
unknowns ``x`` are laid out as ``[V.ravel(), N.ravel()]``: vertex ``v``, axis ``a`` is column
``3 v + a``; normal slot ``s`` (see :class:`Layout`) is column ``3 n + 3 s + a``.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "Term", "vertex_cols", "hinge_values"]


@dataclass(frozen=True)
class Layout:
    """Layout of the unknowns.

    Attributes
    ----------
    n_vertices : int
    normal_vertex : (q,) int64
        Control vertex of each normal unknown (white faces with planarity).
    """

    n_vertices: int
    normal_vertex: np.ndarray

    @property
    def n_normals(self) -> int:
        return int(self.normal_vertex.shape[0])

    @property
    def n_vars(self) -> int:
        return 3 * (self.n_vertices + self.n_normals)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x (n_vars,)`` -> ``(V (n,3), N (q,3))`` views."""
        n3 = 3 * self.n_vertices
        return x[:n3].reshape(-1, 3), x[n3:].reshape(-1, 3)


def hinge_values(n_rows: int, width: int, act: np.ndarray, vals: np.ndarray) -> np.ndarray:
    """A hinge's Jacobian values over all its rows, zero outside ``act``:
    ``(k,) rows, (k, width) values -> (n_rows * width,)`` (row-major, as ``rows``/``cols``)."""
    full = np.zeros((n_rows, width))
    full[act] = vals
    return full.ravel()


def vertex_cols(idx: np.ndarray, offset: int = 0) -> np.ndarray:
    """Columns of the three coordinates of each index: ``(k,) -> (k, 3)``."""
    idx = np.asarray(idx, dtype=np.int64)
    return (offset + 3 * idx)[..., None] + np.arange(3, dtype=np.int64)


class Term(abc.ABC):
    """A block of residuals with an analytic sparse Jacobian.

    Subclasses set ``name``, ``hard``, ``n_rows``, ``rows`` and ``cols`` (``(nnz,) int64``,
    the fixed sparsity) in ``__init__`` and implement :meth:`evaluate`.

    ``hard`` terms define convergence and keep their weight; soft terms (closeness, fairness)
    are regularisers whose weight the solver decays so that they never stop the hard terms
    from converging.
    """

    name: str = "term"
    hard: bool = True
    identity: bool = False
    """True when the Jacobian is the identity on ``cols`` (one row per column, value 1): the
    solver then folds the term into the diagonal instead of the Jacobian."""
    n_rows: int = 0
    rows: np.ndarray
    cols: np.ndarray
    hinge: bool = False
    """True for a hinge whose rows are mostly zero: it then has ``width`` (entries per row,
    ``rows``/``cols`` row-major with that many each) and ``evaluate_active(V, N) -> (r (n_rows,),
    act (k,) int64, vals (k, width))``, so that only the non-zero rows are assembled."""
    width: int = 0
    takes_shared: bool = False
    """True when ``evaluate`` (and ``evaluate_active``) take ``shared=``, a dict that lives for
    one evaluation of the problem, to compute what several terms need once (quad diagonals)."""

    @abc.abstractmethod
    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals ``(n_rows,)`` and Jacobian values ``(nnz,)`` aligned with rows/cols.

        Every term defines it; the base class has no residual of its own.
        """

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        """Residuals only (default: through :meth:`evaluate`)."""
        return self.evaluate(V, N)[0]

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        """Update per-iteration data (foot points...) at an accepted iterate."""

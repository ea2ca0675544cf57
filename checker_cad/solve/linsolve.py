"""Linear algebra of the LM step: ``(J^T J + diag(M)) dx = -c``.

Two exact forms, chosen by shape, and a factorisation cache:

* fewer residual rows than unknowns (E_orth alone): the push-through (Woodbury) form
  ``dx = -(u - M^-1 J^T y)``, ``u = M^-1 c``, ``(I + J M^-1 J^T) y = J u``, which factorises
  one row per residual instead of one per unknown;
* otherwise the normal equations, with the white-face normals (3x3 blocks that no residual
  couples to each other) eliminated first by a Schur complement, so only the vertex block is
  factorised.

The sparse factorisation (SuperLU, symmetric mode, minimum-degree ordering on ``A + A^T``)
is the expensive part. :class:`StepSolver` keeps the last one and first tries conjugate
gradients on the new system preconditioned by it: between nearby iterates (and when only the
damping changed after a rejected step) a few CG iterations replace a new factorisation.

When the optional package ``pypardiso`` (MKL PARDISO) is installed, the Schur-form systems
(E_plan) with at least 15000 unknowns are factorised by it instead, with its symbolic analysis reused while the sparsity
pattern stays the same (measured 2-3.6x faster LM solves at 10k quads); SuperLU is the
fallback (any PARDISO error, or ``CHECKER_CAD_LINSOLVE=superlu``). It is not a dependency.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["StepSolver", "factor_spd", "solve_spd", "block_inverse", "PardisoSPD",
           "pardiso_available"]

log = logging.getLogger("checker_cad.solve.linsolve")


def factor_spd(A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray] | None:
    """Factorise a sparse SPD matrix; returns its solve function, or None if singular."""
    try:
        lu = spla.splu(
            sp.csc_matrix(A),
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError:
        return None
    return lu.solve


def pardiso_available() -> bool:
    """True when MKL PARDISO (``pypardiso``) can be used for the Schur-form factorisations.

    The environment variable ``CHECKER_CAD_LINSOLVE=superlu`` forces scipy's SuperLU.
    """
    if os.environ.get("CHECKER_CAD_LINSOLVE", "").lower() == "superlu":
        return False
    try:
        import pypardiso  # noqa: F401
    except Exception:  # not installed, or MKL not loadable: SuperLU fallback
        return False
    return True


class PardisoSPD:
    """Repeated sparse Cholesky-type factorisations of SPD matrices with MKL PARDISO.

    The symbolic analysis (ordering, phase 11) is kept and reused while the sparsity pattern
    of the upper triangle stays the same; each new matrix only costs the numeric phase (22).
    Only one factorisation is alive at a time: a solve function returned by :meth:`factor`
    is valid until the next call.
    """

    def __init__(self) -> None:
        from pypardiso import PyPardisoSolver

        self._ps = PyPardisoSolver(mtype=2)  # real symmetric positive definite
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self.n_analysis = 0

    def factor(self, A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray] | None:
        """Factorise ``A``; its solve function, or None if PARDISO refuses it."""
        U = sp.triu(A, format="csr")
        U.sort_indices()
        ps = self._ps
        try:
            ps._check_A(U)
            same = (self._pattern is not None and np.array_equal(self._pattern[0], U.indptr)
                    and np.array_equal(self._pattern[1], U.indices))
            if not same:
                ps.set_phase(11)
                ps._call_pardiso(U, np.zeros(1))
                self._pattern = (U.indptr.copy(), U.indices.copy())
                self.n_analysis += 1
            ps.set_phase(22)
            ps._call_pardiso(U, np.zeros(1))
        except Exception as err:  # PyPardisoError (not SPD...), or an API change
            log.info("PARDISO factorisation failed (%s); SuperLU is used for this step", err)
            self._pattern = None
            return None

        def solve(b: np.ndarray) -> np.ndarray:
            ps.set_phase(33)
            return ps._call_pardiso(U, np.asfortranarray(b, dtype=np.float64))

        return solve


def solve_spd(A: sp.spmatrix, b: np.ndarray) -> np.ndarray:
    """Solve ``A x = b`` for a sparse SPD ``A`` (NaN if it is exactly singular)."""
    f = factor_spd(A)
    return np.full_like(b, np.nan) if f is None else f(b)


def block_inverse(A_nn: sp.spmatrix) -> sp.csr_matrix:
    """Inverse of a block-diagonal matrix with 3x3 blocks, as a sparse matrix."""
    A_nn = sp.csr_matrix(A_nn)
    k = A_nn.shape[0] // 3
    base = 3 * np.arange(k)
    r = np.broadcast_to(base[:, None, None] + np.arange(3)[None, :, None], (k, 3, 3)).ravel()
    c = np.broadcast_to(base[:, None, None] + np.arange(3)[None, None, :], (k, 3, 3)).ravel()
    blocks = np.asarray(A_nn[r, c]).reshape(k, 3, 3)
    inv = np.linalg.inv(blocks)
    return sp.csr_matrix((inv.ravel(), (r, c)), shape=A_nn.shape)


def _active_rows(J: sp.csr_matrix) -> np.ndarray:
    """Rows of ``J`` with a non-zero entry (inactive hinge rows do not change the step)."""
    if J.nnz == 0:
        return np.zeros(J.shape[0], dtype=bool)
    mag = np.add.reduceat(np.abs(J.data), J.indptr[:-1].clip(max=J.nnz - 1))
    mag[np.diff(J.indptr) == 0] = 0.0
    return mag > 0


class StepSolver:
    """Solves successive damped normal equations, reusing the last factorisation.

    Parameters
    ----------
    n_block : int
        Number of trailing unknowns that form uncoupled 3x3 blocks (the normals); 0 if none.
    reuse : bool
        Try CG preconditioned by the previous factorisation before factorising again
        (Woodbury form only: on the Schur form measured slower, CG rarely converged in time).
    cg_rtol : float
        Relative residual at which a CG solve is accepted.
    cg_maxiter : int
        CG iterations before giving up and factorising.
    """

    def __init__(self, n_block: int = 0, *, reuse: bool = True, cg_rtol: float = 1e-10,
                 cg_maxiter: int = 10) -> None:
        self.n_block = int(n_block)
        self.reuse = bool(reuse)
        self.cg_rtol = float(cg_rtol)
        self.cg_maxiter = int(cg_maxiter)
        self._prec: Callable[[np.ndarray], np.ndarray] | None = None
        self._key: Any = None
        self._last_failed = False
        self.n_factor = 0
        self.n_reused = 0
        self.min_reuse_size = 20000
        self._pardiso: PardisoSPD | None = None
        self._want_pardiso = self.n_block > 0 and pardiso_available()
        self.min_pardiso_size = 15000  # below, SuperLU was faster (MKL start-up, threads)
        self.backend = "superlu"

    # ------------------------------------------------------------------ public
    def step(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``dx`` with ``(J^T J + diag(M)) dx = -c`` (``M > 0``)."""
        active = _active_rows(J)
        if not active.all():
            J = J[active]
        n_rows, n_cols = J.shape
        if n_rows < n_cols and self.n_block <= 0:
            return self._woodbury(J, M, c, key=("rows", active.tobytes()))
        return self._normal(J, M, c, key=None)

    # ----------------------------------------------------------------- helpers
    def _try_cg(self, matvec: Callable[[np.ndarray], np.ndarray], b: np.ndarray, key: Any
                ) -> np.ndarray | None:
        if b.shape[0] < self.min_reuse_size:  # small systems: factorising is cheaper than CG
            return None
        if not (self.reuse and self._prec is not None and self._key == key) or self._last_failed:
            self._last_failed = False
            return None
        n = b.shape[0]
        op = spla.LinearOperator((n, n), matvec=matvec, dtype=np.float64)
        prec = spla.LinearOperator((n, n), matvec=self._prec, dtype=np.float64)
        x, info = spla.cg(op, b, rtol=self.cg_rtol, atol=0.0, maxiter=self.cg_maxiter, M=prec)
        if info == 0 and np.all(np.isfinite(x)):
            self.n_reused += 1
            return x
        self._last_failed = True
        return None

    def _woodbury(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray, key: Any) -> np.ndarray:
        Minv = 1.0 / M
        u = c * Minv
        JT = J.T.tocsr()
        b = J @ u

        def kv(y: np.ndarray) -> np.ndarray:
            return y + J @ (Minv * (JT @ y))

        y = self._try_cg(kv, b, key)
        if y is None:
            K = (J @ sp.diags(Minv) @ JT).tocsc() + sp.identity(J.shape[0], format="csc")
            f = factor_spd(K)
            self.n_factor += 1
            if f is None:
                self._prec = None
                return np.full_like(c, np.nan)
            self._prec, self._key = f, key
            y = f(b)
        return -(u - Minv * (JT @ y))

    def _normal(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray, key: Any) -> np.ndarray:
        JT = J.T.tocsr()

        def av(v: np.ndarray) -> np.ndarray:
            return JT @ (J @ v) + M * v

        if key is not None:
            x = self._try_cg(av, -c, key)
            if x is not None:
                return x
        A = (JT @ J).tocsr() + sp.diags(M, format="csr")
        self.n_factor += 1
        if self.n_block <= 0:
            f = factor_spd(A)
            self._prec, self._key = f, key
            return np.full_like(c, np.nan) if f is None else f(-c)
        p = A.shape[0] - self.n_block
        A_vv, A_vn, A_nn = A[:p, :p], A[:p, p:], A[p:, p:]
        B = block_inverse(A_nn)
        AvnB = (A_vn @ B).tocsr()
        A_nv = A_vn.T.tocsr()
        S = A_vv - AvnB @ A_nv
        if self._want_pardiso and self._pardiso is None and S.shape[0] >= self.min_pardiso_size:
            try:
                self._pardiso = PardisoSPD()
                self.backend = "pardiso"
            except Exception as err:  # MKL present but not loadable
                log.info("PARDISO unavailable (%s); using SuperLU", err)
                self._want_pardiso = False
        fs = self._pardiso.factor(S) if self._pardiso is not None else None
        if fs is None:
            fs = factor_spd(S)
        if fs is None:
            self._prec = None
            return np.full_like(c, np.nan)

        def full_inverse(rhs: np.ndarray) -> np.ndarray:
            rv, rn = rhs[:p], rhs[p:]
            xv = fs(rv - AvnB @ rn)
            return np.concatenate([xv, B @ (rn - A_nv @ xv)])

        self._prec, self._key = full_inverse, key
        return full_inverse(-c)

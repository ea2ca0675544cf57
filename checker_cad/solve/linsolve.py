"""Linear algebra of the LM step: ``(J^T J + diag(M)) dx = -c``.

Two exact forms, chosen by shape, and a factorisation cache:

* fewer residual rows than unknowns (E_orth alone): the push-through (Woodbury) form
  ``dx = -(u - M^-1 J^T y)``, ``u = M^-1 c``, ``(I + J M^-1 J^T) y = J u``, which factorises
  one row per residual instead of one per unknown (rows within one vertex's three columns,
  the closeness rows of a reference surface, go into a 3 x 3 block-diagonal ``M`` instead:
  :meth:`StepSolver._woodbury_blocks`);
* otherwise the normal equations. The white-face normals are 3x3 blocks that no residual
  couples to each other: with CHOLMOD the whole system is factorised with the normals ordered
  first (CHOLMOD eliminates them itself; the vertices follow in the AMD order of the Schur
  pattern); with SuperLU they are eliminated first by an explicit Schur complement, so only
  the vertex block is factorised.

The sparse factorisation is the expensive part. Normal-equation systems of E_plan with at
least :data:`PARDISO_MIN_SIZE` unknowns go to MKL PARDISO (``pypardiso``; METIS ordering,
threaded, analysis kept while the pattern stays): measured 0.065-0.075 s per factorisation of
the 60k-unknown system of a 10k-quad E_plan step against CHOLMOD's 0.14-0.16 s, and 1.7-1.8 s
against 3.4-4.4 s at 100k quads. PARDISO factorises in single precision (1.0 s at 100k) and
the step is solved by conjugate gradients on the float64 system preconditioned by that factor
(an inexact-Newton step, relative residual <= :data:`PARDISO_REFINE_RTOL`; 0-2 CG steps),
with the float64 factorisation as fallback. Everything else (and any PARDISO failure) uses a supernodal
sparse Cholesky
(CHOLMOD, through the ``cvxopt`` package) whose symbolic analysis (AMD ordering, supernodes)
is kept while the sparsity pattern stays the same, so that each LM step only pays the numeric
phase: measured 8x faster than scipy's SuperLU on the 30k x 30k Schur matrix of a 10k-quad
E_plan problem (0.12 s against 1.07 s). SuperLU (symmetric mode, minimum-degree ordering on
``A + A^T``) is the fallback when cvxopt cannot be loaded, when CHOLMOD finds the matrix not
numerically positive definite, or on request (environment variable
``CHECKER_CAD_LINSOLVE=superlu``; ``=cholmod`` switches PARDISO off).

:class:`StepSolver` keeps the last factorisation. Two ways of reusing it are implemented and
switched off by default, because they were measured not to pay: conjugate gradients on the new
Woodbury system preconditioned by it (``reuse``; none of 7 attempts converged at 100k quads),
and chord steps on the normal equations (:meth:`StepSolver.chord`, the last factorisation
applied to a new gradient; with mixed-precision PARDISO the weaker steps cost more than the
factorisations they save, see ``checker_cad.solve.api.CHORD_STEPS``). On the normal equations
CG with the old factor also stalled (at 1e-2 after 20 iterations: the decaying soft weights and
the damping change the matrix too much between steps).
"""

from __future__ import annotations

import functools
import logging
import os
import warnings
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from checker_cad.solve._sparse import same_pattern as _same_pattern
from checker_cad.solve.pardiso import (  # re-exported: PARDISO's public names
    PARDISO_REFINE_MAX,
    PARDISO_REFINE_RTOL,
    PARDISO_SHIFT,
    PardisoSPD,
    pardiso_available,
    shared_pardiso,
)

__all__ = ["StepSolver", "factor_spd", "solve_spd", "block_inverse", "CholmodSPD",
           "cholmod_available", "PardisoSPD", "pardiso_available", "shared_pardiso",
           "PARDISO_REFINE_MAX", "PARDISO_REFINE_RTOL", "PARDISO_SHIFT"]

#: normal-equation systems with at least this many unknowns go to PARDISO when it is there
#: (below, MKL's start-up and threading cost more than CHOLMOD's serial factorisation)
PARDISO_MIN_SIZE = 20000
# (the Woodbury systems of E_orth stay with CHOLMOD: PARDISO measured 6.5 s against 6.0 s at
# 100k quads and 1.3 s against 0.35 s at 10k, its analysis and threads cost more there)

log = logging.getLogger("checker_cad.solve.linsolve")


def _superlu(A: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray] | None:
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


@functools.lru_cache(maxsize=None)
def _warn_unknown_backend(choice: str) -> None:
    warnings.warn(f"CHECKER_CAD_LINSOLVE={choice!r} is not a known backend (use 'pardiso', "
                  "'cholmod' or 'superlu'); using the default order", UserWarning, stacklevel=3)


def cholmod_available() -> bool:
    """True when the supernodal Cholesky (CHOLMOD through ``cvxopt``) can be used.

    The environment variable ``CHECKER_CAD_LINSOLVE=superlu`` forces scipy's SuperLU.
    """
    choice = os.environ.get("CHECKER_CAD_LINSOLVE", "").strip().lower()
    if choice == "superlu":
        return False
    if choice not in ("", "cholmod", "pardiso"):
        _warn_unknown_backend(choice)
    try:
        import cvxopt.cholmod  # noqa: F401
    except Exception:  # not installed, or its shared libraries not loadable
        return False
    return True


class CholmodSPD:
    """Repeated supernodal Cholesky factorisations ``A = L L^T`` of SPD matrices (CHOLMOD).

    The symbolic analyses of the last :attr:`CACHE` sparsity patterns are kept; a new matrix
    with one of those patterns only costs the numeric factorisation. A solve function returned
    by :meth:`factor` is valid until the next factorisation with the same pattern.
    """

    def __init__(self) -> None:
        import cvxopt
        import cvxopt.cholmod as cholmod

        self._cvxopt, self._cholmod = cvxopt, cholmod
        cholmod.options["supernodal"] = 2  # always supernodal (simplicial: 10x slower here)
        # the analyses of the last CACHE patterns, newest first: [pattern, lower, M, symbolic]
        # (E_orth's push-through matrix gains and loses a hinge row between steps: at 10k quads
        # its pattern went A, B, A in the first three steps)
        self._cache: list[list[Any]] = []
        self.n_analysis = 0

    #: symbolic analyses kept per object
    CACHE = 3

    @property
    def _pattern(self) -> tuple[np.ndarray, np.ndarray] | None:
        return self._cache[0][0] if self._cache else None

    @_pattern.setter
    def _pattern(self, value: None) -> None:  # only ever reset: forget every analysis
        self._cache = []

    def factor(self, A: sp.spmatrix, *, symmetric_csr: bool = False,
               ordering: Callable[[sp.spmatrix], np.ndarray] | None = None
               ) -> Callable[[np.ndarray], np.ndarray] | None:
        """Factorise the SPD matrix ``A`` (only its lower triangle is read).

        Parameters
        ----------
        A : (n, n) sparse matrix
        symmetric_csr : bool
            ``A`` is CSR and exactly symmetric, so its CSR arrays are used as CSC ones
            (saves a conversion).
        ordering : callable, optional
            ``ordering(A) -> (n,) int64`` fill-reducing permutation, called only when a new
            symbolic analysis is needed; default CHOLMOD's own (AMD).

        Returns
        -------
        callable or None
            ``solve(b)`` for ``b`` of shape ``(n,)`` or ``(n, k)``; None if CHOLMOD finds
            ``A`` not numerically positive definite.
        """
        n = A.shape[0]
        C = A if (symmetric_csr and sp.isspmatrix_csr(A)) else sp.csc_matrix(A)
        C.sort_indices()
        cm = self._cholmod
        hit = next((e for e in self._cache if _same_pattern(e[0], C)), None)
        try:
            if hit is not None:
                # a pattern analysed before: only the values of the lower triangle are replaced
                self._cache = [e for e in self._cache if e is not hit]
                hit[2].V = self._cvxopt.matrix(C.data.take(hit[1]))
            else:
                cols = np.repeat(np.arange(n, dtype=np.int64), np.diff(C.indptr))
                lower = C.indices >= cols
                M = self._cvxopt.spmatrix(
                    C.data[lower].astype(np.float64), C.indices[lower].astype(np.int64),
                    cols[lower], (n, n))
                if ordering is None:
                    symbolic = cm.symbolic(M, uplo="L")
                else:
                    perm = np.asarray(ordering(C), dtype=np.int64)
                    symbolic = cm.symbolic(M, uplo="L", p=self._cvxopt.matrix(perm))
                # positions of the lower triangle in data
                hit = [(C.indptr.copy(), C.indices.copy()), np.flatnonzero(lower), M, symbolic]
                self.n_analysis += 1
            self._cache.insert(0, hit)
            del self._cache[self.CACHE:]
            cm.numeric(hit[2], hit[3])
        except ArithmeticError:  # a non-positive pivot
            self._cache = [e for e in self._cache if e is not hit]
            return None
        Fs = hit[3]
        matrix = self._cvxopt.matrix

        def solve(b: np.ndarray) -> np.ndarray:
            B = matrix(np.array(b, dtype=np.float64, order="F"))
            cm.solve(Fs, B)
            return np.array(B).reshape(np.shape(b))

        return solve


def factor_spd(A: sp.spmatrix, cholesky: CholmodSPD | None = None, *,
               symmetric_csr: bool = False) -> Callable[[np.ndarray], np.ndarray] | None:
    """Factorise a sparse SPD matrix; returns its solve function, or None if singular.

    With ``cholesky`` (a :class:`CholmodSPD`) its symbolic analysis is reused; without, a
    fresh CHOLMOD factorisation is made when cvxopt is available. When CHOLMOD is not
    available, or finds a non-positive pivot (rounding on a nearly singular matrix), scipy's
    SuperLU is used.
    """
    if cholesky is None and cholmod_available():
        cholesky = CholmodSPD()
    if cholesky is not None:
        f = cholesky.factor(A, symmetric_csr=symmetric_csr)
        if f is not None:
            return f
    return _superlu(A)


def _plus_diagonal(A: sp.csr_matrix, d: np.ndarray, cache: dict[str, np.ndarray] | None = None
                   ) -> sp.csr_matrix:
    """``A + diag(d)`` for a square CSR ``A``, in place when every diagonal entry is stored
    (the usual case for ``J^T J``: 3x faster than adding a sparse diagonal matrix).

    ``cache`` keeps the positions of the diagonal entries for the next matrix: they are
    reused after an O(n) check (each still lies in its row and holds its column), instead
    of an O(nnz) search (measured 78 ms -> 6 ms at 100k quads with E_plan).
    """
    A.sort_indices()
    n = A.shape[0]
    pos = cache.get("diag") if cache is not None else None
    if pos is not None and not (pos.shape[0] == n and A.indptr.shape[0] == n + 1
                                and np.all(pos >= A.indptr[:-1]) and np.all(pos < A.indptr[1:])
                                and np.array_equal(A.indices[pos], np.arange(n))):
        pos = None
    if pos is None:
        rows = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
        pos = np.flatnonzero(A.indices == rows)
        if pos.shape[0] != n:  # an empty column of J: no stored diagonal entry there
            return (A + sp.diags(d, format="csr")).tocsr()
        if cache is not None:
            cache["diag"] = pos
    A.data[pos] += d
    return A


def _normals_first(A: sp.spmatrix, p: int) -> np.ndarray:
    """Permutation of ``[vertices (p) | normals]`` for a Cholesky factorisation: every normal
    first (its 3x3 block is eliminated without fill among the normals), then the vertices in
    the AMD order of the Schur complement's pattern ``A_vv + A_vn A_nv``."""
    import cvxopt
    import cvxopt.amd

    A = sp.csr_matrix(A)
    n = A.shape[0]
    A_vn = A[:p, p:]
    A_vn.data[:] = 1.0
    S = abs(A[:p, :p]) + A_vn @ A_vn.T
    L = sp.tril(S, format="csc")
    L.sort_indices()
    cols = np.repeat(np.arange(p, dtype=np.int64), np.diff(L.indptr))
    pat = cvxopt.spmatrix(np.ones(L.nnz), L.indices.astype(np.int64), cols, (p, p))
    order_v = np.asarray(cvxopt.amd.order(pat, uplo="L"), dtype=np.int64).ravel()
    return np.concatenate([np.arange(p, n, dtype=np.int64), order_v])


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


#: value given to stored zeros of the scaled Jacobian in the push-through matrix (see
#: :meth:`StepSolver._woodbury`); squares stay normal doubles (1e-300 > 2.2e-308)
WOODBURY_TINY = 1e-150

#: from this many kept Jacobian rows the LM loop keeps every row it kept once (``active_rows``'
#: ``sticky``) and the push-through matrix keeps its stored zeros, so that its sparsity
#: pattern, and CHOLMOD's symbolic analysis, survive hinges switching off (100k quads:
#: 4 analyses instead of 8, E_orth 3.5 -> 3.2 s). Smaller systems are left as they were: an
#: analysis costs little there, and their rounding (and so the path of chaotic runs such as
#: a closed torus under surface closeness) stays the same
STABLE_PATTERN_MIN_ROWS = 20000


def _active_rows(J: sp.csr_matrix) -> np.ndarray:
    """Rows of ``J`` with a non-zero entry (inactive hinge rows do not change the step)."""
    if J.nnz == 0:
        return np.zeros(J.shape[0], dtype=bool)
    mag = np.add.reduceat(np.abs(J.data), J.indptr[:-1].clip(max=J.nnz - 1))
    mag[np.diff(J.indptr) == 0] = 0.0
    return mag > 0


def _rows_nonzero(J: sp.csr_matrix, rows: np.ndarray) -> np.ndarray:
    """Whether each of ``rows`` of ``J`` has a non-zero entry: ``(k,) int -> (k,) bool``."""
    start = J.indptr[rows].astype(np.int64)
    counts = J.indptr[rows + 1].astype(np.int64) - start
    total = int(counts.sum())
    if total == 0:
        return np.zeros(rows.shape[0], dtype=bool)
    owner = np.repeat(np.arange(rows.shape[0]), counts)
    entries = np.arange(total) + np.repeat(start - (np.cumsum(counts) - counts), counts)
    hit = np.zeros(rows.shape[0], dtype=bool)
    hit[owner[J.data[entries] != 0.0]] = True
    return hit


def active_rows(r: np.ndarray, J: sp.csr_matrix, sticky: np.ndarray | None = None
                ) -> tuple[np.ndarray, sp.csr_matrix, np.ndarray | None]:
    """``(r, J)`` without the rows that are zero in both (inactive hinge rows), and the mask.

    Such rows change neither the energy, nor the gradient, nor the Gauss-Newton model, so the
    LM loop drops them once per evaluation instead of carrying them through every product (on
    E_orth grids the two hinges are 3/4 of the rows and 2/3 of the Jacobian's entries).
    Rows in ``sticky`` (those kept before) are kept even when zero, so that the system keeps
    its sparsity pattern while hinges switch off again (see :meth:`StepSolver._woodbury`).
    The mask is None when every row is kept.
    """
    keep = r != 0.0
    if sticky is not None:
        keep |= sticky
    cand = np.flatnonzero(~keep)
    if cand.size:
        # only rows with a zero residual can be dropped: look at their entries alone (at 100k
        # quads with E_plan a pass over every entry cost 50 ms per evaluation)
        keep[cand] = _rows_nonzero(J, cand)
    if keep.all():
        return r, J, None
    return r[keep], _keep_rows(J, keep), keep


def _keep_rows(J: sp.csr_matrix, keep: np.ndarray) -> sp.csr_matrix:
    """``J[keep]`` for a boolean row mask, straight on the CSR arrays (scipy's row indexing
    costs 0.15 ms at 1k quads, this a third of it); the same arrays, in the same order."""
    counts = np.diff(J.indptr)
    entries = np.repeat(keep, counts)
    indptr = np.zeros(int(np.count_nonzero(keep)) + 1, dtype=J.indptr.dtype)
    np.cumsum(counts[keep], out=indptr[1:])
    return sp.csr_matrix((J.data[entries], J.indices[entries], indptr),
                         shape=(indptr.shape[0] - 1, J.shape[1]), copy=False)


#: from this many rows the push-through form moves the rows that lie within one vertex's
#: three columns (the closeness rows of a reference surface) into a 3 x 3 block-diagonal
#: damping (:meth:`StepSolver._woodbury_blocks`; 0: never). Measured per step on the same
#: system (jittered saddle, surface closeness): 0.031 against 0.038 s at 10k quads (21k rows,
#: 11k of them local), 0.25 against 0.38 s at 100k
LOCAL_ROWS_MIN = 2000


def local_rows(J: sp.csr_matrix) -> np.ndarray:
    """Rows of ``J`` whose stored entries all lie within one aligned triple of columns
    ``3t, 3t + 1, 3t + 2`` (at least one entry): ``(m,) bool``."""
    counts = np.diff(J.indptr)
    tri = J.indices // 3
    out = np.zeros(J.shape[0], dtype=bool)
    rows = np.flatnonzero(counts > 0)
    if rows.size == 0:
        return out
    start = J.indptr[rows]
    lo = np.minimum.reduceat(tri, start)
    hi = np.maximum.reduceat(tri, start)
    out[rows] = (lo == hi) & (counts[rows] <= 3)
    return out


def _block_factor(J: sp.csr_matrix, M: np.ndarray, local: np.ndarray, t: int) -> sp.csr_matrix:
    """``L`` (block lower-triangular CSR, 3 x 3 blocks) with ``L L^T = B^-1``, ``B = diag(M)
    + J_l^T J_l``, ``J_l`` the ``local`` rows of ``J`` (:func:`local_rows`).

    Per block ``B = U U^T`` with ``U`` upper triangular (Cholesky from the last unknown up),
    so ``B^-1 = U^-T U^-1`` and ``L = U^-T``: closed forms on arrays of blocks (numpy's
    batched ``inv`` took 20 ms for 10k blocks)."""
    counts = np.diff(J.indptr)
    row_of = np.repeat(np.arange(J.shape[0]), counts)
    pos = np.cumsum(local) - 1  # the index of each local row among them
    sel = local[row_of]
    r, col, val = pos[row_of[sel]], J.indices[sel], J.data[sel]
    k = int(np.count_nonzero(local))
    R = np.bincount(3 * r + col % 3, weights=val, minlength=3 * k).reshape(k, 3)
    tl = np.zeros(k, dtype=np.int64)
    tl[r] = col // 3

    def acc(i: int, j: int) -> np.ndarray:
        return np.bincount(tl, weights=R[:, i] * R[:, j], minlength=t)

    Md = M.reshape(t, 3)
    b11, b22, b33 = acc(0, 0) + Md[:, 0], acc(1, 1) + Md[:, 1], acc(2, 2) + Md[:, 2]
    b12, b13, b23 = acc(0, 1), acc(0, 2), acc(1, 2)
    u33 = np.sqrt(b33)
    u23, u13 = b23 / u33, b13 / u33
    u22 = np.sqrt(b22 - u23 * u23)
    u12 = (b12 - u13 * u23) / u22
    u11 = np.sqrt(b11 - u12 * u12 - u13 * u13)
    # L = U^-T, row by row: [l11], [l21, l22], [l31, l32, l33]
    data = np.stack([1.0 / u11, -u12 / (u11 * u22), 1.0 / u22,
                     (u12 * u23 - u13 * u22) / (u11 * u22 * u33), -u23 / (u22 * u33),
                     1.0 / u33], axis=1).ravel()
    base = 3 * np.arange(t)[:, None]
    indices = (base + np.array([0, 0, 1, 0, 1, 2])).ravel()
    indptr = np.concatenate([[0], (6 * np.arange(t)[:, None] + np.array([1, 3, 6])).ravel()])
    return sp.csr_matrix((data, indices, indptr), shape=(3 * t, 3 * t))


class StepSolver:
    """Solves successive damped normal equations, reusing the last factorisation.

    Parameters
    ----------
    n_block : int
        Number of trailing unknowns that form uncoupled 3x3 blocks (the normals); 0 if none.
    reuse : bool
        Try CG preconditioned by the previous factorisation before factorising again
        (Woodbury form only: on the Schur form CG rarely converged, see the module notes).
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
        self._chol: CholmodSPD | None = None
        if cholmod_available():
            try:
                self._chol = CholmodSPD()
            except Exception as err:  # cvxopt importable but its libraries broken
                log.info("CHOLMOD unavailable (%s); using SuperLU", err)
        self.backend = "cholmod" if self._chol is not None else "superlu"
        self._full: Callable[[np.ndarray], np.ndarray] | None = None
        self._diag_cache: dict[str, np.ndarray] = {}
        self._wood_cache: dict[str, np.ndarray] = {}
        self._pardiso: PardisoSPD | None = None
        # looked up on the first large system only: importing pypardiso and setting up its
        # solver cost ~0.9 s once per process (a 1k-quad E_plan run: 0.23 s -> 0.53 s when
        # it was done up front)
        self._want_pardiso = self.n_block > 0

    # ------------------------------------------------------------------ public
    def can_chord(self) -> bool:
        """Whether :meth:`chord` can be used: the last step factorised the full normal
        equations (E_plan, Schur or CHOLMOD form) and nothing has replaced it since."""
        return self._full is not None

    def chord(self, c: np.ndarray) -> np.ndarray:
        """``dx`` with the LAST factorised matrix: ``A_old dx = -c`` (one solve)."""
        assert self._full is not None
        return self._full(-c)

    def step(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray,
             active: np.ndarray | None = None) -> np.ndarray:
        """``dx`` with ``(J^T J + diag(M)) dx = -c`` (``M > 0``).

        ``active``: when given, ``J`` holds only these rows of the full Jacobian already
        (:func:`active_rows`); the mask identifies the system for the reuse of factorisations.
        """
        self._full = None
        if active is None:
            active = _active_rows(J)
            if not active.all():
                J = _keep_rows(J, active)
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
        if LOCAL_ROWS_MIN > 0 and J.shape[1] % 3 == 0 and J.shape[0] >= LOCAL_ROWS_MIN:
            local = local_rows(J)
            if local.any() and not local.all():
                return self._woodbury_blocks(J, M, c, local)
        Minv = 1.0 / M
        u = c * Minv
        JT = J.T  # a CSC view: products with vectors need no conversion
        b = J @ u

        def kv(y: np.ndarray) -> np.ndarray:
            return y + J @ (Minv * (JT @ y))

        y = self._try_cg(kv, b, key)
        if y is None:
            # K = I + (J M^-1/2)(J M^-1/2)^T: one product, the identity added in place, and
            # symmetric CSR handed to CHOLMOD as CSC (no conversion)
            Js = sp.csr_matrix((J.data * np.sqrt(Minv)[J.indices], J.indices, J.indptr),
                               shape=J.shape)
            if J.shape[0] >= STABLE_PATTERN_MIN_ROWS:
                # stored zeros (a hinge that switched off, a coordinate that does not enter)
                # would be dropped by the product, changing K's pattern and forcing a new
                # symbolic analysis (100k quads: every step, 43 ms each); at 1e-150 they
                # change K by 1e-150 x its entries, far below rounding, and keep the pattern
                Js.data[Js.data == 0.0] = WOODBURY_TINY
            K = _plus_diagonal((Js @ Js.T).tocsr(), np.ones(J.shape[0]), self._wood_cache)
            f = factor_spd(K, self._chol, symmetric_csr=True)
            self.n_factor += 1
            if f is None:
                self._prec = None
                return np.full_like(c, np.nan)
            self._prec, self._key = f, key
            y = f(b)
        return -(u - Minv * (JT @ y))

    def _woodbury_blocks(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray,
                         local: np.ndarray) -> np.ndarray:
        """The push-through form with the rows in ``local`` (each within one aligned triple
        of columns: a vertex's closeness row) moved into the damping: ``B = diag(M) +
        J_l^T J_l`` is block diagonal (3 x 3), so ``dx = -(u - B^-1 J_o^T y)``, ``u = B^-1
        c``, ``(I + J_o B^-1 J_o^T) y = J_o u`` with the other rows ``J_o`` only (a surface
        pull: 20k -> 10k rows to factorise at 10k quads). ``B^-1 = L L^T`` by blocks, so the
        matrix is ``I + (J_o L)(J_o L)^T``, exactly symmetric as in :meth:`_woodbury`."""
        n = J.shape[1]
        t = n // 3
        Lb = _block_factor(J, M, local, t)
        Jo = _keep_rows(J, ~local)
        Js = (Jo @ Lb).tocsr()
        if Jo.shape[0] >= STABLE_PATTERN_MIN_ROWS:
            Js.data[Js.data == 0.0] = WOODBURY_TINY
        K = _plus_diagonal((Js @ Js.T).tocsr(), np.ones(Jo.shape[0]), self._wood_cache)
        f = factor_spd(K, self._chol, symmetric_csr=True)
        self.n_factor += 1
        self._prec = None  # not the solver of I + J M^-1 J^T (the CG variants need that one)
        if f is None:
            return np.full_like(c, np.nan)
        u = Lb @ (Lb.T @ c)
        y = f(Jo @ u)
        return -(u - Lb @ (Js.T @ y))

    def _normal(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray, key: Any) -> np.ndarray:
        JT = J.T  # a CSC view: enough for products with vectors

        def av(v: np.ndarray) -> np.ndarray:
            return JT @ (J @ v) + M * v

        if key is not None:
            x = self._try_cg(av, -c, key)
            if x is not None:
                return x
        self.n_factor += 1
        big = self.n_block > 0 and J.shape[1] >= PARDISO_MIN_SIZE
        if big and self._want_pardiso and self._pardiso is None:
            self._want_pardiso = False
            self._pardiso = shared_pardiso()
        if big and self._pardiso is not None:
            # the upper triangle of J^T J from MKL's sparse BLAS, straight into PARDISO
            U = self._pardiso.gram_upper(J)
            if U is not None:
                U.data[U.indptr[:-1]] += M  # the diagonal leads every row
                f = self._pardiso.factor_upper(U, lambda v: JT @ (J @ v) + M * v)
                if f is not None:
                    self.backend = "pardiso"
                    self._prec, self._key = f, key
                    self._full = f
                    return f(-c)
        A = _plus_diagonal((JT.tocsr() @ J).tocsr(), M, self._diag_cache)
        if self.n_block <= 0:
            f = factor_spd(A, self._chol, symmetric_csr=True)
            self._prec, self._key = f, key
            return np.full_like(c, np.nan) if f is None else f(-c)
        p = A.shape[0] - self.n_block
        if big and self._pardiso is not None:
            f = self._pardiso.factor(A)
            if f is not None:
                self.backend = "pardiso"
                self._prec, self._key = f, key
                self._full = f
                return f(-c)
        if self._chol is not None:
            # CHOLMOD factorises the whole system with the normals ordered first: it then does
            # the Schur elimination itself, in compiled code (measured 0.19 s per step at 10k
            # quads against 0.21 s for the Schur complement formed with scipy.sparse)
            f = self._chol.factor(A, symmetric_csr=True, ordering=lambda C: _normals_first(C, p))
            if f is not None:
                self._prec, self._key = f, key
                self._full = f
                return f(-c)
        A_vv, A_vn, A_nn = A[:p, :p], A[:p, p:], A[p:, p:]
        B = block_inverse(A_nn)
        AvnB = (A_vn @ B).tocsr()
        A_nv = A_vn.T.tocsr()
        S = (A_vv - AvnB @ A_nv).tocsr()
        fs = factor_spd(S, self._chol, symmetric_csr=True)
        if fs is None:
            self._prec = None
            return np.full_like(c, np.nan)

        def full_inverse(rhs: np.ndarray) -> np.ndarray:
            rv, rn = rhs[:p], rhs[p:]
            xv = fs(rv - AvnB @ rn)
            return np.concatenate([xv, B @ (rn - A_nv @ xv)])

        self._prec, self._key = full_inverse, key
        self._full = full_inverse
        return full_inverse(-c)

"""Linear algebra of the LM step: ``(J^T J + diag(M)) dx = -c``.

Two exact forms, chosen by shape, and a factorisation cache:

* fewer residual rows than unknowns (E_orth alone): the push-through (Woodbury) form
  ``dx = -(u - M^-1 J^T y)``, ``u = M^-1 c``, ``(I + J M^-1 J^T) y = J u``, which factorises
  one row per residual instead of one per unknown;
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

:class:`StepSolver` keeps the last factorisation and, on the Woodbury form, first tries
conjugate gradients on the new system preconditioned by it: between nearby iterates (and when
only the damping changed after a rejected step) a few CG iterations replace a new
factorisation. On the normal equations this was measured not to pay (the decaying soft weights
and the damping change the matrix too much between steps: CG stalled at 1e-2 after 20
iterations); there the LM loop instead asks for an occasional chord step (:meth:`StepSolver.chord`:
the last factorisation applied to a new gradient) near convergence.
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

__all__ = ["StepSolver", "factor_spd", "solve_spd", "block_inverse", "CholmodSPD",
           "cholmod_available", "PardisoSPD", "pardiso_available", "shared_pardiso"]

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


def _same_pattern(pattern: tuple[np.ndarray, np.ndarray] | None, M: sp.spmatrix) -> bool:
    """Whether the compressed matrix ``M`` has the stored sparsity ``(indptr, indices)``."""
    return (pattern is not None and pattern[0].shape == M.indptr.shape
            and pattern[1].shape == M.indices.shape
            and np.array_equal(pattern[0], M.indptr) and np.array_equal(pattern[1], M.indices))


def _point_pypardiso_at_mkl() -> None:
    """Tell pypardiso where the mkl wheel put ``libmkl_rt`` (``PYPARDISO_MKL_RT``).

    Without it, pypardiso globs the whole environment recursively for the library (measured
    1.5-2 s, once per process); the wheel's file list gives it in a few milliseconds. A path
    the user set is kept.
    """
    if os.environ.get("PYPARDISO_MKL_RT"):
        return
    try:
        import importlib.metadata as md

        files = md.distribution("mkl").files or []
        paths = sorted((str(f.locate()) for f in files if "mkl_rt" in f.name), key=len)
    except Exception:  # no mkl distribution metadata: pypardiso searches itself
        return
    for path in paths:
        if os.path.isfile(path):
            os.environ["PYPARDISO_MKL_RT"] = path
            return


def pardiso_available() -> bool:
    """True when MKL PARDISO (``pypardiso``) is used for the E_plan normal equations.

    ``CHECKER_CAD_LINSOLVE=cholmod`` or ``=superlu`` switches it off.
    """
    if os.environ.get("CHECKER_CAD_LINSOLVE", "").strip().lower() in ("cholmod", "superlu"):
        return False
    _point_pypardiso_at_mkl()  # before the import: pypardiso makes a solver when imported
    try:
        import pypardiso  # noqa: F401
    except Exception:  # not installed, or MKL not loadable
        return False
    return True


#: mixed precision: the float32 factor's solutions are refined against the float64 matrix until
#: the relative residual is below this (or the float64 factorisation is used)
PARDISO_REFINE_RTOL = 1e-4
#: relative diagonal shift of the float32 factor (CG on the unshifted float64 matrix corrects it)
PARDISO_SHIFT = 1e-6
#: conjugate-gradient steps (preconditioned by the float32 factor) allowed before falling back
#: to the float64 factorisation
PARDISO_REFINE_MAX = 6


def _flush_denormals() -> Callable[[], None] | None:
    """Set flush-to-zero and denormals-are-zero (MXCSR) on this thread; returns the restorer.

    PARDISO's single-precision factor of a well-conditioned system has fill entries that
    decay below float32's normal range, and denormal arithmetic is ~20x slower on x86
    (measured: the 100k-quad factorisation at damping 0.1 took 22.8 s against 1.1 s with
    FTZ/DAZ). Intel's OpenMP runtime copies the calling thread's floating-point control to
    its workers at every parallel region (``KMP_INHERIT_FP_CONTROL``, on by default). Only on
    x86-64 Linux with glibc (``fenv_t`` has MXCSR at byte 28); elsewhere None (no change).
    """
    import ctypes
    import ctypes.util
    import platform
    import sys

    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")):
        return None
    global _LIBM
    if _LIBM is None:
        name = ctypes.util.find_library("m")
        if name is None:
            return None
        _LIBM = ctypes.CDLL(name)
    old = (ctypes.c_ubyte * 32)()
    if _LIBM.fegetenv(old) != 0:
        return None
    new = (ctypes.c_ubyte * 32).from_buffer_copy(old)
    mxcsr = int.from_bytes(bytes(new[28:32]), "little") | 0x8040  # FTZ | DAZ
    new[28:32] = list(mxcsr.to_bytes(4, "little"))
    if _LIBM.fesetenv(new) != 0:
        return None

    def restore() -> None:
        _LIBM.fesetenv(old)

    return restore


_LIBM: Any = None


class _PardisoHandle:
    """One PARDISO instance (its ``pt`` handle and ``iparm``) at one precision.

    Calls MKL's ``pardiso`` through the ctypes function pypardiso loaded (``_mkl_pardiso``,
    with its argument types). The CSR index arrays are passed one-based (MKL's default: its
    zero-based mode, ``iparm(35) = 1``, measured 9x slower in the METIS analysis).
    """

    def __init__(self, fn: Any, pt_type: tuple[Any, Any], single: bool) -> None:
        import ctypes

        self._ct = ctypes
        self._fn = fn
        self._pt = np.zeros(64, dtype=pt_type[1])
        self._pt_ptr = self._pt.ctypes.data_as(ctypes.POINTER(pt_type[0]))
        self.iparm = np.zeros(64, dtype=np.int32)
        self.iparm[0] = 1  # iparm(1): the values below are ours, zeros mean defaults
        self.iparm[1] = 2  # iparm(2): METIS nested-dissection ordering
        self.iparm[27] = 1 if single else 0  # iparm(28): single-precision factor
        self.dtype = np.float32 if single else np.float64
        self._perm = np.zeros(1, dtype=np.int32)
        self.analysed = False
        self._keep: tuple[Any, ...] = ()

    def call(self, phase: int, data: np.ndarray, indptr: np.ndarray, indices: np.ndarray,
             b: np.ndarray | None = None) -> np.ndarray | None:
        """Run ``phase`` (11 analysis, 22 factorisation, 33 solve, -1 release)."""
        ct = self._ct
        i32 = ct.POINTER(ct.c_int32)
        n = indptr.shape[0] - 1
        if b is None:
            rhs = np.zeros(1, dtype=self.dtype)
            x = np.zeros(1, dtype=self.dtype)
            nrhs = 1
        else:
            rhs = np.asfortranarray(b, dtype=self.dtype)
            x = np.zeros_like(rhs)
            nrhs = 1 if rhs.ndim == 1 else rhs.shape[1]
        err = ct.c_int32(0)
        self._keep = (data, indptr, indices)  # PARDISO may keep pointers between phases
        restore = _flush_denormals() if self.dtype == np.float32 else None
        try:
            self._fn(self._pt_ptr, ct.byref(ct.c_int32(1)), ct.byref(ct.c_int32(1)),
                     ct.byref(ct.c_int32(2)), ct.byref(ct.c_int32(phase)), ct.byref(ct.c_int32(n)),
                     data.ctypes.data_as(ct.c_void_p), indptr.ctypes.data_as(i32),
                     indices.ctypes.data_as(i32), self._perm.ctypes.data_as(i32),
                     ct.byref(ct.c_int32(nrhs)), self.iparm.ctypes.data_as(i32),
                     ct.byref(ct.c_int32(0)), rhs.ctypes.data_as(ct.c_void_p),
                     x.ctypes.data_as(ct.c_void_p), ct.byref(err))
        finally:
            if restore is not None:
                restore()
        if err.value != 0:
            raise RuntimeError(f"PARDISO phase {phase} returned error {err.value}")
        return x if b is not None else None


def _pcg(A: sp.csr_matrix, b: np.ndarray, precond: Callable[[np.ndarray], np.ndarray],
         rtol: float, maxiter: int) -> np.ndarray | None:
    """Preconditioned conjugate gradients for ``A x = b``; None when ``rtol`` is not reached.

    With the single-precision Cholesky factor of ``A`` as preconditioner, 1-3 iterations
    reach ``rtol = 1e-10`` on the damped LM systems (measured at 10k and 100k quads).
    """
    nb = float(np.linalg.norm(b))
    if nb == 0.0:
        return np.zeros_like(b)
    if not np.isfinite(nb):
        return None
    x = precond(b)
    r = b - A @ x
    z = None
    p = None
    rz_old = 0.0
    for _ in range(maxiter):
        if float(np.linalg.norm(r)) <= rtol * nb:
            return x
        z = precond(r)
        rz = float(r @ z)
        if not np.isfinite(rz) or rz <= 0.0:
            return None
        p = z if p is None else z + (rz / rz_old) * p
        Ap = A @ p
        pAp = float(p @ Ap)
        if not np.isfinite(pAp) or pAp <= 0.0:
            return None
        alpha = rz / pAp
        x = x + alpha * p
        r = r - alpha * Ap
        rz_old = rz
    return x if float(np.linalg.norm(r)) <= rtol * nb else None


class PardisoSPD:
    """Repeated factorisations of SPD matrices with MKL PARDISO (METIS ordering, threaded).

    The analysis (ordering and symbolic factorisation, phase 11) is kept while the sparsity
    pattern stays the same; a new matrix with that pattern only costs the numeric phase (22).
    Only one factorisation is alive at a time: a solve function returned by :meth:`factor` is
    valid until the next call.

    Parameters
    ----------
    mixed : bool
        Factorise in single precision and solve by conjugate gradients on the float64
        matrix, preconditioned by that factor (residual ``<= PARDISO_REFINE_RTOL`` x
        right-hand side, at most :data:`PARDISO_REFINE_MAX` steps). Measured on the 600k-unknown system of a
        100k-quad E_plan step: factorisation 1.0 s against 1.7 s in float64, one refinement
        CG step 0.08 s. When CG does not converge (an ill-conditioned system, small
        damping) or the single-precision factorisation fails, the float64 factorisation is made
        and kept for the rest of this pattern.

    Notes
    -----
    Uses MKL's ``pardiso`` routine through the ctypes function that pypardiso loads (its
    public ``factorize`` repeats the analysis at every call and has no single precision).
    """

    def __init__(self, mixed: bool = True) -> None:
        from pypardiso import PyPardisoSolver

        ps = PyPardisoSolver(mtype=2)  # finds and loads libmkl_rt
        self._fn, self._pt_type = ps._mkl_pardiso, ps._pt_type
        self.mixed = bool(mixed)
        self._handles: dict[bool, _PardisoHandle] = {}
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._upper = np.zeros(0, dtype=np.int64)
        self._ia = np.zeros(1, dtype=np.int32)
        self._ja = np.zeros(0, dtype=np.int32)
        self._double_only = not self.mixed
        self.n_analysis = 0
        self.n_double = 0
        self.n_refine = 0

    def _handle(self, single: bool) -> _PardisoHandle:
        h = self._handles.get(single)
        if h is None:
            h = self._handles[single] = _PardisoHandle(self._fn, self._pt_type, single)
        return h

    def _release(self) -> None:
        for h in self._handles.values():
            if h.analysed:
                try:
                    h.call(-1, np.zeros(1, h.dtype), self._ia, self._ja)
                except RuntimeError:
                    pass
                h.analysed = False

    def _factor_with(self, single: bool, values: np.ndarray) -> tuple[_PardisoHandle, np.ndarray]:
        h = self._handle(single)
        data = values.astype(h.dtype)
        if not h.analysed:
            h.call(11, data, self._ia, self._ja)
            h.analysed = True
            self.n_analysis += 1
        h.call(22, data, self._ia, self._ja)
        return h, data

    def factor(self, A: sp.csr_matrix) -> Callable[[np.ndarray], np.ndarray] | None:
        """Factorise the symmetric CSR matrix ``A`` (its upper triangle is read); its solve
        function, or None when PARDISO refuses it (then another backend is used)."""
        A = A if sp.isspmatrix_csr(A) else sp.csr_matrix(A)
        A.sort_indices()
        try:
            if not _same_pattern(self._pattern, A):
                self._release()
                n = A.shape[0]
                rows = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
                upper = np.flatnonzero(A.indices >= rows)
                counts = np.bincount(rows[upper], minlength=n)
                self._ia = np.concatenate([[1], 1 + np.cumsum(counts)]).astype(np.int32)
                self._ja = 1 + A.indices.take(upper).astype(np.int32)  # one-based
                self._pattern, self._upper = (A.indptr.copy(), A.indices.copy()), upper
                self._double_only = not self.mixed
            values = A.data.take(self._upper)
            h = None
            if not self._double_only and float(np.abs(values).max(initial=0.0)) > 1e30:
                self._double_only = True  # beyond float32's range (3.4e38 for the products)
            if not self._double_only:
                try:
                    # the float32 factor is only CG's preconditioner: a relative diagonal shift
                    # keeps its pivots positive when the damping is tiny (float32 rounding
                    # otherwise meets a non-positive pivot: seen in the last steps at 100k)
                    shifted = values.copy()
                    diag = self._ia[:-1] - 1  # one-based rows: the diagonal comes first
                    shifted[diag] *= 1.0 + PARDISO_SHIFT
                    h, data = self._factor_with(True, shifted)
                except RuntimeError as err:  # e.g. a non-positive pivot in single precision
                    log.info("PARDISO single-precision factorisation failed (%s)", err)
                    self._double_only = True
            if h is None:
                h, data = self._factor_with(False, values)
                self.n_double += 1
        except Exception as err:  # not positive definite, MKL or API change
            log.info("PARDISO factorisation failed (%s); CHOLMOD/SuperLU used for this step", err)
            self._pattern = None
            return None
        ia, ja = self._ia, self._ja
        if h.dtype == np.float64:
            def solve64(b: np.ndarray) -> np.ndarray:
                x = h.call(33, data, ia, ja, b)
                assert x is not None
                return np.ascontiguousarray(x)

            return solve64

        def precond(r: np.ndarray) -> np.ndarray:
            nr = float(np.linalg.norm(r))
            z = h.call(33, data, ia, ja, r / nr)
            assert z is not None
            self.n_refine += 1
            return nr * np.ascontiguousarray(z, dtype=np.float64)

        def solve(b: np.ndarray) -> np.ndarray:
            b = np.asarray(b, dtype=np.float64)
            if b.ndim == 1:
                x = _pcg(A, b, precond, PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
            else:
                cols = [_pcg(A, b[:, j], precond, PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
                        for j in range(b.shape[1])]
                x = None if any(c is None for c in cols) else np.stack(cols, axis=1)
            if x is not None:
                return x
            # the single-precision factor is too inexact for this matrix: float64 from now on
            log.info("PARDISO mixed precision: CG did not reach %.0e in %d steps; using float64",
                     PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
            f64 = self._refactor_double(A)
            return f64(b) if f64 is not None else np.full_like(b, np.nan)

        return solve

    def _refactor_double(self, A: sp.csr_matrix) -> Callable[[np.ndarray], np.ndarray] | None:
        self._double_only = True
        return self.factor(A)


_SHARED_PARDISO: list[PardisoSPD] = []




def shared_pardiso() -> PardisoSPD | None:
    """The process's PARDISO solver (made on first use), or None when PARDISO is unavailable.

    One object serves every optimisation of the process: setting one up costs ~0.3 s (MKL
    initialisation), more than a whole factorisation at 10k quads. It is not thread-safe; LM
    runs one after the other use it in turn (each new pattern gets a new analysis).
    """
    if not pardiso_available():
        return None
    if not _SHARED_PARDISO:
        try:
            _SHARED_PARDISO.append(PardisoSPD())
        except Exception as err:  # pypardiso importable, MKL not loadable
            log.info("PARDISO unavailable (%s)", err)
            return None
    return _SHARED_PARDISO[0]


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

    The symbolic analysis is kept and reused while the sparsity pattern stays the same; a new
    matrix with that pattern then only costs the numeric factorisation. Only one
    factorisation is alive at a time: a solve function returned by :meth:`factor` is valid
    until the next call.
    """

    def __init__(self) -> None:
        import cvxopt
        import cvxopt.cholmod as cholmod

        self._cvxopt, self._cholmod = cvxopt, cholmod
        cholmod.options["supernodal"] = 2  # always supernodal (simplicial: 10x slower here)
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._lower = np.zeros(0, dtype=np.int64)
        self._M: Any = None
        self._symbolic: Any = None
        self.n_analysis = 0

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
        same = _same_pattern(self._pattern, C)
        try:
            if same:
                # same pattern: only the values of the lower triangle are replaced
                self._M.V = self._cvxopt.matrix(C.data.take(self._lower))
            else:
                cols = np.repeat(np.arange(n, dtype=np.int64), np.diff(C.indptr))
                lower = C.indices >= cols
                self._M = self._cvxopt.spmatrix(
                    C.data[lower].astype(np.float64), C.indices[lower].astype(np.int64),
                    cols[lower], (n, n))
                if ordering is None:
                    self._symbolic = cm.symbolic(self._M, uplo="L")
                else:
                    perm = np.asarray(ordering(C), dtype=np.int64)
                    self._symbolic = cm.symbolic(self._M, uplo="L",
                                                 p=self._cvxopt.matrix(perm))
                self._pattern = (C.indptr.copy(), C.indices.copy())
                self._lower = np.flatnonzero(lower)  # positions of the lower triangle in data
                self.n_analysis += 1
            cm.numeric(self._M, self._symbolic)
        except ArithmeticError:  # a non-positive pivot
            self._pattern = None
            return None
        Fs = self._symbolic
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


def _plus_diagonal(A: sp.csr_matrix, d: np.ndarray) -> sp.csr_matrix:
    """``A + diag(d)`` for a square CSR ``A``, in place when every diagonal entry is stored
    (the usual case for ``J^T J``: 3x faster than adding a sparse diagonal matrix)."""
    A.sort_indices()
    n = A.shape[0]
    rows = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
    pos = np.flatnonzero(A.indices == rows)
    if pos.shape[0] != n:  # an empty column of J: no stored diagonal entry there
        return (A + sp.diags(d, format="csr")).tocsr()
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

    def step(self, J: sp.csr_matrix, M: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``dx`` with ``(J^T J + diag(M)) dx = -c`` (``M > 0``)."""
        self._full = None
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
            f = factor_spd(K, self._chol)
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
        A = _plus_diagonal((JT @ J).tocsr(), M)
        self.n_factor += 1
        if self.n_block <= 0:
            f = factor_spd(A, self._chol, symmetric_csr=True)
            self._prec, self._key = f, key
            return np.full_like(c, np.nan) if f is None else f(-c)
        p = A.shape[0] - self.n_block
        if self._want_pardiso and self._pardiso is None and A.shape[0] >= PARDISO_MIN_SIZE:
            self._want_pardiso = False
            self._pardiso = shared_pardiso()
        if self._pardiso is not None and A.shape[0] >= PARDISO_MIN_SIZE:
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

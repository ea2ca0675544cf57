"""MKL PARDISO for the large E_plan normal equations: mixed precision, analysis reused.

The factorisation is made in single precision (with flush-to-zero, see
:func:`_flush_denormals`) and each step is solved by conjugate gradients on the float64
system preconditioned by it (:func:`_pcg`); the float64 factorisation is the fallback.
:meth:`PardisoSPD.gram_upper` forms the upper triangle of ``J^T J`` with MKL's threaded sparse
BLAS.
MKL's routines are called through ctypes, with the library that pypardiso loads.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp

from checker_cad.solve._sparse import same_pattern as _same_pattern

__all__ = ["PardisoSPD", "pardiso_available", "shared_pardiso",
           "PARDISO_REFINE_RTOL", "PARDISO_REFINE_MAX", "PARDISO_SHIFT"]

log = logging.getLogger("checker_cad.solve.linsolve")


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


#: mixed precision: conjugate gradients on the float64 system, preconditioned by the float32
#: factor, stop at this relative residual (an inexact-Newton step; the LM stopping tests are
#: evaluated in float64 regardless)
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
    with its argument types). The CSR index arrays are passed one-based (MKL's default),
    made once per sparsity pattern.
    """

    def __init__(self, fn: Any, pt_type: tuple[Any, Any], single: bool) -> None:
        import ctypes

        self._ct = ctypes
        self._fn = fn
        self._pt = np.zeros(64, dtype=pt_type[1])
        self._pt_ptr = self._pt.ctypes.data_as(ctypes.POINTER(pt_type[0]))
        self.iparm = np.zeros(64, dtype=np.int32)
        self.iparm[0] = 1  # iparm(1): the values below are ours, zeros mean defaults
        self.iparm[1] = 3  # iparm(2): METIS nested dissection, OpenMP-parallel (analysis 2.0 -> 1.6 s at 100k)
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


def _pcg(matvec: Callable[[np.ndarray], np.ndarray], b: np.ndarray,
         precond: Callable[[np.ndarray], np.ndarray], rtol: float, maxiter: int
         ) -> np.ndarray | None:
    """Preconditioned conjugate gradients for ``A x = b`` (``matvec(x) = A @ x``); None when
    ``rtol`` is not reached.

    With the single-precision Cholesky factor of ``A`` as preconditioner, 1-3 iterations
    reach ``rtol = 1e-10`` on the damped LM systems (measured at 10k and 100k quads).
    """
    nb = float(np.linalg.norm(b))
    if nb == 0.0:
        return np.zeros_like(b)
    if not np.isfinite(nb):
        return None
    x = precond(b)
    r = b - matvec(x)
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
        Ap = matvec(p)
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
        self._lib = ps.libmkl
        self._gram_ok = True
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

    def reset(self) -> None:
        """Forget the analysis (the next matrix is analysed afresh, even with the same
        pattern): for benchmarks that time repeated runs like first ones."""
        self._release()
        self._pattern = None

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
        data = values.astype(h.dtype, copy=False)
        if not h.analysed:
            h.call(11, data, self._ia, self._ja)
            h.analysed = True
            self.n_analysis += 1
        h.call(22, data, self._ia, self._ja)
        return h, data

    def _set_pattern(self, key: tuple[np.ndarray, np.ndarray], ia: np.ndarray,
                     ja: np.ndarray) -> None:
        self._release()
        self._pattern = (key[0].copy(), key[1].copy())
        self._ia, self._ja = ia, ja
        self._double_only = not self.mixed

    def factor(self, A: sp.csr_matrix) -> Callable[[np.ndarray], np.ndarray] | None:
        """Factorise the symmetric CSR matrix ``A`` (its upper triangle is read); its solve
        function, or None when PARDISO refuses it (then another backend is used)."""
        A = A if sp.isspmatrix_csr(A) else sp.csr_matrix(A)
        A.sort_indices()
        if not _same_pattern(self._pattern, A):
            n = A.shape[0]
            rows = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
            upper = np.flatnonzero(A.indices >= rows)
            counts = np.bincount(rows[upper], minlength=n)
            ia = np.concatenate([[1], 1 + np.cumsum(counts)]).astype(np.int32)
            ja = 1 + A.indices.take(upper).astype(np.int32)  # one-based
            self._set_pattern((A.indptr, A.indices), ia, ja)
            self._upper = upper
        return self._factor_values(A.data.take(self._upper), A.__matmul__, lambda: self.factor(A))

    def factor_upper(self, U: sp.csr_matrix, matvec: Callable[[np.ndarray], np.ndarray]
                     ) -> Callable[[np.ndarray], np.ndarray] | None:
        """Like :meth:`factor` for a matrix given by its upper triangle.

        Parameters
        ----------
        U : (n, n) CSR, sorted indices, every diagonal entry stored
            The upper triangle (as :meth:`gram_upper` returns it).
        matvec : callable
            ``x -> A @ x`` for the whole symmetric matrix (e.g. ``J^T (J x) + M x``), used by
            the conjugate gradients of the mixed-precision solve.
        """
        if not _same_pattern(self._pattern, U):
            self._set_pattern((U.indptr, U.indices), (U.indptr + 1).astype(np.int32),
                              (U.indices + 1).astype(np.int32))
        return self._factor_values(U.data, matvec, lambda: self.factor_upper(U, matvec))

    def _factor_values(self, values: np.ndarray, matvec: Callable[[np.ndarray], np.ndarray],
                       redo: Callable[[], Callable[[np.ndarray], np.ndarray] | None]
                       ) -> Callable[[np.ndarray], np.ndarray] | None:
        try:
            h = None
            if not self._double_only and values.size and max(
                    float(values.max()), -float(values.min())) > 1e30:
                self._double_only = True  # beyond float32's range (3.4e38 for the products)
            if not self._double_only:
                try:
                    # the float32 factor is only CG's preconditioner: a relative diagonal shift
                    # keeps its pivots positive when the damping is tiny (float32 rounding
                    # otherwise meets a non-positive pivot: seen in the last steps at 100k);
                    # shifted on the float32 copy, the one copy of the values made per step
                    shifted = values.astype(np.float32)
                    diag = self._ia[:-1] - 1  # one-based rows: the diagonal comes first
                    shifted[diag] *= np.float32(1.0 + PARDISO_SHIFT)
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
                x = _pcg(matvec, b, precond, PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
            else:
                cols = [_pcg(matvec, b[:, j], precond, PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
                        for j in range(b.shape[1])]
                x = None if any(c is None for c in cols) else np.stack(cols, axis=1)
            if x is not None:
                return x
            # the single-precision factor is too inexact for this matrix: float64 from now on
            log.info("PARDISO mixed precision: CG did not reach %.0e in %d steps; using float64",
                     PARDISO_REFINE_RTOL, PARDISO_REFINE_MAX)
            self._double_only = True
            f64 = redo()
            return f64(b) if f64 is not None else np.full_like(b, np.nan)

        return solve


    def gram_upper(self, J: sp.csr_matrix) -> sp.csr_matrix | None:
        """Upper triangle of ``J^T J`` (CSR, sorted, diagonal stored), or None.

        MKL's threaded ``mkl_sparse_syrk``: measured 0.33 s against 0.61 s for scipy's
        ``J.T.tocsr() @ J`` on the 696k x 599k Jacobian of a 100k-quad E_plan step, and it
        yields the upper triangle PARDISO reads. None when MKL's sparse BLAS fails or the sizes
        exceed 32-bit indices (the caller then forms ``J^T J`` with scipy).
        """
        if not self._gram_ok or J.nnz >= 2**31 - 1 or max(J.shape) >= 2**31 - 1:
            return None
        import ctypes as ct

        lib = self._lib
        J = J if sp.isspmatrix_csr(J) else sp.csr_matrix(J)
        m, n = J.shape
        indptr = np.asarray(J.indptr, dtype=np.int32)  # no copy when already 32-bit
        indices = np.asarray(J.indices, dtype=np.int32)
        data = np.ascontiguousarray(J.data, dtype=np.float64)
        i32p, dp = ct.POINTER(ct.c_int32), ct.POINTER(ct.c_double)
        h, C = ct.c_void_p(), ct.c_void_p()
        try:
            if lib.mkl_sparse_d_create_csr(ct.byref(h), 0, ct.c_int32(m), ct.c_int32(n),
                                           indptr[:-1].ctypes.data_as(i32p),
                                           indptr[1:].ctypes.data_as(i32p),
                                           indices.ctypes.data_as(i32p),
                                           data.ctypes.data_as(dp)) != 0:
                raise RuntimeError("mkl_sparse_d_create_csr failed")
            if lib.mkl_sparse_syrk(11, h, ct.byref(C)) != 0:  # 11: C = J^T J (transpose)
                raise RuntimeError("mkl_sparse_syrk failed")
            if lib.mkl_sparse_order(C) != 0:
                raise RuntimeError("mkl_sparse_order failed")
            base, rows, cols = ct.c_int(), ct.c_int32(), ct.c_int32()
            rs, re, ci, vals = i32p(), i32p(), i32p(), dp()
            if lib.mkl_sparse_d_export_csr(C, ct.byref(base), ct.byref(rows), ct.byref(cols),
                                           ct.byref(rs), ct.byref(re), ct.byref(ci),
                                           ct.byref(vals)) != 0:
                raise RuntimeError("mkl_sparse_d_export_csr failed")
            k = rows.value
            start = np.ctypeslib.as_array(rs, shape=(k,)).astype(np.int64)
            end = np.ctypeslib.as_array(re, shape=(k,)).astype(np.int64)
            b = int(base.value)
            nnz = int(end[-1] - b) if k else 0
            if k != n or not np.array_equal(start[1:], end[:-1]):
                raise RuntimeError("unexpected layout of the syrk result")
            U = sp.csr_matrix(
                (np.ctypeslib.as_array(vals, shape=(nnz,)).copy(),
                 np.ctypeslib.as_array(ci, shape=(nnz,)).astype(np.int32) - b,
                 np.append(start, end[-1]).astype(np.int32) - b), shape=(n, n))
        except Exception as err:  # MKL without sparse BLAS, an API change
            log.info("MKL syrk unavailable (%s); J^T J formed with scipy", err)
            self._gram_ok = False
            return None
        finally:
            if C.value:
                lib.mkl_sparse_destroy(C)
            if h.value:
                lib.mkl_sparse_destroy(h)
        counts = np.diff(U.indptr)
        if np.any(counts == 0) or not np.array_equal(U.indices[U.indptr[:-1]], np.arange(n)):
            # an empty column of J: no diagonal entry; let the caller use scipy
            return None
        return U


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

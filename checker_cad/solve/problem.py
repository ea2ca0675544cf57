"""Assembly of the weighted residual vector and its sparse Jacobian from several terms.

The sparsity is fixed: the CSR index arrays are built once and every evaluation only fills
``.data`` (a gather through a precomputed permutation).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from checker_cad.solve._sparse import dot
from checker_cad.solve.linsolve import active_rows
from checker_cad.solve.registry import UnknownTermError
from checker_cad.solve.residuals.base import Layout, Term, hinge_values

__all__ = ["Problem"]


def _row_major_width(term: Term) -> int:
    """``w`` when the term's entries are ``w`` per row in row order (``rows`` is
    ``repeat(arange(n_rows), w)``), else 0."""
    n, k = int(term.n_rows), int(term.rows.shape[0])
    if n == 0 or k % n:
        return 0
    w = k // n
    r = term.rows.reshape(n, w)
    if not (np.array_equal(r[:, 0], np.arange(n)) and bool(np.all(r == r[:, :1]))):
        return 0
    return w


def _csr_layout(terms: Sequence[Term], col_map: np.ndarray, n_free: int
                ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """The fixed CSR structure of the stacked Jacobian.

    Returns
    -------
    keep : list of (nnz_t,) bool
        Per term, which of its entries are on free unknowns.
    perm : (nnz,) int64
        Entry ``p`` in CSR order is entry ``perm[p]`` of the terms' kept values, concatenated.
    cols : (nnz,) int64
        Column of every entry, in CSR order (by row, then column).
    counts : (n_rows,) int64
        Entries per row.

    Terms whose entries come ``w`` per row in row order (every term here) are sorted row by
    row, ``w`` columns at a time; others by one stable argsort of a ``row * n + col`` key over
    all their entries. At 100k quads with E_plan (7.5M entries) the one global argsort took
    0.25-1.3 s and 450 MB of temporaries.
    """
    keep_l, perm_l, cols_l, counts_l = [], [], [], []
    offset = 0
    for term in terms:
        c = col_map[term.cols]
        keep = c >= 0
        keep_l.append(keep)
        n = int(term.n_rows)
        w = _row_major_width(term)
        all_kept = bool(keep.all())
        if w and all_kept:  # the usual case: no fixed unknown in the term
            c2 = c.reshape(n, w)
            order = np.argsort(c2, axis=1, kind="stable")
            cols_t = np.take_along_axis(c2, order, axis=1).ravel()
            order += np.arange(0, n * w, w, dtype=order.dtype)[:, None]
            raw = order.ravel()
            cnt = np.full(n, w, dtype=np.int64)
        elif w:
            c2 = c.reshape(n, w)
            k2 = keep.reshape(n, w)
            key = np.where(k2, c2, n_free)  # fixed unknowns sort last and are cut off
            order = np.argsort(key, axis=1, kind="stable")
            cnt = k2.sum(axis=1)
            inside = np.arange(w)[None, :] < cnt[:, None]
            cols_t = np.take_along_axis(key, order, axis=1)[inside]
            raw = (np.arange(n, dtype=np.int64)[:, None] * w + order)[inside]
        else:
            rows_t = term.rows[keep]
            local = np.argsort(rows_t.astype(np.int64) * max(n_free, 1) + c[keep], kind="stable")
            cols_t = c[keep][local]
            raw = np.flatnonzero(keep)[local]
            cnt = np.bincount(rows_t, minlength=n)
        if all_kept:
            perm_l.append(raw + offset)
        else:
            rank = np.cumsum(keep) - 1  # raw entry -> its index among the kept ones
            perm_l.append(rank[raw] + offset)
        cols_l.append(cols_t)
        counts_l.append(cnt)
        offset += int(keep.sum())
    if not terms:
        z = np.zeros(0, np.int64)
        return [], z, z, z
    return (keep_l, np.concatenate(perm_l).astype(np.int64, copy=False), np.concatenate(cols_l),
            np.concatenate(counts_l).astype(np.int64, copy=False))


class Problem:
    """Weighted least-squares problem ``0.5 * sum_t w_t |r_t(x)|^2`` over the free unknowns.

    Parameters
    ----------
    layout : Layout
    terms : sequence of Term
    weights : dict of str to float
        Weight ``w_t`` of each term, by name.
    free : (n_vars,) bool
        Unknowns that may move (fixed vertices are False).
    """

    def __init__(
        self,
        layout: Layout,
        terms: Sequence[Term],
        weights: dict[str, float],
        free: np.ndarray,
    ) -> None:
        self.layout = layout
        self.terms = [t for t in terms if not t.identity]
        self.identity_terms = [t for t in terms if t.identity]
        self.all_terms = list(terms)
        self.free = np.asarray(free, dtype=bool)
        self.free_idx = np.flatnonzero(self.free)
        self.n_free = int(self.free_idx.shape[0])
        col_map = np.full(layout.n_vars, -1, dtype=np.int64)
        col_map[self.free_idx] = np.arange(self.n_free, dtype=np.int64)

        self.row_offsets = np.zeros(len(self.terms) + 1, dtype=np.int64)
        for t_i, term in enumerate(self.terms):
            self.row_offsets[t_i + 1] = self.row_offsets[t_i] + term.n_rows
        self.n_rows = int(self.row_offsets[-1])
        keep_l, perm, cols, counts = _csr_layout(self.terms, col_map, self.n_free)
        # None where a term keeps every entry (no fixed unknown in it): no gather needed
        self._keep = [None if k.all() else k for k in keep_l]
        self._perm = perm
        self._indices = cols.astype(np.int32 if self.n_free < 2**31 else np.int64)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(self._indices.dtype)
        self._row_term = np.repeat(np.arange(len(self.terms)), np.diff(self.row_offsets))
        self._blocks = self._row_blocks(keep_l)
        self._ident = []
        for t in self.identity_terms:
            c = col_map[t.cols]
            keep = c >= 0
            ck = c[keep]
            counts = np.bincount(ck, minlength=self.n_free).astype(np.float64)
            unique = bool(counts.max(initial=0.0) <= 1.0)
            self._ident.append((keep, ck, counts, unique))
        self.weights = {t.name: 0.0 for t in self.all_terms}
        self._evaluated: tuple[np.ndarray, list[np.ndarray]] | None = None
        self._trial: tuple[np.ndarray, tuple[list[np.ndarray], list[np.ndarray]]] | None = None
        # Jacobian terms with per-iteration data (Term.refresh overridden, e.g. foot points)
        self._refreshing = any(type(t).refresh is not Term.refresh for t in self.terms)
        self.set_weights(weights)

    def _row_blocks(self, keep_l: list[np.ndarray]) -> list[tuple[Any, ...]]:
        """Per term, what :meth:`evaluate_active` needs to assemble its rows.

        Ordinary terms: ``("rows", start, stop, perm)``, their entries' range in the full CSR
        arrays and the order of their values there. Hinges: ``("hinge", order (n_rows,
        width), cols (n_rows, width), counts (n_rows,))``: each row's kept entries in CSR
        order (by column; the padding after ``counts`` is unused) and how many are kept.
        ``keep_l``: per term, which of its entries are on free unknowns (from the layout).
        """
        out: list[tuple[Any, ...]] = []
        for t_i, term in enumerate(self.terms):
            r0, r1 = int(self.row_offsets[t_i]), int(self.row_offsets[t_i + 1])
            if term.hinge:
                # read off the CSR order of the whole problem (sorted by row, then column):
                # entry p of row i is raw entry order[i, p] of that row
                w = int(term.width)
                a, b = int(self._indptr[r0]), int(self._indptr[r1])
                kept = np.flatnonzero(keep_l[t_i])  # raw entries kept, in order
                raw = kept[self._perm[a:b] - a]
                row = raw // w
                counts = np.diff(self._indptr[r0:r1 + 1])
                pos = np.arange(b - a) - np.repeat(self._indptr[r0:r1] - a, counts)
                order = np.zeros((term.n_rows, w), dtype=np.int64)
                cols = np.zeros((term.n_rows, w), dtype=self._indices.dtype)
                order[row, pos] = raw - row * w
                cols[row, pos] = self._indices[a:b]
                out.append(("hinge", order, cols, counts))
            else:
                a, b = int(self._indptr[r0]), int(self._indptr[r1])
                # the term's entries are the a-th to b-th of the concatenated values
                out.append(("rows", a, b, self._perm[a:b] - a))
        return out

    # ------------------------------------------------------------------ weights
    def set_weights(self, weights: dict[str, float]) -> None:
        """Update term weights (by name).

        Raises
        ------
        UnknownTermError
            A name is no term of this problem (nothing is changed then).
        """
        unknown = [name for name in weights if name not in self.weights]
        if unknown:
            known = tuple(self.weights)
            raise UnknownTermError(
                f"set_weights: {unknown[0]!r} is no term of this problem (its terms: "
                f"{', '.join(known)})", name=unknown[0], known=known)
        for name, w in weights.items():
            self.weights[name] = float(w)
        sw = np.sqrt(np.array([self.weights[t.name] for t in self.terms], dtype=np.float64))
        self._sw = sw  # per term: residual blocks and Jacobian values are scaled term by term
        self._row_scale = sw[self._row_term] if self.terms else np.zeros(0)

    def term_slices(self) -> dict[str, slice]:
        """Row range of every term in the residual vector."""
        return {
            t.name: slice(int(self.row_offsets[i]), int(self.row_offsets[i + 1]))
            for i, t in enumerate(self.terms)
        }

    # --------------------------------------------------------------- evaluation
    def raw_residuals(self, x: np.ndarray) -> list[np.ndarray]:
        """Unweighted residual blocks of the Jacobian terms, one per term."""
        V, N = self.layout.split(x)
        return [t.residual(V, N) for t in self.terms]

    def identity_part(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The identity-Jacobian terms as ``sum_i w_i (d_i + dx)^2`` on the free unknowns.

        Returns
        -------
        dw : (n_free,) float64
            Sum of the weights per unknown (adds to the diagonal of the normal equations).
        dwr : (n_free,) float64
            Sum of ``w_i d_i`` per unknown (adds to the gradient).
        cost : float
            ``sum_i w_i |d_i|^2``.
        """
        V, N = self.layout.split(x)
        dw = np.zeros(self.n_free)
        dwr = np.zeros(self.n_free)
        cost = 0.0
        for t, (keep, c, counts, unique) in zip(self.identity_terms, self._ident):
            w = self.weights[t.name]
            if w == 0.0:
                continue
            d = t.residual(V, N)[keep]
            dw += w * counts
            if unique:
                dwr[c] += w * d
            else:
                dwr += np.bincount(c, weights=w * d, minlength=self.n_free)
            cost += w * dot(d, d)
        return dw, dwr, cost

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Weighted residual vector ``(n_rows,)`` of the Jacobian terms."""
        blocks = self.raw_residuals(x)
        r = np.concatenate(blocks) if blocks else np.zeros(0)
        return r * self._row_scale

    def _identity_cost(self, x: np.ndarray) -> float:
        V, N = self.layout.split(x)
        c_id = 0.0
        for t, (keep, _, _, _) in zip(self.identity_terms, self._ident):
            w = self.weights[t.name]
            if w != 0.0:
                d = t.residual(V, N)[keep]
                c_id += w * dot(d, d)
        return c_id

    def cost(self, x: np.ndarray) -> float:
        """Total weighted energy ``sum_t w_t |r_t|^2`` (identity terms included)."""
        r = self.residual(x)
        return dot(r, r) + self._identity_cost(x)

    def trial_cost(self, x: np.ndarray) -> float:
        """:meth:`cost` at a trial point, through a full evaluation that is kept: when the
        point is accepted, the next :meth:`evaluate` there reuses its residuals and Jacobian
        values (rescaled to the weights then in force) unless a term's per-iteration data
        changed in between (:meth:`refresh` of a term that has any). Saves one residual
        evaluation per accepted LM step (1k quads: 0.3 ms of 3 ms)."""
        raw = self._raw(x)
        self._trial = (x.copy(), raw)
        r = np.concatenate([b * w for b, w in zip(raw[0], self._sw)]) if raw[0] else np.zeros(0)
        return dot(r, r) + self._identity_cost(x)

    def _raw(self, x: np.ndarray) -> tuple[list[np.ndarray], list[Any]]:
        """Unweighted residual blocks and Jacobian values: the kept entries (fixed unknowns'
        dropped) of ordinary terms, ``(act, vals (k, width))`` of hinges."""
        V, N = self.layout.split(x)
        rs, vals = [], []
        shared: dict = {}  # quantities several terms need, computed once (quad diagonals)
        for term, keep in zip(self.terms, self._keep):
            kw = {"shared": shared} if term.takes_shared else {}
            if term.hinge:
                r, act, v = term.evaluate_active(V, N, **kw)
                vals.append((act, v))
            else:
                r, v = term.evaluate(V, N, **kw)
                vals.append(v if keep is None else v[keep])
            rs.append(r)
        return rs, vals

    def _raw_at(self, x: np.ndarray) -> tuple[list[np.ndarray], list[Any]]:
        trial = self._trial
        if trial is not None and trial[0].shape == x.shape and np.array_equal(trial[0], x):
            raw = trial[1]
        else:
            raw = self._raw(x)
            self._trial = (x.copy(), raw)  # e.g. evaluated again after new weights
        self._evaluated = (x.copy(), raw[0])  # energies(x) reuses the raw residuals
        return raw

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Weighted residuals ``(n_rows,)`` and Jacobian ``(n_rows, n_free)`` CSR of the
        Jacobian terms (see :meth:`identity_part` for the others)."""
        rs, raw_vals = self._raw_at(x)
        vals = []
        for term, keep, v, w in zip(self.terms, self._keep, raw_vals, self._sw):
            if isinstance(v, tuple):  # a hinge's non-zero rows: spread over all its rows
                v = hinge_values(term.n_rows, term.width, *v)
                v = v if keep is None else v[keep]
            vals.append(v * w)
        scaled = [r * w for r, w in zip(rs, self._sw)]
        data = (np.concatenate(vals) if vals else np.zeros(0))[self._perm]
        J = sp.csr_matrix(
            (data, self._indices, self._indptr), shape=(self.n_rows, self.n_free), copy=False
        )
        return (np.concatenate(scaled) if scaled else np.zeros(0)), J

    def evaluate_active(self, x: np.ndarray, sticky: np.ndarray | None = None
                        ) -> tuple[np.ndarray, sp.csr_matrix, np.ndarray | None]:
        """:meth:`evaluate` without the rows that are zero in both ``r`` and ``J`` (inactive
        hinge rows), as :func:`checker_cad.solve.linsolve.active_rows` gives them, but
        assembled without them: the hinges' zero rows are never built (on E_orth grids the
        two hinges are 3/4 of the rows and 2/3 of the entries).

        Returns ``(r (k,), J (k, n_free), keep (n_rows,) bool or None when every row is
        kept)``; rows in ``sticky`` are kept even when zero (explicit zeros in ``J``).
        """
        rs, raw_vals = self._raw_at(x)
        r_parts, d_parts, i_parts, n_parts, k_parts = [], [], [], [], []
        for t_i, (term, blk, r, v, w) in enumerate(zip(self.terms, self._blocks, rs, raw_vals,
                                                       self._sw)):
            if blk[0] == "rows":
                r0, r1 = int(self.row_offsets[t_i]), int(self.row_offsets[t_i + 1])
                a, b, local = blk[1], blk[2], blk[3]
                d_parts.append((v * w)[local])
                i_parts.append(self._indices[a:b])
                n_parts.append(np.diff(self._indptr[r0:r1 + 1]))
                r_parts.append(r * w)
                k_parts.append(np.ones(term.n_rows, dtype=bool))
                continue
            _, order, cols, counts = blk
            act, va = v
            used = np.zeros(term.n_rows, dtype=bool)
            used[act] = True
            if sticky is not None:
                r0 = int(self.row_offsets[t_i])
                used |= sticky[r0:r0 + term.n_rows]
            rows = np.flatnonzero(used)
            vals = np.zeros((rows.shape[0], term.width))
            vals[np.searchsorted(rows, act)] = va * w
            vals = np.take_along_axis(vals, order[rows], axis=1)
            cnt = counts[rows]
            if np.all(cnt == term.width):
                d_parts.append(vals.ravel())
                i_parts.append(cols[rows].ravel())
            else:
                m = np.arange(term.width)[None, :] < cnt[:, None]
                d_parts.append(vals[m])
                i_parts.append(cols[rows][m])
            n_parts.append(cnt)
            r_parts.append(r[rows] * w)
            k_parts.append(used)
        keep = np.concatenate(k_parts) if k_parts else np.zeros(0, dtype=bool)
        counts_all = np.concatenate(n_parts) if n_parts else np.zeros(0, np.int64)
        indptr = np.zeros(counts_all.shape[0] + 1, dtype=self._indptr.dtype)
        np.cumsum(counts_all, out=indptr[1:])
        J = sp.csr_matrix(
            (np.concatenate(d_parts) if d_parts else np.zeros(0),
             np.concatenate(i_parts) if i_parts else np.zeros(0, self._indices.dtype), indptr),
            shape=(counts_all.shape[0], self.n_free), copy=False)
        r_k = np.concatenate(r_parts) if r_parts else np.zeros(0)
        # the ordinary terms' zero rows (rare): dropped as active_rows does
        r2, J2, keep2 = active_rows(r_k, J, None if sticky is None else sticky[keep])
        if keep2 is not None:
            keep[np.flatnonzero(keep)[~keep2]] = False
        return r2, J2, (None if keep.all() else keep)

    def term_residual(self, term: Term, x: np.ndarray) -> np.ndarray:
        """Unweighted residual block of one Jacobian term at ``x`` (the last :meth:`evaluate`'s
        when it was at ``x``)."""
        last = self._evaluated
        if last is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            for t, b in zip(self.terms, last[1]):
                if t is term:
                    return b
        V, N = self.layout.split(x)
        return term.residual(V, N)

    def energies(self, x: np.ndarray) -> dict[str, float]:
        """Unweighted energy ``sum r_t^2`` of every term.

        At the point of the last :meth:`evaluate` its residuals are reused (saves one
        residual evaluation per LM step: 85 ms at 100k quads with E_plan).
        """
        V, N = self.layout.split(x)
        cached: dict[str, np.ndarray] = {}
        last = self._evaluated
        if last is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            cached = {id(t): b for t, b in zip(self.terms, last[1])}
        out = {}
        for t in self.all_terms:
            b = cached[id(t)] if id(t) in cached else t.residual(V, N)
            out[t.name] = dot(b, b)
        return out

    def refresh(self, x: np.ndarray) -> None:
        """Let the terms update per-iteration data (foot points) at an accepted iterate."""
        self._evaluated = None  # the residuals may change with the refreshed data
        if self._refreshing:
            self._trial = None  # a term with per-iteration data: its kept values are stale
        V, N = self.layout.split(x)
        for t in self.all_terms:
            t.refresh(V, N)

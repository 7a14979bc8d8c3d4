"""Coarse levels of :mod:`hpfviz.field.gmg` as sparse graphs: leak-free aggregation.

Below some scale the 2x2 blocks of a layout straddle its walls: a block whose unknown cells
are not connected inside the block would, as one coarse unknown, join the two sides of a wall
(a "leak": the coarse problem then short-circuits the maze and PCG needs 10x the iterations).
Here each block is split into its connected parts instead: an aggregate is a connected
component of the unknowns of one block, where two unknowns are connected when the operator
couples them (Notay's plain aggregation restricted to geometric blocks).  The Galerkin operator
``P^T A P`` of the piecewise-constant prolongation ``P`` is formed with scipy.sparse; coarsening
repeats on it (block of an aggregate: its parent block), down to ``EXACT_MAX`` unknowns that
are solved exactly: by a sparse LDL^T factor, or up to ``DENSE_MAX`` by a dense inverse formed
from their Cholesky factor.  The whole cycle -- every level's smoothing, restriction,
prolongation and the exact solve -- is one compiled call over flat arrays (:func:`_wcycle`).

Smoother: symmetric Gauss-Seidel on CSR (forward before the coarse correction, backward after),
so the V-cycle stays a symmetric preconditioner.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ._jit import jit
from ._types import AnyIntArray, FloatArray, IntArray

# a sparse LDL^T factor as :func:`_ldl_solve` reads it: perm, L's column pointers, row indices and
# values (strict lower part, CSC), 1 / D
Factor = tuple[AnyIntArray, AnyIntArray, AnyIntArray, FloatArray, FloatArray]

DENSE_MAX = 400  # unknowns solved by a dense Cholesky factor
EXACT_MAX = 8192  # graph coarsening stops at this many unknowns, solved exactly (sparse LDL^T above DENSE_MAX)
MIN_RATIO = 1.6  # stop coarsening when a step shrinks the problem less than this
GAMMA = 2  # cycles per coarse correction on the graph levels (2: a W-cycle)


@jit
def _aggregate(r: FloatArray, agg: IntArray, rc: FloatArray) -> None:
    """``rc[a]`` = sum of ``r`` over the unknowns of aggregate ``a`` (the restriction P^T r)."""
    rc[:] = 0.0
    for i in range(r.shape[0]):
        rc[agg[i]] += r[i]


@jit
def _prolong(x: FloatArray, e: FloatArray, agg: IntArray, alpha: float) -> None:
    for i in range(x.shape[0]):
        x[i] += alpha * e[agg[i]]


# -- the whole W-cycle as one compiled call ------------------------------------------------------
# All graph levels in flat arrays: level k owns rows ``roff[k]:roff[k+1]`` of every per-unknown
# array; ``indptr`` points into the flat ``off``, ``indices`` and ``agg`` hold flat row numbers
# (``agg`` of a row: its aggregate's row in the next level).  Per row four work values: the
# iterate ``X``, the right-hand side ``B`` (written by the finer level), the residual ``R`` and,
# for the W-cycle's repeated solves at one level, ``ACC`` (their sum) and ``RA`` (its residual).


@jit
def _gs_rows(indptr: AnyIntArray, indices: AnyIntArray, off: FloatArray, invd: FloatArray, x: FloatArray,
             b: FloatArray, r0: int, r1: int, forward: bool) -> None:
    """Gauss-Seidel sweep of rows ``r0:r1`` on ``off`` (the operator without its diagonal), in
    place, forward or backward."""
    for t in range(r1 - r0):
        i = r0 + t if forward else r1 - 1 - t
        s = b[i]
        for p in range(indptr[i], indptr[i + 1]):
            s -= off[p] * x[indices[p]]
        x[i] = s * invd[i]


@jit
def _residual_rows(indptr: AnyIntArray, indices: AnyIntArray, off: FloatArray, diag: FloatArray, x: FloatArray,
                   b: FloatArray, r: FloatArray, r0: int, r1: int) -> None:
    """``r = b - A x`` on rows ``r0:r1``."""
    for i in range(r0, r1):
        s = b[i] - diag[i] * x[i]
        for p in range(indptr[i], indptr[i + 1]):
            s -= off[p] * x[indices[p]]
        r[i] = s


@jit
def _ldl_solve(perm: AnyIntArray, Lp: AnyIntArray, Li: AnyIntArray, Lx: FloatArray, dinv: FloatArray,
               b: FloatArray, x: FloatArray, y: FloatArray) -> None:
    """``x = P^T L^-T D^-1 L^-1 P b`` (``y`` scratch): the solve by the factor ``P A P^T = L D L^T``,
    ``L`` unit lower triangular held as its strict lower part in CSC, ``(P b)[perm[i]] = b[i]``."""
    n = b.shape[0]
    for i in range(n):
        y[perm[i]] = b[i]
    for j in range(n):
        yj = y[j]
        for p in range(Lp[j], Lp[j + 1]):
            y[Li[p]] -= Lx[p] * yj
    for j in range(n - 1, -1, -1):
        s = y[j] * dinv[j]
        for p in range(Lp[j], Lp[j + 1]):
            s -= Lx[p] * y[Li[p]]
        y[j] = s
    for i in range(n):
        x[i] = y[perm[i]]


@jit
def _ldl_solve_rows(perm: AnyIntArray, Rp: AnyIntArray, Rj: AnyIntArray, Rx: FloatArray, Lp: AnyIntArray,
                    Li: AnyIntArray, Lx: FloatArray, dinv: FloatArray, b: FloatArray, x: FloatArray,
                    y: FloatArray) -> None:
    """:func:`_ldl_solve` with the forward solve by the rows of L (``Rp``, ``Rj``, ``Rx``: L's
    strict lower part in CSR, columns ascending): each ``y[i]`` takes its subtractions in the
    same order, in a register instead of through memory, so the result is the same to the bit."""
    n = b.shape[0]
    for i in range(n):
        y[perm[i]] = b[i]
    for i in range(n):
        s = y[i]
        for p in range(Rp[i], Rp[i + 1]):
            s -= Rx[p] * y[Rj[p]]
        y[i] = s
    for j in range(n - 1, -1, -1):
        s = y[j] * dinv[j]
        for p in range(Lp[j], Lp[j + 1]):
            s -= Lx[p] * y[Li[p]]
        y[j] = s
    for i in range(n):
        x[i] = y[perm[i]]


@jit
def _rows_of(Lp: AnyIntArray, Li: AnyIntArray, Lx: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """CSR (columns ascending) of the CSC ``(Lp, Li, Lx)``."""
    n = Lp.shape[0] - 1
    Rp = np.zeros(n + 1, dtype=np.int64)
    for p in range(Lp[n]):
        Rp[Li[p] + 1] += 1
    for i in range(n):
        Rp[i + 1] += Rp[i]
    fill = Rp[:n].copy()
    Rj = np.empty(Lp[n], dtype=np.int64)
    Rx = np.empty(Lp[n])
    for j in range(n):
        for p in range(Lp[j], Lp[j + 1]):
            q = fill[Li[p]]
            Rj[q] = j
            Rx[q] = Lx[p]
            fill[Li[p]] = q + 1
    return Rp, Rj, Rx


@jit
def _vsolve(k: int, b: FloatArray, roff: AnyIntArray, indptr: AnyIntArray, indices: AnyIntArray, off: FloatArray,
            diag: FloatArray, invd: FloatArray, agg: AnyIntArray, inv: FloatArray, fac: Factor, X: FloatArray,
            B: FloatArray, R: FloatArray, ACC: FloatArray, RA: FloatArray, alpha: float, nu: int, gamma: int) -> None:
    """One symmetric V-cycle at level ``k`` for the rows of ``b`` (``B`` or ``RA``) of that level
    into ``X``, its coarse correction ``gamma`` cycles at ``k + 1``.  On the last level the exact
    solve: the dense inverse ``inv`` when it has that level's size, else the factor ``fac``
    (:func:`_ldl_solve`)."""
    last = roff.shape[0] - 2
    r0, r1 = roff[k], roff[k + 1]
    if k == last:
        if inv.shape[0] == r1 - r0 and r1 > r0:
            X[r0:r1] = np.dot(inv, b[r0:r1])
        elif r1 > r0:
            perm, Lp, Li, Lx, dinv = fac
            _ldl_solve(perm, Lp, Li, Lx, dinv, b[r0:r1], X[r0:r1], R[r0:r1])
        return
    X[r0:r1] = 0.0
    for _ in range(nu):
        _gs_rows(indptr, indices, off, invd, X, b, r0, r1, True)
    _residual_rows(indptr, indices, off, diag, X, b, R, r0, r1)
    c0, c1 = roff[k + 1], roff[k + 2]
    B[c0:c1] = 0.0
    for i in range(r0, r1):
        B[agg[i]] += R[i]
    _vsolve(k + 1, B, roff, indptr, indices, off, diag, invd, agg, inv, fac, X, B, R, ACC, RA, alpha, nu, gamma)
    e = X
    if gamma >= 2 and k + 1 != last:
        ACC[c0:c1] = X[c0:c1]
        for _ in range(gamma - 1):
            _residual_rows(indptr, indices, off, diag, ACC, B, RA, c0, c1)
            _vsolve(k + 1, RA, roff, indptr, indices, off, diag, invd, agg, inv, fac, X, B, R, ACC, RA, alpha, nu,
                    gamma)
            for i in range(c0, c1):
                ACC[i] += X[i]
        e = ACC
    for i in range(r0, r1):
        X[i] += alpha * e[agg[i]]
    for _ in range(nu):
        _gs_rows(indptr, indices, off, invd, X, b, r0, r1, False)


@jit
def _wcycle(k: int, roff: AnyIntArray, indptr: AnyIntArray, indices: AnyIntArray, off: FloatArray,
            diag: FloatArray, invd: FloatArray, agg: AnyIntArray, inv: FloatArray, fac: Factor, X: FloatArray,
            B: FloatArray, R: FloatArray, ACC: FloatArray, RA: FloatArray, alpha: float, nu: int, gamma: int) -> None:
    """The coarse correction at level ``k`` for its rows of ``B``, into its rows of ``ACC``:
    ``gamma`` V-cycles (one on the last level), as :meth:`GraphHierarchy.cycle_reference`."""
    last = roff.shape[0] - 2
    r0, r1 = roff[k], roff[k + 1]
    _vsolve(k, B, roff, indptr, indices, off, diag, invd, agg, inv, fac, X, B, R, ACC, RA, alpha, nu, gamma)
    ACC[r0:r1] = X[r0:r1]
    if gamma < 2 or k == last:
        return
    for _ in range(gamma - 1):
        _residual_rows(indptr, indices, off, diag, ACC, B, RA, r0, r1)
        _vsolve(k, RA, roff, indptr, indices, off, diag, invd, agg, inv, fac, X, B, R, ACC, RA, alpha, nu, gamma)
        for i in range(r0, r1):
            ACC[i] += X[i]


def ldl_factor(A: sp.spmatrix) -> Factor:
    """The factor ``P A P^T = L D L^T`` of a symmetric positive definite ``A`` in the form of
    :func:`_ldl_solve`, from SuperLU in symmetric mode without pivoting (``P A P^T = L U`` with
    ``U = D L^T`` to round-off; only ``L`` and the diagonal of ``U`` are kept)."""
    from .solvers import spd_lu

    lu = spd_lu(sp.csc_matrix(A))
    if not np.array_equal(lu.perm_r, lu.perm_c):  # symmetric mode keeps one permutation
        raise ValueError("SuperLU permuted rows and columns differently: not a symmetric positive definite matrix")
    L = lu.L
    Lp, Li, Lx = _strict_lower(L.indptr.astype(np.int64), L.indices.astype(np.int64), np.ascontiguousarray(L.data))
    d = lu.U.diagonal()
    return lu.perm_r.astype(np.int64), Lp, Li, Lx, np.ascontiguousarray(1.0 / d)


@jit
def _strict_lower(indptr: IntArray, indices: IntArray, data: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """The strict lower part of a CSC matrix, each column's rows sorted (``sp.tril(L, -1)`` with
    sorted indices), dropping zero entries as scipy's ``tril`` does."""
    n = indptr.shape[0] - 1
    Lp = np.zeros(n + 1, dtype=np.int64)
    Li = np.empty(indices.shape[0], dtype=np.int64)
    Lx = np.empty(indices.shape[0])
    nnz = 0
    for j in range(n):
        start = nnz
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            if i > j and data[p] != 0.0:
                q = nnz  # insertion by row
                while q > start and Li[q - 1] > i:
                    Li[q] = Li[q - 1]
                    Lx[q] = Lx[q - 1]
                    q -= 1
                Li[q] = i
                Lx[q] = data[p]
                nnz += 1
        Lp[j + 1] = nnz
    return Lp, Li[:nnz].copy(), Lx[:nnz].copy()


def ldl_solve_reference(factor: Factor, b: FloatArray) -> FloatArray:
    """:func:`_ldl_solve` by scipy's sparse triangular solves."""
    from scipy.sparse.linalg import spsolve_triangular

    perm, Lp, Li, Lx, dinv = factor
    n = b.shape[0]
    L = sp.csr_matrix(sp.csc_matrix((Lx, Li, Lp), shape=(n, n)) + sp.eye(n))
    y = np.empty(n)
    y[perm] = b
    y = spsolve_triangular(L, y, lower=True, unit_diagonal=True)
    y = spsolve_triangular(sp.csr_matrix(L.T), y * dinv, lower=False, unit_diagonal=True)
    return np.asarray(y[perm])


def aggregate(A: sp.csr_matrix, pos: IntArray) -> tuple[IntArray, IntArray]:
    """Aggregates of the unknowns of ``A`` at block positions ``pos (n, 2)`` (row, col at this
    level's scale): connected components of each parent block ``pos // 2``.  Returns
    ``(agg (n,) int, coarse positions (nc, 2))``."""
    parent = pos // 2
    key = parent[:, 0].astype(np.int64) * (int(parent[:, 1].max(initial=0)) + 1) + parent[:, 1]
    C = A.tocoo()
    keep = (C.row != C.col) & (key[C.row] == key[C.col]) & (C.data != 0)
    n = A.shape[0]
    G = sp.csr_matrix((np.ones(int(keep.sum())), (C.row[keep], C.col[keep])), shape=(n, n))
    nc, agg = connected_components(G, directed=False)
    cpos = np.zeros((nc, 2), dtype=np.int64)
    cpos[agg] = parent
    return agg.astype(np.int64), cpos


class GraphLevel:
    """A coarse level: CSR operator split into diagonal and off-diagonal parts."""

    def __init__(self, A: sp.csr_matrix, pos: IntArray) -> None:
        A = sp.csr_matrix(A)
        A.sort_indices()
        self.n = A.shape[0]
        self.pos = pos
        self.diag = np.ascontiguousarray(A.diagonal())
        self.invd = 1.0 / self.diag
        off = A - sp.diags(self.diag)
        off = sp.csr_matrix(off)
        off.eliminate_zeros()
        self.indptr, self.indices, self.off = off.indptr, off.indices, np.ascontiguousarray(off.data)
        self.A = A
        self.agg: IntArray | None = None  # aggregate of each unknown in the next level

    def coarsen(self) -> GraphLevel:
        agg, cpos = aggregate(self.A, self.pos)
        self.agg = agg
        P = sp.csr_matrix((np.ones(self.n), (np.arange(self.n), agg)), shape=(self.n, int(agg.max()) + 1))
        return GraphLevel((P.T @ self.A @ P).tocsr(), cpos)


class GraphHierarchy:
    """Graph levels from a first operator down to an exact solve (dense inverse or sparse LDL^T)."""

    def __init__(self, A: sp.csr_matrix, pos: IntArray, alpha: float, nu: int, keys: IntArray | None = None,
                 hint: GraphHierarchy | None = None) -> None:
        """``keys``: a key of each unknown of ``A`` (ascending; :func:`hpfviz.field.gmg_coarse.first_graph_level`);
        with ``hint``, a previous hierarchy with keys, a single level factored by LDL^T takes
        its elimination order (:mod:`hpfviz.field.gmg_ldl`) instead of asking SuperLU for one."""
        import scipy.linalg as sl

        self.levels = [GraphLevel(A, pos)]
        while self.levels[-1].n > EXACT_MAX:
            nxt = self.levels[-1].coarsen()
            if nxt.n * MIN_RATIO > self.levels[-1].n:  # not shrinking (blocks all split): stop
                self.levels[-1].agg = None
                break
            self.levels.append(nxt)
        last = self.levels[-1]
        # the exact solve: up to DENSE_MAX unknowns a dense inverse (one matrix-vector product per
        # visit; symmetrised so the preconditioner stays symmetric), above a sparse LDL^T factor
        # (its two triangular solves cost a fraction of the W-cycle over the levels it replaces;
        # the solve by one L and D is a symmetric operator)
        self.inv: FloatArray | None = None
        self.factor: Factor | None = None
        if 0 < last.n <= DENSE_MAX:
            inv = sl.cho_solve(sl.cho_factor(last.A.toarray(), lower=True, check_finite=False), np.eye(last.n),
                               check_finite=False)
            self.inv = np.ascontiguousarray(0.5 * (inv + inv.T))
        elif last.n:
            self.factor = self._factor_by_hint(keys, hint) if len(self.levels) == 1 else None
            if self.factor is None:
                self.factor = ldl_factor(last.A)
                self.fill = self.factor[2].size / last.n
        self.keys = keys if len(self.levels) == 1 and self.factor is not None else None
        # the factor's L by rows too, for the forward solve of a single level (gmg_last)
        self.rows = _rows_of(*self.factor[1:4]) if len(self.levels) == 1 and self.factor is not None else None
        self.alpha = alpha
        self.nu = nu
        self.gamma = GAMMA
        self._flatten()
        # the reference cycle's work arrays, per level: iterate, right-hand side, residual
        self._work = [(np.zeros(lv.n), np.zeros(lv.n), np.zeros(lv.n)) for lv in self.levels]
        self._acc = [(np.zeros(lv.n), np.zeros(lv.n)) for lv in self.levels]

    fill = 0.0  # nonzeros of L per unknown of the last SuperLU order this factor's order descends from
    chain = 0  # mapped orders since that SuperLU build (gmg_ldl.MAX_CHAIN)

    def _factor_by_hint(self, keys: IntArray | None, hint: GraphHierarchy | None) -> Factor | None:
        """The factor in ``hint``'s elimination order mapped onto these unknowns, while its fill
        stays within ``FILL_SLACK`` of the SuperLU order it descends from; else None."""
        from .gmg_ldl import FILL_SLACK, MAX_CHAIN, ldl_ordered, mapped_order

        if keys is None or hint is None or hint.keys is None or hint.factor is None or hint.chain >= MAX_CHAIN:
            return None
        A = self.levels[0].A
        try:
            fac = ldl_ordered(A, mapped_order(A, keys, hint.keys, hint.factor[0]))
        except ValueError:
            return None
        if fac[2].size > FILL_SLACK * hint.fill * A.shape[0]:
            return None
        self.fill = hint.fill
        self.chain = hint.chain + 1
        return fac

    def _flatten(self) -> None:
        """The levels in the flat form of :func:`_wcycle`, with its work arrays."""
        lvs = self.levels
        roff = np.zeros(len(lvs) + 1, dtype=np.int64)
        roff[1:] = np.cumsum([lv.n for lv in lvs])
        poff = np.cumsum([0] + [lv.indices.size for lv in lvs])
        self._roff = roff
        self._indptr = np.concatenate([lv.indptr[:-1] + poff[k] for k, lv in enumerate(lvs)]
                                      + [np.array([poff[-1]])]).astype(np.int64)
        self._indices = np.concatenate([lv.indices.astype(np.int64) + roff[k] for k, lv in enumerate(lvs)])
        self._off = np.concatenate([lv.off for lv in lvs])
        self._diag = np.concatenate([lv.diag for lv in lvs])
        self._invd = np.concatenate([lv.invd for lv in lvs])
        self._agg = np.full(int(roff[-1]), -1, dtype=np.int64)
        for k, lv in enumerate(lvs):
            if lv.agg is not None:
                self._agg[roff[k]:roff[k + 1]] = lv.agg + roff[k + 1]
        self._inv = self.inv if self.inv is not None else np.zeros((0, 0))
        empty = np.zeros(1, dtype=np.int64)
        self._factor = self.factor if self.factor is not None else (empty, empty, empty, np.zeros(1), np.zeros(1))
        self._X, self._B, self._R, self._ACC, self._RA = (np.zeros(int(roff[-1])) for _ in range(5))

    def rhs(self, k: int = 0) -> FloatArray:
        """The right-hand-side work array of graph level ``k`` for :meth:`cycle` (the finer
        level restricts into it)."""
        return self._B[self._roff[k]:self._roff[k + 1]]

    def cycle(self, b: FloatArray, k: int = 0) -> FloatArray:
        """The coarse correction at graph level ``k`` for ``b``: ``GAMMA`` cycles (a W-cycle for
        2: plain aggregation loses accuracy level by level, the second cycle wins it back; the
        graph levels are small, so it is cheap), all levels in one compiled call.  Returns a work
        array of this level, valid until the next call."""
        r0, r1 = int(self._roff[k]), int(self._roff[k + 1])
        dst = self._B[r0:r1]
        if b.ctypes.data != dst.ctypes.data:  # not already in place (rhs() is)
            dst[:] = b
        _wcycle(k, self._roff, self._indptr, self._indices, self._off, self._diag, self._invd, self._agg,
                self._inv, self._factor, self._X, self._B, self._R, self._ACC, self._RA, self.alpha, self.nu,
                self.gamma)
        return self._ACC[r0:r1]

    # the same cycle level by level in Python over per-level CSR arrays: the reference the
    # compiled one is tested against
    def solve_reference(self, b: FloatArray, k: int = 0) -> FloatArray:
        """One symmetric V-cycle on graph level ``k`` for ``b`` (exact on the last level).
        Returns a work array, valid until the next call on this level."""
        lv = self.levels[k]
        x, _, r = self._work[k]
        if k == len(self.levels) - 1:
            if self.inv is not None:
                np.dot(self.inv, b, out=x)
            elif self.factor is not None:
                x[:] = ldl_solve_reference(self.factor, b)
            return x
        agg = lv.agg
        assert agg is not None  # every level above the last has its aggregates
        x.fill(0.0)
        for _ in range(self.nu):
            _gs_rows(lv.indptr, lv.indices, lv.off, lv.invd, x, b, 0, len(x), True)
        rc = self._work[k + 1][1]
        _residual_rows(lv.indptr, lv.indices, lv.off, lv.diag, x, b, r, 0, len(x))
        _aggregate(r, agg, rc)
        e = self.cycle_reference(rc, k + 1)
        _prolong(x, e, agg, self.alpha)
        for _ in range(self.nu):
            _gs_rows(lv.indptr, lv.indices, lv.off, lv.invd, x, b, 0, len(x), False)
        return x

    def cycle_reference(self, b: FloatArray, k: int = 0) -> FloatArray:
        """:meth:`cycle` level by level (one Python call per kernel)."""
        e = self.solve_reference(b, k)
        if self.gamma < 2 or k == len(self.levels) - 1:
            return e
        lv = self.levels[k]
        acc, r = self._acc[k]
        acc[:] = e
        for _ in range(self.gamma - 1):
            _residual_rows(lv.indptr, lv.indices, lv.off, lv.diag, acc, b, r, 0, len(acc))
            acc += self.solve_reference(r, k)
        return acc

    @property
    def sizes(self) -> list[int]:
        return [lv.n for lv in self.levels]

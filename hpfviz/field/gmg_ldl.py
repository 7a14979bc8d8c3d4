"""A compiled sparse LDL^T factorisation for a given elimination order, and an order kept across rebuilds.

The exact solve at the bottom of the graph levels (:mod:`hpfviz.field.gmg_graph`) is a sparse
LDL^T factor.  SuperLU finds a fill-reducing order (minimum degree on A^T + A) and factors;
most of its time goes to its general supernodal machinery, which a few thousand unknowns do not
need.  When a re-planner's masks change a few cells at a time, the previous build's order still
fits: its unknowns (aggregates) are the previous ones but for a few, so this module

* maps the previous order onto the new unknowns (:func:`mapped_order`: an unknown keeps its
  rank when an unknown of the previous build had the same key -- the flat index of its first
  cell -- and a new one goes just before the earliest of its neighbours);
* factors in that order by the up-looking algorithm of Davis' LDL (:func:`_symbolic`,
  :func:`_numeric`): the elimination tree, the column counts, then row by row a sparse
  triangular solve.

The factor is exact for its matrix (to round-off), so the coarse solve and CG's iterations are
those of SuperLU's factor; its rounding differs from SuperLU's.  A mapped order drifts from a
good one as the masks change: on the 256^2 paper room's belief masks, rebuilt every 7th re-plan,
the factor had 3% more nonzeros than SuperLU's own order after one mapped rebuild, 5% after
two, 7% after four and 20% after twenty.  So the caller goes back to SuperLU after
``MAX_CHAIN`` mapped rebuilds in a row, or when the fill per unknown exceeds that of the
SuperLU build the order descends from by ``FILL_SLACK``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._jit import jit
from ._types import AnyIntArray, FloatArray, IntArray

FILL_SLACK = 1.05  # a mapped order is used while its fill per unknown is within this of SuperLU's
MAX_CHAIN = 3  # ... and for at most this many rebuilds in a row


@jit
def _permuted_upper(indptr: AnyIntArray, indices: AnyIntArray, data: FloatArray, perm: IntArray,
                    Ap: IntArray, Ai: IntArray, Ax: FloatArray) -> None:
    """The upper triangle (diagonal included) of ``P A P^T`` in CSC (``Ap``, ``Ai``, ``Ax``), for
    a symmetric CSR ``A`` and ``perm`` (old index -> new)."""
    n = indptr.shape[0] - 1
    cnt = np.zeros(n + 1, dtype=np.int64)
    for r in range(n):
        for p in range(indptr[r], indptr[r + 1]):
            i, k = perm[r], perm[indices[p]]
            if i <= k:
                cnt[k + 1] += 1
    for k in range(n):
        cnt[k + 1] += cnt[k]
    Ap[:] = cnt
    for r in range(n):
        for p in range(indptr[r], indptr[r + 1]):
            i, k = perm[r], perm[indices[p]]
            if i <= k:
                Ai[cnt[k]] = i
                Ax[cnt[k]] = data[p]
                cnt[k] += 1


@jit
def _symbolic(Ap: IntArray, Ai: IntArray, parent: IntArray, Lp: IntArray) -> None:
    """Elimination tree ``parent`` and column pointers ``Lp`` of L (Davis' ldl_symbolic)."""
    n = Ap.shape[0] - 1
    flag = np.empty(n, dtype=np.int64)
    lnz = np.zeros(n, dtype=np.int64)
    for k in range(n):
        parent[k] = -1
        flag[k] = k
        for p in range(Ap[k], Ap[k + 1]):
            i = Ai[p]
            while i < k and flag[i] != k:
                if parent[i] == -1:
                    parent[i] = k
                lnz[i] += 1
                flag[i] = k
                i = parent[i]
    Lp[0] = 0
    for k in range(n):
        Lp[k + 1] = Lp[k] + lnz[k]


@jit
def _numeric(Ap: IntArray, Ai: IntArray, Ax: FloatArray, parent: IntArray, Lp: IntArray, Li: IntArray,
             Lx: FloatArray, D: FloatArray) -> int:
    """L (strict lower, CSC, rows ascending) and D of ``A = L D L^T`` (Davis' ldl_numeric);
    returns n, or the column whose pivot is not positive."""
    n = Ap.shape[0] - 1
    y = np.zeros(n)
    pattern = np.empty(n, dtype=np.int64)
    flag = np.empty(n, dtype=np.int64)
    lnz = np.zeros(n, dtype=np.int64)
    for k in range(n):
        top = n
        flag[k] = k
        for p in range(Ap[k], Ap[k + 1]):
            i = Ai[p]
            y[i] += Ax[p]
            ln = 0
            while flag[i] != k:
                pattern[ln] = i
                ln += 1
                flag[i] = k
                i = parent[i]
            while ln > 0:
                top -= 1
                ln -= 1
                pattern[top] = pattern[ln]
        dk = y[k]
        y[k] = 0.0
        while top < n:
            i = pattern[top]
            top += 1
            yi = y[i]
            y[i] = 0.0
            p2 = Lp[i] + lnz[i]
            for p in range(Lp[i], p2):
                y[Li[p]] -= Lx[p] * yi
            lki = yi / D[i]
            dk -= lki * yi
            Li[p2] = k
            Lx[p2] = lki
            lnz[i] += 1
        if not dk > 0.0:
            return k
        D[k] = dk
    return int(n)


def ldl_ordered(A: sp.csr_matrix, perm: IntArray) -> tuple[IntArray, IntArray, IntArray, FloatArray, FloatArray]:
    """The factor ``P A P^T = L D L^T`` of a symmetric positive definite CSR ``A`` for ``perm``
    (old index -> position), in the form of :func:`hpfviz.field.gmg_graph._ldl_solve`:
    ``(perm, Lp, Li, Lx, 1 / D)``.  Raises ValueError when a pivot is not positive."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    perm = np.ascontiguousarray(perm, dtype=np.int64)
    Ap = np.empty(n + 1, dtype=np.int64)
    nu = (A.nnz + n) // 2 + 1
    Ai = np.empty(nu, dtype=np.int64)
    Ax = np.empty(nu)
    _permuted_upper(A.indptr, A.indices, np.ascontiguousarray(A.data, dtype=float), perm, Ap, Ai, Ax)
    parent = np.empty(n, dtype=np.int64)
    Lp = np.empty(n + 1, dtype=np.int64)
    _symbolic(Ap, Ai, parent, Lp)
    Li = np.empty(int(Lp[-1]), dtype=np.int64)
    Lx = np.empty(int(Lp[-1]))
    D = np.empty(n)
    if int(_numeric(Ap, Ai, Ax, parent, Lp, Li, Lx, D)) != n:
        raise ValueError("not a symmetric positive definite matrix")
    return perm, Lp, Li, Lx, 1.0 / D


def mapped_order(A: sp.csr_matrix, keys: IntArray, old_keys: IntArray, old_perm: IntArray) -> IntArray:
    """``perm`` (unknown -> position) for the unknowns of ``A`` with ``keys`` (ascending) from the
    previous build's ``old_keys`` (ascending) and ``old_perm``: a kept unknown keeps its rank, a
    new one goes just before the earliest-ranked of its neighbours (at the end when none is kept)."""
    n = A.shape[0]
    at = np.searchsorted(old_keys, keys)
    at_c = np.minimum(at, max(len(old_keys) - 1, 0))
    kept = (at < len(old_keys)) & (old_keys[at_c] == keys) if len(old_keys) else np.zeros(n, dtype=bool)
    rank = np.full(n, float(len(old_keys)))
    rank[kept] = old_perm[at_c[kept]]
    new = np.flatnonzero(~kept)
    if new.size:
        for r in new:
            nb = A.indices[A.indptr[r]:A.indptr[r + 1]]
            nb = nb[kept[nb]]
            if nb.size:
                rank[r] = rank[nb].min() - 0.5
    order = np.argsort(rank, kind="stable")
    perm = np.empty(n, dtype=np.int64)
    perm[order] = np.arange(n)
    return perm

"""The first graph level below the last grid level of :mod:`hpfviz.field.gmg`, built in compiled passes.

:func:`hpfviz.field.gmg_graph.aggregate` and the Galerkin product ``P^T A P`` by scipy.sparse
build the first graph level from the last grid level's sparse matrix; here the same level comes
straight from the grid level's stencil (mask, conductances, diagonal):

* the aggregates: the connected parts of each 2x2 block (two unknowns connected when the face
  between them has a nonzero conductance), numbered in the order of their first unknown in the
  row-major order of the level's unknowns -- the labels of scipy's ``connected_components``;
* their block positions;
* ``P^T A P`` in CSR with sorted column indices: the diagonal of an aggregate is the sum of its
  cells' diagonals less twice the conductances inside it, an off-diagonal entry minus the sum
  of the conductances between two aggregates.

Used when every conductance and diagonal is an integer (the eq. 1 problems): then every sum is
exact in float64, in any order, so the matrix equals scipy's to the bit and so does everything
built from it (the factor, the W-cycle).  Other levels keep the sparse-matrix path.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._jit import jit
from ._types import BoolArray, FloatArray, IntArray

MAX_ROW = 17  # entries of a coarse row: its diagonal and at most 4 cells x 4 faces outward


@jit
def _integers(cx: FloatArray, cy: FloatArray, diag: FloatArray) -> bool:
    """Every value an integer of magnitude below 2^40 (sums of a few of them stay exact)."""
    for a in (cx, cy, diag):
        for v in a.ravel():
            if not (abs(v) < 2.0**40 and v == np.floor(v)):
                return False
    return True


@jit
def _aggregate_grid(m: BoolArray, cx: FloatArray, cy: FloatArray, agg: IntArray, members: IntArray) -> int:
    """``agg (ny, nx)`` the aggregate of each unknown (-1 elsewhere), ``members (n, 4)`` each
    aggregate's cells as flat indices ``j * nx + i`` (-1 padded); returns the number of aggregates."""
    ny, nx = m.shape
    agg[:, :] = -1
    na = 0
    for j in range(ny):
        for i in range(nx):
            if not m[j, i] or agg[j, i] >= 0:
                continue
            agg[j, i] = na
            cnt = 1
            members[na, 0] = j * nx + i
            j0, i0 = 2 * (j // 2), 2 * (i // 2)
            j1, i1 = min(j0 + 2, ny), min(i0 + 2, nx)
            grew = True
            while grew:  # flood the block's cells joined by a nonzero face
                grew = False
                for jj in range(j0, j1):
                    for ii in range(i0, i1):
                        if not m[jj, ii] or agg[jj, ii] >= 0:
                            continue
                        link = ((ii > i0 and agg[jj, ii - 1] == na and cx[jj, ii] != 0.0)
                                or (ii + 1 < i1 and agg[jj, ii + 1] == na and cx[jj, ii + 1] != 0.0)
                                or (jj > j0 and agg[jj - 1, ii] == na and cy[jj, ii] != 0.0)
                                or (jj + 1 < j1 and agg[jj + 1, ii] == na and cy[jj + 1, ii] != 0.0))
                        if link:
                            agg[jj, ii] = na
                            members[na, cnt] = jj * nx + ii
                            cnt += 1
                            grew = True
            for t in range(cnt, 4):
                members[na, t] = -1
            na += 1
    return na


@jit
def _galerkin(m: BoolArray, cx: FloatArray, cy: FloatArray, diag: FloatArray, agg: IntArray, members: IntArray,
              na: int, indptr: IntArray, indices: IntArray, data: FloatArray, cpos: IntArray) -> int:
    """CSR of ``P^T A P`` (sorted columns, no zero entries) into ``indptr``, ``indices``,
    ``data`` and each aggregate's block position ``cpos``; returns the number of entries."""
    ny, nx = m.shape
    cols = np.empty(MAX_ROW, dtype=np.int64)
    vals = np.empty(MAX_ROW)
    nnz = 0
    indptr[0] = 0
    for a in range(na):
        cnt = 1
        cols[0] = a
        d = 0.0
        for t in range(4):
            f = members[a, t]
            if f < 0:
                break
            j, i = f // nx, f % nx
            if t == 0:
                cpos[a, 0], cpos[a, 1] = j // 2, i // 2
            d += diag[j, i]
            for q in range(4):  # left, right, lower, upper
                if q == 0:
                    jn, i_n, c = j, i - 1, cx[j, i]
                elif q == 1:
                    jn, i_n, c = j, i + 1, cx[j, i + 1]
                elif q == 2:
                    jn, i_n, c = j - 1, i, cy[j, i]
                else:
                    jn, i_n, c = j + 1, i, cy[j + 1, i]
                if c == 0.0 or jn < 0 or jn >= ny or i_n < 0 or i_n >= nx or not m[jn, i_n]:
                    continue
                b = agg[jn, i_n]
                if b == a:
                    d -= c
                    continue
                found = False
                for p in range(1, cnt):
                    if cols[p] == b:
                        vals[p] -= c
                        found = True
                        break
                if not found:
                    cols[cnt] = b
                    vals[cnt] = -c
                    cnt += 1
        vals[0] = d
        for p in range(1, cnt):  # insertion sort by column
            cp, vp = cols[p], vals[p]
            q = p - 1
            while q >= 0 and cols[q] > cp:
                cols[q + 1] = cols[q]
                vals[q + 1] = vals[q]
                q -= 1
            cols[q + 1] = cp
            vals[q + 1] = vp
        for p in range(cnt):
            if vals[p] != 0.0:
                indices[nnz] = cols[p]
                data[nnz] = vals[p]
                nnz += 1
        indptr[a + 1] = nnz
    return nnz


def first_graph_level(m: BoolArray, cx: FloatArray, cy: FloatArray,
                      diag: FloatArray) -> tuple[sp.csr_matrix, IntArray, IntArray, IntArray] | None:
    """``(P^T A P csr, block positions (na, 2), aggregate of each cell (ny, nx), -1 off the
    mask, key of each aggregate (na,): the flat index j * nx + i of its first cell, ascending)``
    of the grid level with mask ``m``, conductances ``cx``, ``cy`` and diagonal ``diag`` (see
    the module doc), or None when its values are not all integers."""
    m = np.ascontiguousarray(m)
    cx, cy = np.ascontiguousarray(cx, dtype=float), np.ascontiguousarray(cy, dtype=float)
    diag = np.ascontiguousarray(diag, dtype=float)
    if not _integers(cx, cy, diag):
        return None
    n = int(np.count_nonzero(m))
    agg = np.empty(m.shape, dtype=np.int64)
    members = np.empty((max(n, 1), 4), dtype=np.int64)
    na = int(_aggregate_grid(m, cx, cy, agg, members))
    indptr = np.empty(na + 1, dtype=np.int64)
    indices = np.empty(max(na, 1) * MAX_ROW, dtype=np.int64)
    data = np.empty(max(na, 1) * MAX_ROW)
    cpos = np.empty((na, 2), dtype=np.int64)
    nnz = int(_galerkin(m, cx, cy, diag, agg, members, na, indptr, indices, data, cpos))
    idx_dtype = np.int32 if nnz < 2**31 - 1 else np.int64  # scipy's own index width
    A = sp.csr_matrix((data[:nnz].copy(), indices[:nnz].astype(idx_dtype), indptr.astype(idx_dtype)), shape=(na, na))
    A.has_sorted_indices = True
    return A, cpos, agg, members[:na, 0].copy()

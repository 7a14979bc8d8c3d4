"""The last grid level of :mod:`hpfviz.field.gmg` in the checkerboard-packed layout, over graph levels.

The last grid level hands its residual to the graph levels of :mod:`hpfviz.field.gmg_graph` and
adds their correction back.  In the natural layout its red-black sweeps run in stride-2 loops
that the compiler cannot vectorise; here the level has the packed layout of
:mod:`hpfviz.field.gmg_fine` (byte conductances, unit-stride rows), and its whole part of the
V-cycle is one compiled call when a single graph level lies below (solved by its LDL^T factor:
the sweeps, the residual into the graph level's right-hand side, the factor's solve, the
prolongation and the post-sweeps), else three around the graph levels' W-cycle (numba's disk
cache cannot hold a function that calls the recursive W-cycle: loaded from the cache, it
crashes).

It keeps the natural level's arithmetic exactly: a float64 iterate and right-hand side, the
float32 conductances and 1/diagonal of the natural smoother (small integers: the bytes hold them
exactly), the float64 diagonal and conductances of its residual, the same order of every sum
(the residual of each cell goes to its aggregate in row-major order).  So the V-cycle, and every
solve, is the same to the bit as with the natural level.

Used when the level's conductances are integers in 0..255 (the eq. 1 problems); otherwise the
natural level stays.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit, jit_inline
from ._types import ByteArray, Float32Array, FloatArray, IntArray
from .gmg_fine import GridLevel, _row_g, sweep_g
from .gmg_graph import GraphHierarchy, _ldl_solve_rows
from .gmg_setup import encode_last


@jit_inline
def _row_start64(xc: FloatArray, bc: FloatArray, dc: Float32Array) -> None:
    """The first half sweep's row from a zero iterate, as the general row computes it
    (``b + 0 + 0 + 0 + 0``: a ``-0.0`` right-hand side gives ``+0.0``)."""
    for k in range(1, xc.shape[0] - 1):
        xc[k] = (bc[k] + 0.0) * dc[k]


@jit
def sweep64_from_zero(X: FloatArray, B: FloatArray, C: ByteArray, D: Float32Array, first: int) -> None:
    """:func:`~hpfviz.field.gmg_fine.sweep_g` of a zero iterate (float64), whatever ``X`` held
    (but a zero halo)."""
    ny = X.shape[1] - 2
    for jj in range(ny + 1):
        if jj < ny:
            _row_start64(X[first, jj + 1], B[first, jj + 1], D[first, jj + 1])
        j = jj - 1
        if j >= 0:
            c, o = 1 - first, first
            _row_g(X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], C[0, c, j + 1], C[1, c, j + 1],
                   C[2, c, j + 1], C[3, c, j + 1], D[c, j + 1], (j + c) & 1)


@jit
def residual_to_graph_packed(X: FloatArray, B: FloatArray, C: ByteArray, G: FloatArray, agg: IntArray,
                             rc: FloatArray) -> None:
    """``rc[agg[j, i]] += (B - A X)[j, i]`` over the cells with ``agg >= 0``, in row-major order
    (``agg`` natural ``(ny, nx)``, ``G`` the float64 diagonal)."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    nx = agg.shape[1]
    rc[:] = 0.0
    r = np.zeros((2, W))
    for j in range(ny):
        for c in range(2):
            o = 1 - c
            s = (j + c) & 1
            xc, xm, xd, xu = X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2]
            bc, g, rr = B[c, j + 1], G[c, j + 1], r[c]
            cl, cr, cdn, cup = C[0, c, j + 1], C[1, c, j + 1], C[2, c, j + 1], C[3, c, j + 1]
            for k in range(1, W + 1):
                rr[k - 1] = (bc[k] - g[k] * xc[k] + np.float64(cl[k]) * xm[k + s - 1]
                             + np.float64(cr[k]) * xm[k + s] + np.float64(cdn[k]) * xd[k]
                             + np.float64(cup[k]) * xu[k])
        aj = agg[j]
        for i in range(nx):
            a = aj[i]
            if a >= 0:
                rc[a] += r[(i + j) & 1, i // 2]


@jit
def prolong_from_graph_packed(X: FloatArray, e: FloatArray, agg: IntArray, alpha: float) -> None:
    """``X += alpha * e[agg]`` on the cells with ``agg >= 0``."""
    ny, nx = agg.shape
    for j in range(ny):
        aj = agg[j]
        for i in range(nx):
            a = aj[i]
            if a >= 0:
                X[(i + j) & 1, j + 1, i // 2 + 1] += alpha * e[a]


@jit
def last_down(X: FloatArray, B: FloatArray, C: ByteArray, D: Float32Array, G: FloatArray, agg: IntArray,
              rc: FloatArray, nu: int) -> None:
    """The last level's V-cycle down to the graph levels: ``nu`` sweeps red->black for ``B``
    into ``X``, and the residual into the first graph level's right-hand side ``rc``."""
    if nu:
        sweep64_from_zero(X, B, C, D, 0)
    else:
        X[:] = 0.0
    for _ in range(nu - 1):
        sweep_g(X, B, C, D, 0)
    residual_to_graph_packed(X, B, C, G, agg, rc)


@jit
def last_up(X: FloatArray, B: FloatArray, C: ByteArray, D: Float32Array, agg: IntArray, e: FloatArray,
            alpha: float, nu: int) -> None:
    """... and back up: the graph levels' correction ``e`` prolonged, ``nu`` sweeps black->red."""
    prolong_from_graph_packed(X, e, agg, alpha)
    for _ in range(nu):
        sweep_g(X, B, C, D, 1)


@jit
def last_cycle_ldl(X: FloatArray, B: FloatArray, C: ByteArray, D: Float32Array, G: FloatArray, agg: IntArray,
                   perm: IntArray, Lp: IntArray, Li: IntArray, Lx: FloatArray, dinv: FloatArray, Rp: IntArray,
                   Rj: IntArray, Rx: FloatArray, rc: FloatArray, e: FloatArray, y: FloatArray, alpha: float,
                   nu: int) -> None:
    """The last level's whole V-cycle when a single graph level lies below, solved by its LDL^T
    factor (L also by rows: ``Rp``, ``Rj``, ``Rx``): :func:`last_down`, the factor's solve of
    ``rc`` into ``e`` (``y`` scratch; what :func:`~hpfviz.field.gmg_graph._wcycle` does on a
    single level, to the bit), :func:`last_up`."""
    last_down(X, B, C, D, G, agg, rc, nu)
    _ldl_solve_rows(perm, Rp, Rj, Rx, Lp, Li, Lx, dinv, rc, e, y)
    last_up(X, B, C, D, agg, e, alpha, nu)


class PackedLast:
    """The last grid level, packed, over the graph levels (see the module doc)."""

    @classmethod
    def build(cls, lv: GridLevel, agg: IntArray, reuse: PackedLast | None = None) -> PackedLast | None:
        """The packed level of ``lv`` (the aggregate of each cell ``agg``, -1 for none), or None
        when its conductances do not fit bytes.  Its diagonal and the smoother's float32
        1/diagonal are ``lv.diag`` and ``lv.invd32`` (:class:`hpfviz.field.gmg.Level`) to the
        bit, computed in the same pass (:func:`~hpfviz.field.gmg_setup.encode_last`).
        ``reuse``: a level of the same shape whose arrays this one takes over (rewritten whole);
        ``reuse`` must not cycle afterwards."""
        self = cls(lv.shape, reuse)
        ok = encode_last(np.ascontiguousarray(lv.m), np.ascontiguousarray(lv.cx, dtype=float),
                         np.ascontiguousarray(lv.cy, dtype=float), np.ascontiguousarray(lv.dg, dtype=float),
                         self.C, self.D, self.G)
        self.agg = np.ascontiguousarray(agg, dtype=np.int64)
        return self if ok else None

    def __init__(self, shape: tuple[int, int], reuse: PackedLast | None = None) -> None:
        """Zeroed arrays for a ``shape = (ny, nx)`` level (or those of ``reuse``, of that shape);
        :meth:`build` fills them."""
        ny, nx = shape
        self.shape = (ny, nx)
        self.pshape = (2, ny + 2, (nx + 1) // 2 + 2)
        self.agg: IntArray
        self.C: ByteArray
        self.D: Float32Array
        self.G: FloatArray
        self.X: FloatArray
        self.B: FloatArray
        if reuse is not None and reuse.pshape == self.pshape:
            # X is overwritten by each cycle, B written whole by the finer level; C, D, G by build
            self.C, self.D, self.G, self.X, self.B = reuse.C, reuse.D, reuse.G, reuse.X, reuse.B
            return
        self.C = np.zeros((4,) + self.pshape, dtype=np.uint8)
        self.D = np.zeros(self.pshape, dtype=np.float32)
        self.G = np.zeros(self.pshape)
        self.X, self.B = np.zeros(self.pshape), np.zeros(self.pshape)

    def cycle(self, graph: GraphHierarchy, alpha: float, nu: int) -> FloatArray:
        """The V-cycle for the right-hand side in ``self.B`` -> the packed correction (``self.X``,
        valid until the next call)."""
        fac, rows = graph.factor, graph.rows
        if len(graph.levels) == 1 and fac is not None and rows is not None:  # one compiled call
            n = graph.levels[0].n
            last_cycle_ldl(self.X, self.B, self.C, self.D, self.G, self.agg, *fac, *rows, graph._B[:n],
                           graph._X[:n], graph._R[:n], alpha, nu)
            return self.X
        last_down(self.X, self.B, self.C, self.D, self.G, self.agg, graph.rhs(), nu)
        last_up(self.X, self.B, self.C, self.D, self.agg, graph.cycle(graph.rhs()), alpha, nu)
        return self.X

"""Per-solve setup of the packed multigrid levels and of the packed CG, in storage kept across solves.

A re-planner solves a sequence of problems on one grid whose masks differ in a few cells.  The
setup of each solve (the fine level's byte codes, the packed last level, the CG vectors) then
writes into the arrays of the previous solve's hierarchy instead of fresh ones: every kernel
here writes *every* slot of the grid (0 off the unknowns), so an array that held another
level's values ends up equal to one built from zeros, and the halo (never written) stays 0.

The values are exactly those of the natural definitions (tests/field/test_gmg_setup.py):
:func:`encode_fine` the fine level's byte codes and float32 1/diagonal; :func:`encode_last` the
last level's byte conductances, the packed ``Level.invd32`` and ``Level.diag`` (the same sums
in the same order); :func:`pack_start` packs ``np.nan_to_num(np.where(m, x0, 0))`` as the guess.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from ._types import BoolArray, ByteArray, Float32Array, FloatArray

FMAX = float(np.finfo(np.float64).max)  # what np.nan_to_num puts for +inf


@jit
def encode_fine(u: BoolArray, cx: FloatArray, cy: FloatArray, dg: FloatArray, code: ByteArray,
                D: Float32Array) -> bool:
    """The fine level's packed ``code`` (neighbour bits left 1, right 2, lower 4, upper 8 |
    diagonal << 4) and ``D`` = 1/diagonal, both 0 off the unknowns ``u``, every slot of the grid
    written; False when the stencil is not a unit one (conductances 0/1, integer diagonal
    <= 7 to fixed cells).  Each row is encoded branch-free in natural order (a loop the compiler
    vectorises; the check is accumulated), then scattered to its packed slots."""
    ny, nx = u.shape
    tc = np.empty(nx, dtype=np.uint8)
    td = np.empty(nx, dtype=np.float32)
    nbad = 0
    for j in range(ny):
        uj, cxj, cdj, cuj, dgj = u[j], cx[j], cy[j], cy[j + 1], dg[j]
        for i in range(nx):
            cl, cr, cd, cu, d = cxj[i], cxj[i + 1], cdj[i], cuj[i], dgj[i]
            on = np.int32(uj[i])
            l1, r1 = np.int32(cl == 1.0), np.int32(cr == 1.0)
            d1, u1 = np.int32(cd == 1.0), np.int32(cu == 1.0)
            deg = l1 + r1 + d1 + u1
            okc = ((l1 | np.int32(cl == 0.0)) & (r1 | np.int32(cr == 0.0)) & (d1 | np.int32(cd == 0.0))
                   & (u1 | np.int32(cu == 0.0)))
            dd = min(max(d, 0.0), 7.0)
            okd = np.int32(dd == d) & np.int32(d == np.floor(d)) & np.int32(d + deg <= 7.0)
            nbad += int(on & (1 - (okc & okd)))
            diag = np.int32(dd) + deg  # = d + deg where the check holds
            tc[i] = np.uint8((l1 | (r1 << 1) | (d1 << 2) | (u1 << 3) | (diag << 4)) * on)
            td[i] = np.float32(1.0 / max(float(diag), 1.0)) * np.float32(on * (diag > 0))
        for i in range(nx):
            code[(i + j) & 1, j + 1, i // 2 + 1] = tc[i]
            D[(i + j) & 1, j + 1, i // 2 + 1] = td[i]
    return nbad == 0


@jit
def encode_last(m: BoolArray, cx: FloatArray, cy: FloatArray, dg: FloatArray, C: ByteArray, D: Float32Array,
                G: FloatArray) -> bool:
    """The packed last level in one pass, every slot of the grid written: byte conductances
    ``C`` (left, right, lower, upper), the smoother's float32 1/diagonal ``D`` and the float64
    diagonal ``G`` (all 0 off the mask ``m``); False (nothing written) when a
    conductance is not an integer in 0..255.  Row by row as :func:`encode_fine`."""
    nbad = 0
    for a in (cx, cy):
        for j in range(a.shape[0]):
            aj = a[j]
            for i in range(a.shape[1]):
                c = aj[i]
                nbad += int(not (0.0 <= c <= 255.0 and c == np.floor(c)))
    if nbad:
        return False
    ny, nx = m.shape
    tc = np.empty((4, nx), dtype=np.uint8)
    td = np.empty(nx, dtype=np.float32)
    tg = np.empty(nx)
    for j in range(ny):
        mj, cxj, cdj, cuj, dgj = m[j], cx[j], cy[j], cy[j + 1], dg[j]
        for i in range(nx):
            on = mj[i]
            cl, cr, cd, cu = cxj[i], cxj[i + 1], cdj[i], cuj[i]
            tc[0, i] = np.uint8(cl) if on else np.uint8(0)
            tc[1, i] = np.uint8(cr) if on else np.uint8(0)
            tc[2, i] = np.uint8(cd) if on else np.uint8(0)
            tc[3, i] = np.uint8(cu) if on else np.uint8(0)
            d = dgj[i] + cr + cl + cu + cd  # Level.diag's order
            tg[i] = d if on else 0.0
            inv = np.float32(1.0 / d) if d != 0.0 else np.float32(math.copysign(math.inf, d))
            td[i] = inv if on else np.float32(0.0)
        for i in range(nx):
            c, jp, kp = (i + j) & 1, j + 1, i // 2 + 1
            for q in range(4):
                C[q, c, jp, kp] = tc[q, i]
            D[c, jp, kp] = td[i]
            G[c, jp, kp] = tg[i]
    return True


@jit
def pack_start(b: FloatArray, x0: FloatArray, m: BoolArray, B: FloatArray, X: FloatArray) -> None:
    """``pack(where(m, b, 0), B)`` and ``pack(np.nan_to_num(where(m, x0, 0)), X)`` in one pass (the
    halos untouched)."""
    ny, nx = m.shape
    tb = np.empty(nx)
    tx = np.empty(nx)
    for j in range(ny):
        mj, bj, xj = m[j], b[j], x0[j]
        for i in range(nx):
            on = mj[i]
            tb[i] = bj[i] if on else 0.0
            v = xj[i] if on else 0.0
            tx[i] = 0.0 if v != v else min(max(v, -FMAX), FMAX)  # nan_to_num: NaN 0, +-inf +-max
        for i in range(nx):
            c, k = (i + j) & 1, i // 2 + 1
            B[c, j + 1, k] = tb[i]
            X[c, j + 1, k] = tx[i]


@jit
def residual32(B: FloatArray, Q: FloatArray, R: FloatArray, R32: Float32Array) -> None:
    """``R = B - Q`` and ``R32 = float32(R)`` in one pass."""
    for c in range(2):
        for j in range(B.shape[1]):
            b, q, r, r32 = B[c, j], Q[c, j], R[c, j], R32[c, j]
            for k in range(B.shape[2]):
                v = b[k] - q[k]
                r[k] = v
                r32[k] = np.float32(v)


@jit
def assemble_packed(X: FloatArray, domain: BoolArray, fixed: BoolArray, values: FloatArray, V: FloatArray) -> None:
    """``V`` = the fixed values on the fixed cells, the packed ``X`` on the other domain cells,
    NaN elsewhere."""
    ny, nx = domain.shape
    for j in range(ny):
        dj, fj, vj, out = domain[j], fixed[j], values[j], V[j]
        x0, x1 = X[j & 1, j + 1], X[1 - (j & 1), j + 1]  # the colours of the row's even / odd cells
        for i in range(nx):
            x = x0[i // 2 + 1] if i % 2 == 0 else x1[i // 2 + 1]
            out[i] = (vj[i] if fj[i] else x) if dj[i] else np.nan


@jit
def coarsen_blocks(m: BoolArray, dg: FloatArray, cx: FloatArray, cy: FloatArray, mc: BoolArray, dgc: FloatArray,
                   cxc: FloatArray, cyc: FloatArray) -> int:
    """The Galerkin coarsening of :class:`hpfviz.field.gmg.Level` over 2x2 blocks, block by block
    into the zeroed ``mc``, ``dgc``, ``cxc``, ``cyc`` (each sum from 0.0 in the fine row-major
    order, as cell-by-cell accumulation has it), and in the same pass the number of leaky
    blocks (``Level.leaky_blocks``: unknowns of the block not connected inside it)."""
    ny, nx = m.shape
    Ny, Nx = mc.shape
    leaky = 0
    for jb in range(Ny):
        j0 = 2 * jb
        two = j0 + 1 < ny
        j1 = j0 + 1 if two else j0
        m0, m1, d0, d1, x0, x1, y0, y1 = m[j0], m[j1], dg[j0], dg[j1], cx[j0], cx[j1], cy[j0], cy[j1]
        for ib in range(Nx):
            i0 = 2 * ib
            r = i0 + 1 < nx
            i1 = i0 + 1 if r else i0
            s = 0.0 + d0[i0]
            nodes = int(m0[i0])
            edges = 0
            if r:
                s += d0[i1]
                nodes += int(m0[i1])
                edges += int(x0[i1] > 0)
            if two:
                s += d1[i0]
                nodes += int(m1[i0])
                edges += int(y1[i0] > 0)
                if r:
                    s += d1[i1]
                    nodes += int(m1[i1])
                    edges += int(x1[i1] > 0) + int(y1[i1] > 0)
            mc[jb, ib] = nodes > 0
            dgc[jb, ib] = s
            if ib >= 1:
                cxc[jb, ib] = (0.0 + x0[i0] + x1[i0]) if two else 0.0 + x0[i0]
            if jb >= 1:
                cyc[jb, ib] = (0.0 + y0[i0] + y0[i1]) if r else 0.0 + y0[i0]
            leaky += int(nodes - edges + (1 if edges == 4 else 0) > 1)
    return leaky


class CGWork:
    """The packed CG's vectors for one grid shape (kept across solves: no fresh pages per solve).
    ``B``, ``X``, ``R``, ``R32``, ``Q``, ``P``: right-hand side, iterate, residual and its
    float32 copy, ``A P``, search direction; their halo is never written, so it stays 0."""

    def __init__(self, pshape: tuple[int, int, int]) -> None:
        self.pshape = pshape
        self.B, self.X, self.R, self.Q, self.P = (np.zeros(pshape) for _ in range(5))
        self.R32 = np.zeros(pshape, dtype=np.float32)

"""Per-solve setup of the packed multigrid levels and of the packed CG, in storage kept across solves.

A re-planner solves a sequence of problems on one grid whose masks differ in a few cells.  The
setup of each solve (the fine level's byte codes, the packed last level, the CG vectors) then
writes into the arrays of the previous solve's hierarchy instead of fresh ones: every kernel
here writes *every* slot of the grid (0 off the unknowns), so an array that held another
level's values ends up equal to one built from zeros, and the halo (never written) stays 0.

The values are exactly those of the natural definitions (tests/field/test_gmg_setup.py):
:func:`encode_fine` the fine level's byte codes and float32 1/diagonal; :func:`encode_last` the
last level's byte conductances, the packed ``Level.invd32`` and ``Level.diag`` (the same sums
in the same order); :func:`pack_guess` packs ``np.nan_to_num(np.where(m, x0, 0))``.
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
    <= 7 to fixed cells).  Packed row by packed row, branch-free (the check is accumulated)."""
    ny, nx = u.shape
    bad = False
    for c in range(2):
        for j in range(ny):
            s = (j + c) & 1
            uj, cxj, cdj, cuj, dgj = u[j], cx[j], cy[j], cy[j + 1], dg[j]
            crow, drow = code[c, j + 1], D[c, j + 1]
            for k in range((nx - s + 1) // 2):
                i = 2 * k + s
                cl, cr, cd, cu, d, on = cxj[i], cxj[i + 1], cdj[i], cuj[i], dgj[i], uj[i]
                deg = np.int64(cl == 1.0) + np.int64(cr == 1.0) + np.int64(cd == 1.0) + np.int64(cu == 1.0)
                ok = (((cl == 0.0) | (cl == 1.0)) & ((cr == 0.0) | (cr == 1.0)) & ((cd == 0.0) | (cd == 1.0))
                      & ((cu == 0.0) | (cu == 1.0)) & (d >= 0.0) & (d == np.floor(d)) & (d + deg <= 7.0))
                bad |= on & (not ok)
                diag = np.int64(min(max(d, 0.0), 7.0)) + deg  # = d + deg when ok
                bits = (np.int64(cl == 1.0) | (np.int64(cr == 1.0) << 1) | (np.int64(cd == 1.0) << 2)
                        | (np.int64(cu == 1.0) << 3))
                crow[k + 1] = np.uint8((bits | (diag << 4)) if on else 0)
                drow[k + 1] = np.float32(1.0 / diag) if (on and diag > 0) else np.float32(0.0)
    return not bad


@jit
def encode_last(m: BoolArray, cx: FloatArray, cy: FloatArray, dg: FloatArray, C: ByteArray, D: Float32Array,
                G: FloatArray) -> bool:
    """The packed last level in one pass, every slot of the grid written: byte conductances
    ``C`` (left, right, lower, upper), the smoother's float32 1/diagonal ``D`` and the float64
    diagonal ``G`` (all 0 off the mask ``m``); False (the arrays partly written) when a
    conductance is not an integer in 0..255."""
    for a in (cx, cy):
        for j in range(a.shape[0]):
            for i in range(a.shape[1]):
                c = a[j, i]
                if not (0.0 <= c <= 255.0 and c == np.floor(c)):
                    return False
    ny, nx = m.shape
    for j in range(ny):
        for i in range(nx):
            c, jp, kp = (i + j) & 1, j + 1, i // 2 + 1
            if not m[j, i]:
                for q in range(4):
                    C[q, c, jp, kp] = 0
                D[c, jp, kp] = np.float32(0.0)
                G[c, jp, kp] = 0.0
                continue
            C[0, c, jp, kp] = np.uint8(cx[j, i])
            C[1, c, jp, kp] = np.uint8(cx[j, i + 1])
            C[2, c, jp, kp] = np.uint8(cy[j, i])
            C[3, c, jp, kp] = np.uint8(cy[j + 1, i])
            d = dg[j, i] + cx[j, i + 1] + cx[j, i] + cy[j + 1, i] + cy[j, i]  # Level.diag's order
            G[c, jp, kp] = d
            D[c, jp, kp] = np.float32(1.0 / d) if d != 0.0 else np.float32(math.copysign(math.inf, d))
    return True


@jit
def pack_guess(a: FloatArray, m: BoolArray, out: FloatArray) -> None:
    """``pack(np.nan_to_num(np.where(m, a, 0)), out)`` in one pass (the halo untouched)."""
    ny, nx = a.shape
    for j in range(ny):
        for i in range(nx):
            v = a[j, i] if m[j, i] else 0.0
            if not np.isfinite(v):
                v = 0.0 if np.isnan(v) else (FMAX if v > 0 else -FMAX)
            out[(i + j) & 1, j + 1, i // 2 + 1] = v


@jit
def assemble_packed(X: FloatArray, domain: BoolArray, fixed: BoolArray, values: FloatArray, V: FloatArray) -> None:
    """``V`` = the fixed values on the fixed cells, the packed ``X`` on the other domain cells,
    NaN elsewhere."""
    ny, nx = domain.shape
    for j in range(ny):
        for i in range(nx):
            if not domain[j, i]:
                V[j, i] = np.nan
            elif fixed[j, i]:
                V[j, i] = values[j, i]
            else:
                V[j, i] = X[(i + j) & 1, j + 1, i // 2 + 1]


class CGWork:
    """The packed CG's vectors for one grid shape (kept across solves: no fresh pages per solve).
    ``B``, ``X``, ``R``, ``R32``, ``Q``, ``P``: right-hand side, iterate, residual and its
    float32 copy, ``A P``, search direction; their halo is never written, so it stays 0."""

    def __init__(self, pshape: tuple[int, int, int]) -> None:
        self.pshape = pshape
        self.B, self.X, self.R, self.Q, self.P = (np.zeros(pshape) for _ in range(5))
        self.R32 = np.zeros(pshape, dtype=np.float32)

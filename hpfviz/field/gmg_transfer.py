"""Grid transfers between two checkerboard-packed multigrid levels (:mod:`hpfviz.field.gmg_fine`).

The residual of a packed level goes straight into the packed right-hand side of the next one,
and that level's packed correction straight back, with no natural-layout copy in between.
Each kernel does the arithmetic of the natural-layout transfer it replaces in the same order
(the 2x2 block sums in float64, rounded once to float32), so the V-cycle is unchanged to the bit.

Coarse cell (J, I) is the 2x2 block of fine packed column ``I + 1`` (both colours) in fine rows
2J and 2J + 1; in the coarse packed arrays it sits at ``[(I + J) % 2, J + 1, I // 2 + 1]``.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit, jit_inline
from ._types import AnyFloatArray, ByteArray, Float32Array, FloatArray


@jit_inline
def residual_row(row: Float32Array, xc: Float32Array, xm: Float32Array, xd: Float32Array, xu: Float32Array,
                 bc: Float32Array, cc: ByteArray, s: int) -> None:
    """``row[k - 1]`` = the residual ``B - A X`` of packed slot ``k`` of one colour's row (``xc`` its
    values, ``xm`` the other colour's same row, ``xd``/``xu`` the rows below and above, ``s`` the
    row's stagger), in float32."""
    for k in range(1, row.shape[0] + 1):
        cd = cc[k]
        row[k - 1] = (bc[k] - np.float32(cd >> 4) * xc[k]
                      + np.float32(cd & 1) * xm[k + s - 1] + np.float32((cd >> 1) & 1) * xm[k + s]
                      + np.float32((cd >> 2) & 1) * xd[k] + np.float32((cd >> 3) & 1) * xu[k])


@jit_inline
def _store_row(acc: FloatArray, Bc: AnyFloatArray, J: int) -> None:
    """Natural coarse row ``J`` (float64 block sums) -> its packed slots, rounded once to the
    dtype of ``Bc`` (float32 for a packed coarse level, float64 for the last level)."""
    for i in range(acc.shape[0]):
        Bc[(i + J) & 1, J + 1, i // 2 + 1] = acc[i]


@jit
def residual_restrict_packed(X: Float32Array, B: Float32Array, code: ByteArray, Bc: AnyFloatArray) -> None:
    """The fine level's :func:`~hpfviz.field.gmg_fine.residual_restrict` into the packed coarse
    right-hand side ``Bc`` (its halo untouched)."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    row = np.zeros(W, dtype=np.float32)
    acc = np.zeros(W)
    for j in range(ny):
        for c in range(2):
            o = 1 - c
            s = (j + c) & 1
            residual_row(row, X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], code[c, j + 1], s)
            for k in range(W):
                acc[k] += np.float64(row[k])
        if j % 2 == 1 or j == ny - 1:
            _store_row(acc, Bc, j // 2)
            acc[:] = 0.0


@jit
def residual_restrict_g_packed(X: Float32Array, B: Float32Array, C: Float32Array | ByteArray, G: Float32Array,
                               Bc: AnyFloatArray) -> None:
    """A packed coarse level's :func:`~hpfviz.field.gmg_fine.residual_restrict_g` into the packed
    right-hand side ``Bc`` of the next level."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    acc = np.zeros(W)
    for J in range((ny + 1) // 2):
        acc[:] = 0.0
        for c in range(2):
            o = 1 - c
            for j in range(2 * J, min(2 * J + 2, ny)):
                s = (j + c) & 1
                xc, xm, xd, xu = X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2]
                bc, g = B[c, j + 1], G[c, j + 1]
                cl, cr, cdn, cup = C[0, c, j + 1], C[1, c, j + 1], C[2, c, j + 1], C[3, c, j + 1]
                for k in range(1, W + 1):
                    acc[k - 1] += (bc[k] - g[k] * xc[k] + np.float32(cl[k]) * xm[k + s - 1]
                                   + np.float32(cr[k]) * xm[k + s] + np.float32(cdn[k]) * xd[k]
                                   + np.float32(cup[k]) * xu[k])
        _store_row(acc, Bc, J)


@jit
def prolong_add_packed(X: Float32Array, Xc: AnyFloatArray, D: Float32Array, alpha: float) -> None:
    """:func:`~hpfviz.field.gmg_fine.prolong_add` from the packed coarse correction ``Xc``
    (float32, or the last level's float64: rounded to float32 as that kernel does)."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    a = np.float32(alpha)
    e = np.zeros(W + 2, dtype=np.float32)  # natural coarse row J at e[I + 1]
    for J in range((ny + 1) // 2):
        for i in range(W):
            e[i + 1] = np.float32(Xc[(i + J) & 1, J + 1, i // 2 + 1])
        for j in range(2 * J, min(2 * J + 2, ny)):
            for c in range(2):
                x, d = X[c, j + 1], D[c, j + 1]
                for k in range(1, W + 1):
                    x[k] += (a * e[k]) if d[k] != 0 else np.float32(0.0)

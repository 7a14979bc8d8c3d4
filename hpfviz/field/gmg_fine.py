"""The fine level of :mod:`hpfviz.field.gmg` in checkerboard-packed single precision.

Used when every fine face conductance is 0 or 1 (the isotropic eq. 1 problems, Neumann and
Dirichlet; NAHPF keeps the general path).  Then a cell's whole stencil is one byte: four
neighbour bits and its diagonal (an integer 1..4); with the float32 value, right-hand side and
1/diagonal a red-black Gauss-Seidel sweep reads ~13 bytes per cell instead of ~28, in
unit-stride loops that the compiler vectorises (the interleaved natural layout forces stride-2
gathers; measured 1.3 ms vs 6.7 ms per sweep at 1M cells).

Layout: cell (j, i) has colour ``c = (i + j) % 2`` and packed column ``k = i // 2``; arrays are
``(2, ny + 2, W + 2)`` with ``W = (nx + 1) // 2`` and a zero halo, cell at ``[c, j + 1, k + 1]``.
In row j the colour-c cells sit at ``i = 2k + s`` with ``s = (j + c) % 2``, so their left,
right, lower and upper neighbours (all of the other colour) are at packed columns
``k + s - 1``, ``k + s``, ``k``, ``k``.  The 2x2 block (J, I) of the coarse level holds packed
column ``I`` of rows ``2J`` and ``2J + 1`` in both colours.

Precision: the preconditioner (the V-cycle) runs in float32; CG keeps float64 vectors and the
float64 operator, so the solve still converges to a 1e-10 relative residual (the preconditioner
only has to be a good, fixed approximation of A^-1; its rounding at 1e-7 costs no iterations).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, TypeVar, overload

import numpy as np
import numpy.typing as npt

from ._jit import jit, jit_inline, jit_reassoc
from ._types import AnyFloatArray, BoolArray, ByteArray, Float32Array, FloatArray, Progress
from .gmg_setup import CGWork, encode_fine, pack_start, residual32
from .gmg_transfer import prolong_add_packed, residual_restrict_g_packed, residual_restrict_packed, residual_row
from .pcg import CGOps, cg_iterate

if TYPE_CHECKING:
    from .gmg_graph import GraphHierarchy

S = TypeVar("S", bound=np.floating[Any])
Conductances = Float32Array | ByteArray


class GridLevel(Protocol):
    """What the packed levels read of a grid level (:class:`hpfviz.field.gmg.Level`)."""

    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def m(self) -> BoolArray: ...
    @property
    def cx(self) -> FloatArray: ...
    @property
    def cy(self) -> FloatArray: ...
    @property
    def dg(self) -> FloatArray: ...


class LastLevel(Protocol):
    """What the packed levels call of a packed last level (:class:`hpfviz.field.gmg_last.PackedLast`)."""

    B: FloatArray  # its right-hand side, which the finer level restricts into

    def cycle(self, graph: GraphHierarchy, alpha: float, nu: int) -> FloatArray: ...


class Hierarchy(Protocol):
    """What the packed levels read of the multigrid hierarchy (:class:`hpfviz.field.gmg.GMG`)."""

    nu: int
    alpha: float
    graph: GraphHierarchy | None

    @property
    def last(self) -> LastLevel | None: ...  # the last grid level packed, over graph levels (gmg_last)

    @property
    def levels(self) -> Sequence[GridLevel]: ...
    @property
    def packed_levels(self) -> Mapping[int, PackedLevel]: ...
    def _buffer(self, key: Hashable, shape: tuple[int, ...]) -> FloatArray: ...
    def vcycle(self, b: FloatArray, k: int = 0) -> FloatArray: ...


@jit
def pack(a: AnyFloatArray | ByteArray, out: AnyFloatArray | ByteArray) -> None:
    """Natural ``a (ny, nx)`` -> packed ``out (2, ny+2, W+2)`` (halo untouched)."""
    ny, nx = a.shape
    for j in range(ny):
        for i in range(nx):
            out[(i + j) & 1, j + 1, i // 2 + 1] = a[j, i]


@jit
def pack_masked(a: FloatArray, m: BoolArray, out: FloatArray) -> None:
    """``pack(where(m, a, 0), out)`` in one pass (the halo untouched)."""
    ny, nx = a.shape
    for j in range(ny):
        for i in range(nx):
            out[(i + j) & 1, j + 1, i // 2 + 1] = a[j, i] if m[j, i] else 0.0


@jit
def unpack(p: AnyFloatArray, out: AnyFloatArray) -> None:
    ny, nx = out.shape
    for j in range(ny):
        for i in range(nx):
            out[j, i] = p[(i + j) & 1, j + 1, i // 2 + 1]


# Every kernel works on 1-D row views (``X[c, j]``): with them the compiler vectorises the
# inner loops (a 3-D index, or a table lookup such as 1/diag[code], keeps them scalar: 5x slower).

@jit_inline
def _row(xc: Float32Array, xm: Float32Array, xd: Float32Array, xu: Float32Array, bc: Float32Array, cc: ByteArray,
         dc: Float32Array, s: int) -> None:
    """Gauss-Seidel update of one packed row: ``xm, xd, xu`` the other colour's rows j, j-1, j+1."""
    for k in range(1, xc.shape[0] - 1):
        cd = cc[k]
        v = (bc[k] + np.float32(cd & 1) * xm[k + s - 1] + np.float32((cd >> 1) & 1) * xm[k + s]
             + np.float32((cd >> 2) & 1) * xd[k] + np.float32((cd >> 3) & 1) * xu[k])
        xc[k] = v * dc[k]


@jit
def sweep(X: Float32Array, B: Float32Array, code: ByteArray, D: Float32Array, first: int) -> None:
    """One red-black sweep, colour ``first`` then the other, fused in one pass over memory
    (row j of the first colour, then row j-1 of the second: identical to two half sweeps).
    ``D`` holds 1/diagonal (float32, 0 off the unknowns)."""
    ny = X.shape[1] - 2
    for jj in range(ny + 1):
        for h in range(2):
            j = jj - h
            if j < 0 or j >= ny:
                continue
            c = first if h == 0 else 1 - first
            o = 1 - c
            _row(X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], code[c, j + 1], D[c, j + 1],
                 (j + c) & 1)


@jit_inline
def _row_start(xc: Float32Array, bc: Float32Array, dc: Float32Array) -> None:
    """The first half sweep's row from a zero iterate: the neighbour terms are all 0."""
    for k in range(1, xc.shape[0] - 1):
        xc[k] = bc[k] * dc[k]


@jit
def sweep_from_zero(X: Float32Array, B: Float32Array, code: ByteArray, D: Float32Array, first: int) -> None:
    """:func:`sweep` of a zero iterate, whatever ``X`` holds on entry (but a zero halo): the
    first colour is ``B D``, then the second sweeps as usual (it reads only the first)."""
    ny = X.shape[1] - 2
    for jj in range(ny + 1):
        if jj < ny:
            _row_start(X[first, jj + 1], B[first, jj + 1], D[first, jj + 1])
        j = jj - 1
        if j >= 0:
            c = 1 - first
            _row(X[c, j + 1], X[first, j + 1], X[first, j], X[first, j + 2], B[c, j + 1], code[c, j + 1],
                 D[c, j + 1], (j + c) & 1)


@jit
def residual_restrict(X: Float32Array, B: Float32Array, code: ByteArray, rc: FloatArray) -> None:
    """``rc (Ny, Nx)`` float64 = 2x2 block sums of ``B - A X`` (float32 packed inputs).  Each packed
    row's residual goes to a float32 row first (a loop the compiler vectorises; accumulating into
    the float64 coarse row directly keeps it scalar), then into its coarse row."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    rc[:, :] = 0.0
    row = np.zeros(W, dtype=np.float32)
    for j in range(ny):
        out = rc[j // 2]
        for c in range(2):
            o = 1 - c
            s = (j + c) & 1
            residual_row(row, X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], code[c, j + 1], s)
            for k in range(W):
                out[k] += np.float64(row[k])


@jit
def prolong_add(X: Float32Array, ep: FloatArray, D: Float32Array, alpha: float) -> None:
    """X += alpha * (piecewise-constant prolongation of the padded natural coarse ``ep``), on the
    unknowns (``D != 0``)."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    a = np.float32(alpha)
    for c in range(2):
        for j in range(ny):
            x, e, d = X[c, j + 1], ep[j // 2 + 1], D[c, j + 1]
            for k in range(1, W + 1):
                x[k] += (a * np.float32(e[k])) if d[k] != 0 else np.float32(0.0)


@jit_reassoc
def apply_dot(P: FloatArray, Q: FloatArray, code: ByteArray) -> float:
    """``Q = A P`` (float64 packed) and returns ``P . Q``."""
    ny = P.shape[1] - 2
    W = P.shape[2] - 2
    acc = 0.0
    for c in range(2):
        o = 1 - c
        for j in range(ny):
            s = (j + c) & 1
            pc, pm, pd, pu = P[c, j + 1], P[o, j + 1], P[o, j], P[o, j + 2]
            cc, q = code[c, j + 1], Q[c, j + 1]
            for k in range(1, W + 1):
                cd = cc[k]
                v = (np.float64(cd >> 4) * pc[k] - np.float64(cd & 1) * pm[k + s - 1]
                     - np.float64((cd >> 1) & 1) * pm[k + s]
                     - np.float64((cd >> 2) & 1) * pd[k] - np.float64((cd >> 3) & 1) * pu[k])
                q[k] = v
                acc += v * pc[k]
    return acc


@jit_reassoc
def update_xr(X: FloatArray, R: FloatArray, R32: Float32Array, P: FloatArray, Q: FloatArray, a: float) -> float:
    """x += a p; r -= a q; r32 = float32(r); returns |r|^2."""
    s = 0.0
    for c in range(2):
        for j in range(X.shape[1]):
            x, r_, r32, p, q = X[c, j], R[c, j], R32[c, j], P[c, j], Q[c, j]
            for k in range(X.shape[2]):
                x[k] += a * p[k]
                r = r_[k] - a * q[k]
                r_[k] = r
                r32[k] = np.float32(r)
                s += r * r
    return s


@jit_reassoc
def dot32(R: FloatArray, Z: Float32Array) -> float:
    s = 0.0
    for c in range(2):
        for j in range(R.shape[1]):
            r, z = R[c, j], Z[c, j]
            for k in range(R.shape[2]):
                s += r[k] * np.float64(z[k])
    return s


@jit
def update_p(P: FloatArray, Z: Float32Array, beta: float) -> None:
    for c in range(2):
        for j in range(P.shape[1]):
            p, z = P[c, j], Z[c, j]
            for k in range(P.shape[2]):
                p[k] = np.float64(z[k]) + beta * p[k]


class PackedFine:
    """The fine level: byte codes, work arrays and its half of the V-cycle."""

    @classmethod
    def build(cls, u: BoolArray, cx: FloatArray, cy: FloatArray, dg: FloatArray,
              reuse: PackedFine | None = None) -> PackedFine | None:
        """The packed fine level, or None when the stencil is not a unit one (NAHPF).
        ``reuse``: a fine level of the same shape whose arrays this one takes over (they are
        rewritten whole, :mod:`hpfviz.field.gmg_setup`); ``reuse`` must not solve afterwards."""
        self = cls(u.shape, reuse if reuse is not None and reuse.shape == tuple(u.shape) else None)
        ok = encode_fine(np.ascontiguousarray(u), np.ascontiguousarray(cx, dtype=float),
                         np.ascontiguousarray(cy, dtype=float), np.ascontiguousarray(dg, dtype=float),
                         self.code, self.D)
        return self if ok else None

    def __init__(self, shape: tuple[int, int], reuse: PackedFine | None = None) -> None:
        """Zeroed arrays for a ``shape = (ny, nx)`` grid (or those of ``reuse``, a level of
        that shape); :meth:`build` fills them."""
        ny, nx = shape
        self.shape = (ny, nx)
        self.pshape = (2, ny + 2, (nx + 1) // 2 + 2)
        self._work: CGWork | None = None
        self.code: ByteArray
        self.D: Float32Array  # 1/diagonal, 0 off the unknowns
        self.Z: Float32Array
        if reuse is not None:
            self.code, self.D, self.Z, self._work = reuse.code, reuse.D, reuse.Z, reuse._work
            return
        self.code = np.zeros(self.pshape, dtype=np.uint8)
        self.D = np.zeros(self.pshape, dtype=np.float32)
        self.Z = np.zeros(self.pshape, dtype=np.float32)

    def work(self) -> CGWork:
        """The packed CG's vectors (made on first use, handed on with the arrays)."""
        if self._work is None:
            self._work = CGWork(self.pshape)
        return self._work

    @overload
    def zeros(self) -> FloatArray: ...
    @overload
    def zeros(self, dtype: type[S]) -> npt.NDArray[S]: ...
    def zeros(self, dtype: type[np.floating[Any]] = np.float64) -> AnyFloatArray:
        return np.zeros(self.pshape, dtype=dtype)

    @overload
    def to_packed(self, a: npt.ArrayLike) -> FloatArray: ...
    @overload
    def to_packed(self, a: npt.ArrayLike, dtype: type[S]) -> npt.NDArray[S]: ...
    def to_packed(self, a: npt.ArrayLike, dtype: type[np.floating[Any]] = np.float64) -> AnyFloatArray:
        out = self.zeros(dtype)
        pack(np.ascontiguousarray(a, dtype=dtype), out)
        return out

    def to_natural(self, p: npt.NDArray[S]) -> npt.NDArray[S]:
        out = np.empty(self.shape, dtype=p.dtype)
        unpack(p, out)
        return out

    def vcycle(self, gmg: Hierarchy, B32: Float32Array) -> Float32Array:
        """Symmetric V-cycle for the packed float32 right-hand side -> packed float32 correction
        (a work array, valid until the next call).  ``gmg`` supplies the coarse levels."""
        Z = self.Z  # no need to zero it: the first sweep starts from zero
        if gmg.nu:
            sweep_from_zero(Z, B32, self.code, self.D, 0)
        else:
            Z.fill(0.0)
        for _ in range(gmg.nu - 1):
            sweep(Z, B32, self.code, self.D, 0)
        nxt = gmg.packed_levels.get(1)
        if nxt is not None:  # packed to packed
            residual_restrict_packed(Z, B32, self.code, nxt.B)
            prolong_add_packed(Z, nxt.vcycle_packed(gmg, 1), self.D, gmg.alpha)
        elif gmg.last is not None and len(gmg.levels) == 2:  # to the packed last level
            assert gmg.graph is not None
            residual_restrict_packed(Z, B32, self.code, gmg.last.B)
            prolong_add_packed(Z, gmg.last.cycle(gmg.graph, gmg.alpha, gmg.nu), self.D, gmg.alpha)
        else:
            rc = gmg._buffer(("rc", 0), gmg.levels[1].shape)
            residual_restrict(Z, B32, self.code, rc)
            prolong_add(Z, gmg.vcycle(rc, 1), self.D, gmg.alpha)
        for _ in range(gmg.nu):
            sweep(Z, B32, self.code, self.D, 1)
        return Z


def pcg_packed(
    gmg: Hierarchy, fine: PackedFine, b: FloatArray, x0: FloatArray | None, tol: float, maxiter: int = 500,
    progress: Progress | None = None,
) -> tuple[FloatArray, int, float]:
    """Preconditioned CG in the packed layout (same contract as :func:`hpfviz.field.gmg.pcg`)."""
    X, it, res = pcg_packed_raw(gmg, fine, b, x0, tol, maxiter=maxiter, progress=progress)
    return fine.to_natural(X), it, res


def pcg_packed_raw(
    gmg: Hierarchy, fine: PackedFine, b: FloatArray, x0: FloatArray | None, tol: float, maxiter: int = 500,
    progress: Progress | None = None,
) -> tuple[FloatArray, int, float]:
    """:func:`pcg_packed` with the packed solution (``fine``'s work array ``X``, valid until its
    next solve).  A non-finite ``x0`` value on the unknowns starts as ``np.nan_to_num`` has it."""
    m = np.ascontiguousarray(gmg.levels[0].m)
    w = fine.work()
    B, X, Q, R, R32, P = w.B, w.X, w.Q, w.R, w.R32, w.P
    b = np.ascontiguousarray(b, dtype=float)
    if x0 is not None:
        pack_start(b, np.ascontiguousarray(x0, dtype=float), m, B, X)
        apply_dot(X, Q, fine.code)
        residual32(B, Q, R, R32)  # R32: the V-cycle's right-hand side, kept equal to R by update_xr
    else:  # Q is written by the first apply_dot before it is read
        pack_masked(b, m, B)
        X.fill(0.0)
        np.copyto(R, B)  # B - 0, to the bit
        np.copyto(R32, R, casting="same_kind")
    nb = float(np.sqrt(np.vdot(B, B))) or 1.0

    def first_p(Z: Float32Array) -> FloatArray:
        np.copyto(P, Z)
        return P

    ops = CGOps(
        precond=lambda _R: fine.vcycle(gmg, R32),
        first_p=first_p,
        dot=dot32,
        apply_dot=lambda P_, Q_: apply_dot(P_, Q_, fine.code),
        update_xr=lambda X_, R_, P_, Q_, a: update_xr(X_, R_, R32, P_, Q_, a),
        update_p=update_p,
    )
    it, _ = cg_iterate(ops, X, R, Q, float(np.sqrt(np.vdot(R, R))) / nb, nb, tol, maxiter, progress)
    apply_dot(X, Q, fine.code)  # true residual (the recurrence drifts slightly)
    np.subtract(B, Q, out=R)
    return X, it, float(np.sqrt(np.vdot(R, R))) / nb


# -- coarse grid levels: the same packed layout, conductances one array per direction and colour ---
# (sums of fine ones: small integers for eq. 1, held in bytes, which the sweeps read a quarter of;
# float32 otherwise.  ``np.float32(c)`` converts either exactly, so both give the same arithmetic.)

@jit_inline
def _row_g(xc: AnyFloatArray, xm: AnyFloatArray, xd: AnyFloatArray, xu: AnyFloatArray, bc: AnyFloatArray,
           cl: Conductances, cr: Conductances, cdn: Conductances, cup: Conductances, dc: Float32Array,
           s: int) -> None:
    for k in range(1, xc.shape[0] - 1):
        v = (bc[k] + np.float32(cl[k]) * xm[k + s - 1] + np.float32(cr[k]) * xm[k + s]
             + np.float32(cdn[k]) * xd[k] + np.float32(cup[k]) * xu[k])
        xc[k] = v * dc[k]


@jit
def sweep_g(X: AnyFloatArray, B: AnyFloatArray, C: Conductances, D: Float32Array, first: int) -> None:
    """Red-black sweep of a packed coarse level; ``C (4, 2, ny+2, W+2)`` the left, right, lower,
    upper conductances, ``D`` 1/diagonal (0 off the unknowns); ``X``, ``B`` float32, or float64
    on the packed last level (:mod:`hpfviz.field.gmg_last`)."""
    ny = X.shape[1] - 2
    for jj in range(ny + 1):
        for h in range(2):
            j = jj - h
            if j < 0 or j >= ny:
                continue
            c = first if h == 0 else 1 - first
            o = 1 - c
            _row_g(X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], C[0, c, j + 1], C[1, c, j + 1],
                   C[2, c, j + 1], C[3, c, j + 1], D[c, j + 1], (j + c) & 1)


@jit
def sweep_g_from_zero(X: Float32Array, B: Float32Array, C: Conductances, D: Float32Array, first: int) -> None:
    """:func:`sweep_g` of a zero iterate (as :func:`sweep_from_zero`)."""
    ny = X.shape[1] - 2
    for jj in range(ny + 1):
        if jj < ny:
            _row_start(X[first, jj + 1], B[first, jj + 1], D[first, jj + 1])
        j = jj - 1
        if j >= 0:
            c, o = 1 - first, first
            _row_g(X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2], B[c, j + 1], C[0, c, j + 1], C[1, c, j + 1],
                   C[2, c, j + 1], C[3, c, j + 1], D[c, j + 1], (j + c) & 1)


@jit
def residual_restrict_g(X: Float32Array, B: Float32Array, C: Conductances, G: Float32Array,
                        rc: FloatArray) -> None:
    """``rc`` = 2x2 block sums of ``B - A X`` on a packed coarse level (``G`` the diagonal)."""
    ny = X.shape[1] - 2
    W = X.shape[2] - 2
    rc[:, :] = 0.0
    for c in range(2):
        o = 1 - c
        for j in range(ny):
            s = (j + c) & 1
            xc, xm, xd, xu = X[c, j + 1], X[o, j + 1], X[o, j], X[o, j + 2]
            bc, g, out = B[c, j + 1], G[c, j + 1], rc[j // 2]
            cl, cr, cdn, cup = C[0, c, j + 1], C[1, c, j + 1], C[2, c, j + 1], C[3, c, j + 1]
            for k in range(1, W + 1):
                out[k - 1] += (bc[k] - g[k] * xc[k] + np.float32(cl[k]) * xm[k + s - 1]
                               + np.float32(cr[k]) * xm[k + s] + np.float32(cdn[k]) * xd[k]
                               + np.float32(cup[k]) * xu[k])


@jit
def _small_integers(cx: FloatArray, cy: FloatArray) -> bool:
    """Every conductance an integer in 0..255 (then they fit the byte arrays)."""
    for a in (cx, cy):
        for j in range(a.shape[0]):
            for i in range(a.shape[1]):
                c = a[j, i]
                if not (0.0 <= c <= 255.0 and c == np.floor(c)):
                    return False
    return True


@jit
def _encode_level(m: BoolArray, cx: FloatArray, cy: FloatArray, dg: FloatArray, C: Conductances,
                  D: Float32Array, G: Float32Array) -> None:
    """A grid level's packed conductances ``C`` (left, right, lower, upper), diagonal ``G`` and
    1/diagonal ``D`` (all 0 off the mask ``m``), in one pass."""
    ny, nx = m.shape
    for j in range(ny):
        for i in range(nx):
            if not m[j, i]:
                continue
            c, jp, kp = (i + j) & 1, j + 1, i // 2 + 1
            C[0, c, jp, kp] = cx[j, i]
            C[1, c, jp, kp] = cx[j, i + 1]
            C[2, c, jp, kp] = cy[j, i]
            C[3, c, jp, kp] = cy[j + 1, i]
            d = dg[j, i] + cx[j, i + 1] + cx[j, i] + cy[j + 1, i] + cy[j, i]
            G[c, jp, kp] = np.float32(d)
            D[c, jp, kp] = np.float32(1.0 / d) if d != 0.0 else np.float32(np.inf)


class PackedLevel:
    """An intermediate grid level (neither the finest nor the last) in the packed layout."""

    def __init__(self, lv: GridLevel) -> None:
        ny, nx = lv.shape
        self.shape = (ny, nx)
        self.pshape = (2, ny + 2, (nx + 1) // 2 + 2)
        cx, cy = np.ascontiguousarray(lv.cx, dtype=float), np.ascontiguousarray(lv.cy, dtype=float)
        small = _small_integers(cx, cy)
        shape4 = (4,) + self.pshape
        self.C: Conductances = np.zeros(shape4, dtype=np.uint8) if small else np.zeros(shape4, dtype=np.float32)
        self.D = np.zeros(self.pshape, dtype=np.float32)
        self.G = np.zeros(self.pshape, dtype=np.float32)
        _encode_level(np.ascontiguousarray(lv.m), cx, cy, np.ascontiguousarray(lv.dg, dtype=float), self.C, self.D,
                      self.G)
        self.X = np.zeros(self.pshape, dtype=np.float32)
        self.B = np.zeros(self.pshape, dtype=np.float32)

    def vcycle(self, gmg: Hierarchy, k: int, b: FloatArray) -> FloatArray:
        """V-cycle from level ``k`` down for the natural right-hand side ``b``; returns the
        natural padded correction."""
        pack(b, self.B)
        X = self.vcycle_packed(gmg, k)
        vp = gmg._buffer(("vp", k), (self.shape[0] + 2, self.shape[1] + 2))
        unpack(X, vp[1:-1, 1:-1])
        return vp

    def vcycle_packed(self, gmg: Hierarchy, k: int) -> Float32Array:
        """V-cycle from level ``k`` down for the right-hand side in ``self.B``; returns the packed
        correction (``self.X``, valid until the next call).  The transfers to a packed next level
        stay packed, to the last level too when it is packed (:mod:`hpfviz.field.gmg_last`); a
        natural last level gets and gives the natural form its solve reads."""
        X = self.X
        if gmg.nu:
            sweep_g_from_zero(X, self.B, self.C, self.D, 0)
        else:
            X.fill(0.0)
        for _ in range(gmg.nu - 1):
            sweep_g(X, self.B, self.C, self.D, 0)
        nxt = gmg.packed_levels.get(k + 1)
        if nxt is not None:
            residual_restrict_g_packed(X, self.B, self.C, self.G, nxt.B)
            prolong_add_packed(X, nxt.vcycle_packed(gmg, k + 1), self.D, gmg.alpha)
        elif gmg.last is not None and k + 2 == len(gmg.levels):  # to the packed last level
            assert gmg.graph is not None
            residual_restrict_g_packed(X, self.B, self.C, self.G, gmg.last.B)
            prolong_add_packed(X, gmg.last.cycle(gmg.graph, gmg.alpha, gmg.nu), self.D, gmg.alpha)
        else:
            rc = gmg._buffer(("rc", k), gmg.levels[k + 1].shape)
            residual_restrict_g(X, self.B, self.C, self.G, rc)
            prolong_add(X, gmg.vcycle(rc, k + 1), self.D, gmg.alpha)
        for _ in range(gmg.nu):
            sweep_g(X, self.B, self.C, self.D, 1)
        return X


WARM_UPS: list[Callable[[], None]] = []
"""More kernels for :func:`warm_up_levels` to load, from the modules above this one
(:mod:`hpfviz.field.gmg` adds its coarse side's)."""


def warm_up_levels() -> None:
    """Load the packed coarse-level kernels that a small warm-up solve leaves out (a 4 x 4 level
    of each conductance type): the float32 ones (NAHPF hierarchies with an intermediate level)
    the transfers between two packed coarse levels (hierarchies of five levels and more) and the
    natural entry of a packed level, below a natural fine level (NAHPF); then those of
    :data:`WARM_UPS`."""
    n = 4
    for cond in (1.0, 0.5):
        cx, cy = np.full((n, n + 1), cond), np.full((n + 1, n), cond)
        cx[:, [0, n]] = 0.0
        cy[[0, n], :] = 0.0
        dg = np.zeros((n, n))
        dg[0, 0] = 1.0
        pl = PackedLevel(_Level(shape=(n, n), m=np.ones((n, n), dtype=bool), cx=cx, cy=cy, dg=dg))
        sweep_g_from_zero(pl.X, pl.B, pl.C, pl.D, 0)
        sweep_g(pl.X, pl.B, pl.C, pl.D, 0)
        residual_restrict_g(pl.X, pl.B, pl.C, pl.G, np.zeros((n // 2, n // 2)))
        coarse = np.zeros((2, n // 2 + 2, n // 4 + 2), dtype=np.float32)
        residual_restrict_g_packed(pl.X, pl.B, pl.C, pl.G, coarse)
        prolong_add_packed(pl.X, coarse, pl.D, 1.0)
    pack(np.zeros((n, n)), pl.B)
    unpack(pl.X, np.zeros((n + 2, n + 2))[1:-1, 1:-1])
    for f in WARM_UPS:
        f()


class _Level(NamedTuple):
    shape: tuple[int, int]
    m: BoolArray
    cx: FloatArray
    cy: FloatArray
    dg: FloatArray

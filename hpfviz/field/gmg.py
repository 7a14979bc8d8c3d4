"""Geometric multigrid for masked cell-centred grids (``method="gmg"``), CG-accelerated.

Written for these systems (docs/solvers.md: off-the-shelf AMG spends ~900 stencil sweeps at 1024²;
a multigrid that knows the grid needs a few dozen):

* **Coarsening**: 2x2 cell blocks.  With the piecewise-constant prolongation P over the
  unknown cells of a block, the Galerkin operator P^T A P is again a 5-point stencil: a coarse
  face conductance is the sum of the fine conductances crossing it, the coarse coupling to
  fixed cells / walls is the sum over the block, interior faces cancel.  So every level is the
  same kind of masked stencil and no sparse matrix is ever formed, and obstacles of any shape
  are respected exactly at the fine level and in the Galerkin sense below.
* **Smoother**: red-black Gauss-Seidel on the stencil (compiled with numba), pre-smoothing
  red->black and post-smoothing black->red, so the V-cycle is a symmetric preconditioner.
* **Coarse-grid correction** scaled by ``ALPHA`` (over-correction: the Galerkin operator of
  piecewise-constant aggregation is about twice too stiff, Braess 1995 / Notay's AGMG).
* **Below the grid levels** (coarsening stops at ``COARSEST`` cells, or where 2x2 blocks
  would leak across thin walls): an exact solve -- dense Cholesky up to a few hundred
  unknowns, sparse LU up to ``MAX_COARSE_LU`` -- or, above that, the leak-free graph
  aggregation of :mod:`hpfviz.field.gmg_graph` (blocks split into their connected parts) down
  to an exact solve of the aggregated operator.
* **Fine level** of the eq. 1 problems in checkerboard-packed float32 with one-byte stencil
  codes (:mod:`hpfviz.field.gmg_fine`): the sweeps are memory bound, this reads a third.
* **Krylov**: preconditioned CG on the stencil, stopped on |b - A v| / |b| <= tol.

The unknown layout is the ``(ny, nx)`` grid itself (non-unknown cells hold 0).
"""

from __future__ import annotations

import time
from collections.abc import Hashable
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from ._jit import jit, jit_inline
from ._types import BoolArray, Float32Array, FloatArray, IntArray, Progress
from .gmg_coarse import first_graph_level
from .gmg_fine import WARM_UPS, PackedFine, PackedLevel, pack, pcg_packed, pcg_packed_raw, unpack
from .gmg_graph import DENSE_MAX, GraphHierarchy, aggregate
from .gmg_last import PackedLast
from .gmg_setup import assemble_packed, coarsen_blocks
from .pcg import CGOps, cg_iterate
from .solvers import SolveExtra

if TYPE_CHECKING:
    from .problem import Problem

ALPHA = 2.0  # measured best at 512^2-1024^2 (1.8 at 256^2 is equal); any alpha > 0 keeps the V-cycle SPD
COARSEST = 4096  # grid coarsening stops at this many unknowns
MAX_COARSE_LU = 8192  # last grid level solved by sparse LU up to this size, by graph levels above
STALE_EXTRA = 3  # a reused coarse solve is rebuilt once CG needs this many iterations more than fresh
STALE_CHANGE = 0.02  # ... or once this fraction of the last grid level's cells changed since it was built
LEAK_TOL = 0.002  # fraction of leaky blocks tolerated in a grid coarsening step
NU = 2  # pre- and post-smoothing sweeps (each a red + a black half sweep)


# Kernels work on *padded* iterates ``vp (ny+2, nx+2)`` (cell (j, i) at vp[j+1, i+1], a zero
# halo), branch-free: off the mask ``b = 0`` and ``invd = 0`` keep the value 0, and a face
# conductance is 0 unless both of its cells are unknown.


@jit_inline
def _rb_row(vp: FloatArray, b: FloatArray, cx: Float32Array, cy: Float32Array, invd: Float32Array, j: int,
            color: int) -> None:
    nx = b.shape[1]
    i0 = (j + color) % 2
    for k in range((nx - i0 + 1) // 2):  # explicit index: ~2x faster than a step-2 range here
        i = i0 + 2 * k
        s = (b[j, i] + cx[j, i] * vp[j + 1, i] + cx[j, i + 1] * vp[j + 1, i + 2]
             + cy[j, i] * vp[j, i + 1] + cy[j + 1, i] * vp[j + 2, i + 1])
        vp[j + 1, i + 1] = s * invd[j, i]


@jit
def _rb_sweep(vp: FloatArray, b: FloatArray, cx: Float32Array, cy: Float32Array, invd: Float32Array,
              first: int) -> None:
    """One red-black Gauss-Seidel sweep, colour ``first`` then the other, fused into a single
    pass over memory: row j of the first colour, then row j-1 of the second (which only needs
    first-colour values of rows j-2..j).  Identical to two separate half sweeps."""
    ny = b.shape[0]
    for j in range(ny + 1):
        if j < ny:
            _rb_row(vp, b, cx, cy, invd, j, first)
        if j >= 1:
            _rb_row(vp, b, cx, cy, invd, j - 1, 1 - first)


@jit
def _apply(vp: FloatArray, out: FloatArray, cx: FloatArray, cy: FloatArray, diag: FloatArray) -> None:
    """out (unpadded) = A v for the padded ``vp`` (diag is 0 off the mask)."""
    ny, nx = diag.shape
    for j in range(ny):
        for i in range(nx):
            out[j, i] = (diag[j, i] * vp[j + 1, i + 1] - cx[j, i] * vp[j + 1, i]
                         - cx[j, i + 1] * vp[j + 1, i + 2] - cy[j, i] * vp[j, i + 1]
                         - cy[j + 1, i] * vp[j + 2, i + 1])


@jit
def _dot_pad(r: FloatArray, zp: FloatArray) -> float:
    ny, nx = r.shape
    s = 0.0
    for j in range(ny):
        for i in range(nx):
            s += r[j, i] * zp[j + 1, i + 1]
    return s


@jit
def _update_xr(xp: FloatArray, r: FloatArray, pp: FloatArray, q: FloatArray, a: float) -> float:
    """x += a p; r -= a q; returns |r|^2 (x, p padded; r, q unpadded)."""
    ny, nx = r.shape
    s = 0.0
    for j in range(ny):
        for i in range(nx):
            xp[j + 1, i + 1] += a * pp[j + 1, i + 1]
            ri = r[j, i] - a * q[j, i]
            r[j, i] = ri
            s += ri * ri
    return s


@jit
def _update_p(pp: FloatArray, zp: FloatArray, beta: float) -> None:
    ny, nx = pp.shape
    for j in range(1, ny - 1):
        for i in range(1, nx - 1):
            pp[j, i] = zp[j, i] + beta * pp[j, i]


@jit
def _residual_restrict(vp: FloatArray, b: FloatArray, cx: FloatArray, cy: FloatArray, diag: FloatArray,
                       rc: FloatArray) -> None:
    """rc[J, I] (unpadded) = sum over the 2x2 block of (b - A v)."""
    ny, nx = b.shape
    rc[:, :] = 0.0
    for j in range(ny):
        for i in range(nx):
            r = (b[j, i] - diag[j, i] * vp[j + 1, i + 1] + cx[j, i] * vp[j + 1, i]
                 + cx[j, i + 1] * vp[j + 1, i + 2] + cy[j, i] * vp[j, i + 1] + cy[j + 1, i] * vp[j + 2, i + 1])
            rc[j // 2, i // 2] += r


@jit
def _prolong_add(vp: FloatArray, ep: FloatArray, m: BoolArray, alpha: float) -> None:
    """vp += alpha * (piecewise-constant prolongation of the padded coarse ep), on the mask."""
    ny, nx = m.shape
    for j in range(ny):
        for i in range(nx):
            if m[j, i]:
                vp[j + 1, i + 1] += alpha * ep[j // 2 + 1, i // 2 + 1]


@jit
def _residual_to_graph(vp: FloatArray, b: FloatArray, cx: FloatArray, cy: FloatArray, diag: FloatArray,
                       agg: IntArray, rc: FloatArray) -> None:
    """rc[agg[j, i]] += (b - A v)[j, i] over the unknowns (agg >= 0)."""
    ny, nx = b.shape
    rc[:] = 0.0
    for j in range(ny):
        for i in range(nx):
            a = agg[j, i]
            if a >= 0:
                rc[a] += (b[j, i] - diag[j, i] * vp[j + 1, i + 1] + cx[j, i] * vp[j + 1, i]
                          + cx[j, i + 1] * vp[j + 1, i + 2] + cy[j, i] * vp[j, i + 1]
                          + cy[j + 1, i] * vp[j + 2, i + 1])


@jit
def _prolong_from_graph(vp: FloatArray, e: FloatArray, agg: IntArray, alpha: float) -> None:
    ny, nx = agg.shape
    for j in range(ny):
        for i in range(nx):
            a = agg[j, i]
            if a >= 0:
                vp[j + 1, i + 1] += alpha * e[a]


@jit
def _leaky_blocks(m: BoolArray, cx: FloatArray, cy: FloatArray) -> int:
    ny, nx = m.shape
    count = 0
    for jb in range((ny + 1) // 2):
        for ib in range((nx + 1) // 2):
            j, i = 2 * jb, 2 * ib
            has_r, has_u = i + 1 < nx, j + 1 < ny
            nodes = int(m[j, i]) + (int(m[j, i + 1]) if has_r else 0) + (int(m[j + 1, i]) if has_u else 0) \
                + (int(m[j + 1, i + 1]) if has_r and has_u else 0)
            edges = 0
            if has_r and cx[j, i + 1] > 0:
                edges += 1
            if has_r and has_u and cx[j + 1, i + 1] > 0:
                edges += 1
            if has_u and cy[j + 1, i] > 0:
                edges += 1
            if has_r and has_u and cy[j + 1, i + 1] > 0:
                edges += 1
            comps = nodes - edges + (1 if edges == 4 else 0)
            if comps > 1:
                count += 1
    return count


class Level:
    """One grid level: mask ``m (ny, nx)``, conductances ``cx (ny, nx+1)``, ``cy (ny+1, nx)``
    between unknown cells, and the full diagonal ``diag (ny, nx)`` (1 off the mask)."""

    def __init__(self, m: BoolArray, cx: npt.ArrayLike, cy: npt.ArrayLike, dg: npt.ArrayLike) -> None:
        self.m: BoolArray = np.ascontiguousarray(m)
        self.cx: FloatArray = np.ascontiguousarray(cx, dtype=float)
        self.cy: FloatArray = np.ascontiguousarray(cy, dtype=float)
        self.dg: FloatArray = np.ascontiguousarray(dg, dtype=float)

    # diagonal and its inverse (0 off the mask), on first use (a packed fine level never needs them)
    @cached_property
    def diag(self) -> FloatArray:
        cx, cy = self.cx, self.cy
        d = self.dg + cx[:, 1:] + cx[:, :-1] + cy[1:, :] + cy[:-1, :]
        return np.ascontiguousarray(np.where(self.m, d, 0.0))

    @cached_property
    def invd(self) -> FloatArray:
        return np.ascontiguousarray(np.where(self.m, 1.0 / np.where(self.m, self.diag, 1.0), 0.0))

    # the smoother reads float32 copies (the sweeps are memory bound; the preconditioner stays a
    # fixed symmetric operator, and CG applies the exact float64 stencil); made on first use, so
    # a fine level handled by :mod:`hpfviz.field.gmg_fine` never builds them
    @cached_property
    def cx32(self) -> Float32Array:
        return self.cx.astype(np.float32)

    @cached_property
    def cy32(self) -> Float32Array:
        return self.cy.astype(np.float32)

    @cached_property
    def invd32(self) -> Float32Array:
        return self.invd.astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        ny, nx = self.m.shape
        return ny, nx

    def coarsen(self) -> Level:
        """The Galerkin coarsening over 2x2 blocks (see the module doc): block mask, summed
        coupling to fixed cells, summed conductances of the fine faces on each coarse face
        (outer faces 0)."""
        return self.coarsen_counted()[0]

    def coarsen_counted(self) -> tuple[Level, int]:
        """``(coarsen(), leaky_blocks())`` in one pass."""
        ny, nx = self.m.shape
        Ny, Nx = (ny + 1) // 2, (nx + 1) // 2
        mc, dgc, cxc, cyc = np.zeros((Ny, Nx), dtype=bool), np.zeros((Ny, Nx)), np.zeros((Ny, Nx + 1)), \
            np.zeros((Ny + 1, Nx))
        leaky = coarsen_blocks(self.m, self.dg, self.cx, self.cy, mc, dgc, cxc, cyc)
        return Level(mc, cxc, cyc, dgc), int(leaky)

    def leaky_blocks(self) -> int:
        """Number of 2x2 blocks whose unknown cells are *not* connected inside the block: their
        aggregate would join the two sides of a wall (a leak in the coarse problem)."""
        return int(_leaky_blocks(self.m, self.cx, self.cy))

    def matrix(self) -> tuple[sp.csr_matrix, IntArray]:
        """``(A csr, idx)``: this level over its mask as a sparse matrix (for the exact solve
        below the grid levels)."""
        from .problem import stencil_matrix

        return stencil_matrix(self.m, self.cx, self.cy, self.diag)


class GMG:
    """The hierarchy and the symmetric V-cycle preconditioner."""

    graph: GraphHierarchy | None
    chol: tuple[FloatArray, bool] | None
    lu: Any  # scipy's SuperLU factor, or None
    agg2d: IntArray | None
    coarse_mask: BoolArray
    reused_coarse: bool
    last: PackedLast | None

    def __init__(self, fine: Level, alpha: float = ALPHA, nu: int = NU, packed: bool = True,
                 reuse: GMG | None = None, max_lu: int | None = None, packed_last: bool = True,
                 hint: GraphHierarchy | None = None) -> None:
        """``reuse``: a previous hierarchy whose solve below the grid levels this one may take
        (:meth:`_reuse_coarse`), and whose packed fine and last levels' arrays it builds into
        (:meth:`_take_fine`: ``reuse`` then goes on in the natural layout); ``hint``: a previous
        hierarchy's graph levels whose elimination order a new factor may take
        (:class:`~hpfviz.field.gmg_graph.GraphHierarchy`)."""
        self.levels = [fine]
        while (n := np.count_nonzero(self.levels[-1].m)) > COARSEST and min(self.levels[-1].shape) > 2:
            lv = self.levels[-1]
            # stop the grid coarsening where 2x2 blocks would leak across walls (thin maze walls
            # at the coarse scale): a leaky coarse problem is a poor preconditioner (10x
            # iterations); below it the leak-free graph aggregation of gmg_graph takes over
            coarse, leaky = lv.coarsen_counted()
            if leaky > LEAK_TOL * n / 4:
                break
            self.levels.append(coarse)
        self.alpha = alpha
        self.nu = nu
        self._buffers: dict[Hashable, FloatArray] = {}
        self.reused_coarse = reuse is not None and self._reuse_coarse(reuse)
        if not self.reused_coarse:
            self._coarse_setup(MAX_COARSE_LU if max_lu is None else max_lu, hint)
        # the fine level in packed float32 byte-code form when its stencil allows (eq. 1 problems)
        self.fine: PackedFine | None = None
        if packed and len(self.levels) > 1:
            self.fine = PackedFine.build(fine.m, fine.cx, fine.cy, fine.dg, reuse=self._take_fine(reuse))
        # intermediate grid levels packed too (vectorised sweeps; the last keeps the natural form
        # its exact / graph solve reads)
        self.packed_levels: dict[int, PackedLevel] = {}
        if packed:
            self.packed_levels = {k: PackedLevel(self.levels[k]) for k in range(1, len(self.levels) - 1)}
        # the last grid level packed too when graph levels lie below it (same arithmetic: the
        # natural form is kept for the exact solves, which read it, and for general conductances)
        self.last = None
        if packed and packed_last and self.graph is not None and self.agg2d is not None and len(self.levels) > 1:
            lv = self.levels[-1]
            self.last = PackedLast.build(lv, self.agg2d, reuse=self._take_last(reuse))

    @staticmethod
    def _take_fine(old: GMG | None) -> PackedFine | None:
        """``old``'s packed fine level, whose arrays a new one takes over; ``old`` goes on with
        its natural fine level (the same operator and V-cycle, in the slower layout)."""
        if old is None or old.fine is None:
            return None
        fine, old.fine = old.fine, None
        return fine

    @staticmethod
    def _take_last(old: GMG | None) -> PackedLast | None:
        """``old``'s packed last level (as :meth:`_take_fine`: ``old`` keeps its natural one)."""
        if old is None or old.last is None:
            return None
        last, old.last = old.last, None
        return last

    def _coarse_setup(self, max_lu: int, hint: GraphHierarchy | None = None) -> None:
        """Below the last grid level: a dense Cholesky solve when it is small, a sparse LU up to
        ``max_lu`` unknowns, else the graph levels of :mod:`hpfviz.field.gmg_graph`
        (aggregates = connected parts of its 2x2 blocks)."""
        import scipy.linalg as sl

        last = self.levels[-1]
        self.graph = self.chol = self.lu = self.agg2d = None
        self.coarse_mask = last.m  # the unknowns the exact / graph solve was built for
        n = int(np.count_nonzero(last.m))
        if n == 0:
            return
        if n > max_lu:
            direct = first_graph_level(last.m, last.cx, last.cy, last.diag)
            if direct is not None:  # integer stencils: the same first graph level, without the sparse products
                Ac, cpos, self.agg2d, keys = direct
                self.graph = GraphHierarchy(Ac, cpos, self.alpha, self.nu, keys=keys, hint=hint)
                return
        A, idx = last.matrix()
        A = A.tocsr()
        if n <= DENSE_MAX:
            self.chol = sl.cho_factor(A.toarray(), lower=True, check_finite=False)
            return
        if n <= max_lu:  # exact: the fewest iterations (graph levels cost ~3 more here)
            from .solvers import spd_lu

            self.lu = spd_lu(A.tocsc())
            return
        jj, ii = np.nonzero(last.m)  # row-major, the order of idx
        agg, cpos = aggregate(A, np.stack([jj, ii], axis=1))
        P = sp.csr_matrix((np.ones(n), (np.arange(n), agg)), shape=(n, int(agg.max()) + 1))
        self.graph = GraphHierarchy((P.T @ A @ P).tocsr(), cpos, self.alpha, self.nu)
        agg2d = np.full(last.shape, -1, dtype=np.int64)
        agg2d[last.m] = agg
        self.agg2d = agg2d

    def _reuse_coarse(self, old: GMG) -> bool:
        """Take ``old``'s solve below the grid levels (its factor or graph levels) when this
        hierarchy has as many grid levels of the same shapes and its last level differs from the
        mask that solve was built for in at most ``STALE_CHANGE`` of the cells.  The V-cycle stays
        a symmetric positive definite preconditioner (the fine level's smoothing is definite, and
        the coarse correction is still ``P C P^T`` with ``C`` positive semi-definite), so CG still
        converges to the tolerance; only the convergence rate can suffer, which the caller
        watches (:class:`HierarchyCache`).  Unknowns the old solve does not know get no coarse
        correction; cells that left the mask carry a zero residual."""
        if len(self.levels) < 2:  # one level: its exact solve is the whole preconditioner, never stale
            return False
        if len(old.levels) != len(self.levels) or old.alpha != self.alpha or old.nu != self.nu:
            return False
        if any(a.shape != b.shape for a, b in zip(old.levels, self.levels, strict=True)):
            return False
        last = self.levels[-1]
        if np.count_nonzero(old.coarse_mask != last.m) > STALE_CHANGE * last.m.size:
            return False
        self.graph, self.chol, self.lu, self.agg2d = old.graph, old.chol, old.lu, old.agg2d
        self.coarse_mask = old.coarse_mask
        self._buffers = old._buffers  # same shapes: the work arrays carry over
        return True

    @property
    def sizes(self) -> list[int]:
        """Unknowns per level: grid levels, then graph levels."""
        return [int(lv.m.sum()) for lv in self.levels] + (self.graph.sizes if self.graph is not None else [])

    def _buffer(self, key: Hashable, shape: tuple[int, ...]) -> FloatArray:
        """A zeroed work array of ``shape``, allocated once per key (no fresh pages per cycle)."""
        buf = self._buffers.get(key)
        if buf is None:
            buf = self._buffers[key] = np.zeros(shape)
        else:
            buf.fill(0.0)
        return buf

    def vcycle(self, b: FloatArray, k: int = 0) -> FloatArray:
        """One symmetric V-cycle for the right-hand side ``b (ny, nx)`` -> padded correction."""
        pl = self.packed_levels.get(k)
        if pl is not None:
            return pl.vcycle(self, k, b)
        lv = self.levels[k]
        ny, nx = lv.shape
        vp = self._buffer(("vp", k), (ny + 2, nx + 2))  # reused: each result is consumed before the next cycle
        last = k == len(self.levels) - 1
        if last and self.last is not None:  # natural entry to the packed last level
            assert self.graph is not None
            pack(b, self.last.B)
            unpack(self.last.cycle(self.graph, self.alpha, self.nu), vp[1:-1, 1:-1])
            return vp
        if last and self.graph is None:
            cm = self.coarse_mask  # the last level's mask, or the one a reused factor was built for
            if self.lu is not None:
                vp[1:-1, 1:-1][cm] = self.lu.solve(b[cm])
            elif self.chol is not None:
                import scipy.linalg as sl

                vp[1:-1, 1:-1][cm] = sl.cho_solve(self.chol, b[cm], check_finite=False)
            return vp
        for _ in range(self.nu):
            _rb_sweep(vp, b, lv.cx32, lv.cy32, lv.invd32, 0)
        if last:
            graph, agg2d = self.graph, self.agg2d
            assert graph is not None and agg2d is not None  # the last level's exact solve returned above
            rc = graph.rhs()
            _residual_to_graph(vp, b, lv.cx, lv.cy, lv.diag, agg2d, rc)
            _prolong_from_graph(vp, graph.cycle(rc), agg2d, self.alpha)
        else:
            rc = self._buffer(("rc", k), self.levels[k + 1].shape)
            _residual_restrict(vp, b, lv.cx, lv.cy, lv.diag, rc)
            ep = self.vcycle(rc, k + 1)
            _prolong_add(vp, ep, lv.m, self.alpha)
        for _ in range(self.nu):
            _rb_sweep(vp, b, lv.cx32, lv.cy32, lv.invd32, 1)
        return vp

    def apply(self, vp: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """A v (unpadded) for a padded ``vp``."""
        lv = self.levels[0]
        out = np.empty(lv.shape) if out is None else out
        _apply(vp, out, lv.cx, lv.cy, lv.diag)
        return out


def pcg(
    gmg: GMG, b: FloatArray, x0: FloatArray | None, tol: float, maxiter: int = 500, progress: Progress | None = None
) -> tuple[FloatArray, int, float]:
    """Preconditioned CG on the fine stencil; returns ``(x (ny, nx), iterations, relative
    residual)``.  ``x0`` the initial guess (off the mask ignored, non-finite values as
    ``np.nan_to_num`` has them).  The vector updates are fused compiled loops (one pass each)."""
    if gmg.fine is not None:
        return pcg_packed(gmg, gmg.fine, b, x0, tol, maxiter=maxiter, progress=progress)
    m = gmg.levels[0].m
    b = np.ascontiguousarray(np.where(m, b, 0.0))
    xp = np.zeros((b.shape[0] + 2, b.shape[1] + 2))
    if x0 is not None:
        xp[1:-1, 1:-1] = np.nan_to_num(np.where(m, x0, 0.0))
    nb = float(np.sqrt(np.vdot(b, b))) or 1.0
    r = b - gmg.apply(xp)

    def apply_dot(pp: FloatArray, q: FloatArray) -> float:
        gmg.apply(pp, q)
        return _dot_pad(q, pp)

    ops = CGOps(precond=gmg.vcycle, first_p=np.copy, dot=_dot_pad, apply_dot=apply_dot,
                update_xr=_update_xr, update_p=_update_p)
    it, _ = cg_iterate(ops, xp, r, np.empty_like(b), float(np.sqrt(np.vdot(r, r))) / nb, nb, tol, maxiter, progress)
    rt = b - gmg.apply(xp)  # true residual (the recurrence drifts slightly)
    return xp[1:-1, 1:-1].copy(), it, float(np.sqrt(np.vdot(rt, rt))) / nb


class HierarchyCache:
    """A hierarchy kept from one solve to the next, for a caller whose masks change a few cells
    at a time (:class:`hpfviz.field.replan.Replanner`).

    Every solve rebuilds the fine level and the grid levels (exact for the new mask, and cheap:
    compiled block sums, the packed levels and CG vectors written into the previous hierarchy's
    arrays, :mod:`hpfviz.field.gmg_setup`), and takes the previous hierarchy's solve below them -- the sparse LU
    or dense Cholesky factor, or the graph levels, the costly part of a setup -- while
    :meth:`GMG._reuse_coarse` allows it.  After a solve that needed ``STALE_EXTRA`` iterations
    more than the last solve with a freshly built coarse solve, the next one builds afresh."""

    def __init__(self) -> None:
        self.gmg: GMG | None = None
        self.hint: GraphHierarchy | None = None  # the last solve's graph levels (their elimination order)
        self.fresh_iterations = 0  # CG iterations of the last solve whose coarse solve was new
        self.built = 0  # solves that built their coarse solve
        self.reused = 0  # solves that reused one

    def take(self) -> GMG | None:
        """The hierarchy the next solve may reuse (None: build afresh)."""
        return self.gmg

    def record(self, gm: GMG, iterations: int) -> None:
        """Note the solve ``gm`` just finished in ``iterations``."""
        self.hint = gm.graph if gm.graph is not None else self.hint
        if gm.reused_coarse:
            self.reused += 1
            self.gmg = None if iterations > self.fresh_iterations + STALE_EXTRA else gm
        else:
            self.built += 1
            self.fresh_iterations = iterations
            self.gmg = gm


@jit
def _assemble(x: FloatArray, domain: BoolArray, fixed: BoolArray, values: FloatArray, V: FloatArray) -> None:
    """``V`` = the fixed values on the fixed cells, ``x`` on the other domain cells, NaN elsewhere."""
    ny, nx = domain.shape
    for j in range(ny):
        for i in range(nx):
            V[j, i] = (values[j, i] if fixed[j, i] else x[j, i]) if domain[j, i] else np.nan


def solve_gmg_problem(
    prob: Problem, x0_grid: FloatArray | None = None, tol: float = 1e-10, progress: Progress | None = None,
    cache: HierarchyCache | None = None, maxiter: int = 500,
) -> tuple[FloatArray, SolveExtra]:
    """Solve a :class:`~hpfviz.field.problem.Problem` by GMG-PCG on its stencil; ``cache`` keeps
    the hierarchy for the next solve (:class:`HierarchyCache`); at most ``maxiter`` CG iterations.
    Returns ``(V (ny, nx) with NaN off the domain, dict(iterations, setup_s, residual))``."""
    t0 = time.perf_counter()
    u, cx, cy, dg, rhs = prob.stencil()
    gm = GMG(Level(u, cx, cy, dg), reuse=None if cache is None else cache.take(),
             hint=None if cache is None else cache.hint)
    setup = time.perf_counter() - t0
    V = np.empty(u.shape)
    domain, fixed = np.ascontiguousarray(prob.domain), np.ascontiguousarray(prob.fixed)
    values = np.ascontiguousarray(prob.values, dtype=float)
    if gm.fine is not None:  # assembled from the packed solution, no natural copy
        X, it, res = pcg_packed_raw(gm, gm.fine, rhs, x0_grid, tol, maxiter=maxiter, progress=progress)
        assemble_packed(X, domain, fixed, values, V)
    else:
        x, it, res = pcg(gm, np.ascontiguousarray(rhs), x0_grid, tol, maxiter=maxiter, progress=progress)
        _assemble(x, domain, fixed, values, V)
    if cache is not None:
        cache.record(gm, it)
    return V, SolveExtra(iterations=it, setup_s=setup, residual=res, levels=len(gm.levels),
                         reused=gm.reused_coarse)



def warm_up_coarse() -> None:
    """Load the kernels of a packed last level over one graph level solved by its factor, and of
    a rebuild in a previous order (:mod:`hpfviz.field.gmg_ldl`), which the engine's small
    warm-up solves do not reach: squares of 90 x 90 and 180 x 180 (their last grid level 45 x 45,
    about 530 aggregates, below the fine level or below a packed level), solved, then rebuilt
    with the first build as the hint (and warm-started: the packed CG's start from a guess)."""
    for n in (90, 180):
        m = np.ones((n, n), dtype=bool)
        cx, cy = np.ones((n, n + 1)), np.ones((n + 1, n))
        cx[:, [0, n]] = 0.0
        cy[[0, n], :] = 0.0
        dg = np.zeros((n, n))
        dg[0, 0] = 1.0
        b = np.zeros((n, n))
        b[0, 0] = 1.0
        gm = GMG(Level(m, cx, cy, dg), max_lu=0)
        pcg(gm, b, None, 1e-3, maxiter=2)
        pcg(GMG(Level(m, cx, cy, dg), max_lu=0, hint=gm.graph), b, b, 1e-3, maxiter=2)  # a warm start too


WARM_UPS.append(warm_up_coarse)

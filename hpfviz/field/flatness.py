"""Exponential flatness remedy: nested re-solves of the potential *relative to a reference*.

The problem (docs/field.md).  In a dead end or a long side corridor of width w the harmonic
potential approaches a constant like exp(-pi d / w): 40 widths in, the variation is ~1e-55 of
the potential's range, far below double precision (1e-16).  The computed V is then constant
to the last bit, |grad V| is 0 or round-off noise, and a controller has no usable direction.

The remedy used here ("store the potential relative to a reference", applied recursively;
an exact domain-decomposition identity, not an approximation):

1. After the global solve, mark the cells whose face differences are all below
   ``THETA * scale`` (not resolved to a safe relative accuracy).  Call their 4-connected set D.
2. The true V restricted to D solves the *same* discrete Laplace problem on D with Dirichlet
   data on the ring of resolved cells around it (plus the original walls).  Subtracting a
   constant reference ``ref`` (the mean of that ring; the wall value 1 for Dirichlet walls,
   so wall data stays exactly 0) leaves a problem whose data delta = V - ref is O(THETA)
   and *representable*: solving it in floating point resolves delta to relative accuracy
   eps, i.e. ~1e-6 x 1e-16 of the original scale.
3. Recurse on the cells of D still unresolved relative to delta's scale, until every cell is
   resolved (or the data are exactly constant: a truly flat, e.g. symmetric, region).

Gradients are differences, so the reference cancels: the face fluxes assembled from the levels
are those of the *true* harmonic V, with their physical magnitude (e.g. 1e-55 /m; doubles
reach 1e-308), and ``Field.potential`` stays the plain V.  Each level shrinks D by ~THETA in
field scale, so 40 widths need ~10 levels of ever smaller sparse solves.

Why this and not a log-space solve (Wray et al. 2016, v = ln(1 - u)): the log transform needs a
quantity that decays to a fixed boundary value (Connolly's Dirichlet walls at 1).  In the
paper's Neumann setting (eq. 1) walls are insulating and the dead-end potential tends to an
unknown interior constant with sign-changing exponentially small modes, which a logarithm
cannot resolve; the relative re-solve treats both boundary settings, and NAHPF conductances,
with one exact mechanism and keeps the Neumann streamlines (no switch to another field).

Cost (docs/solvers.md, "Re-planning on a changing mask").  A source near the goal leaves most of
the domain flat below THETA, so the first nested region can hold most of the grid; the other
regions are small slits and pockets, many of them the same from one re-solve to the next.  With
``method="auto"`` a sub-problem of at least ``GMG_MIN`` unknowns is solved by geometric
multigrid from the enclosing level's values, aiming at a relative residual of ``GMG_TOL`` (the
direct LU takes over if it stops short of ``SUB_TOL``), a smaller one by the sparse LU; a
:class:`RemedyCache` keeps the LU factors of small sub-problems by geometry, so a repeated
sub-problem costs one triangular solve (the same factor: bit for bit the same solution, so the
remedy's result never depends on what the cache holds).  ``method="direct"`` solves every
sub-problem by its own LU.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ._jit import jit
from ._types import BoolArray, FloatArray
from .gmg import solve_gmg_problem
from .grid import Grid
from .linear import solve_problem
from .problem import Problem
from .sampling import face_flux
from .solvers import spd_lu

THETA = 1e-6
"""Relative face difference below which a cell is re-solved at the next level."""

MAX_LEVELS = 80
ESCAPE_FRACTION = 1e-3
"""Escape flow of an exactly flat region, relative to the flux just outside it (``_escape_flow``)."""
SUB_TOL = 1e-13
"""Relative residual a nested solve must reach (the direct LU's is ~1e-15)."""
GMG_TOL = 1e-14
"""Relative residual the multigrid aims at: the deeper levels inherit a level's error amplified
by up to 1 / THETA, and a closer solve costs about one CG iteration from the warm start."""
GMG_MAXITER = 40
"""CG iterations after which a nested multigrid solve gives way to the direct LU (round-off can
hold the residual above ``GMG_TOL``; ``SUB_TOL`` is reached in about 15 from a zero guess)."""
GMG_MIN = 6000
"""Unknowns from which ``method="auto"`` solves a sub-problem by multigrid (below: sparse LU)."""
CACHE_MAX = 2000
"""Largest sub-problem (unknowns) whose LU factor a :class:`RemedyCache` keeps (the repeated
sub-problems of a sensed run are slits and pockets; a larger factor costs more memory than it
saves)."""


class RemedyCache:
    """LU factors of nested sub-problems kept from one field to the next (a
    :class:`~hpfviz.field.replan.Replanner`'s re-solves), keyed by the sub-problem's geometry
    (domain, fixed cells, conductances, wall conductance): the matrix depends on nothing else, so
    a hit solves with the very factor a fresh LU would compute.  Factors of at most ``CACHE_MAX``
    unknowns are kept, together at most ``max_nnz`` nonzeros of L and U (about 12 bytes each), the
    least recently used dropped first."""

    def __init__(self, max_nnz: int = 3_000_000) -> None:
        self.max_nnz = max_nnz
        self.factors: dict[tuple[Any, ...], Any] = {}
        self.nnz = 0  # nonzeros of the kept factors
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(sub: Problem) -> tuple[Any, ...]:
        return (sub.domain.shape, float(sub.wall_c), np.packbits(sub.domain).tobytes(),
                np.packbits(sub.fixed).tobytes(), np.ascontiguousarray(sub.cx).tobytes(),
                np.ascontiguousarray(sub.cy).tobytes())

    def factor(self, sub: Problem, n_unknown: int) -> Any:
        """The SuperLU factor of ``sub``'s matrix (:func:`hpfviz.field.solvers.spd_lu`) of
        ``n_unknown`` unknowns, kept when it is small."""
        if n_unknown > CACHE_MAX:
            return spd_lu(sub.system()[0])
        k = self.key(sub)
        lu = self.factors.pop(k, None)
        if lu is not None:
            self.hits += 1
            self.factors[k] = lu  # now the most recently used
            return lu
        self.misses += 1
        lu = spd_lu(sub.system()[0])
        self.factors[k] = lu
        self.nnz += _nnz(lu)
        while self.nnz > self.max_nnz and len(self.factors) > 1:
            self.nnz -= _nnz(self.factors.pop(next(iter(self.factors))))
        return lu


def _nnz(lu: Any) -> int:
    return int(lu.L.nnz + lu.U.nnz)


def _solve_sub(sub: Problem, n_unknown: int, scale: float, guess: FloatArray, method: str,
               cache: RemedyCache | None) -> FloatArray:
    """``sub``'s solution ``(ny, nx)`` (NaN off its domain) by ``method`` (see the module doc);
    ``scale`` the magnitude of its data, ``guess (ny, nx)`` the enclosing level's values less the
    reference (the multigrid's initial guess: their error is that level's, a small fraction of
    ``scale``)."""
    if method == "auto" and n_unknown >= GMG_MIN:
        # the multigrid's smoother runs in float32, whose range (1e-38) the deep levels' data
        # leave: solve for the data times a power of two near 1 / scale (exact in both directions)
        p2 = 2.0 ** -math.frexp(scale)[1]
        unit = replace(sub, values=sub.values * p2, wall_value=sub.wall_value * p2)
        x0 = np.where(unit.unknown, guess * p2, 0.0)
        delta, extra = solve_gmg_problem(unit, x0, tol=GMG_TOL, maxiter=GMG_MAXITER)
        if extra["residual"] <= SUB_TOL:
            return delta / p2
        method = "direct"
    if method == "auto" and n_unknown > 0:
        lu = cache.factor(sub, n_unknown) if cache is not None else spd_lu(sub.system()[0])
        u, _, _, _, rhs = sub.stencil()
        return sub.assemble(lu.solve(rhs[u]))
    method = "direct" if method == "auto" else method
    delta, _ = solve_problem(sub, method=method if n_unknown < 200_000 else "amg", tol=SUB_TOL)
    return delta


def resolved_cells(
    W: FloatArray, region: BoolArray, cx: FloatArray, cy: FloatArray, wall_c: float, wall_value: float, scale: float
) -> BoolArray:
    """Cells of ``region`` with a face difference ``>= THETA * scale`` (bool (ny, nx)): the
    differences of :func:`hpfviz.field.sampling.face_differences`, in one compiled pass."""
    ok = np.zeros(region.shape, dtype=bool)
    # contiguous copies of box slices too: one compiled signature for every call
    _resolved_kernel(np.ascontiguousarray(W, dtype=float), np.ascontiguousarray(region),
                     np.ascontiguousarray(cx, dtype=float), np.ascontiguousarray(cy, dtype=float), float(wall_c),
                     float(wall_value), THETA * scale, ok)
    return ok


def unresolved_cells(
    W: FloatArray, region: BoolArray, cx: FloatArray, cy: FloatArray, wall_c: float, wall_value: float, scale: float,
    fixed: BoolArray,
) -> BoolArray:
    """The cells a level re-solves (bool (ny, nx)): cells of ``region``, not ``fixed``, whose face
    differences all lie below ``THETA * scale`` (:func:`resolved_cells`)."""
    out: BoolArray = region & ~resolved_cells(W, region, cx, cy, wall_c, wall_value, scale) & ~fixed
    return out


@jit
def _resolved_kernel(W: FloatArray, region: BoolArray, cx: FloatArray, cy: FloatArray, wall_c: float,
                     wall_value: float, threshold: float, ok: BoolArray) -> None:
    """``ok[j, i]``: cell (j, i) of ``region`` has a face whose conductance-weighted difference
    (the wall's ghost value ``wall_value`` at conductance ``wall_c`` across a face to a cell off
    ``region`` or off the grid; Neumann walls 0) reaches ``threshold`` in magnitude."""
    ny, nx = region.shape
    for j in range(ny):
        for i in range(nx):
            if not region[j, i]:
                continue
            v = W[j, i]
            s = 0.0
            for f in range(4):
                if f == 0:
                    jn, i_n, inside, c = j, i - 1, i > 0, cx[j, i]
                elif f == 1:
                    jn, i_n, inside, c = j, i + 1, i < nx - 1, cx[j, i + 1]
                elif f == 2:
                    jn, i_n, inside, c = j - 1, i, j > 0, cy[j, i]
                else:
                    jn, i_n, inside, c = j + 1, i, j < ny - 1, cy[j + 1, i]
                if inside and region[jn, i_n]:
                    d = abs(c * (v - W[jn, i_n]))
                elif wall_c != 0.0:
                    d = abs(wall_c * (wall_value - v))
                elif inside:
                    d = abs(c * v)  # a neighbour off the region counts as 0 (its face is no wall)
                else:
                    d = 0.0
                s = max(s, d)
            ok[j, i] = s >= threshold


def _ring(D: BoolArray, domain: BoolArray) -> BoolArray:
    """Domain cells outside ``D`` that share a face with it."""
    nb = np.zeros_like(D)
    nb[1:, :] |= D[:-1, :]
    nb[:-1, :] |= D[1:, :]
    nb[:, 1:] |= D[:, :-1]
    nb[:, :-1] |= D[:, 1:]
    return nb & domain & ~D


def relative_faces(
    prob: Problem, V: FloatArray, Fx: FloatArray, Fy: FloatArray, *, method: str = "direct",
    cache: RemedyCache | None = None,
) -> tuple[FloatArray, FloatArray, int]:
    """Remedied face fluxes ``(Fx (ny, nx+1), Fy (ny+1, nx))`` [1/m] and the deepest nesting
    level used.

    ``prob`` the solved problem, ``V (ny, nx)`` its solution, ``Fx``/``Fy`` its raw face fluxes
    (:func:`hpfviz.field.sampling.face_flux`).  Faces of resolved cells keep their value; every
    face touching an unresolved cell takes the value of the nested solve that resolves it.
    Each 4-connected unresolved component gets its own reference and scale (a stack of
    sub-problems, each solved exactly and independently).  ``method`` 'direct' (every
    sub-problem by its own sparse LU) or 'auto' (multigrid for large ones, a ``cache`` of LU
    factors for small ones: the module doc)."""
    Fx, Fy, deepest, _, _ = remedy(prob, V, Fx, Fy, method=method, cache=cache, scales=False)
    return Fx, Fy, deepest


def remedy(
    prob: Problem, V: FloatArray, Fx: FloatArray, Fy: FloatArray, *, method: str = "direct",
    cache: RemedyCache | None = None, scales: bool = True,
) -> tuple[FloatArray, FloatArray, int, FloatArray | None, FloatArray | None]:
    """:func:`relative_faces` plus, with ``scales``, the scale of the level each face was taken
    from: ``(Fx, Fy, deepest, Sx (ny, nx+1), Sy (ny+1, nx))`` (1 for the faces of the global
    solve; a level's scale is the largest magnitude, Dirichlet, or the range, Neumann, of its
    data; None without ``scales``)."""
    from scipy import ndimage

    assert prob.grid is not None, "the flatness remedy works on a problem of a grid"
    h = prob.grid.resolution
    Fx, Fy = Fx.copy(), Fy.copy()
    Sx, Sy = (np.ones(Fx.shape), np.ones(Fy.shape)) if scales else (None, None)
    W0 = np.where(prob.domain, V, 0.0)
    # stack items: (y0, x0, W, region, wall_value, fixed, scale, level); arrays cropped to a box
    stack = [(0, 0, W0, prob.domain, prob.wall_value, prob.fixed & prob.domain, 1.0, 0)]
    deepest = 0
    while stack:
        oy, ox, W, region, wall_value, fixed_all, scale, level = stack.pop()
        if level >= MAX_LEVELS:
            continue
        by, bx = region.shape
        cx = prob.cx[oy : oy + by, ox : ox + bx + 1]
        cy = prob.cy[oy : oy + by + 1, ox : ox + bx]
        Dall = unresolved_cells(W, region, cx, cy, prob.wall_c, wall_value, scale, fixed_all)
        if not Dall.any():
            continue
        labels, _ = ndimage.label(Dall)
        for k, sl in enumerate(ndimage.find_objects(labels), start=1):
            # the component's bounding box plus its ring of neighbours
            y0, y1 = max(sl[0].start - 1, 0), min(sl[0].stop + 1, by)
            x0, x1 = max(sl[1].start - 1, 0), min(sl[1].stop + 1, bx)
            box = (slice(y0, y1), slice(x0, x1))
            D = labels[box] == k
            reg = region[box]
            ring = _ring(D, reg)
            if not ring.any():
                continue
            Wb = W[box]
            ref = wall_value if prob.wall_c else float(np.mean(Wb[ring]))
            data = Wb[ring] - ref
            new_scale = float(np.max(np.abs(data))) if prob.wall_c else float(np.max(data) - np.min(data))
            if not new_scale > 0:  # exactly constant data: V is exactly constant in D, no flux
                _escape_flow(Fx, Fy, D, ring, oy + y0, ox + x0)
                if Sx is not None and Sy is not None:
                    Sx[oy + y0 : oy + y1, ox + x0 : ox + x1 + 1][_touching(D, 0)] = scale
                    Sy[oy + y0 : oy + y1 + 1, ox + x0 : ox + x1][_touching(D, 1)] = scale
                continue
            sub_dom = D | ring
            fixed = ring | (D & fixed_all[box])
            values = np.where(fixed, Wb - ref, 0.0)
            scx = cx[y0:y1, x0 : x1 + 1] * _faces(sub_dom, 0)
            scy = cy[y0 : y1 + 1, x0:x1] * _faces(sub_dom, 1)
            sub = Problem(
                grid=Grid(nx=x1 - x0, ny=y1 - y0, resolution=h), domain=sub_dom, fixed=fixed, values=values,
                cx=scx, cy=scy, wall_c=prob.wall_c, wall_value=wall_value - ref,
            )
            # Faces from ring cells to domain cells outside D | ring count as walls here; they
            # touch no cell of D, whose faces alone are taken from this level.  A box edge that
            # is not the grid edge only ever touches ring or non-domain cells.
            n_d = int(np.count_nonzero(D))  # D holds no fixed cell: its cells are the unknowns
            delta = _solve_sub(sub, n_d, new_scale, Wb - ref, method, cache)
            delta = np.where(sub_dom, delta, 0.0)
            fxd, fyd = face_flux(delta, sub_dom, scx, scy, h, sub.wall_c, sub.wall_value)
            mx, my = _touching(D, 0), _touching(D, 1)
            gy0, gx0 = oy + y0, ox + x0
            Fx[gy0 : gy0 + (y1 - y0), gx0 : gx0 + (x1 - x0) + 1][mx] = fxd[mx]
            Fy[gy0 : gy0 + (y1 - y0) + 1, gx0 : gx0 + (x1 - x0)][my] = fyd[my]
            if Sx is not None and Sy is not None:
                Sx[gy0 : gy0 + (y1 - y0), gx0 : gx0 + (x1 - x0) + 1][mx] = new_scale
                Sy[gy0 : gy0 + (y1 - y0) + 1, gx0 : gx0 + (x1 - x0)][my] = new_scale
            deepest = max(deepest, level + 1)
            stack.append((gy0, gx0, delta, sub_dom, sub.wall_value, fixed, new_scale, level + 1))
    return Fx, Fy, deepest, Sx, Sy


def _touching(D: BoolArray, axis: int) -> BoolArray:
    """Faces touching a cell of ``D``: x faces ``(ny, nx+1)`` (axis 0) or y faces ``(ny+1, nx)``."""
    ny, nx = D.shape
    if axis == 0:
        m = np.zeros((ny, nx + 1), dtype=bool)
        m[:, 1:] |= D
        m[:, :-1] |= D
    else:
        m = np.zeros((ny + 1, nx), dtype=bool)
        m[1:, :] |= D
        m[:-1, :] |= D
    return m


@jit
def _ring_distance(D: BoolArray, ring: BoolArray, dist: FloatArray) -> None:
    """Breadth-first 4-connected distance [cells] from ``ring`` (0) through ``D``; ``dist`` holds
    inf on entry and keeps it where ``D`` is not reached."""
    ny, nx = D.shape
    queue = np.empty(ny * nx, dtype=np.int64)
    head = tail = 0
    for j in range(ny):
        for i in range(nx):
            if ring[j, i]:
                dist[j, i] = 0.0
                queue[tail] = j * nx + i
                tail += 1
    while head < tail:
        c = queue[head]
        head += 1
        j, i = c // nx, c % nx
        for dj, di in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            jj, ii = j + dj, i + di
            if 0 <= jj < ny and 0 <= ii < nx and D[jj, ii] and dist[jj, ii] == np.inf:
                dist[jj, ii] = dist[j, i] + 1.0
                queue[tail] = jj * nx + ii
                tail += 1


def _escape_flow(Fx: FloatArray, Fy: FloatArray, D: BoolArray, ring: BoolArray, gy0: int, gx0: int) -> None:
    """Faces of an exactly flat region ``D`` (a box at ``(gy0, gx0)`` of the global face arrays,
    ``ring`` its resolved neighbours): a one-cell-wide dead end, or any region whose boundary data
    are exactly constant, has V exactly constant and zero flux, so nothing leads out of it.  Its
    faces get a flow toward the ring instead, down the 4-connected distance to it, with
    ``ESCAPE_FRACTION`` of the largest flux on the ring's faces (walls stay 0): the guidance
    leaves the region the shortest way and then follows the field, and the flow past the
    region's mouth changes by at most that fraction."""
    assert Fx.flags.c_contiguous and Fy.flags.c_contiguous, "the face arrays are written in place"
    _escape_kernel(Fx, Fy, int(gy0), int(gx0), np.ascontiguousarray(D), np.ascontiguousarray(ring), ESCAPE_FRACTION)


@jit
def _escape_kernel(Fx: FloatArray, Fy: FloatArray, gy0: int, gx0: int, D: BoolArray, ring: BoolArray,
                   fraction: float) -> None:
    """:func:`_escape_flow` in place on the global face arrays (contiguous: one compiled signature),
    ``D`` and ``ring`` a box at ``(gy0, gx0)``."""
    by, bx = D.shape
    big = 0.0
    for j in range(by):
        for i in range(bx):
            if ring[j, i]:
                y, x = gy0 + j, gx0 + i
                big = max(big, abs(Fx[y, x + 1]), abs(Fx[y, x]), abs(Fy[y + 1, x]), abs(Fy[y, x]))
    m = fraction * big
    if m == 0.0:
        return
    dist = np.full((by, bx), np.inf)
    _ring_distance(D, ring, dist)
    # a face between two cells of D | ring, one of them in D, flows toward the cell nearer the
    # ring (+m along the axis); equal distances, or two cells the search did not reach, give 0
    for j in range(by):
        for i in range(1, bx):
            if (D[j, i] or D[j, i - 1]) and (D[j, i] or ring[j, i]) and (D[j, i - 1] or ring[j, i - 1]):
                d = dist[j, i - 1] - dist[j, i]
                Fx[gy0 + j, gx0 + i] = m if d > 0 else (-m if d < 0 else 0.0)
    for j in range(1, by):
        for i in range(bx):
            if (D[j, i] or D[j - 1, i]) and (D[j, i] or ring[j, i]) and (D[j - 1, i] or ring[j - 1, i]):
                d = dist[j - 1, i] - dist[j, i]
                Fy[gy0 + j, gx0 + i] = m if d > 0 else (-m if d < 0 else 0.0)


def _faces(mask: BoolArray, axis: int) -> FloatArray:
    ny, nx = mask.shape
    if axis == 0:
        f = np.zeros((ny, nx + 1))
        f[:, 1:-1] = mask[:, 1:] & mask[:, :-1]
    else:
        f = np.zeros((ny + 1, nx))
        f[1:-1, :] = mask[1:, :] & mask[:-1, :]
    return f

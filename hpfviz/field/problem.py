"""Boundary settings -> a sparse linear system (cell-centred 5-point finite volumes).

numpy/scipy and compiled passes (the flood fill of the domain, the unit faces, the grid form).
The unknowns are the *domain* cells (free cells 4-connected to the goal) that are not held at
a fixed value.  Every face between two domain cells carries a
conductance ``c`` (1 for the isotropic Laplacian, eq. 1; direction dependent for NAHPF,
:mod:`hpfviz.field.nahpf`).  A face between a domain cell and a blocked cell or the outside
of the world is

* ``neumann`` (paper eq. 1): insulating, conductance 0 (zero normal flux);
* ``dirichlet`` (Connolly): a ghost cell at the wall held at V = 1, conductance 1 (the wall
  value sits one cell spacing away, at the blocked cell centre).

Face arrays: ``cx (ny, nx+1)``: ``cx[iy, ix]`` is the face between cells ``(iy, ix-1)`` and
``(iy, ix)`` (column 0 and nx are the outer walls); ``cy (ny+1, nx)`` likewise in y.
The discrete equation at an unknown cell i is ``sum_f c_f (V_i - V_nb(f)) = 0`` — a weighted
average, hence the discrete maximum principle.  The matrix is a symmetric M-matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from ._jit import jit
from ._types import BoolArray, FloatArray, IntArray, PointLike
from .grid import Grid, disk_cells

U8Array = npt.NDArray[np.uint8]

WALL_VALUE = 1.0
"""Dirichlet value of blocked cells and of the outside of the world (Connolly)."""


@jit
def _flood(state: U8Array, seeds: BoolArray, out: BoolArray) -> None:
    """Mark in ``out`` (all False on entry) the cells 4-connected to a seed through cells of
    ``state`` 1 (the free cells, a copy: the fill sets each cell it reaches to 0), by a scanline
    fill: each popped cell fills its whole open run of the row, which pushes one cell per open
    run it touches in the rows above and below."""
    ny, nx = state.shape
    # a filled run pushes at most one cell per run of each neighbouring row segment it spans,
    # and the runs of one row are disjoint: at most 2 ny nx pushes beyond the seeds
    stack = np.empty(3 * ny * nx, dtype=np.int32)
    top = 0
    for j in range(ny):
        for i in range(nx):
            if seeds[j, i] and state[j, i]:
                stack[top] = j * nx + i
                top += 1
    while top > 0:
        top -= 1
        j = stack[top] // nx
        i = stack[top] - j * nx
        if not state[j, i]:
            continue
        lo = i
        while lo > 0 and state[j, lo - 1]:
            lo -= 1
        hi = i
        while hi < nx - 1 and state[j, hi + 1]:
            hi += 1
        for k in range(lo, hi + 1):
            state[j, k] = 0
            out[j, k] = True
        for jn in (j - 1, j + 1):
            if jn < 0 or jn >= ny:
                continue
            k = lo
            while k <= hi:
                if state[jn, k]:
                    stack[top] = jn * nx + k
                    top += 1
                    while k <= hi and state[jn, k]:
                        k += 1
                else:
                    k += 1


def reachable(free: BoolArray, seeds: BoolArray) -> BoolArray:
    """Cells of ``free (ny, nx)`` 4-connected to any cell of ``seeds (ny, nx)`` (bool): one
    compiled flood fill from the free seeds (the union of the 4-connected components of ``free``
    that hold a seed)."""
    state = np.array(free, dtype=np.bool_, order="C").view(np.uint8)
    out = np.zeros(state.shape, dtype=np.bool_)
    _flood(state, np.ascontiguousarray(seeds, dtype=np.bool_), out)
    return out


@jit
def _unit_faces(domain: BoolArray, cx: FloatArray, cy: FloatArray) -> None:
    """``cx (ny, nx+1)``, ``cy (ny+1, nx)`` = 1 on the faces between two ``domain`` cells, 0 on
    the others: the float form of :func:`interior_faces`, every entry written in one pass."""
    ny, nx = domain.shape
    for j in range(ny):
        cx[j, 0] = cx[j, nx] = 0.0
        for i in range(1, nx):
            cx[j, i] = 1.0 if domain[j, i] and domain[j, i - 1] else 0.0
    for i in range(nx):
        cy[0, i] = cy[ny, i] = 0.0
    for j in range(1, ny):
        for i in range(nx):
            cy[j, i] = 1.0 if domain[j, i] and domain[j - 1, i] else 0.0


def interior_faces(domain: BoolArray) -> tuple[BoolArray, BoolArray]:
    """Masks of faces between two domain cells: ``fx (ny, nx+1)``, ``fy (ny+1, nx)``."""
    ny, nx = domain.shape
    fx = np.zeros((ny, nx + 1), dtype=bool)
    fy = np.zeros((ny + 1, nx), dtype=bool)
    fx[:, 1:-1] = domain[:, 1:] & domain[:, :-1]
    fy[1:-1, :] = domain[1:, :] & domain[:-1, :]
    return fx, fy


@jit
def _stencil_kernel(domain: BoolArray, fixed: BoolArray, values: FloatArray, cx: FloatArray, cy: FloatArray,
                    wall_c: float, wall_value: float, u: BoolArray, cxu: FloatArray, cyu: FloatArray, dg: FloatArray,
                    rhs: FloatArray) -> None:
    """:meth:`Problem.stencil` in compiled passes that write every entry of the outputs (they may
    start uninitialised): the unknowns, the faces between two of them and zeros, each in a
    branch-free loop; then ``dg``/``rhs`` of the unknown cells next to a wall or a fixed cell,
    their faces summed in the order west, east, south, north (a cell whose four neighbours are
    unknowns has no such face: 0)."""
    ny, nx = domain.shape
    for j in range(ny):
        for i in range(nx):
            u[j, i] = domain[j, i] & ~fixed[j, i]
    for j in range(ny):
        cxu[j, 0] = 0.0
        cxu[j, nx] = 0.0
        for i in range(1, nx):
            cxu[j, i] = cx[j, i] if u[j, i] & u[j, i - 1] else 0.0
    for i in range(nx):
        cyu[0, i] = 0.0
        cyu[ny, i] = 0.0
    for j in range(1, ny):
        for i in range(nx):
            cyu[j, i] = cy[j, i] if u[j, i] & u[j - 1, i] else 0.0
    for j in range(ny):
        for i in range(nx):
            dg[j, i] = 0.0
            rhs[j, i] = 0.0
    for j in range(ny):
        for i in range(nx):
            if not u[j, i]:
                continue
            if 0 < i < nx - 1 and 0 < j < ny - 1 and u[j, i - 1] and u[j, i + 1] and u[j - 1, i] and u[j + 1, i]:
                continue
            d = 0.0
            r = 0.0
            # the four faces: (neighbour j, neighbour i, whether it lies in the grid, conductance)
            for f in range(4):
                if f == 0:
                    jn, i_n, inside, c = j, i - 1, i > 0, cx[j, i]
                elif f == 1:
                    jn, i_n, inside, c = j, i + 1, i < nx - 1, cx[j, i + 1]
                elif f == 2:
                    jn, i_n, inside, c = j - 1, i, j > 0, cy[j, i]
                else:
                    jn, i_n, inside, c = j + 1, i, j < ny - 1, cy[j + 1, i]
                if not inside or not domain[jn, i_n]:  # a wall face: Dirichlet ghost or insulating
                    d += wall_c
                    r += wall_c * wall_value
                elif fixed[jn, i_n]:
                    d += c
                    r += c * values[jn, i_n]
            dg[j, i] = d
            rhs[j, i] = r


def stencil_matrix(u: BoolArray, cx: FloatArray, cy: FloatArray, diag: FloatArray) -> tuple[sp.csr_matrix, IntArray]:
    """``(A (n, n) csr, idx (ny, nx))``: the 5-point grid-form operator over the cells ``u``
    as a sparse matrix -- ``diag`` on the diagonal, ``-c`` for each face of conductance ``c``
    between two cells of ``u``; ``idx`` numbers ``u`` row-major (-1 elsewhere)."""
    idx = np.full(u.shape, -1, dtype=np.int64)
    n = int(np.count_nonzero(u))
    idx[u] = np.arange(n)
    rows, cols, vals = [idx[u]], [idx[u]], [diag[u]]
    for a, b, c in ((idx[:, :-1], idx[:, 1:], cx[:, 1:-1]), (idx[:-1, :], idx[1:, :], cy[1:-1, :])):
        k = (a >= 0) & (b >= 0) & (c != 0)
        rows += [a[k], b[k]]
        cols += [b[k], a[k]]
        vals += [-c[k], -c[k]]
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return A, idx


@dataclass
class Problem:
    """A discrete boundary-value problem on a grid.

    ``domain (ny, nx)`` cells carrying a value; ``fixed (ny, nx)`` the subset held at
    ``values`` (start/goal disks); ``cx, cy`` interior-face conductances (0 off the domain);
    ``wall_value`` the ghost value behind wall faces with conductance ``wall_c`` (0 = Neumann).
    ``grid`` None for a bare system that only its cells define (:class:`~hpfviz.field.solvers.TerminalSolver`).
    """

    grid: Grid | None
    domain: BoolArray
    fixed: BoolArray
    values: FloatArray
    cx: FloatArray
    cy: FloatArray
    wall_c: float = 0.0
    wall_value: float = WALL_VALUE

    @property
    def unknown(self) -> BoolArray:
        return self.domain & ~self.fixed

    def index(self) -> IntArray:
        """``(ny, nx)`` int: unknown number of each cell, -1 elsewhere (row-major order)."""
        idx = np.full(self.domain.shape, -1, dtype=np.int64)
        u = self.unknown
        idx[u] = np.arange(int(u.sum()))
        return idx

    def stencil(self) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """The system in grid form: ``(unknown (ny, nx), cx (ny, nx+1), cy (ny+1, nx), dg (ny, nx),
        rhs (ny, nx))`` with face conductances only between two unknown cells and ``dg`` the
        diagonal coupling to fixed cells and wall ghosts, so that
        ``(A v)_i = (dg_i + sum_f c_f) v_i - sum_f c_f v_nb(f)`` and ``A v = rhs``."""
        ny, nx = self.domain.shape
        u = np.empty((ny, nx), dtype=bool)
        cxu, cyu = np.empty((ny, nx + 1)), np.empty((ny + 1, nx))
        dg, rhs = np.empty((ny, nx)), np.empty((ny, nx))
        _stencil_kernel(np.ascontiguousarray(self.domain), np.ascontiguousarray(self.fixed),
                        np.ascontiguousarray(self.values, dtype=float), np.ascontiguousarray(self.cx, dtype=float),
                        np.ascontiguousarray(self.cy, dtype=float), float(self.wall_c), float(self.wall_value),
                        u, cxu, cyu, dg, rhs)
        return u, cxu, cyu, dg, rhs

    def system(self) -> tuple[sp.csr_matrix, FloatArray, IntArray]:
        """``(A (n, n) csr, b (n,), idx (ny, nx))`` with ``A v = b`` for the unknowns: the
        :meth:`stencil` as a sparse matrix."""
        u, cx, cy, dg, rhs = self.stencil()
        A, idx = stencil_matrix(u, cx, cy, dg + cx[:, 1:] + cx[:, :-1] + cy[1:, :] + cy[:-1, :])
        return A, rhs[u], idx

    def assemble(self, v: npt.ArrayLike) -> FloatArray:
        """Full ``(ny, nx)`` potential from the unknown vector ``v (n,)``; NaN off the domain."""
        out = np.full(self.domain.shape, np.nan)
        out[self.fixed & self.domain] = self.values[self.fixed & self.domain]
        out[self.unknown] = v
        return out


def stencil_cells(grid: Grid, point: PointLike) -> BoolArray:
    """Bool mask ``(ny, nx)`` of the cells with a positive weight in the bilinear stencil of
    ``point`` (x, y) [m] between cell centres (1 cell at a centre, 2 on a centre line, else 4)."""
    ny, nx = grid.shape
    h = grid.resolution
    m = np.zeros((ny, nx), dtype=bool)
    fx = min(max(float(point[0]) / h - 0.5, 0.0), nx - 1.0)
    fy = min(max(float(point[1]) / h - 0.5, 0.0), ny - 1.0)
    i0, j0 = int(np.floor(fx)), int(np.floor(fy))
    tx, ty = fx - i0, fy - j0
    for dj, wy in ((0, 1 - ty), (1, ty)):
        for di, wx in ((0, 1 - tx), (1, tx)):
            if wx * wy > 1e-9 and j0 + dj < ny and i0 + di < nx:
                m[j0 + dj, i0 + di] = True
    return m


def terminal_sets(
    grid: Grid, blocked: BoolArray, start: PointLike, goal: PointLike, terminal_radius: float | None,
    start_stencil: bool = False,
) -> tuple[BoolArray, BoolArray]:
    """Start and goal disks ``(ny, nx)`` bool (free cells only), radius default ``0.5 h``.

    With ``start_stencil`` the start set also holds every cell of the start point's bilinear stencil
    (:func:`stencil_cells`): so the start point is surrounded by the V = 1 source and samples
    the outflow direction the start cells carry (:func:`hpfviz.field.guidance.start_descent`),
    not the neighbours' vectors pointing away from the source (a start at a cell centre keeps
    its single cell)."""
    r = 0.5 * grid.resolution if terminal_radius is None else float(terminal_radius)
    s = disk_cells(grid, tuple(start), r)
    if start_stencil:
        s |= stencil_cells(grid, start)
    s &= ~blocked
    g = disk_cells(grid, tuple(goal), r) & ~blocked
    s &= ~g  # a cell in both disks belongs to the goal
    if not s.any() and (disk_cells(grid, tuple(start), r) & g).any():
        from ..errors import UserError

        raise UserError(f"start {list(start)} and goal {list(goal)} share their grid cells; move them apart")
    return s, g


def build_problem(
    blocked: npt.ArrayLike,
    grid: Grid,
    start: PointLike,
    goal: PointLike,
    *,
    bc: str = "neumann",
    terminal_radius: float | None = None,
    conductance: tuple[FloatArray, FloatArray] | None = None,
    start_stencil: bool = False,
    domain: BoolArray | None = None,
) -> tuple[Problem, BoolArray, BoolArray]:
    """The HPF problem of a layout: ``(Problem, start_cells, goal_cells)``.

    Neumann (eq. 1): V = 1 on the start disk, V = 0 on the goal disk, walls insulating.
    Dirichlet: V = 0 on the goal disk, blocked cells and the outside at V = 1 (the start is
    not held).  ``conductance`` optionally overrides the unit face conductances (NAHPF).
    ``start_stencil`` adds the start point's bilinear stencil to the start set (:func:`terminal_sets`).
    ``domain``: the free cells 4-connected to the goal disk, ``reachable(~blocked, goal_cells)``,
    when the caller has flooded them already (:meth:`hpfviz.field.replan.Replanner.resolve`); not
    checked, and the problem keeps this very array.
    """
    from ..errors import UserError

    if bc not in ("neumann", "dirichlet"):
        raise UserError(f"bc must be 'neumann' or 'dirichlet', not {bc!r}")
    blocked = np.asarray(blocked, dtype=bool)
    if blocked.shape != grid.shape:
        raise UserError(f"blocked mask shape {blocked.shape} does not match the grid {grid.shape}")
    s, g = terminal_sets(grid, blocked, start, goal, terminal_radius, start_stencil)
    if not g.any():
        raise UserError(f"goal {list(goal)} falls in a blocked grid cell")
    if domain is None:
        domain = reachable(~blocked, g)
    if bc == "neumann":
        if not (s & domain).any():
            raise UserError(f"start {list(start)} is blocked or unreachable from the goal")
        s &= domain
    fixed = g.copy()
    values = np.zeros(grid.shape)
    if bc == "neumann":
        fixed |= s
        values[s] = 1.0
    if conductance is None:
        cx, cy = np.empty((grid.ny, grid.nx + 1)), np.empty((grid.ny + 1, grid.nx))
        _unit_faces(np.ascontiguousarray(domain), cx, cy)
    else:
        fx, fy = interior_faces(domain)
        cx, cy = conductance[0] * fx, conductance[1] * fy
    prob = Problem(
        grid=grid, domain=domain, fixed=fixed, values=values, cx=cx, cy=cy,
        wall_c=1.0 if bc == "dirichlet" else 0.0,
    )
    return prob, s, g

"""Face-flux guidance: the lowest-order Raviart–Thomas (RT0) field of a finite-volume solve.

The finite-volume solve knows the flux through every cell face exactly, and that flux is
exactly zero through every insulating (Neumann) wall face.  The guidance is interpolated from
those face values, not from cell-centred gradients (docs/field.md, "Guidance from face fluxes"):

* in each cell the x velocity is linear in x between the cell's west and east face values, the
  y velocity linear in y between its south and north face values;
* a face value is the descent ``-c (V_nb - V_i) / h`` [1/m] across that face (``c`` the face
  conductance: 1, or the NAHPF one), shared by the two cells of the face, so the normal
  component is continuous across every face and is 0 on Neumann walls (Dirichlet walls push
  away from the wall).  No continuous trajectory of this field can cross a wall.

Per cell the field is stored as six numbers, ``faces (ny, nx, 6)``:
``[u_west, u_east, v_south, v_north, zx, zy]``.  ``zx``/``zy`` are -1 except in the cell that
holds the goal point, where they are the goal's fractional position in the cell (kept a quarter
cell from its faces): there each component is piecewise linear, from the face value to 0 at the
goal (the equilibrium is the goal *point*, :func:`rest_point`).  Three kinds of cells carry
values of their own instead of the shared ones:

* **start (source) cells**: every face flux points out of a source, so the RT0 field of a start
  cell has a stagnation point inside it.  The start cells carry one launch vector per start
  component: the mean of the component's cell-centre values (the outflow direction) when it
  leaves through the face with the largest outflow, else that face's flux (a mean pointing
  elsewhere lies between two routes, and its streamline can take the long way round); a
  component pointing into a wall face of its cell is 0 on that face, so the launch never leaves
  through a wall;
* **goal cells**: faces open to the rest of the domain keep their (inflowing) flux, raised to
  the mean inflow where it is smaller (a dead-end pocket beside the goal brings none); the
  other faces (walls, faces between goal cells) carry the mean inflow, pointing toward the goal
  point's side, or 0 where that would point into a wall;
* **cells off the domain** (obstacles, unreachable free cells): a push-out field toward the free
  neighbours, with their magnitude, so an integrator stage that ends inside a wall is led back
  out.  The solve gives them no values; they are never reached by the exact flow.

Pure numpy plus one numba scalar sampler (:func:`sample_rt`) shared by the compiled simulator
and the exact tracer.  Cell-centred scalars (the potential, the lab's height map) are sampled by
the one bilinear interpolation, :func:`bilinear`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._jit import jit, jit_inline
from ._types import BoolArray, FloatArray, IntArray, PointLike

NO_KINK = -1.0
"""``zx``/``zy`` of a cell without the goal point: the components are plain linear."""
KINK_MARGIN = 0.25
"""The rest point stays this fraction of a cell inside the goal point's cell."""


def rest_point(rt: FloatArray, h: float, goal: PointLike) -> tuple[float, float]:
    """The rest point (x, y) [m] of the guidance: the goal point, moved at most a quarter cell
    into its cell when it lies near a face (:func:`build_faces`)."""
    k = int(_first_kink(np.ascontiguousarray(rt, dtype=float)))
    if k < 0:
        return float(goal[0]), float(goal[1])
    j, i = divmod(k, rt.shape[1])
    return float((i + rt[j, i, 4]) * h), float((j + rt[j, i, 5]) * h)


def rest_point_at_goal(rt: FloatArray, h: float, goal: PointLike) -> tuple[float, float]:
    """:func:`rest_point` of faces whose one kink, if any, lies in a cell holding the goal point
    (the faces :func:`build_faces` builds): only those (at most four) cells are read."""
    ny, nx = rt.shape[0], rt.shape[1]
    gx, gy = float(goal[0]), float(goal[1])
    for ey in (1e-9, -1e-9):  # the cells build_faces picks the kink's from
        for ex in (1e-9, -1e-9):
            j = min(max(int(np.floor(gy / h + ey)), 0), ny - 1)
            i = min(max(int(np.floor(gx / h + ex)), 0), nx - 1)
            if rt[j, i, 4] >= 0.0:
                return float((i + rt[j, i, 4]) * h), float((j + rt[j, i, 5]) * h)
    return gx, gy


@jit
def _first_kink(rt: FloatArray) -> int:
    """Row-major number ``j nx + i`` of the first cell whose ``zx`` is not :data:`NO_KINK` (>= 0), else -1."""
    ny, nx = rt.shape[0], rt.shape[1]
    for j in range(ny):
        for i in range(nx):
            if rt[j, i, 4] >= 0.0:
                k: int = j * nx + i
                return k
    return -1


@jit
def _finite(a: FloatArray) -> bool:
    ok = True
    for k in range(a.size):
        ok &= np.isfinite(a[k])
    return ok


def all_finite(a: FloatArray) -> bool:
    """Whether every value of the float array ``a`` is finite (``np.isfinite(a).all()`` without its mask)."""
    return bool(_finite(np.ascontiguousarray(a, dtype=float).reshape(-1)))


def face_differences(
    V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, wall_c: float, wall_value: float
) -> tuple[FloatArray, FloatArray]:
    """Conductance-weighted differences across faces: ``dx (ny, nx+1)``, ``dy (ny+1, nx)``.

    ``dx[iy, ix] = c (V[iy, ix] - V[iy, ix-1])`` for an interior face; on wall faces the
    Dirichlet ghost value is used with conductance ``wall_c`` (0 for Neumann)."""
    ny, nx = V.shape
    dx = np.empty((ny, nx + 1))
    dy = np.empty((ny + 1, nx))
    _interior_differences(np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(domain, dtype=np.bool_),
                          np.ascontiguousarray(cx, dtype=float), np.ascontiguousarray(cy, dtype=float), dx, dy)
    if wall_c:
        W = np.where(domain, V, 0.0)
        pad = np.zeros((ny, nx + 2), dtype=bool)
        pad[:, 1:-1] = domain
        left_in = pad[:, :-1]  # cell on the low side of face is in the domain
        right_in = pad[:, 1:]
        wall = left_in ^ right_in
        Wp = np.zeros((ny, nx + 2))
        Wp[:, 1:-1] = W
        # value of the domain cell next to the wall face; ghost is wall_value
        inner = np.where(left_in, Wp[:, :-1], Wp[:, 1:])
        sign = np.where(left_in, 1.0, -1.0)  # difference = V_high_side - V_low_side
        dx = np.where(wall, wall_c * sign * (wall_value - inner), dx)
        pad = np.zeros((ny + 2, nx), dtype=bool)
        pad[1:-1, :] = domain
        lo_in, hi_in = pad[:-1, :], pad[1:, :]
        wall = lo_in ^ hi_in
        Wp = np.zeros((ny + 2, nx))
        Wp[1:-1, :] = W
        inner = np.where(lo_in, Wp[:-1, :], Wp[1:, :])
        sign = np.where(lo_in, 1.0, -1.0)
        dy = np.where(wall, wall_c * sign * (wall_value - inner), dy)
    return dx, dy


@jit
def _interior_differences(V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, dx: FloatArray,
                          dy: FloatArray) -> None:
    """``dx``, ``dy`` of :func:`face_differences` without the wall faces (0 there), one pass;
    cells off the domain count as 0."""
    ny, nx = V.shape
    for j in range(ny):
        dx[j, 0] = dx[j, nx] = 0.0
        for i in range(1, nx):
            a = V[j, i] if domain[j, i] else 0.0
            b = V[j, i - 1] if domain[j, i - 1] else 0.0
            dx[j, i] = cx[j, i] * (a - b)
    for i in range(nx):
        dy[0, i] = dy[ny, i] = 0.0
    for j in range(1, ny):
        for i in range(nx):
            a = V[j, i] if domain[j, i] else 0.0
            b = V[j - 1, i] if domain[j - 1, i] else 0.0
            dy[j, i] = cy[j, i] * (a - b)


def face_flux(
    V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, h: float, wall_c: float = 0.0,
    wall_value: float = 1.0,
) -> tuple[FloatArray, FloatArray]:
    """Descent across every face [1/m]: ``Fx (ny, nx+1)`` in +x, ``Fy (ny+1, nx)`` in +y.

    ``Fx[iy, ix]`` is the face between cells ``(iy, ix-1)`` and ``(iy, ix)`` (columns 0 and nx
    are the world's outer faces), ``Fx = -c (V[iy, ix] - V[iy, ix-1]) / h``.  Faces to cells off
    the domain are walls: 0 for Neumann (``wall_c = 0``), the Dirichlet ghost value otherwise."""
    if wall_c:
        dx, dy = face_differences(V, domain, cx, cy, wall_c, wall_value)
        dx /= -h  # -dx / h, in place
        dy /= -h
        return dx, dy
    ny, nx = V.shape
    Fx, Fy = np.empty((ny, nx + 1)), np.empty((ny + 1, nx))
    _interior_fluxes(np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(domain, dtype=np.bool_),
                     np.ascontiguousarray(cx, dtype=float), np.ascontiguousarray(cy, dtype=float), -h, Fx, Fy)
    return Fx, Fy


@jit
def _interior_fluxes(V: FloatArray, domain: BoolArray, cx: FloatArray, cy: FloatArray, mh: float, Fx: FloatArray,
                     Fy: FloatArray) -> None:
    """The Neumann :func:`face_flux`: the differences of :func:`_interior_differences` divided by
    ``mh`` = -h, in the same pass (the same two roundings as the difference and then the division)."""
    ny, nx = V.shape
    for j in range(ny):
        Fx[j, 0] = 0.0 / mh
        Fx[j, nx] = 0.0 / mh
        for i in range(1, nx):
            a = V[j, i] if domain[j, i] else 0.0
            b = V[j, i - 1] if domain[j, i - 1] else 0.0
            Fx[j, i] = cx[j, i] * (a - b) / mh
    for i in range(nx):
        Fy[0, i] = 0.0 / mh
        Fy[ny, i] = 0.0 / mh
    for j in range(1, ny):
        for i in range(nx):
            a = V[j, i] if domain[j, i] else 0.0
            b = V[j - 1, i] if domain[j - 1, i] else 0.0
            Fy[j, i] = cy[j, i] * (a - b) / mh


def build_faces(
    Fx: FloatArray, Fy: FloatArray, domain: npt.ArrayLike, source_cells: BoolArray, goal_cells: BoolArray,
    goal: PointLike, h: float,
) -> FloatArray:
    """The per-cell face values ``(ny, nx, 6)`` of the module doc from the face fluxes ``Fx``,
    ``Fy`` (:func:`face_flux`), the ``domain`` (ny, nx), the V = 1 ``source_cells`` (the held
    start cells; none for Dirichlet) and ``goal_cells`` (V = 0), the goal point (x, y) [m]."""
    from scipy import ndimage

    domain = np.ascontiguousarray(domain, dtype=np.bool_)
    ny, nx = domain.shape
    rt = np.empty((ny, nx, 6))
    # the cells off the domain are pushed out toward their free neighbours; the neighbours are
    # final here but for the terminal cells below, whose own values set the magnitude next to them:
    # around those (their bounding boxes grown by one cell) the push-out is done again after them
    _fill_push(np.ascontiguousarray(Fx, dtype=float), np.ascontiguousarray(Fy, dtype=float), domain, rt)
    boxes: list[tuple[int, int, int, int]] = []

    # ---- goal cells: inflow on open faces, the mean inflow toward the goal elsewhere
    goal_cells = goal_cells & domain
    if goal_cells.any():
        gx, gy = float(goal[0]), float(goal[1])
        iy, ix = cells_of(goal_cells)
        boxes.append((int(iy.min()), int(iy.max()), int(ix.min()), int(ix.max())))

        def rest(j: int, i: int) -> bool:  # a domain cell that is not a goal cell
            return 0 <= j < ny and 0 <= i < nx and domain[j, i] and not goal_cells[j, i]

        inflow = [abs(v) for j, i in zip(iy.tolist(), ix.tolist(), strict=True)
                  for v, ok in ((Fx[j, i], rest(j, i - 1)), (Fx[j, i + 1], rest(j, i + 1)),
                                (Fy[j, i], rest(j - 1, i)), (Fy[j + 1, i], rest(j + 1, i))) if ok]
        f_in = float(np.mean(inflow)) if inflow else 0.0
        for j, i in zip(iy.tolist(), ix.tolist(), strict=True):
            faces = (
                (0, rest(j, i - 1), np.sign(gx - i * h), not (i > 0 and domain[j, i - 1]), -1.0),
                (1, rest(j, i + 1), np.sign(gx - (i + 1) * h), not (i + 1 < nx and domain[j, i + 1]), 1.0),
                (2, rest(j - 1, i), np.sign(gy - j * h), not (j > 0 and domain[j - 1, i]), -1.0),
                (3, rest(j + 1, i), np.sign(gy - (j + 1) * h), not (j + 1 < ny and domain[j + 1, i]), 1.0),
            )
            for ch, open_to_rest, toward, wall, outward in faces:
                v = f_in * toward
                if open_to_rest:
                    if toward * outward < 0 and abs(rt[j, i, ch]) < f_in:
                        rt[j, i, ch] = v  # inflow at least the mean (a dead-end pocket brings none)
                    continue
                if wall and v * outward > 0:
                    v = 0.0  # never toward a wall
                rt[j, i, ch] = v
        # the goal cell holding the goal point (a point on a face or corner: any cell it touches)
        for ey in (1e-9, -1e-9):
            for ex in (1e-9, -1e-9):
                cj = min(max(int(np.floor(gy / h + ey)), 0), ny - 1)
                ci = min(max(int(np.floor(gx / h + ex)), 0), nx - 1)
                if goal_cells[cj, ci]:
                    break
            else:
                continue
            break
        if goal_cells[cj, ci]:
            # the rest point: the goal point, kept a quarter cell inside its cell, so the
            # velocity falls to 0 over at least h/4 (a goal on a face would meet the
            # neighbour's full inflow there, and a fixed-step integrator oscillate across it)
            zx = min(max(gx / h - ci, KINK_MARGIN), 1.0 - KINK_MARGIN)
            zy = min(max(gy / h - cj, KINK_MARGIN), 1.0 - KINK_MARGIN)
            # each half falls to 0 with the slope (face value) / cell, as a cell-centred taper
            # would: a steeper sink would exceed RK4's stability at the lab's steps
            rt[cj, ci, :4] *= (zx, 1.0 - zx, zy, 1.0 - zy)
            rt[cj, ci, 4], rt[cj, ci, 5] = zx, zy

    # ---- source cells: one launch vector per 4-connected component
    src = source_cells & domain & ~goal_cells
    if src.any():
        sy, sx = cells_of(src)  # a few cells: work in their bounding box
        oy, ox = int(sy.min()), int(sx.min())
        boxes.append((oy, int(sy.max()), ox, int(sx.max())))
        if (int(sy.max()) - oy + 1) * (int(sx.max()) - ox + 1) == sy.size:  # a full box: one component
            groups = [np.column_stack([sy, sx])]  # row-major, as the labelled cells are
        else:
            labels, n = ndimage.label(src[oy : sy.max() + 1, ox : sx.max() + 1])
            groups = [np.argwhere(labels == k) + (oy, ox) for k in range(1, n + 1)]
        for cells in groups:
            c = rt[cells[:, 0], cells[:, 1]]
            d = np.array([0.5 * (c[:, 0] + c[:, 1]).mean(), 0.5 * (c[:, 2] + c[:, 3]).mean()])
            # the steepest outgoing face: the largest outflow west / south / east / north
            cand = np.concatenate([c[:, :4].min(axis=0)[[0, 2]], c[:, :4].max(axis=0)[[1, 3]]])
            best = int(np.argmax(np.abs(cand)))
            axis = 0 if abs(d[0]) >= abs(d[1]) else 1
            d_face = (2 if d[0] > 0 else 0) if axis == 0 else (3 if d[1] > 0 else 1)
            if d_face != best or not np.hypot(*d) > 0:
                d = np.zeros(2)
                d[best % 2] = cand[best]
            for j, i in cells.tolist():
                walls = (not (i > 0 and domain[j, i - 1]), not (i + 1 < nx and domain[j, i + 1]),
                         not (j > 0 and domain[j - 1, i]), not (j + 1 < ny and domain[j + 1, i]))
                rt[j, i, 0] = 0.0 if walls[0] and d[0] < 0 else d[0]
                rt[j, i, 1] = 0.0 if walls[1] and d[0] > 0 else d[0]
                rt[j, i, 2] = 0.0 if walls[2] and d[1] < 0 else d[1]
                rt[j, i, 3] = 0.0 if walls[3] and d[1] > 0 else d[1]

    # ---- cells off the domain next to the terminals: push out again, from the terminals' values
    for j0, j1, i0, i1 in boxes:
        _push_out_box(domain, rt, max(j0 - 1, 0), min(j1 + 2, ny), max(i0 - 1, 0), min(i1 + 2, nx))
    return rt


def cells_of(m: BoolArray, room: int = 64) -> tuple[IntArray, IntArray]:
    """``np.nonzero(m)`` of a 2-D bool mask ``m`` (int64, row-major), from the flat indices of its
    set cells (``np.nonzero`` of a 2-D mask costs several times more).  ``room`` is accepted and
    ignored."""
    m = np.ascontiguousarray(m, dtype=np.bool_)
    k = np.flatnonzero(m).astype(np.int64, copy=False)
    nx = max(m.shape[1], 1)
    return k // nx, k % nx


@jit_inline
def _mag(rt: FloatArray, Fx: FloatArray, Fy: FloatArray, fluxes: bool, j: int, i: int) -> float:
    """The largest face magnitude of domain cell (j, i): of its face fluxes (``fluxes``, the values
    :func:`_fill_push` gives it) or of its values in ``rt``."""
    if fluxes:
        m: float = max(max(abs(Fx[j, i]), abs(Fx[j, i + 1])), max(abs(Fy[j, i]), abs(Fy[j + 1, i])))
        return m
    m = max(max(abs(rt[j, i, 0]), abs(rt[j, i, 1])), max(abs(rt[j, i, 2]), abs(rt[j, i, 3])))
    return m


@jit_inline
def _push_cell(domain: BoolArray, rt: FloatArray, Fx: FloatArray, Fy: FloatArray, fluxes: bool, j: int,
               i: int) -> None:
    """Cell (j, i) off the domain: toward its free face neighbours with those cells' largest face
    magnitude (both ways when free on both sides), else toward free diagonal neighbours."""
    ny, nx = domain.shape
    wo = i > 0 and domain[j, i - 1]
    eo = i + 1 < nx and domain[j, i + 1]
    so = j > 0 and domain[j - 1, i]
    no = j + 1 < ny and domain[j + 1, i]
    mw = _mag(rt, Fx, Fy, fluxes, j, i - 1) if wo else 0.0
    me = _mag(rt, Fx, Fy, fluxes, j, i + 1) if eo else 0.0
    ms = _mag(rt, Fx, Fy, fluxes, j - 1, i) if so else 0.0
    mn = _mag(rt, Fx, Fy, fluxes, j + 1, i) if no else 0.0
    if wo or eo or so or no:
        rt[j, i, 0] = -mw if wo else me
        rt[j, i, 1] = me if eo else -mw
        rt[j, i, 2] = -ms if so else mn
        rt[j, i, 3] = mn if no else -ms
        if not (wo or eo):
            rt[j, i, 0] = rt[j, i, 1] = 0.0
        if not (so or no):
            rt[j, i, 2] = rt[j, i, 3] = 0.0
        return
    sx = 0.0
    sy = 0.0
    md = 0.0
    for dy in (-1, 1):
        for dx in (-1, 1):
            jj, ii = j + dy, i + dx
            if 0 <= jj < ny and 0 <= ii < nx and domain[jj, ii]:
                sx += dx
                sy += dy
                md = max(md, _mag(rt, Fx, Fy, fluxes, jj, ii))
    ux = md * np.sign(sx)
    uy = md * np.sign(sy)
    rt[j, i, 0] = rt[j, i, 1] = ux
    rt[j, i, 2] = rt[j, i, 3] = uy


@jit
def _fill_push(Fx: FloatArray, Fy: FloatArray, domain: BoolArray, rt: FloatArray) -> None:
    """One pass: the shared face values of every domain cell, the push-out of every cell off the
    domain from its neighbours' shared values, no kink anywhere."""
    ny, nx = domain.shape
    for j in range(ny):
        for i in range(nx):
            if domain[j, i]:
                rt[j, i, 0], rt[j, i, 1] = Fx[j, i], Fx[j, i + 1]
                rt[j, i, 2], rt[j, i, 3] = Fy[j, i], Fy[j + 1, i]
            else:
                _push_cell(domain, rt, Fx, Fy, True, j, i)
            rt[j, i, 4] = rt[j, i, 5] = NO_KINK


@jit
def _push_out_box(domain: BoolArray, rt: FloatArray, j0: int, j1: int, i0: int, i1: int) -> None:
    """The push-out of the cells off the domain in rows ``j0:j1``, columns ``i0:i1``, from their
    neighbours' values in ``rt``."""
    for j in range(j0, j1):
        for i in range(i0, i1):
            if not domain[j, i]:
                _push_cell(domain, rt, rt[:, :, 0], rt[:, :, 0], False, j, i)  # no fluxes read


@jit
def _centres(rt: FloatArray, out: FloatArray) -> None:
    ny, nx = rt.shape[0], rt.shape[1]
    for j in range(ny):
        for i in range(nx):
            out[j, i, 0] = _axis(rt[j, i, 0], rt[j, i, 1], rt[j, i, 4], 0.5)
            out[j, i, 1] = _axis(rt[j, i, 2], rt[j, i, 3], rt[j, i, 5], 0.5)


def _axis_np(lo: FloatArray, hi: FloatArray, z: FloatArray, s: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        kinked = np.where(s < z, lo * (z - s) / np.where(z > 0, z, 1.0), hi * (s - z) / np.where(z < 1, 1.0 - z, 1.0))
    return np.where(z < 0.0, lo + (hi - lo) * s, kinked)


def sample_faces(rt: FloatArray, h: float, points: npt.ArrayLike) -> FloatArray:
    """The face-flux guidance ``(N, 2)`` [1/m] at world ``points (N, 2)`` [m].  Points outside
    the world are clamped to it (so they see the border faces' values); NaN samples (0, 0)."""
    ny, nx = rt.shape[:2]
    p = np.nan_to_num(np.atleast_2d(np.asarray(points, dtype=float)), nan=0.0)
    ih = 1.0 / h  # x * (1/h) as the compiled sampler, so both pick the same cell on a face
    fx = np.clip(p[:, 0] * ih, 0.0, float(nx))
    fy = np.clip(p[:, 1] * ih, 0.0, float(ny))
    i = np.minimum(fx.astype(np.int64), nx - 1)
    j = np.minimum(fy.astype(np.int64), ny - 1)
    c = rt[j, i]
    return np.column_stack([_axis_np(c[:, 0], c[:, 1], c[:, 4], fx - i), _axis_np(c[:, 2], c[:, 3], c[:, 5], fy - j)])


@jit
def _centres_min(rt: FloatArray, domain: BoolArray, goal_cells: BoolArray, out: FloatArray,
                 store: bool) -> tuple[float, int, int]:
    """Over the cells of ``domain`` off ``goal_cells`` (row-major) the min of the centre value's
    magnitude (:func:`_centres`), the cells where it is 0, and their number; with ``store`` the
    centre values of every cell go to ``out (ny, nx, 2)`` too (else ``out`` is not touched)."""
    ny, nx = rt.shape[0], rt.shape[1]
    lo = np.inf
    zeros = 0
    n = 0
    for j in range(ny):
        for i in range(nx):
            keep = domain[j, i] and not goal_cells[j, i]
            if not (store or keep):
                continue
            gx = _axis(rt[j, i, 0], rt[j, i, 1], rt[j, i, 4], 0.5)
            gy = _axis(rt[j, i, 2], rt[j, i, 3], rt[j, i, 5], 0.5)
            if store:
                out[j, i, 0] = gx
                out[j, i, 1] = gy
            if keep:
                v = np.sqrt(gx * gx + gy * gy)
                lo = min(lo, v)
                zeros += v == 0.0
                n += 1
    return lo, zeros, n


def _min_of_centres(rt: FloatArray, domain: BoolArray, goal_cells: BoolArray, out: FloatArray,
                    store: bool) -> tuple[float, int]:
    lo, zeros, n = _centres_min(np.ascontiguousarray(rt, dtype=float), np.ascontiguousarray(domain, dtype=np.bool_),
                                np.ascontiguousarray(goal_cells, dtype=np.bool_), out, store)
    return (float(lo), int(zeros)) if n else (0.0, 1)


def centre_values_min(rt: FloatArray, domain: BoolArray, goal_cells: BoolArray) -> tuple[FloatArray, float, int]:
    """``(centre_values(rt), min |value|, cells of value 0)`` with the min and the count over the
    ``domain`` cells off ``goal_cells`` (``(0.0, 1)`` when there are none), in one compiled pass."""
    out = np.empty(rt.shape[:2] + (2,))
    lo, zeros = _min_of_centres(rt, domain, goal_cells, out, True)
    return out, lo, zeros


def descent_min(rt: FloatArray, domain: BoolArray, goal_cells: BoolArray) -> tuple[float, int]:
    """``centre_values_min(rt, domain, goal_cells)[1:]``: (min |centre value|, cells where it is 0)
    over the ``domain`` cells off ``goal_cells``, without the values."""
    return _min_of_centres(rt, domain, goal_cells, np.empty((0, 0, 2)), False)


def centre_values(rt: FloatArray) -> FloatArray:
    """The face-flux guidance at every cell centre ``(ny, nx, 2)`` [1/m]: what the lab's arrows
    draw, and for ordinary cells exactly the central difference of the potential."""
    out = np.empty(rt.shape[:2] + (2,))
    _centres(np.ascontiguousarray(rt, dtype=float), out)
    return out


@jit_inline
def _axis(lo: float, hi: float, z: float, s: float) -> float:
    if z < 0.0:
        return lo + (hi - lo) * s
    if s < z:
        return lo * (z - s) / z
    return hi * (s - z) / (1.0 - z)


@jit_inline
def sample_rt(rt: FloatArray, ih: float, x: float, y: float) -> tuple[float, float]:
    """Scalar twin of :func:`sample_faces`; ``ih`` = 1 / cell size [1/m] (a product, not a
    division, on the simulator's hot path).  NaN coordinates sample the lower-left corner."""
    ny, nx = rt.shape[0], rt.shape[1]
    fx = x * ih
    fy = y * ih
    if not fx > 0.0:
        fx = 0.0
    elif fx > nx:
        fx = float(nx)
    if not fy > 0.0:
        fy = 0.0
    elif fy > ny:
        fy = float(ny)
    i = min(int(fx), nx - 1)
    j = min(int(fy), ny - 1)
    return (_axis(rt[j, i, 0], rt[j, i, 1], rt[j, i, 4], fx - i),
            _axis(rt[j, i, 2], rt[j, i, 3], rt[j, i, 5], fy - j))


def bilinear(values: npt.ArrayLike, points: npt.ArrayLike, resolution: float, *, skip_nan: bool = False) -> FloatArray:
    """Bilinear interpolation of cell-centred ``values`` (ny, nx) at ``points`` (N, 2) [m],
    clamped to the outermost cell centres; returns (N,).

    ``skip_nan``: the non-finite corners of a sample are left out and the weights of the others
    renormalised (NaN where all four are non-finite), for a potential that is NaN off the free
    cells; without it a non-finite corner makes the sample non-finite."""
    g: FloatArray = np.asarray(values, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    ny, nx = g.shape
    fx = np.clip(p[:, 0] / resolution - 0.5, 0.0, nx - 1.0)
    fy = np.clip(p[:, 1] / resolution - 0.5, 0.0, ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(int), max(nx - 2, 0))
    j0 = np.minimum(np.floor(fy).astype(int), max(ny - 2, 0))
    i1, j1 = np.minimum(i0 + 1, nx - 1), np.minimum(j0 + 1, ny - 1)
    ax, ay = fx - i0, fy - j0
    if not skip_nan:
        plain: FloatArray = (g[j0, i0] * (1 - ax) * (1 - ay) + g[j0, i1] * ax * (1 - ay)
                             + g[j1, i0] * (1 - ax) * ay + g[j1, i1] * ax * ay)
        return plain
    vals = np.stack([g[j0, i0], g[j0, i1], g[j1, i0], g[j1, i1]], axis=1)
    w = np.stack([(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay], axis=1)
    w = np.where(np.isfinite(vals), w, 0.0)
    den = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (w * np.nan_to_num(vals)).sum(axis=1) / den, np.nan)

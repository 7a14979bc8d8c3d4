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
and the exact tracer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

NO_KINK = -1.0
"""``zx``/``zy`` of a cell without the goal point: the components are plain linear."""
KINK_MARGIN = 0.25
"""The rest point stays this fraction of a cell inside the goal point's cell."""


def rest_point(rt: np.ndarray, h: float, goal) -> tuple[float, float]:
    """The rest point (x, y) [m] of the guidance: the goal point, moved at most a quarter cell
    into its cell when it lies near a face (:func:`build_faces`)."""
    kink = np.argwhere(rt[..., 4] >= 0.0)
    if not len(kink):
        return float(goal[0]), float(goal[1])
    j, i = kink[0]
    return float((i + rt[j, i, 4]) * h), float((j + rt[j, i, 5]) * h)


def face_differences(
    V: np.ndarray, domain: np.ndarray, cx: np.ndarray, cy: np.ndarray, wall_c: float, wall_value: float
) -> tuple[np.ndarray, np.ndarray]:
    """Conductance-weighted differences across faces: ``dx (ny, nx+1)``, ``dy (ny+1, nx)``.

    ``dx[iy, ix] = c (V[iy, ix] - V[iy, ix-1])`` for an interior face; on wall faces the
    Dirichlet ghost value is used with conductance ``wall_c`` (0 for Neumann)."""
    ny, nx = V.shape
    W = np.where(domain, V, 0.0)
    dx = np.zeros((ny, nx + 1))
    dy = np.zeros((ny + 1, nx))
    dx[:, 1:-1] = cx[:, 1:-1] * (W[:, 1:] - W[:, :-1])
    dy[1:-1, :] = cy[1:-1, :] * (W[1:, :] - W[:-1, :])
    if wall_c:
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


def face_flux(V, domain, cx, cy, h, wall_c=0.0, wall_value=1.0) -> tuple[np.ndarray, np.ndarray]:
    """Descent across every face [1/m]: ``Fx (ny, nx+1)`` in +x, ``Fy (ny+1, nx)`` in +y.

    ``Fx[iy, ix]`` is the face between cells ``(iy, ix-1)`` and ``(iy, ix)`` (columns 0 and nx
    are the world's outer faces), ``Fx = -c (V[iy, ix] - V[iy, ix-1]) / h``.  Faces to cells off
    the domain are walls: 0 for Neumann (``wall_c = 0``), the Dirichlet ghost value otherwise."""
    dx, dy = face_differences(V, domain, cx, cy, wall_c, wall_value)
    return -dx / h, -dy / h


def _open_neighbours(domain: np.ndarray):
    """Whether the west / east / south / north neighbour of each cell is a domain cell."""
    ny, nx = domain.shape
    p = np.zeros((ny + 2, nx + 2), dtype=bool)
    p[1:-1, 1:-1] = domain
    return p[1:-1, :-2], p[1:-1, 2:], p[:-2, 1:-1], p[2:, 1:-1]


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``out[iy, ix] = a[iy + dy, ix + dx]`` (0 outside)."""
    ny, nx = a.shape
    p = np.zeros((ny + 2, nx + 2), dtype=a.dtype)
    p[1:-1, 1:-1] = a
    return p[1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]


def build_faces(Fx, Fy, domain, source_cells, goal_cells, goal, h) -> np.ndarray:
    """The per-cell face values ``(ny, nx, 6)`` of the module doc from the face fluxes ``Fx``,
    ``Fy`` (:func:`face_flux`), the ``domain`` (ny, nx), the V = 1 ``source_cells`` (the held
    start cells; none for Dirichlet) and ``goal_cells`` (V = 0), the goal point (x, y) [m]."""
    from scipy import ndimage

    domain = np.asarray(domain, dtype=bool)
    ny, nx = domain.shape
    rt = np.zeros((ny, nx, 6))
    rt[..., 0], rt[..., 1] = Fx[:, :-1], Fx[:, 1:]
    rt[..., 2], rt[..., 3] = Fy[:-1, :], Fy[1:, :]
    rt[..., 4:] = NO_KINK
    rt[~domain, :4] = 0.0
    w_open, e_open, s_open, n_open = _open_neighbours(domain)
    # same-cell wall flags (a face whose other side is off the domain or outside the world)
    w_wall, e_wall, s_wall, n_wall = ~w_open, ~e_open, ~s_open, ~n_open

    # ---- goal cells: inflow on open faces, the mean inflow toward the goal elsewhere
    goal_cells = goal_cells & domain
    if goal_cells.any():
        gx, gy = float(goal[0]), float(goal[1])
        not_goal = domain & ~goal_cells
        inflow = np.concatenate([
            np.abs(Fx[:, :-1][goal_cells & _shift(not_goal, 0, -1)]),
            np.abs(Fx[:, 1:][goal_cells & _shift(not_goal, 0, 1)]),
            np.abs(Fy[:-1, :][goal_cells & _shift(not_goal, -1, 0)]),
            np.abs(Fy[1:, :][goal_cells & _shift(not_goal, 1, 0)]),
        ])
        f_in = float(inflow.mean()) if inflow.size else 0.0
        iy, ix = np.nonzero(goal_cells)
        for j, i in zip(iy.tolist(), ix.tolist()):
            faces = (
                (0, not_goal[j, i - 1] if i > 0 else False, np.sign(gx - i * h), w_wall[j, i], -1.0),
                (1, not_goal[j, i + 1] if i + 1 < nx else False, np.sign(gx - (i + 1) * h), e_wall[j, i], 1.0),
                (2, not_goal[j - 1, i] if j > 0 else False, np.sign(gy - j * h), s_wall[j, i], -1.0),
                (3, not_goal[j + 1, i] if j + 1 < ny else False, np.sign(gy - (j + 1) * h), n_wall[j, i], 1.0),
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
        labels, n = ndimage.label(src)
        cu = 0.5 * (rt[..., 0] + rt[..., 1])
        cv = 0.5 * (rt[..., 2] + rt[..., 3])
        for k in range(1, n + 1):
            m = labels == k
            d = np.array([cu[m].mean(), cv[m].mean()])
            # the steepest outgoing face: the largest outflow west / south / east / north
            cand = np.concatenate([rt[m][:, :4].min(axis=0)[[0, 2]], rt[m][:, :4].max(axis=0)[[1, 3]]])
            best = int(np.argmax(np.abs(cand)))
            axis = 0 if abs(d[0]) >= abs(d[1]) else 1
            d_face = (2 if d[0] > 0 else 0) if axis == 0 else (3 if d[1] > 0 else 1)
            if d_face != best or not np.hypot(*d) > 0:
                d = np.zeros(2)
                d[best % 2] = cand[best]
            for c_lo, c_hi, comp, lo_wall, hi_wall in ((0, 1, 0, w_wall, e_wall), (2, 3, 1, s_wall, n_wall)):
                lo = np.where(lo_wall[m] & (d[comp] < 0), 0.0, d[comp])
                hi = np.where(hi_wall[m] & (d[comp] > 0), 0.0, d[comp])
                rt[m, c_lo], rt[m, c_hi] = lo, hi

    # ---- cells off the domain: push out toward free neighbours
    off = ~domain
    if off.any():
        mag = np.where(domain, np.abs(rt[..., :4]).max(axis=2), 0.0)
        mw, me = _shift(mag, 0, -1), _shift(mag, 0, 1)
        ms, mn = _shift(mag, -1, 0), _shift(mag, 1, 0)
        u_lo = np.where(w_open, -mw, np.where(e_open, me, 0.0))
        u_hi = np.where(e_open, me, np.where(w_open, -mw, 0.0))
        v_lo = np.where(s_open, -ms, np.where(n_open, mn, 0.0))
        v_hi = np.where(n_open, mn, np.where(s_open, -ms, 0.0))
        # corner-only cells (no face neighbour in the domain): toward the diagonal neighbours
        none = off & ~(w_open | e_open | s_open | n_open)
        if none.any():
            sx = np.zeros((ny, nx))
            sy = np.zeros((ny, nx))
            md = np.zeros((ny, nx))
            for dy in (-1, 1):
                for dx in (-1, 1):
                    nb = _shift(domain, dy, dx)
                    sx += dx * nb
                    sy += dy * nb
                    md = np.maximum(md, np.where(nb, _shift(mag, dy, dx), 0.0))
            u_lo = np.where(none, np.sign(sx) * md, u_lo)
            u_hi = np.where(none, np.sign(sx) * md, u_hi)
            v_lo = np.where(none, np.sign(sy) * md, v_lo)
            v_hi = np.where(none, np.sign(sy) * md, v_hi)
        rt[off, 0], rt[off, 1], rt[off, 2], rt[off, 3] = u_lo[off], u_hi[off], v_lo[off], v_hi[off]
    return rt


def _axis_np(lo, hi, z, s):
    with np.errstate(invalid="ignore", divide="ignore"):
        kinked = np.where(s < z, lo * (z - s) / np.where(z > 0, z, 1.0), hi * (s - z) / np.where(z < 1, 1.0 - z, 1.0))
    return np.where(z < 0.0, lo + (hi - lo) * s, kinked)


def sample_faces(rt: np.ndarray, h: float, points) -> np.ndarray:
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


def centre_values(rt: np.ndarray) -> np.ndarray:
    """The face-flux guidance at every cell centre ``(ny, nx, 2)`` [1/m]: what the lab's arrows
    draw, and for ordinary cells exactly the central difference of the potential."""
    return np.stack([_axis_np(rt[..., 0], rt[..., 1], rt[..., 4], 0.5),
                     _axis_np(rt[..., 2], rt[..., 3], rt[..., 5], 0.5)], axis=-1)


@njit(cache=True, inline="always")
def _axis(lo, hi, z, s):
    if z < 0.0:
        return lo + (hi - lo) * s
    if s < z:
        return lo * (z - s) / z
    return hi * (s - z) / (1.0 - z)


@njit(cache=True, inline="always")
def sample_rt(rt, ih, x, y):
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

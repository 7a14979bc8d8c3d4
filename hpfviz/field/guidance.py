"""Gradient, bilinear sampling, the kinematic trace (eq. 2) and flatness statistics.

Pure numpy.  Conventions (NOTES §1):

* Per cell, ``descent = -grad V`` [1/m] from central differences of the *face* differences:
  across a face to a domain neighbour the difference is ``V_nb - V_i``; across a Neumann wall
  it is 0 (insulating); across a Dirichlet wall it is ``1 - V_i`` (the wall value).  With face
  conductances ``c`` (NAHPF) each face difference is weighted by ``c`` so the descent is the
  current density ``-Sigma grad V``; for unit conductance this is exactly ``-grad V``.
* Sampling between cells is bilinear; a stencil corner in an obstacle takes a *ghost* value:
  its free partner's vector with the normal component reflected, so the interpolated normal
  component vanishes on the wall face (no flux into obstacles) — see :func:`sample_reflected`.
* ``descent := 0`` on the goal cells, so the goal is an exact equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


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


def cell_descent(
    V: np.ndarray,
    domain: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    h: float,
    wall_c: float = 0.0,
    wall_value: float = 1.0,
) -> np.ndarray:
    """``-grad V`` per domain cell ``(ny, nx, 2)`` [1/m] (0 off the domain)."""
    dx, dy = face_differences(V, domain, cx, cy, wall_c, wall_value)
    g = np.zeros(V.shape + (2,))
    g[..., 0] = -(dx[:, 1:] + dx[:, :-1]) / (2.0 * h)
    g[..., 1] = -(dy[1:, :] + dy[:-1, :]) / (2.0 * h)
    g[~domain] = 0.0
    return g


def start_descent(g: np.ndarray, start_cells: np.ndarray, domain: np.ndarray, h: float, start) -> np.ndarray:
    """Give the start cells ``(ny, nx)`` of ``g (ny, nx, 2)`` one descent vector per 4-connected
    start component (returns a copy) [1/m].

    The start disk is the V = 1 source (eq. 1): every neighbour points away from it and the
    central difference on a start cell mostly cancels (0 inside a multi-cell disk), so the
    bilinear sample at a start point off the cell centre could point *away* from the goal.
    The wanted vector ``d`` is the mean of the component's central-difference vectors: the
    flux-weighted mean of its outgoing face fluxes (internal faces carry none), i.e. the
    outflow direction.  The component's cells get the one vector ``u`` for which the plain
    bilinear sample (as :func:`bilinear` and the compiled sim) *at the start point* ``start``
    (x, y) [m] equals ``d``:  ``u = (d - sum_k w_k g_k) / W``, ``W`` the start cells' weight in
    the stencil, ``w_k g_k`` the other corners.  For a start at a cell centre this leaves the
    field exactly as solved; components not holding the start point get ``d``."""
    from scipy import ndimage

    out = g.copy()
    s = start_cells & domain
    if not s.any():
        return out
    ny, nx = s.shape
    labels, n = ndimage.label(s)
    fx = min(max(float(start[0]) / h - 0.5, 0.0), nx - 1.0)
    fy = min(max(float(start[1]) / h - 0.5, 0.0), ny - 1.0)
    i0, j0 = min(int(np.floor(fx)), max(nx - 2, 0)), min(int(np.floor(fy)), max(ny - 2, 0))
    tx, ty = fx - i0, fy - j0
    corners = [(j0, i0, (1 - tx) * (1 - ty)), (j0, min(i0 + 1, nx - 1), tx * (1 - ty)),
               (min(j0 + 1, ny - 1), i0, (1 - tx) * ty), (min(j0 + 1, ny - 1), min(i0 + 1, nx - 1), tx * ty)]
    for k in range(1, n + 1):
        m = labels == k
        d = g[m].mean(axis=0)
        W, acc = 0.0, np.zeros(2)
        for jj, ii, w in corners:
            if labels[jj, ii] == k:
                W += w
            else:
                acc += w * g[jj, ii]
        out[m] = (d - acc) / W if W > 0.05 else d
    return out


def clip_border(g: np.ndarray, domain: np.ndarray) -> np.ndarray:
    """Wall reflection at the world's outer border, for clamped samplers (returns a copy).

    Samplers that clamp to the outermost cell centres (the compiled sim, hpfviz.sim.kernels)
    see the border cell's vector unchanged out to the world's edge, so an outward normal
    component there carries the flow across the border.  The outer border is a wall (zero
    normal flux, eq. 1): on the domain cells of the first/last column the outward x component
    is set to 0, on the first/last row the outward y component.  The flow then cannot cross
    the line of the border cells' centres, and :func:`sample_reflected` (which reflects at the
    border face) agrees."""
    out = g.copy()
    d = domain
    out[:, 0, 0] = np.where(d[:, 0], np.maximum(out[:, 0, 0], 0.0), out[:, 0, 0])
    out[:, -1, 0] = np.where(d[:, -1], np.minimum(out[:, -1, 0], 0.0), out[:, -1, 0])
    out[0, :, 1] = np.where(d[0, :], np.maximum(out[0, :, 1], 0.0), out[0, :, 1])
    out[-1, :, 1] = np.where(d[-1, :], np.minimum(out[-1, :, 1], 0.0), out[-1, :, 1])
    return out


def goal_weight(goal_cells: np.ndarray, h: float, points: np.ndarray) -> np.ndarray:
    """Bilinear weight ``(N,)`` of the goal-cell corners in the stencil of each point (the
    same stencil and clamping as :func:`sample_reflected`; 0 far from the goal)."""
    ny, nx = goal_cells.shape
    gp = np.zeros((ny + 2, nx + 2))
    gp[1:-1, 1:-1] = goal_cells
    p = np.nan_to_num(np.atleast_2d(np.asarray(points, dtype=float)))
    fx = np.clip(p[:, 0], 0.0, nx * h) / h + 0.5
    fy = np.clip(p[:, 1], 0.0, ny * h) / h + 0.5
    i0 = np.clip(np.floor(fx).astype(np.int64), 0, nx)
    j0 = np.clip(np.floor(fy).astype(np.int64), 0, ny)
    tx, ty = fx - i0, fy - j0
    return (gp[j0, i0] * (1 - tx) * (1 - ty) + gp[j0, i0 + 1] * tx * (1 - ty)
            + gp[j0 + 1, i0] * (1 - tx) * ty + gp[j0 + 1, i0 + 1] * tx * ty)


def goal_guidance(g: np.ndarray, points: np.ndarray, goal, goal_cells: np.ndarray, h: float,
                  scale: float) -> np.ndarray:
    """Guidance ``(N, 2)`` [1/m] near the goal *point*, from the plain samples ``g (N, 2)``
    (which see 0 on the goal cells) at ``points (N, 2)`` [m].

    The goal cells are V = 0 sinks whose descent is 0 (NOTES §1), so a goal point off the cell
    centre would be missed by up to half a cell.  Here every goal-cell corner of a bilinear
    stencil takes the per-query vector ``R(p) = scale (goal - p) / h`` (pointing at the goal
    point, ``scale`` [1/m] the typical |descent| next to the goal cells) instead of 0; inside
    the cell containing the goal point the result is blended into ``R`` with the tent weight
    ``w`` (1 at the goal point, 0 on the cell's edges):  ``G = (1 - w) G1 + w R``.  So the
    guidance is continuous everywhere, points at the goal point inside its cell and vanishes
    exactly there (the equilibrium is the goal point, not the cell centre)."""
    p = np.nan_to_num(np.atleast_2d(np.asarray(points, dtype=float)))  # NaN samples the lower-left corner
    ny, nx = goal_cells.shape
    p = np.column_stack([np.clip(p[:, 0], 0.0, nx * h), np.clip(p[:, 1], 0.0, ny * h)])
    gx, gy = float(goal[0]), float(goal[1])
    R = scale * (np.array([gx, gy]) - p) / h
    G = g + goal_weight(goal_cells, h, p)[:, None] * R
    ix, iy = min(max(int(gx // h), 0), nx - 1), min(max(int(gy // h), 0), ny - 1)
    x0, y0 = ix * h, iy * h

    def tent(q, lo, c):
        a, b = max(c - lo, 1e-12 * h), max(lo + h - c, 1e-12 * h)
        return np.clip(np.where(q < c, (q - lo) / a, (lo + h - q) / b), 0.0, 1.0)

    inside = (np.floor(p[:, 0] / h) == ix) & (np.floor(p[:, 1] / h) == iy)
    w = np.where(inside, tent(p[:, 0], x0, gx) * tent(p[:, 1], y0, gy), 0.0)[:, None]
    return (1.0 - w) * G + w * R


def sample_reflected(g: np.ndarray, free: np.ndarray, h: float, points: np.ndarray) -> np.ndarray:
    """Bilinear samples of the per-cell vectors ``g (ny, nx, 2)`` at world ``points (N, 2)``
    [m], with walls handled per query (NOTES §1, ghost gradient with reflected normal):

    each of the four stencil corners that is not ``free`` (an obstacle, an unreachable cell,
    or outside the world) takes a ghost built from its partner corners on the query's side:
    its x component is the horizontal partner's x reflected (the face between them is a wall;
    else the vertical partner's x copied as a tangential component, else the diagonal's
    reflected, else 0), and its y component likewise with the vertical partner.  So the interpolated normal component vanishes
    on every wall face, also for walls one cell thin (a stored ghost cell could not serve both
    sides).  Points are clamped to the world; NaN coordinates sample the lower-left corner.
    """
    ny, nx = free.shape
    gp = np.zeros((ny + 2, nx + 2, 2))
    gp[1:-1, 1:-1] = np.where(free[..., None], g, 0.0)
    fp = np.zeros((ny + 2, nx + 2), dtype=bool)
    fp[1:-1, 1:-1] = free
    p = np.nan_to_num(np.atleast_2d(np.asarray(points, dtype=float)))
    px = np.clip(p[:, 0], 0.0, nx * h)
    py = np.clip(p[:, 1], 0.0, ny * h)
    fx = px / h + 0.5  # fractional index in the padded array
    fy = py / h + 0.5
    i0 = np.clip(np.floor(fx).astype(np.int64), 0, nx)
    j0 = np.clip(np.floor(fy).astype(np.int64), 0, ny)
    tx = (fx - i0)[:, None]
    ty = (fy - j0)[:, None]
    idx = {"A": (j0, i0), "B": (j0, i0 + 1), "C": (j0 + 1, i0), "D": (j0 + 1, i0 + 1)}
    v = {k: gp[jj, ii] for k, (jj, ii) in idx.items()}
    f = {k: fp[jj, ii] for k, (jj, ii) in idx.items()}
    partners = {"A": ("B", "C", "D"), "B": ("A", "D", "C"), "C": ("D", "A", "B"), "D": ("C", "B", "A")}
    out = {}
    for k, (hk, vk, dk) in partners.items():
        fh, fv, fd = f[hk], f[vk], f[dk]
        # x: normal to the face shared with the horizontal partner
        gx = np.where(fh, -v[hk][:, 0], np.where(fv, v[vk][:, 0], np.where(fd, -v[dk][:, 0], 0.0)))
        # y: normal to the face shared with the vertical partner
        gy = np.where(fv, -v[vk][:, 1], np.where(fh, v[hk][:, 1], np.where(fd, -v[dk][:, 1], 0.0)))
        out[k] = np.where(f[k][:, None], v[k], np.stack([gx, gy], axis=1))
    return (out["A"] * (1 - tx) * (1 - ty) + out["B"] * tx * (1 - ty)
            + out["C"] * (1 - tx) * ty + out["D"] * tx * ty)


def add_ghosts(g: np.ndarray, domain: np.ndarray) -> np.ndarray:
    """Fill non-domain cells next to the domain with ghost vectors ``(ny, nx, 2)``: x from the
    free left/right neighbours, y from the lower/upper ones, each with the neighbour's normal
    magnitude pointing out of the wall toward it; a component with no such neighbour takes
    the tangential mean of the others (diagonal-only cells point out along both axes).  Plain
    bilinear sampling of the result then has no flow into any wall face of walls at least two
    cells thick, inside corners included, and leads back out from inside a wall; for one-cell
    walls the two sides share the ghost, which :func:`sample_reflected` avoids.  One compiled
    pass."""
    out = np.ascontiguousarray(g, dtype=float).copy()
    _add_ghosts_kernel(np.ascontiguousarray(g, dtype=float), np.ascontiguousarray(domain, dtype=np.bool_), out)
    return out


@njit(cache=True)
def _add_ghosts_kernel(g, domain, out):
    ny, nx = domain.shape
    for iy in range(ny):
        for ix in range(nx):
            if domain[iy, ix]:
                continue
            # x component from the free neighbours across a vertical face, y from those across
            # a horizontal one; a component with no such neighbour takes the tangential mean
            # of the others.  The normal component has the neighbour's magnitude and points
            # out of the wall, toward that neighbour: along the face the sampled normal flow
            # is then 0 where the free side runs into the wall and unchanged where it leaves,
            # and inside the wall the flow always leads back out.  (A plain reflected mean of
            # all neighbours gave inside corners a ghost carrying the flow round the corner
            # *into* the wall, and reflection pulled a robot that crossed a face by an RK4 step
            # further in: the kinematic sim cut up to 0.1 m into obstacles.)
            nxr = 0.0; txr = 0.0; cxn = 0  # across vertical faces: normal (x), tangential (y)
            nyr = 0.0; tyr = 0.0; cyn = 0  # across horizontal faces: normal (y), tangential (x)
            if ix + 1 < nx and domain[iy, ix + 1]:
                nxr += abs(g[iy, ix + 1, 0]); txr += g[iy, ix + 1, 1]; cxn += 1
            if ix - 1 >= 0 and domain[iy, ix - 1]:
                nxr -= abs(g[iy, ix - 1, 0]); txr += g[iy, ix - 1, 1]; cxn += 1
            if iy + 1 < ny and domain[iy + 1, ix]:
                nyr += abs(g[iy + 1, ix, 1]); tyr += g[iy + 1, ix, 0]; cyn += 1
            if iy - 1 >= 0 and domain[iy - 1, ix]:
                nyr -= abs(g[iy - 1, ix, 1]); tyr += g[iy - 1, ix, 0]; cyn += 1
            if cxn > 0 or cyn > 0:
                out[iy, ix, 0] = nxr / cxn if cxn > 0 else tyr / cyn
                out[iy, ix, 1] = nyr / cyn if cyn > 0 else txr / cxn
                continue
            ax = 0.0; ay = 0.0; c = 0
            for dy in (-1, 1):
                for dx in (-1, 1):
                    jy, jx = iy + dy, ix + dx
                    if 0 <= jy < ny and 0 <= jx < nx and domain[jy, jx]:  # outward: toward it
                        ax += dx * abs(g[jy, jx, 0]); ay += dy * abs(g[jy, jx, 1]); c += 1
            if c > 0:
                out[iy, ix, 0] = ax / c
                out[iy, ix, 1] = ay / c


def bilinear(arr: np.ndarray, h: float, points: np.ndarray) -> np.ndarray:
    """Plain bilinear samples of cell-centred ``arr (ny, nx, k)`` at world ``points (N, 2)``
    [m] (no wall treatment); points outside the world are clamped to the nearest centre."""
    ny, nx = arr.shape[:2]
    p = np.nan_to_num(np.atleast_2d(np.asarray(points, dtype=float)))
    fx = np.clip(p[:, 0] / h - 0.5, 0.0, nx - 1.0)
    fy = np.clip(p[:, 1] / h - 0.5, 0.0, ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(np.int64), max(nx - 2, 0))
    j0 = np.minimum(np.floor(fy).astype(np.int64), max(ny - 2, 0))
    i1 = np.minimum(i0 + 1, nx - 1)
    j1 = np.minimum(j0 + 1, ny - 1)
    tx = (fx - i0)[:, None]
    ty = (fy - j0)[:, None]
    return (
        arr[j0, i0] * (1 - tx) * (1 - ty)
        + arr[j0, i1] * tx * (1 - ty)
        + arr[j1, i0] * (1 - tx) * ty
        + arr[j1, i1] * tx * ty
    )


def unitize(v: np.ndarray) -> np.ndarray:
    """Row-wise unit vectors of ``v (N, 2)``; 0 where the norm is 0 (or not finite)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(n > 0, v / np.where(n > 0, n, 1.0), 0.0)
    return np.nan_to_num(u)


@dataclass
class TraceBatch:
    """Kinematic traces of many starts.  ``reached (N,)`` bool, ``steps (N,)`` int,
    ``end (N, 2)`` [m] final points, ``entered_obstacle (N,)`` bool (a point of the path lies
    in a blocked cell or outside the world), ``length (N,)`` [m] path lengths."""

    reached: np.ndarray
    steps: np.ndarray
    end: np.ndarray
    entered_obstacle: np.ndarray
    length: np.ndarray



@njit(cache=True)
def _corner(gp, fp, j, i, jh, ih, jv, iv, jd, id_):
    if fp[j, i]:
        return gp[j, i, 0], gp[j, i, 1]
    fh, fv, fd = fp[jh, ih], fp[jv, iv], fp[jd, id_]
    if fh:
        gx = -gp[jh, ih, 0]
    elif fv:
        gx = gp[jv, iv, 0]
    elif fd:
        gx = -gp[jd, id_, 0]
    else:
        gx = 0.0
    if fv:
        gy = -gp[jv, iv, 1]
    elif fh:
        gy = gp[jh, ih, 1]
    elif fd:
        gy = -gp[jd, id_, 1]
    else:
        gy = 0.0
    return gx, gy


@njit(cache=True)
def _sample1(gp, fp, h, px, py):
    """Scalar twin of :func:`sample_reflected` on the padded arrays."""
    ny = fp.shape[0] - 2
    nx = fp.shape[1] - 2
    px = min(max(px, 0.0), nx * h)
    py = min(max(py, 0.0), ny * h)
    fx = px / h + 0.5
    fy = py / h + 0.5
    i0 = min(max(int(np.floor(fx)), 0), nx)
    j0 = min(max(int(np.floor(fy)), 0), ny)
    tx = fx - i0
    ty = fy - j0
    i1, j1 = i0 + 1, j0 + 1
    ax, ay = _corner(gp, fp, j0, i0, j0, i1, j1, i0, j1, i1)
    bx, by = _corner(gp, fp, j0, i1, j0, i0, j1, i1, j1, i0)
    cx, cy = _corner(gp, fp, j1, i0, j1, i1, j0, i0, j0, i1)
    dx, dy = _corner(gp, fp, j1, i1, j1, i0, j0, i1, j0, i0)
    wa, wb, wc, wd = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty
    return ax * wa + bx * wb + cx * wc + dx * wd, ay * wa + by * wb + cy * wc + dy * wd


@njit(cache=True)
def _blocked_at(blocked, h, x, y):
    ny, nx = blocked.shape
    ix = int(np.floor(x / h))
    iy = int(np.floor(y / h))
    if ix < 0 or iy < 0 or ix >= nx or iy >= ny:
        return True
    return blocked[iy, ix]


@njit(cache=True)
def _unit(gx, gy):
    n = np.sqrt(gx * gx + gy * gy)
    if not (n > 0.0) or not np.isfinite(n):
        return 0.0, 0.0
    return gx / n, gy / n


@njit(cache=True)
def _trace_kernel(gp, fp, blocked, h, starts, goal_x, goal_y, radius, step, max_steps, path,
                  reached, steps, end, entered, length):
    """Normalised-step RK2 (midpoint) traces; ``path`` (max_steps+1, 2) is filled for start 0
    when it has that many rows (else ignored)."""
    keep = path.shape[0] == max_steps + 1
    for n in range(starts.shape[0]):
        x, y = starts[n, 0], starts[n, 1]
        if keep and n == 0:
            path[0, 0], path[0, 1] = x, y
        entered[n] = _blocked_at(blocked, h, x, y)
        k = 0
        L = 0.0
        done = (x - goal_x) ** 2 + (y - goal_y) ** 2 <= radius * radius
        reached[n] = done
        while not done and k < max_steps:
            ux, uy = _unit(*_sample1(gp, fp, h, x, y))
            if ux == 0.0 and uy == 0.0:
                break
            vx, vy = _unit(*_sample1(gp, fp, h, x + 0.5 * step * ux, y + 0.5 * step * uy))
            if vx == 0.0 and vy == 0.0:
                vx, vy = ux, uy
            qx, qy = x + step * vx, y + step * vy
            if _blocked_at(blocked, h, qx, qy):
                # slide along the wall: keep the axis component that stays free, else a quarter step
                if abs(vx) > 1e-3 and not _blocked_at(blocked, h, x + step * vx, y):
                    qx, qy = x + step * vx, y
                elif abs(vy) > 1e-3 and not _blocked_at(blocked, h, x, y + step * vy):
                    qx, qy = x, y + step * vy
                elif not _blocked_at(blocked, h, x + 0.25 * step * vx, y + 0.25 * step * vy):
                    qx, qy = x + 0.25 * step * vx, y + 0.25 * step * vy
                else:
                    break
            L += np.sqrt((qx - x) ** 2 + (qy - y) ** 2)
            x, y = qx, qy
            k += 1
            if keep and n == 0:
                path[k, 0], path[k, 1] = x, y
            if _blocked_at(blocked, h, x, y):
                entered[n] = True
            if (x - goal_x) ** 2 + (y - goal_y) ** 2 <= radius * radius:
                reached[n] = True
                done = True
        steps[n] = k
        end[n, 0], end[n, 1] = x, y
        length[n] = L


def trace_batch(g, free, blocked, h, starts, goal, goal_radius, *, step, max_steps, keep_path=False):
    """Integrate ``x' = -grad V / |grad V|`` (eq. 2 with a normalised step) from ``starts (N, 2)``.

    ``g (ny, nx, 2)`` per-cell descent, sampled as :func:`sample_reflected`.  Midpoint (RK2)
    steps of length ``step`` [m].  A step whose end falls in a blocked cell is replaced by its
    axis component that stays free (sliding along the wall), else a quarter step; a trace that
    cannot move, or meets |grad V| = 0, stops.  Returns a :class:`TraceBatch` (and the path
    ``(M, 2)`` of the first start when ``keep_path``).
    """
    ny, nx = free.shape
    gp = np.zeros((ny + 2, nx + 2, 2))
    gp[1:-1, 1:-1] = np.where(free[..., None], g, 0.0)
    fp = np.zeros((ny + 2, nx + 2), dtype=np.bool_)
    fp[1:-1, 1:-1] = free
    st = np.ascontiguousarray(np.atleast_2d(np.asarray(starts, dtype=float)))
    N = len(st)
    path = np.zeros((max_steps + 1 if keep_path else 0, 2))
    res = TraceBatch(reached=np.zeros(N, dtype=np.bool_), steps=np.zeros(N, dtype=np.int64),
                     end=np.zeros((N, 2)), entered_obstacle=np.zeros(N, dtype=np.bool_), length=np.zeros(N))
    _trace_kernel(gp, fp, np.ascontiguousarray(blocked, dtype=np.bool_), float(h), st, float(goal[0]),
                  float(goal[1]), float(goal_radius), float(step), int(max_steps), path, res.reached, res.steps,
                  res.end, res.entered_obstacle, res.length)
    if keep_path:
        return res, path[: res.steps[0] + 1].copy()
    return res


@dataclass
class FieldStats:
    """Flatness of a solved field (NOTES §1).

    ``min_grad`` [1/m]: min of the raw |grad V| over reachable non-goal cells; ``median_grad``
    [1/m]; ``flat_cells``: reachable non-goal cells whose raw |grad V| h is below round-off
    (``ROUNDOFF`` = 64 eps, V is O(1)) or below 10x the solver's relative residual (noise);
    ``free_cells``: reachable (solved) cells;
    ``unreachable_cells``: free cells not 4-connected to the goal; ``remedy``: the flatness
    remedy used for ``descent``; ``remedy_levels``: nested relative solves it took;
    ``flat_cells_after``: cells whose remedied descent is exactly 0; ``min_descent`` [1/m]:
    min |descent| of the remedied field."""

    min_grad: float
    median_grad: float
    flat_cells: int
    free_cells: int
    unreachable_cells: int
    remedy: str = "none"
    remedy_levels: int = 0
    flat_cells_after: int = 0
    min_descent: float = 0.0


ROUNDOFF = 64 * np.finfo(float).eps
"""Relative size of a potential difference below which double precision cannot resolve it."""

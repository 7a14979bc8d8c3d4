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
    ``end (N, 2)`` [m] final points, ``entered_obstacle (N,)`` bool, ``length (N,)`` [m]."""

    reached: np.ndarray
    steps: np.ndarray
    end: np.ndarray
    entered_obstacle: np.ndarray
    length: np.ndarray


def trace_batch(
    guide,
    blocked: np.ndarray,
    h: float,
    starts: np.ndarray,
    goal,
    goal_radius: float,
    *,
    step: float,
    max_steps: int,
    keep_path: bool = False,
):
    """Integrate ``x' = -grad V / |grad V|`` (eq. 2 with a normalised step) for ``starts (N, 2)``.

    ``guide(points (M, 2)) -> (M, 2)`` unit descent.  Midpoint (RK2) steps of length ``step``
    [m].  A step whose end falls in a blocked cell is replaced by its axis-aligned component
    that stays free (sliding along the wall), else halved; a trace that cannot move stops.
    Returns a :class:`TraceBatch` (and the list of paths when ``keep_path``).
    """
    ny, nx = blocked.shape
    x = np.array(np.atleast_2d(starts), dtype=float)
    N = len(x)
    g = np.asarray(goal, dtype=float)
    done = np.zeros(N, dtype=bool)
    reached = np.zeros(N, dtype=bool)
    steps = np.zeros(N, dtype=np.int64)
    length = np.zeros(N)
    entered = np.zeros(N, dtype=bool)
    paths = [[p.copy()] for p in x] if keep_path else None

    def is_blocked(p):
        ix = np.floor(p[:, 0] / h).astype(np.int64)
        iy = np.floor(p[:, 1] / h).astype(np.int64)
        out = (ix < 0) | (iy < 0) | (ix >= nx) | (iy >= ny)
        ixc, iyc = np.clip(ix, 0, nx - 1), np.clip(iy, 0, ny - 1)
        return out | blocked[iyc, ixc]

    entered |= is_blocked(x)
    reached |= np.linalg.norm(x - g, axis=1) <= goal_radius
    done |= reached
    for _ in range(max_steps):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        p = x[act]
        d1 = guide(p)
        mid = p + 0.5 * step * d1
        d2 = guide(mid)
        d = unitize(np.where(np.linalg.norm(d2, axis=1, keepdims=True) > 0, d2, d1))
        stuck = np.linalg.norm(d, axis=1) == 0
        q = p + step * d
        bad = is_blocked(q)
        if bad.any():
            for comp in (0, 1):
                alt = p.copy()
                alt[:, comp] += step * d[:, comp]
                ok = bad & ~is_blocked(alt) & (np.abs(d[:, comp]) > 1e-3)
                q[ok] = alt[ok]
                bad &= ~ok
            half = p + 0.25 * step * d
            ok = bad & ~is_blocked(half)
            q[ok] = half[ok]
            bad &= ~ok
            q[bad] = p[bad]
            stuck |= bad
        length[act] += np.linalg.norm(q - p, axis=1)
        x[act] = q
        steps[act] += 1
        if keep_path:
            for k, i in enumerate(act):
                paths[i].append(q[k].copy())
        r = np.linalg.norm(q - g, axis=1) <= goal_radius
        reached[act] |= r
        done[act] |= r | stuck
    res = TraceBatch(reached=reached, steps=steps, end=x, entered_obstacle=entered, length=length)
    if keep_path:
        return res, [np.array(pp) for pp in paths]
    return res


@dataclass
class FieldStats:
    """Flatness of a solved field (NOTES §1).

    ``min_grad`` [1/m]: min of the raw |grad V| over reachable non-goal cells; ``median_grad``
    [1/m]; ``flat_cells``: reachable non-goal cells whose raw |grad V| h is below round-off
    (``ROUNDOFF`` = 64 eps, V is O(1)); ``free_cells``: reachable (solved) cells;
    ``unreachable_cells``: free cells not 4-connected to the goal; ``remedy``: the flatness
    remedy used for ``descent``; ``remedy_levels``: nested relative solves it took;
    ``flat_cells_after`` / ``min_descent`` [1/m]: the same measures on the remedied descent."""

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

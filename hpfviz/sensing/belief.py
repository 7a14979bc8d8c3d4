"""What the robot believes about the world: an occupancy grid on the field's grid.

Every cell is ``UNKNOWN``, ``FREE`` or ``OCCUPIED``.  The outer walls are known from the start
(they are the field's border, outside the grid), so a return from the wall marks nothing; every
other cell starts unknown.  The rules (docs/sensing.md has the reasons):

* **Seen free** -- the cells a ray crosses before its return (or, without one, up to its range),
  by exact grid traversal (:func:`hpfviz.sensing.raygrid.grid_walk`).  A cell the ray only
  touches at its end is not crossed; an unknown cell once crossed stays known.
* **Remembered hits** -- every obstacle return p is remembered (one per *probe cell*, the cell
  of its probe point: see below) with its surface normal n when the neighbouring returns give
  one (:mod:`hpfviz.sensing.surface`).  A remembered hit blocks, by the rasterisation rule of
  :mod:`hpfviz.field.grid` (a cell is blocked when its centre lies in the obstacle grown by
  ``inflate``), the cells whose centre lies within ``inflate`` of p; and the first layer of the
  obstacle behind p -- the centres ``0 <= (c - p).n <= LAYER_DEPTH`` cells deep and within
  ``LAYER_HALF_WIDTH`` cells of p along the surface -- or, with no normal, the cell the ray is in
  just after p; and its probe cell once a return's probe point fell near that cell's centre
  (:data:`PROBE_CENTRE`).  A cell is **occupied** while any remembered hit blocks it, free when it has
  been seen free and nothing blocks it, unknown otherwise.  So within one scan occupied wins.
* **Forgetting** -- a remembered hit is dropped (the mover that was there has left) once rays
  of ``clear_after`` scans, with no new hit in its probe cell meanwhile, have passed within
  ``clear_radius`` of its probe point and on past it.  The probe point lies half a cell behind
  the surface, inside a static obstacle, where no free ray can pass; the cells it blocked are
  then free again if seen free, and re-blocked by any other remembered hit covering them.
  Static obstacles thus keep their cells from scan to scan instead of flickering, while the
  cells a mover has left are cleared when a ray passes through them again.
* A return counts as the wall when its range reaches the wall along that ray, within
  ``wall_tolerance`` [m].

:meth:`Belief.update` returns a :class:`BeliefDiff` (the flat indices whose state changed and
their new values) or None when nothing changed; :func:`replay` rebuilds the visible belief at
any time from the diffs.  :meth:`Belief.blocked` is the mask a field solve uses
(``unknown='free'``: unknown counts as free, the optimistic assumption; ``'blocked'``: as blocked).

Soundness with noise off (tests/sensing/test_belief.py): when ``inflate`` is at least half a
cell diagonal, every occupied cell is blocked in the true rasterised mask too (rects, circles,
and map cells: shapes whose ``inflate`` is a true margin), because then every cell a hit blocks
has its centre within ``inflate`` of an obstacle point.  With a smaller margin the layer rule
matches the mask on faces at least a cell thick; on thinner obstacles and at corners a layer
cell may have its centre just outside the obstacle (never farther than a cell from it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from ..field.grid import Grid
from .lidar import LidarSpec, Scan
from .raygrid import EPS, grid_walk
from .surface import PROBE_DEPTH, scan_returns

UNKNOWN, FREE, OCCUPIED = 0, 1, 2

#: With a surface normal, a hit blocks the cell centres behind the surface up to LAYER_DEPTH cells
#: deep and LAYER_HALF_WIDTH cells to either side of the hit point (the first layer of the obstacle).
LAYER_DEPTH, LAYER_HALF_WIDTH = 1.0, 0.75
#: From an inflate of half a cell diagonal on, the disk around a hit covers the cell the hit lies
#: in, so the layer behind the surface (which a wrong normal can misplace) is not added.
_HALF_DIAGONAL = math.sqrt(0.5)

#: Scans that must pass through a remembered hit's probe point (with no new hit there) to drop it.
CLEAR_AFTER = 2

#: How close [cells] a ray must pass a probe point to pass through it.
CLEAR_RADIUS = 0.25

# a cell's flags: what this update found (cleared after it), and two that persist between updates
_CROSSED, _HIT, _CLEAR, _DIRTY, _CENTRE, _SEEN_NOW = 1, 2, 4, 8, 16, 32
_THIS_UPDATE = 63
_SEEN, _RECORD = 64, 128  # a ray crossed it; the probe point of a remembered hit lies in it

#: A return whose probe point lies on its ray (a return within 60 deg of head-on) and within
#: PROBE_CENTRE cells of its probe cell's centre makes its record block that cell as well: the
#: layer of an oblique return can miss the cell its own probe point lies in, a one-cell hole in a
#: wall that stays unknown (the probe cell has its record already) and that a robot heading for it
#: (unknown = free) drives into.  Only with a margin below half a cell diagonal (the first-layer
#: regime) or of at least PROBE_DEPTH + PROBE_CENTRE cells, and there only for a return within the
#: margin of that centre (an oblique ray's probe point lies up to PROBE_DEPTH / HEAD_ON cells
#: beyond its return).
PROBE_CENTRE = 0.35


@dataclass(frozen=True, eq=False)
class BeliefDiff:
    """The cells one update changed: flat indices into ``(ny, nx)`` (ascending) and their new values."""

    t: float
    indices: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return len(self.indices)


@njit(cache=True)
def _touch(c, bits, flags, touched, nt):
    if not flags[c] & _THIS_UPDATE:
        touched[nt] = c
        nt += 1
    flags[c] |= bits
    return nt


@njit(cache=True)
def _cover(rec, sign, nx, ny, h, inflate, rp, rq, rn, rhc, rpc, cover, flags, touched, nt):
    """Add (``sign`` = 1) or remove (-1) the cells remembered hit ``rec`` blocks, each once."""
    px, py = rp[rec, 0], rp[rec, 1]
    nxv, nyv, has_n = rq[rec, 2], rq[rec, 3], rn[rec]
    r2 = inflate * inflate * (1.0 - 1e-9)  # a hair inside the disk: never a centre on its rim
    reach = max(inflate, (LAYER_DEPTH + LAYER_HALF_WIDTH) * h)
    i0 = max(int(math.floor((px - reach) / h - 0.5)), 0)
    i1 = min(int(math.ceil((px + reach) / h - 0.5)), nx - 1)
    j0 = max(int(math.floor((py - reach) / h - 0.5)), 0)
    j1 = min(int(math.ceil((py + reach) / h - 0.5)), ny - 1)
    # the probe cell's centre lies within (PROBE_DEPTH + PROBE_CENTRE) h of the hit: blocked where that
    # is within the margin, or in the first-layer regime (whose cells lie as far); not in between
    probe_ok = inflate < _HALF_DIAGONAL * h or inflate >= (PROBE_DEPTH + PROBE_CENTRE) * h
    pc = _cell(rq[rec, 0], rq[rec, 1], nx, ny, h) if rpc[rec] and probe_ok else -1
    for j in range(j0, j1 + 1):
        cy = (j + 0.5) * h - py
        for i in range(i0, i1 + 1):
            cx = (i + 0.5) * h - px
            c = j * nx + i
            inside = inflate > 0.0 and cx * cx + cy * cy <= r2
            if not inside and inflate < _HALF_DIAGONAL * h:  # a wider disk already blocks the hit's cell
                if has_n:
                    depth = cx * nxv + cy * nyv
                    inside = 0.0 <= depth <= LAYER_DEPTH * h and abs(cx * nyv - cy * nxv) <= LAYER_HALF_WIDTH * h
                else:
                    inside = c == rhc[rec]
            if inside or c == pc:
                cover[c] += sign
                nt = _touch(c, _DIRTY, flags, touched, nt)
    return nt


@njit(cache=True)
def _cell(x, y, nx, ny, h):
    ix, iy = int(math.floor(x / h)), int(math.floor(y / h))
    if 0 <= ix < nx and 0 <= iy < ny:
        return iy * nx + ix
    return -1


@njit(cache=True)
def _off_centre(x, y, c, nx, h):
    """Distance [m] of (x, y) from the centre of flat cell ``c``."""
    ex, ey = x - ((c % nx) + 0.5) * h, y - ((c // nx) + 0.5) * h
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def _update(ox, oy, cs, sn, ranges, obstacle, normal, has_n, qdx, qdy, nx, ny, h, inflate, clear_radius,
            clear_after, state, flags, slot, cover, claim, touched, rp, rq, rn, rhc, rpc, rmiss, free, meta,
            buf_c, buf_t, out_idx, out_val):
    eps = EPS * h
    nt = 0
    # 1. what each ray says: cells crossed, probe cells hit, probe points passed through
    for k in range(cs.shape[0]):
        dx, dy, r = cs[k], sn[k], ranges[k]
        hc = -1
        kq = -1
        if obstacle[k]:
            hc = _cell(ox + (r + eps) * dx, oy + (r + eps) * dy, nx, ny, h)
            if hc >= 0:
                kq = _cell(ox + r * dx + qdx[k], oy + r * dy + qdy[k], nx, ny, h)
                if kq < 0:
                    kq = hc
        m = grid_walk(ox, oy, dx, dy, 0.0, r, nx, ny, h, buf_c, buf_t)
        for i in range(m):
            if buf_t[i] >= r - eps:
                break  # touched at the end only, or the hit cell
            c = buf_c[i]
            if c == hc:
                continue
            bits = _CROSSED
            f = flags[c]
            if f & _RECORD:
                s = slot[c]
                wx, wy = rq[s, 0] - ox, rq[s, 1] - oy
                proj = wx * dx + wy * dy
                if abs(wx * dy - wy * dx) <= clear_radius and 0.0 <= proj <= r - clear_radius:
                    bits |= _CLEAR
            # _touch written out: a compiled call taking arrays pays their reference counts, per cell crossed
            if not f & _THIS_UPDATE:
                touched[nt] = c
                nt += 1
            flags[c] = f | bits
        if kq >= 0:
            if not flags[kq] & _HIT:
                claim[kq] = k
            nt = _touch(kq, _HIT, flags, touched, nt)
            along = abs(qdx[k] * dy - qdy[k] * dx) <= 1e-9 * h  # probe point on the ray: a trusted depth
            # the probe point lies up to PROBE_DEPTH / HEAD_ON cells beyond the return along an oblique
            # ray: beyond the first-layer regime the cell's centre must lie within the margin of the
            # return itself, a point of the true surface
            if (along and _off_centre(ox + r * dx + qdx[k], oy + r * dy + qdy[k], kq, nx, h) <= PROBE_CENTRE * h
                    and (inflate < _HALF_DIAGONAL * h
                         or _off_centre(ox + r * dx, oy + r * dy, kq, nx, h) <= inflate * (1.0 - 1e-9))):
                flags[kq] |= _CENTRE
    # 2. remembered hits: a probe cell hit gains one (or keeps its own); one passed through often enough loses it
    n0 = nt
    for i in range(n0):
        c = touched[i]
        b = flags[c]
        s = slot[c] if b & _RECORD else -1
        if b & _HIT:
            if s >= 0:
                rmiss[s] = 0
                if b & _CENTRE and not rpc[s]:  # the record now blocks its probe cell too (counted once)
                    nt = _cover(s, -1, nx, ny, h, inflate, rp, rq, rn, rhc, rpc, cover, flags, touched, nt)
                    rpc[s] = True
                    nt = _cover(s, 1, nx, ny, h, inflate, rp, rq, rn, rhc, rpc, cover, flags, touched, nt)
            else:
                if meta[1] > 0:
                    meta[1] -= 1
                    s = free[meta[1]]
                else:
                    s = meta[0]
                    meta[0] += 1
                k = claim[c]
                dx, dy, r = cs[k], sn[k], ranges[k]
                rp[s, 0], rp[s, 1] = ox + r * dx, oy + r * dy
                rq[s, 0], rq[s, 1] = rp[s, 0] + qdx[k], rp[s, 1] + qdy[k]
                rq[s, 2], rq[s, 3] = math.cos(normal[k]), math.sin(normal[k])
                rn[s] = has_n[k]
                rhc[s] = _cell(rp[s, 0] + eps * dx, rp[s, 1] + eps * dy, nx, ny, h)
                rmiss[s] = 0
                rpc[s] = (b & _CENTRE) != 0
                slot[c] = s
                flags[c] |= _RECORD
                nt = _cover(s, 1, nx, ny, h, inflate, rp, rq, rn, rhc, rpc, cover, flags, touched, nt)
        elif b & _CLEAR and s >= 0:
            rmiss[s] += 1
            if rmiss[s] >= clear_after:
                nt = _cover(s, -1, nx, ny, h, inflate, rp, rq, rn, rhc, rpc, cover, flags, touched, nt)
                slot[c] = -1
                flags[c] &= ~_RECORD
                rpc[s] = False
                free[meta[1]] = s
                meta[1] += 1
        if b & _CROSSED and not b & _SEEN:
            flags[c] |= _SEEN | _SEEN_NOW
    # 3. the visible state of every cell touched whose cover or seen changed (any other keeps its state)
    nc = 0
    for i in range(nt):
        c = touched[i]
        b = flags[c]
        flags[c] = b & (_SEEN | _RECORD)
        if not b & (_DIRTY | _SEEN_NOW):
            continue
        new = OCCUPIED if cover[c] > 0 else (FREE if b & _SEEN else UNKNOWN)
        if new != state[c]:
            state[c] = new
            out_idx[nc] = c
            out_val[nc] = new
            nc += 1
    return nc


class Belief:
    """An occupancy belief on ``grid`` (see the module docstring for the rules).

    ``inflate`` [m]: the field's obstacle margin; ``unknown``: how unknown cells count in
    :meth:`blocked`; ``world_size``: ``(width, height)`` [m] of the walls (default the grid's
    extent); ``wall_tolerance`` [m]: a return this close to the wall is the wall (default a
    billionth of a cell; a few ``noise_std`` for a noisy sensor); ``clear_radius`` [m] (default
    a quarter cell) and ``clear_after`` (scans): how remembered hits are forgotten."""

    def __init__(self, grid: Grid, inflate: float = 0.0, unknown: Literal["free", "blocked"] = "free",
                 world_size: tuple[float, float] | None = None, wall_tolerance: float | None = None,
                 clear_radius: float | None = None, clear_after: int = CLEAR_AFTER):
        if unknown not in ("free", "blocked"):
            raise ValueError(f"unknown {unknown!r} must be 'free' or 'blocked'")
        if not 1 <= int(clear_after) <= 255:
            raise ValueError(f"clear_after {clear_after} must lie in 1..255 scans")
        self.grid = grid
        self.inflate = max(float(inflate), 0.0)
        self.unknown = unknown
        w, h = world_size if world_size is not None else (grid.width, grid.height)
        self.world_size = (float(w), float(h))
        self.wall_tolerance = EPS * grid.resolution if wall_tolerance is None else float(wall_tolerance)
        self.clear_radius = CLEAR_RADIUS * grid.resolution if clear_radius is None else float(clear_radius)
        self.clear_after = int(clear_after)
        n = grid.nx * grid.ny
        self._state = np.zeros(n, dtype=np.uint8)  # what is shown and solved on
        self._flags = np.zeros(n, dtype=np.uint8)  # _SEEN, _RECORD; the bits of an update while it runs
        self._slot = np.full(n, -1, dtype=np.int32)  # the remembered hit whose probe point lies in it
        self._cover = np.zeros(n, dtype=np.int32)  # remembered hits blocking it
        self._claim = np.zeros(n, dtype=np.int32)
        self._touched = np.empty(n, dtype=np.int32)
        self._out_idx = np.empty(n, dtype=np.int32)
        self._out_val = np.empty(n, dtype=np.uint8)
        self._buf_c = np.empty(grid.nx + grid.ny + 2, dtype=np.int64)
        self._buf_t = np.empty(grid.nx + grid.ny + 2)
        self._meta = np.zeros(2, dtype=np.int64)  # records used (high water), free records
        self._grow(1024)

    def _grow(self, capacity: int) -> None:
        """Room for ``capacity`` remembered hits: point, probe point + normal, has-normal, hit cell, misses."""
        old = getattr(self, "_rp", None)
        cap = min(int(capacity), self._state.size)
        rp, rq = np.zeros((cap, 2)), np.zeros((cap, 4))
        rn, rhc, rmiss = np.zeros(cap, np.bool_), np.zeros(cap, np.int32), np.zeros(cap, np.uint8)
        rpc = np.zeros(cap, np.bool_)
        free = np.zeros(cap, np.int32)
        if old is not None:
            k = len(old)
            rp[:k], rq[:k], rn[:k], rhc[:k], rmiss[:k] = self._rp, self._rq, self._rn, self._rhc, self._rmiss
            rpc[:k] = self._rpc
            free[:k] = self._free
        self._rp: np.ndarray = rp
        self._rq: np.ndarray = rq
        self._rn: np.ndarray = rn
        self._rhc: np.ndarray = rhc
        self._rmiss: np.ndarray = rmiss
        self._free: np.ndarray = free
        self._rpc: np.ndarray = rpc

    @classmethod
    def for_lidar(cls, grid: Grid, spec: LidarSpec, inflate: float = 0.0,
                  world_size: tuple[float, float] | None = None) -> Belief:
        """A belief for ``spec``: its ``unknown`` rule, and a wall tolerance of 3 noise sigmas."""
        tol = 3.0 * spec.noise_std if spec.noise_std > 0 else None
        return cls(grid, inflate, spec.unknown, world_size, tol)

    # -- reading -------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """The cells ``(ny, nx)`` uint8 (``UNKNOWN``, ``FREE``, ``OCCUPIED``), a read-only view."""
        v = self._state.reshape(self.grid.shape).view()
        v.setflags(write=False)
        return v

    def blocked(self, unknown: Literal["free", "blocked"] | None = None) -> np.ndarray:
        """The mask ``(ny, nx)`` bool a solve uses: occupied cells, plus unknown ones when
        ``unknown`` (default this belief's rule) is ``'blocked'``."""
        rule = self.unknown if unknown is None else unknown
        if rule not in ("free", "blocked"):
            raise ValueError(f"unknown {rule!r} must be 'free' or 'blocked'")
        s = self.state
        return (s == OCCUPIED) | (s == UNKNOWN) if rule == "blocked" else s == OCCUPIED

    def hit_points(self) -> np.ndarray:
        """The remembered hits (K, 2) [m], in the order of their probe cells."""
        return self._rp[self._slot[self._slot >= 0]].copy()

    @property
    def unknown_cells(self) -> int:
        return int(np.count_nonzero(self._state == UNKNOWN))

    @property
    def discovered_cells(self) -> int:
        """Cells that are free or occupied now."""
        return self._state.size - self.unknown_cells

    # -- changing ------------------------------------------------------------------------
    def update(self, scan: Scan) -> BeliefDiff | None:
        """Fold one scan in; the cells whose state it changed, or None when it changed none."""
        g = self.grid
        if self._meta[0] + len(scan.ranges) > len(self._rp) < self._state.size:
            self._grow(2 * (self._meta[0] + len(scan.ranges)))
        ox, oy = (float(v) for v in scan.origin)
        angles = np.asarray(scan.angles, dtype=float)
        cs, sn = np.cos(angles), np.sin(angles)
        ranges = np.ascontiguousarray(scan.ranges, dtype=float)
        n_rays = len(ranges)
        obstacle, normal, has_n, qdx, qdy = scan_returns(
            ox, oy, cs, sn, ranges, np.ascontiguousarray(scan.hit, dtype=np.bool_),
            np.ascontiguousarray(scan.endpoints, dtype=float).reshape(n_rays, 2), scan.full_circle, g.resolution,
            *self.world_size, self.wall_tolerance, PROBE_DEPTH * g.resolution)
        n = _update(ox, oy, cs, sn, ranges, obstacle, normal, has_n, qdx, qdy, g.nx, g.ny, float(g.resolution),
                    self.inflate, self.clear_radius, self.clear_after, self._state, self._flags, self._slot,
                    self._cover, self._claim, self._touched, self._rp, self._rq, self._rn,
                    self._rhc, self._rpc, self._rmiss, self._free, self._meta, self._buf_c, self._buf_t,
                    self._out_idx, self._out_val)
        if n == 0:
            return None
        order = np.argsort(self._out_idx[:n], kind="stable")
        return BeliefDiff(float(scan.t), self._out_idx[:n][order].copy(), self._out_val[:n][order].copy())


def replay(shape: tuple[int, int], diffs, until: float | None = None) -> np.ndarray:
    """The belief ``(ny, nx)`` after applying ``diffs`` in order to an all-unknown grid, stopping
    after the last diff whose time is ``<= until`` (all of them when None)."""
    state = np.full(int(shape[0]) * int(shape[1]), UNKNOWN, dtype=np.uint8)
    for d in diffs:
        if until is not None and d.t > until:
            break
        state[d.indices] = d.values
    return state.reshape(shape)

"""A 2-D lidar: rays from the robot's pose against the true geometry.

:class:`LidarSpec` is the sensor (range [m], rays, fov [deg], rate [Hz], noise [m], and how the
belief treats cells no ray has seen); :func:`cast` takes one scan from a pose
``(x, y, heading)`` [m, m, rad] in a :class:`~hpfviz.sensing.world.WorldGeometry`.

Ray layout: a full circle (``fov_deg == 360``) has ray ``k`` at ``heading + 2 pi k / rays``; a
narrower fan spreads the rays evenly from ``heading - fov/2`` to ``heading + fov/2``, both ends
included (one ray points along the heading).

What a ray hits: the first point of the closed obstacles (rect, circle, polygon, as the
simulator's signed-clearance collision test treats them), of a blocked map cell (a closed box)
or of the outer wall of ``[0, W] x [0, H]``.  A ray whose first contact lies within ``range``
returns it (``hit``); otherwise it returns ``range`` with ``hit`` False.  A pose inside an
obstacle returns 0 on every ray.  With ``noise_std > 0`` every return gets independent
Gaussian noise from the caller's generator, clipped to ``[0, range]`` (no-return rays stay at
``range``), so a scan is a deterministic function of the pose, the world and the seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from .raygrid import grid_walk
from .world import WorldGeometry

#: Most rays one scan may have.
MAX_RAYS = 4096

#: What a ray's first contact was (``Scan.kind``).
MISS, WALL, SHAPE, CELL = 0, 1, 2, 3


@dataclass(frozen=True)
class LidarSpec:
    """A planar lidar.  ``unknown``: how cells no ray has seen count in the belief's mask."""

    range: float = 3.0
    rays: int = 180
    fov_deg: float = 360.0
    rate_hz: float = 10.0
    noise_std: float = 0.0
    unknown: Literal["free", "blocked"] = "free"

    def __post_init__(self):
        problems = []
        if not (math.isfinite(self.range) and self.range > 0):
            problems.append(f"range {self.range} must be > 0 m")
        if not (1 <= int(self.rays) <= MAX_RAYS) or int(self.rays) != self.rays:
            problems.append(f"rays {self.rays} must be an integer in 1..{MAX_RAYS}")
        if not (0 < self.fov_deg <= 360):
            problems.append(f"fov_deg {self.fov_deg} must lie in (0, 360]")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            problems.append(f"rate_hz {self.rate_hz} must be > 0 Hz")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0):
            problems.append(f"noise_std {self.noise_std} must be >= 0 m")
        if self.unknown not in ("free", "blocked"):
            problems.append(f"unknown {self.unknown!r} must be 'free' or 'blocked'")
        if problems:
            raise ValueError("; ".join(problems))
        object.__setattr__(self, "rays", int(self.rays))

    def check_rate(self, dt: float) -> None:
        """Raise when scans would come faster than the integration steps ``dt`` [s] can take them."""
        if self.rate_hz * dt > 1.0 + 1e-9:
            raise ValueError(f"rate_hz {self.rate_hz:g} exceeds the integration rate 1/dt = {1.0 / dt:g} Hz")

    @property
    def period(self) -> float:
        """Time between scans [s]."""
        return 1.0 / self.rate_hz

    def angles(self, heading: float = 0.0) -> np.ndarray:
        """World angles [rad] of the rays for a robot heading ``heading`` [rad]."""
        n = self.rays
        if self.fov_deg >= 360.0:
            return heading + 2.0 * np.pi * np.arange(n) / n
        if n == 1:
            return np.array([float(heading)])
        half = 0.5 * math.radians(self.fov_deg)
        return heading + np.linspace(-half, half, n)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Scan:
    """One scan: ``angles`` (n,) world angles [rad], ``ranges`` (n,) [m] (``max_range`` where
    nothing returned), ``hit`` (n,) bool, ``endpoints`` (n, 2) [m], ``kind`` (n,) what the
    noise-free ray touched first (``MISS, WALL, SHAPE, CELL``: ground truth for tests and
    displays; the belief does not read it), taken at ``origin`` [m] at time ``t`` [s]."""

    origin: tuple[float, float]
    heading: float
    angles: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray
    endpoints: np.ndarray
    kind: np.ndarray
    max_range: float
    t: float = 0.0

    @property
    def full_circle(self) -> bool:
        """The rays cover the whole circle evenly (a 360 degree lidar): the last ray neighbours the first."""
        n = len(self.angles)
        return n >= 3 and abs((self.angles[1] - self.angles[0]) * n - 2.0 * np.pi) < 1e-9

    @property
    def directions(self) -> np.ndarray:
        """Unit ray directions (n, 2)."""
        return np.column_stack([np.cos(self.angles), np.sin(self.angles)])


@njit(cache=True)
def _ray_rect(ox, oy, dx, dy, x0, y0, x1, y1):
    tmin, tmax = -math.inf, math.inf
    for axis in range(2):
        o = ox if axis == 0 else oy
        d = dx if axis == 0 else dy
        lo = x0 if axis == 0 else y0
        hi = x1 if axis == 0 else y1
        if d == 0.0:
            if o < lo or o > hi:
                return math.inf
        else:
            ta = (lo - o) / d
            tb = (hi - o) / d
            if ta > tb:
                ta, tb = tb, ta
            tmin = max(tmin, ta)
            tmax = min(tmax, tb)
    if tmin > tmax or tmax < 0.0:
        return math.inf
    return max(tmin, 0.0)


@njit(cache=True)
def _ray_circle(ox, oy, dx, dy, cx, cy, r):
    wx, wy = ox - cx, oy - cy
    c = wx * wx + wy * wy - r * r
    if c <= 0.0:
        return 0.0
    b = wx * dx + wy * dy
    disc = b * b - c
    if disc < 0.0 or b > 0.0:
        return math.inf
    return max(-b - math.sqrt(disc), 0.0)


@njit(cache=True)
def _ray_segment(ox, oy, dx, dy, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    wx, wy = ax - ox, ay - oy
    den = dx * ey - dy * ex
    scale = abs(ex) + abs(ey)
    if abs(den) <= 1e-14 * scale:
        if abs(wx * dy - wy * dx) > 1e-12 * (1.0 + abs(wx) + abs(wy)):
            return math.inf  # parallel, apart
        ta = wx * dx + wy * dy
        tb = (bx - ox) * dx + (by - oy) * dy
        if max(ta, tb) < 0.0:
            return math.inf
        return max(min(ta, tb), 0.0)
    t = (wx * ey - wy * ex) / den
    s = (wx * dy - wy * dx) / den
    if t >= 0.0 and -1e-12 <= s <= 1.0 + 1e-12:
        return t
    return math.inf


@njit(cache=True)
def _inside_any(ox, oy, rects, circles, edges, edge_start):
    """The pose lies in a closed obstacle."""
    for k in range(rects.shape[0]):
        if rects[k, 0] <= ox <= rects[k, 2] and rects[k, 1] <= oy <= rects[k, 3]:
            return True
    for k in range(circles.shape[0]):
        if (ox - circles[k, 0]) ** 2 + (oy - circles[k, 1]) ** 2 <= circles[k, 2] ** 2:
            return True
    for p in range(edge_start.shape[0] - 1):
        inside = False
        for e in range(edge_start[p], edge_start[p + 1]):
            x1, y1, x2, y2 = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
            # on the edge counts as inside (closed set)
            ex, ey = x2 - x1, y2 - y1
            den = ex * ex + ey * ey
            f = 0.0 if den == 0.0 else min(max(((ox - x1) * ex + (oy - y1) * ey) / den, 0.0), 1.0)
            if math.hypot(ox - (x1 + f * ex), oy - (y1 + f * ey)) <= 1e-12:
                return True
            if y1 != y2 and ((y1 > oy) != (y2 > oy)) and ox < x1 + (oy - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
        if inside:
            return True
    return False


@njit(cache=True)
def _cast(ox, oy, cs, sn, rmax, W, H, rects, circles, edges, edge_start, cells, ch, out_t, out_kind):
    n = cs.shape[0]
    in_world = 0.0 <= ox <= W and 0.0 <= oy <= H
    if not in_world or _inside_any(ox, oy, rects, circles, edges, edge_start):
        for k in range(n):
            out_t[k] = 0.0
            out_kind[k] = WALL if not in_world else SHAPE
        return
    my, mx = cells.shape
    buf_c = np.empty(mx + my + 2, dtype=np.int64)
    buf_t = np.empty(mx + my + 2)
    for k in range(n):
        dx, dy = cs[k], sn[k]
        best = math.inf
        if dx > 0.0:
            best = (W - ox) / dx
        elif dx < 0.0:
            best = -ox / dx
        if dy > 0.0:
            best = min(best, (H - oy) / dy)
        elif dy < 0.0:
            best = min(best, -oy / dy)
        best = max(best, 0.0)
        kind = WALL
        for j in range(rects.shape[0]):
            t = _ray_rect(ox, oy, dx, dy, rects[j, 0], rects[j, 1], rects[j, 2], rects[j, 3])
            if t < best:
                best, kind = t, SHAPE
        for j in range(circles.shape[0]):
            t = _ray_circle(ox, oy, dx, dy, circles[j, 0], circles[j, 1], circles[j, 2])
            if t < best:
                best, kind = t, SHAPE
        for j in range(edges.shape[0]):
            t = _ray_segment(ox, oy, dx, dy, edges[j, 0], edges[j, 1], edges[j, 2], edges[j, 3])
            if t < best:
                best, kind = t, SHAPE
        if mx > 0:
            m = grid_walk(ox, oy, dx, dy, 0.0, min(best, rmax), mx, my, ch, buf_c, buf_t)
            for i in range(m):
                c = buf_c[i]
                if cells[c // mx, c % mx]:
                    if buf_t[i] < best:
                        best, kind = buf_t[i], CELL
                    break
        if best > rmax:
            out_t[k] = rmax
            out_kind[k] = MISS
        else:
            out_t[k] = best
            out_kind[k] = kind


_NO_CELLS = _readonly(np.zeros((0, 0), dtype=np.bool_))


def true_ranges(spec: LidarSpec, pose, world: WorldGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noise-free ``(angles, ranges, kind)`` of a scan from ``pose`` (movers must already be placed)."""
    angles, _, _, out_t, out_kind = _true_ranges(spec, pose, world)
    return angles, out_t, out_kind


def _true_ranges(spec: LidarSpec, pose, world: WorldGeometry):
    """:func:`true_ranges` with the rays' cosines and sines: ``(angles, cos, sin, ranges, kind)``."""
    x, y, heading = (float(v) for v in pose)
    angles = spec.angles(heading)
    packed = world.packed.near(x, y, spec.range)
    cells = world.cells if world.cells is not None else _NO_CELLS
    out_t = np.empty(len(angles))
    out_kind = np.empty(len(angles), dtype=np.int8)
    cs, sn = np.cos(angles), np.sin(angles)
    _cast(x, y, cs, sn, float(spec.range), float(world.width), float(world.height),
          packed.rects, packed.circles, packed.edges, packed.edge_start, cells, float(world.cell_size or 1.0),
          out_t, out_kind)
    return angles, cs, sn, out_t, out_kind


def cast(spec: LidarSpec, pose, world: WorldGeometry, rng: np.random.Generator | int | None = None,
         t: float = 0.0) -> Scan:
    """One scan from ``pose = (x, y, heading)`` in ``world`` at time ``t`` [s] (movers placed at ``t``).

    ``rng``: a numpy Generator (or a seed) for the noise; required when ``spec.noise_std > 0``,
    so that two scans never share a noise draw by accident."""
    w = world.at(t)
    angles, cs, sn, ranges, kind = _true_ranges(spec, pose, w)
    hit = kind != MISS
    if spec.noise_std > 0:
        if rng is None:
            raise ValueError("a lidar with noise_std > 0 needs a seeded rng (a numpy Generator or an int seed)")
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        noise = gen.normal(0.0, spec.noise_std, size=len(angles))
        ranges = np.where(hit, np.clip(ranges + noise, 0.0, spec.range), ranges)
    x, y = float(pose[0]), float(pose[1])
    ends = np.empty((len(angles), 2))
    ends[:, 0] = x + ranges * cs
    ends[:, 1] = y + ranges * sn
    return Scan(origin=(x, y), heading=float(pose[2]), angles=_readonly(angles), ranges=_readonly(ranges),
                hit=_readonly(hit), endpoints=_readonly(ends), kind=_readonly(kind), max_range=float(spec.range),
                t=float(t))

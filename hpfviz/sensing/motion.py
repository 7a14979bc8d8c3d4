"""Moving obstacles: where a shape is at time t.  Pure numpy, deterministic.

Two motions, both translations of the shape as drawn (no rotation):

* :class:`LinearMotion` -- constant velocity ``(vx, vy)`` [m/s].  With ``bounce`` the shape's
  bounding box reflects off the world's outer walls ``[0, W] x [0, H]`` (each axis folds into a
  triangle wave, so the position is a closed form of t, never an accumulated step); without it
  the shape drifts on, out of the world if it must.  Other obstacles are not walls to a mover.
* :class:`WaypointMotion` -- the centre of the shape's bounding box travels at ``speed`` [m/s]
  from where the shape is drawn through ``points`` in order, along straight segments.  With
  ``loop`` it closes the route back to where it was drawn and repeats; without it it stops at
  the last point.

A :class:`Mover` binds a motion to its shape and the world's size; ``offset_at(t)`` is the
translation [m] at time t [s] and ``shape_at(t)`` the translated shape, the geometry rays and
collisions use at that time.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..field.geometry import Circle, Polygon, Rect, Shape


def translate(shape: Shape, dx: float, dy: float) -> Shape:
    """``shape`` moved by ``(dx, dy)`` [m]."""
    if dx == 0.0 and dy == 0.0:
        return shape
    if isinstance(shape, Rect):
        return Rect(shape.x + dx, shape.y + dy, shape.w, shape.h)
    if isinstance(shape, Circle):
        return Circle(shape.x + dx, shape.y + dy, shape.r)
    return Polygon(tuple((float(x) + dx, float(y) + dy) for x, y in shape.points))


def anchor(shape: Shape) -> tuple[float, float]:
    """The reference point of a shape for waypoints: the centre of its bounding box [m]."""
    x0, y0, x1, y1 = shape.bounds
    return (0.5 * (float(x0) + float(x1)), 0.5 * (float(y0) + float(y1)))


@dataclass(frozen=True)
class LinearMotion:
    """Constant velocity [m/s]; ``bounce``: reflect off the world's walls."""

    velocity: tuple[float, float]
    bounce: bool = True

    def __post_init__(self):
        if not all(math.isfinite(float(v)) for v in self.velocity) or len(self.velocity) != 2:
            raise ValueError(f"velocity {self.velocity} must be two finite numbers [m/s]")


@dataclass(frozen=True)
class WaypointMotion:
    """The bounding-box centre visits ``points`` [m] at ``speed`` [m/s]; ``loop``: back to the start, repeat."""

    points: tuple[tuple[float, float], ...]
    speed: float
    loop: bool = True

    def __post_init__(self):
        if not self.points:
            raise ValueError("waypoints need at least one point")
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"waypoint speed {self.speed} must be > 0 m/s")


Motion = LinearMotion | WaypointMotion


def _fold(s: float, length: float) -> float:
    """``s`` reflected into ``[0, length]`` (a triangle wave of period ``2 length``)."""
    if length <= 0.0:
        return 0.0
    r = math.fmod(s, 2.0 * length)
    if r < 0.0:
        r += 2.0 * length
    return r if r <= length else 2.0 * length - r


@dataclass(frozen=True)
class Mover:
    """A shape with its motion in a world of ``width x height`` [m] (the walls a linear mover bounces off)."""

    shape: Shape
    motion: Motion
    width: float
    height: float

    def offset_at(self, t: float) -> tuple[float, float]:
        """Translation ``(dx, dy)`` [m] of the shape at time ``t`` [s] (t < 0 is t = 0)."""
        t = max(float(t), 0.0)
        m = self.motion
        if isinstance(m, LinearMotion):
            vx, vy = float(m.velocity[0]), float(m.velocity[1])
            if not m.bounce:
                return (vx * t, vy * t)
            x0, y0, x1, y1 = self._box
            out = []
            for lo, hi, v, extent in ((x0, x1, vx, self.width), (y0, y1, vy, self.height)):
                span = extent - (hi - lo)  # room the box has along this axis
                if v == 0.0 or span <= 0.0:
                    out.append(0.0)
                else:
                    out.append(_fold(lo + v * t, span) - lo)
            return (out[0], out[1])
        return self._along_route(t)

    @cached_property
    def _box(self) -> tuple[float, float, float, float]:
        """The shape's bounding box as drawn, ``(x0, y0, x1, y1)`` [m]."""
        x0, y0, x1, y1 = (float(v) for v in self.shape.bounds)
        return x0, y0, x1, y1

    @cached_property
    def _route(self) -> tuple[tuple[float, float], list[list[float]], list[float], list[float]]:
        """A waypoint route: its anchor, its points (the anchor first, and last on a loop), the
        segment lengths and their running sums [m]."""
        m = self.motion
        assert isinstance(m, WaypointMotion)
        a = np.asarray(anchor(self.shape))
        route = np.vstack([a[None, :], np.asarray(m.points, dtype=float)])
        if m.loop:
            route = np.vstack([route, a[None, :]])
        seg = np.hypot(*np.diff(route, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        return (float(a[0]), float(a[1])), route.tolist(), seg.tolist(), cum.tolist()

    def _along_route(self, t: float) -> tuple[float, float]:
        m = self.motion
        assert isinstance(m, WaypointMotion)
        (ax, ay), route, seg, cum = self._route
        total = cum[-1]
        if total <= 0.0:
            px, py = route[-1]
        else:
            s = m.speed * t
            s = math.fmod(s, total) if m.loop else min(s, total)
            k = min(max(bisect_right(cum, s) - 1, 0), len(seg) - 1)
            f = 0.0 if seg[k] == 0 else (s - cum[k]) / seg[k]
            (x0, y0), (x1, y1) = route[k], route[k + 1]
            px, py = x0 + f * (x1 - x0), y0 + f * (y1 - y0)
        return (px - ax, py - ay)

    def shape_at(self, t: float) -> Shape:
        """The shape where it is at time ``t`` [s]."""
        dx, dy = self.offset_at(t)
        return translate(self.shape, dx, dy)

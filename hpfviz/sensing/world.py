"""The true geometry a sensor sees: the same shapes collisions use, map cells, movers.

A :class:`WorldGeometry` is what :func:`hpfviz.sensing.lidar.cast` shoots rays at:

* ``width x height`` [m]: the outer walls of ``[0, W] x [0, H]``;
* ``shapes``: exact obstacles (:mod:`hpfviz.field.geometry`, closed sets, as the simulator's
  signed-clearance collision test uses them);
* ``cells``: an occupancy map laid over the world, ``(my, mx)`` bool with row 0 at y = 0 and its
  lower-left corner at (0, 0), cell size ``cell_size`` [m]; every blocked cell is the closed
  box the simulator's collision test sees (``scenario.maps.map_rects``);
* ``movers``: :class:`~hpfviz.sensing.motion.Mover` obstacles, placed at time t by :meth:`at`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit

from ..field.geometry import Circle, Polygon, Rect, Shape
from .motion import Mover


@dataclass(frozen=True, eq=False)
class Packed:
    """Shapes as flat arrays for the ray kernels: rects ``(R, 4)`` as ``x0, y0, x1, y1``, circles
    ``(C, 3)`` as ``x, y, r``, polygon edges ``(E, 4)`` as ``ax, ay, bx, by`` with polygon ``k``
    owning edges ``edge_start[k]:edge_start[k + 1]`` and bounds ``poly_bounds[k]``."""

    rects: np.ndarray
    circles: np.ndarray
    edges: np.ndarray
    edge_start: np.ndarray
    poly_bounds: np.ndarray

    @classmethod
    def of(cls, shapes) -> Packed:
        rects, circles, edges, starts, pb = [], [], [], [0], []
        for s in shapes:
            if isinstance(s, Rect):
                rects.append(s.bounds)
            elif isinstance(s, Circle):
                circles.append((s.x, s.y, s.r))
            elif isinstance(s, Polygon):
                v = s.array
                edges.append(np.hstack([v, np.roll(v, -1, axis=0)]))
                starts.append(starts[-1] + len(v))
                pb.append(s.bounds)
            else:
                raise TypeError(f"unknown shape {type(s).__name__}")
        return cls(
            rects=np.asarray(rects, dtype=float).reshape(-1, 4),
            circles=np.asarray(circles, dtype=float).reshape(-1, 3),
            edges=np.vstack(edges) if edges else np.zeros((0, 4)),
            edge_start=np.asarray(starts, dtype=np.int64),
            poly_bounds=np.asarray(pb, dtype=float).reshape(-1, 4),
        )

    def concat(self, other: Packed) -> Packed:
        """Both sets of shapes in one."""
        return Packed(np.vstack([self.rects, other.rects]), np.vstack([self.circles, other.circles]),
                      np.vstack([self.edges, other.edges]),
                      np.concatenate([self.edge_start, other.edge_start[1:] + self.edge_start[-1]]),
                      np.vstack([self.poly_bounds, other.poly_bounds]))

    def near(self, x: float, y: float, reach: float) -> Packed:
        """Only the shapes whose bounding box lies within ``reach`` [m] of ``(x, y)``."""
        return Packed(*_near(self.rects, self.circles, self.edges, self.edge_start, self.poly_bounds,
                             float(x), float(y), float(reach)))


@njit(cache=True)
def _close(x0, y0, x1, y1, x, y, reach):
    """The box ``[x0, x1] x [y0, y1]`` lies within ``reach`` of ``(x, y)``."""
    dx = max(max(x0 - x, x - x1), 0.0)
    dy = max(max(y0 - y, y - y1), 0.0)
    return dx * dx + dy * dy <= reach * reach


@njit(cache=True)
def _near(rects, circles, edges, edge_start, poly_bounds, x, y, reach):
    """The arrays of :meth:`Packed.near`: the shapes near ``(x, y)``, in their order."""
    keep_r = np.zeros(rects.shape[0], dtype=np.bool_)
    for k in range(rects.shape[0]):
        keep_r[k] = _close(rects[k, 0], rects[k, 1], rects[k, 2], rects[k, 3], x, y, reach)
    keep_c = np.zeros(circles.shape[0], dtype=np.bool_)
    for k in range(circles.shape[0]):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        keep_c[k] = _close(cx - r, cy - r, cx + r, cy + r, x, y, reach)
    keep_p = np.zeros(poly_bounds.shape[0], dtype=np.bool_)
    n_edges = 0
    for k in range(poly_bounds.shape[0]):
        keep_p[k] = _close(poly_bounds[k, 0], poly_bounds[k, 1], poly_bounds[k, 2], poly_bounds[k, 3], x, y, reach)
        if keep_p[k]:
            n_edges += edge_start[k + 1] - edge_start[k]
    out_e = np.empty((n_edges, 4))
    starts = np.zeros(np.count_nonzero(keep_p) + 1, dtype=np.int64)
    m = 0
    for k in range(poly_bounds.shape[0]):
        if keep_p[k]:
            e0 = starts[m]
            for e in range(edge_start[k], edge_start[k + 1]):
                out_e[e0 + e - edge_start[k]] = edges[e]
            starts[m + 1] = e0 + edge_start[k + 1] - edge_start[k]
            m += 1
    return rects[keep_r], circles[keep_c], out_e, starts, poly_bounds[keep_p]


@dataclass(frozen=True, eq=False)
class WorldGeometry:
    """The true world at one time (``movers`` still unplaced: see :meth:`at`)."""

    width: float
    height: float
    shapes: tuple[Shape, ...] = ()
    cells: np.ndarray | None = None
    cell_size: float = 0.0
    movers: tuple[Mover, ...] = field(default=())

    def __post_init__(self):
        if not (self.width > 0 and self.height > 0):
            raise ValueError(f"world {self.width} x {self.height} m must have a positive size")
        if self.cells is not None:
            c = np.ascontiguousarray(self.cells, dtype=np.bool_)
            c.setflags(write=False)
            object.__setattr__(self, "cells", c)
            if not self.cell_size > 0:
                raise ValueError("cells need a positive cell_size [m]")
        object.__setattr__(self, "shapes", tuple(self.shapes))
        object.__setattr__(self, "movers", tuple(self.movers))

    def shapes_at(self, t: float) -> list[Shape]:
        """The exact shapes at time ``t`` [s]: the static ones, then every mover where it is."""
        return list(self.shapes) + [m.shape_at(t) for m in self.movers]

    def at(self, t: float) -> WorldGeometry:
        """This world frozen at time ``t`` [s]: movers placed and folded into ``shapes``."""
        if not self.movers:
            return self
        moved = [m.shape_at(t) for m in self.movers]
        out = WorldGeometry(self.width, self.height, self.shapes + tuple(moved), self.cells, self.cell_size)
        out.__dict__["packed"] = self.packed.concat(Packed.of(moved))  # the static shapes are packed once
        return out

    @cached_property
    def packed(self) -> Packed:
        """The static shapes packed for the ray kernels (movers are placed per time by :meth:`at`)."""
        return Packed.of(self.shapes)
